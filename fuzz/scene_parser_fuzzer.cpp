// libFuzzer target for the scene parser (issue part 5): caustic::parseScene on arbitrary text.
//
// The contract (docs/scene-format.md, "Errors"): any input either parses or throws
// caustic::InputError. Anything else escaping (another exception type, including nlohmann's or
// std::filesystem's), a crash, a hang or a sanitizer report (ASan, UBSan) is a finding.
//
// Files: parseScene reads OBJ files named by "file" keys and writes nothing. Mesh paths resolve
// against the folder of the source name, here fuzz/meshes/ (CAUSTIC_FUZZ_MESH_DIR), a sandbox of
// small OBJ files (valid, smooth, degenerate, bad index, zero normal, empty). So that the
// fuzzer can only ever open those (never /dev/zero, a FIFO or a huge file, which would be false
// hangs), an input whose "file" values are not plain names - [A-Za-z0-9_][A-Za-z0-9_.-]*, also
// accepted after "../meshes/", which leads back into the sandbox as the data/scenes files do -
// is skipped (returns -1: not added to the corpus). Names that do not exist in the sandbox are
// kept: a missing mesh must raise InputError.
//
// Build and run: tools/fuzz (clang, -fsanitize=fuzzer,address,undefined; see fuzz/CMakeLists.txt).
#include "scene/errors.h"
#include "scene/scene_json.h"

#include "fuzz_sandbox.h"

#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <string>

#ifndef CAUSTIC_FUZZ_MESH_DIR
#error "CAUSTIC_FUZZ_MESH_DIR must name the fuzz/meshes sandbox folder"
#endif

namespace {

// Inputs longer than this are skipped: parse time grows with size, and 64 KiB covers every
// structure of the format many times over.
constexpr size_t kMaxInputBytes = 64 * 1024;

bool sandboxedMeshPath(const std::string& path) {
  static const std::string kBack = "../meshes/";
  if (path.compare(0, kBack.size(), kBack) == 0) return caustic::fuzz::plainName(path.substr(kBack.size()));
  return caustic::fuzz::plainName(path);
}

// True unless some "file" value (at any depth, duplicates included) is not a sandboxed path.
bool meshPathsAreSandboxed(const std::string& text) {
  return caustic::fuzz::valuesOfKeyAreSandboxed(text, "file", sandboxedMeshPath);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size > kMaxInputBytes) return -1;
  const std::string text(reinterpret_cast<const char*>(data), size);
  if (!meshPathsAreSandboxed(text)) return -1;
  try {
    const caustic::Scene scene = caustic::parseScene(text, CAUSTIC_FUZZ_MESH_DIR "/fuzz.json");
    (void)scene;
  } catch (const caustic::InputError&) {
    // the documented outcome for bad input
  }
  return 0;
}
