// Reading an input file whole, with a cap (issue 12, item 9): a scene or mesh path naming
// /dev/zero, a FIFO or a huge file used to be read until memory ran out. Only regular files are
// read, at most `maxBytes` of them; what is refused is an InputError placed as the caller's
// InputFileNaming says (the file itself, or the key that names it).
#pragma once
#include "errors.h"

#include <cstdint>
#include <string>

namespace caustic {

// Scene files describe meshes by file name, so a large scene of thousands of shapes is still well
// under a megabyte. At 64 MiB of text the parsed document (nlohmann::json, a few times the text)
// stays far below bake.memory_limit_gib's default.
inline constexpr std::uintmax_t kMaxSceneFileBytes = std::uintmax_t(64) << 20;
// About 50 million triangles of OBJ text; the mesh, its vertices and Embree's BVH already need
// several GiB at that size.
inline constexpr std::uintmax_t kMaxObjFileBytes = std::uintmax_t(2) << 30;

// How the errors of reading a file are placed and headed (errors.h): a file named on the command
// line is the place itself ("scene.json: cannot open scene file: ..."); a file a key names is placed
// at the key ("scene.json: /shapes/0/file: cannot open mesh 'm.obj' (resolved to ...): ...").
struct InputFileNaming {
  FileLoc namedAt;         // the key that names the file; empty: the file was named on the command line
  std::string cannotOpen;  // the heading when it cannot be opened or read: "cannot open scene file"
  std::string refused;     // the heading when it is there but refused (too large): "scene file refused"
};

// "64 MiB", "2 GiB", "300.5 MiB".
std::string describeBytes(std::uintmax_t bytes);

// The contents of the regular file at `path`. Throws InputError (placed and headed as `naming`
// says; its message() is the reason alone) when it cannot be opened or read, is a directory or not
// a regular file (a device such as /dev/zero, a FIFO, a socket), or holds more than `maxBytes`
// (`kind` names the files in the message: "scene files", "OBJ files").
std::string readInputFile(const std::string& path, std::uintmax_t maxBytes, const char* kind,
                          const InputFileNaming& naming = {});

}  // namespace caustic
