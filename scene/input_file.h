// Reading an input file whole, with a cap (issue 12, item 9): a scene or mesh path naming
// /dev/zero, a FIFO or a huge file used to be read until memory ran out. Only regular files are
// read, at most `maxBytes` of them; what is refused says why in InputFileError::what() (no file
// name: the caller adds the place).
#pragma once
#include <cstdint>
#include <stdexcept>
#include <string>

namespace caustic {

// Scene files describe meshes by file name, so a large scene of thousands of shapes is still well
// under a megabyte. At 64 MiB of text the parsed document (nlohmann::json, a few times the text)
// stays far below bake.memory_limit_gib's default.
inline constexpr std::uintmax_t kMaxSceneFileBytes = std::uintmax_t(64) << 20;
// About 50 million triangles of OBJ text; the mesh, its vertices and Embree's BVH already need
// several GiB at that size.
inline constexpr std::uintmax_t kMaxObjFileBytes = std::uintmax_t(2) << 30;

class InputFileError : public std::runtime_error {
 public:
  InputFileError(bool cannotOpen, const std::string& what) : std::runtime_error(what), cannotOpen_(cannotOpen) {}
  bool cannotOpen() const { return cannotOpen_; }  // false: the file is there but refused (too large)

 private:
  bool cannotOpen_;
};

// "64 MiB", "2 GiB", "300.5 MiB".
std::string describeBytes(std::uintmax_t bytes);

// The contents of the regular file at `path`. Throws InputFileError when it cannot be opened or
// read, is a directory or not a regular file (a device such as /dev/zero, a FIFO, a socket), or
// holds more than `maxBytes` (`kind` names the files in the message: "scene files", "OBJ files").
std::string readInputFile(const std::string& path, std::uintmax_t maxBytes, const char* kind);

}  // namespace caustic
