// Typed exceptions thrown by library code; only main() catches them and picks an exit code
// (OpenVDB Exceptions.h style). An input error carries its place as a value, a FileLoc (pbrt-v4's
// FileLoc, src/pbrt/util/error.h), formatted in one place: toString(const FileLoc&).
#pragma once
#include <stdexcept>
#include <string>
#include <utility>

namespace caustic {

// Where in the input something is. Every part is optional: an empty string or 0 is unknown.
//   file + pointer:        "scene.json: /lights/0/intensity"  (a JSON pointer, or a glTF path)
//   file + line (+ column): "scene.json:3:10", "m.obj:12"
//   line (+ column) only:  "line 12", "line 12, column 3"    (the file is named by the context)
//   pointer only:          "--voxel-size"                    (a command-line option)
struct FileLoc {
  FileLoc() = default;
  explicit FileLoc(std::string file, std::string pointer = {}, int line = 0, int column = 0)
      : file(std::move(file)), pointer(std::move(pointer)), line(line), column(column) {}

  std::string file;
  std::string pointer;
  int line = 0;    // 1-based
  int column = 0;  // 1-based, in UTF-8 code points
  bool empty() const { return file.empty() && pointer.empty() && line == 0; }
};

std::string toString(const FileLoc& loc);

// Bad user input: where (loc()) and what (message()): what() is "LOC: MESSAGE", e.g.
// "scene.json: /lights/0/intensity: expected a number >= 0, got -3".
//
// An error in a file that a key of another file names (a scene's mesh or density grid) is placed
// at that key, namedAt(), as well: "NAMEDAT: HEADING: LOC: MESSAGE", where the heading names the
// file ("cannot read mesh 'm.obj' (resolved to /abs/m.obj)") and then LOC drops the file name
// ("line 3"), e.g. "scene.json: /shapes/0/file: cannot read mesh 'm.obj' (resolved to
// /abs/m.obj): line 3: vertex position coordinate 'nan' is not a finite decimal number". Without
// a heading LOC keeps its file: "scene.json: /media/0/density/file: fog.vdb: no grid named ...".
// A file named on the command line has no namedAt; its heading follows LOC:
// "scene.json: cannot open scene file: No such file or directory".
class InputError : public std::runtime_error {
 public:
  // An error with no place (a command-line check): what() is the message.
  explicit InputError(const std::string& message) : InputError(FileLoc{}, message) {}
  InputError(FileLoc loc, std::string message) : InputError(FileLoc{}, std::string(), std::move(loc), std::move(message)) {}
  InputError(FileLoc namedAt, std::string heading, FileLoc loc, std::string message);

  const FileLoc& loc() const { return loc_; }
  const FileLoc& namedAt() const { return namedAt_; }
  const std::string& heading() const { return heading_; }
  const std::string& message() const { return message_; }

 private:
  FileLoc namedAt_;
  std::string heading_;
  FileLoc loc_;
  std::string message_;
};

// A request the machine cannot satisfy (e.g. a grid too large for the memory limit).
class ResourceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// An output file could not be written.
class OutputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace caustic
