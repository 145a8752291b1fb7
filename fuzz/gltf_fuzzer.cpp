// libFuzzer target for the glTF 2.0 reader (issue 31): caustic::parseGltfScene on arbitrary bytes,
// a .gltf (JSON text) or a .glb (binary: the input starts with the "glTF" magic, which is how
// parseGltfScene itself tells them apart, so no mode byte is needed and mutations can cross over),
// as a still and as a frame of a sequence (its animations sampled, issue 29).
//
// The contract (docs/scene-format.md, "glTF 2.0 scenes"): any input either loads or throws
// caustic::InputError. Anything else escaping (another exception type, including tinygltf's
// nlohmann or std::filesystem's), a crash, a hang or a sanitizer report (ASan, UBSan) is a finding.
//
// External files: a .gltf's buffers (and images, which tinygltf reads before the image callback
// skips them) name files relative to the folder of the source name, here fuzz/gltf_files/
// (CAUSTIC_FUZZ_GLTF_DIR), a fixed sandbox of small buffer files (quad.bin, one_quad.bin,
// short.bin, empty.bin, and a folder, "folder", with quad.bin in it: a uri naming a folder is a
// case the reader must refuse). The input itself is never written to disk. So that the fuzzer can
// only ever open those (never /dev/zero, a FIFO or a huge file, which would be false hangs), an
// input with a "uri" value (at any depth, duplicates included, in the .gltf text or the .glb's
// JSON chunk) that is neither a data: URI nor a plain name - [A-Za-z0-9_][A-Za-z0-9_.-]*, or
// "folder/" and such a name - is skipped (returns -1: not added to the corpus). Plain names that
// do not exist in the sandbox are kept: a missing buffer must raise InputError.
//
// tinygltf is compiled into the fuzzer (gltf_fuzzer_tinygltf.cpp), instrumented, rather than
// linked from Debian's shared library, so that coverage guides the fuzzer through its parser too
// and ASan sees its reads (see fuzz/CMakeLists.txt).
//
// Build and run: tools/fuzz (clang, -fsanitize=fuzzer,address,undefined; see fuzz/CMakeLists.txt).
#include "scene/errors.h"
#include "scene/gltf_reader.h"
#include "scene/scene_gltf.h"

#include "fuzz_sandbox.h"

#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#ifndef CAUSTIC_FUZZ_GLTF_DIR
#error "CAUSTIC_FUZZ_GLTF_DIR must name the fuzz/gltf_files sandbox folder"
#endif

namespace {

// Inputs longer than this are skipped: parse time grows with size, and 256 KiB holds every
// structure of the format (and small data-URI buffers) many times over.
constexpr size_t kMaxInputBytes = 256 * 1024;

bool sandboxedUri(const std::string& uri) {
  static const std::string kData = "data:", kFolder = "folder/";
  if (uri.compare(0, kData.size(), kData) == 0) return true;
  if (uri.compare(0, kFolder.size(), kFolder) == 0) return caustic::fuzz::plainName(uri.substr(kFolder.size()));
  return caustic::fuzz::plainName(uri);
}

// True unless some "uri" value (at any depth, in the .gltf text or the .glb's JSON chunk) is not
// sandboxed.
bool urisAreSandboxed(const std::string& text) {
  return caustic::fuzz::valuesOfKeyAreSandboxed(text, "uri", sandboxedUri);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size > kMaxInputBytes) return -1;
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  const bool binary = bytes.size() >= 4 && bytes.compare(0, 4, "glTF") == 0;
  if (!urisAreSandboxed(caustic::gltf::jsonText(bytes, binary))) return -1;
  try {
    std::vector<std::string> warnings;
    const std::string name = CAUSTIC_FUZZ_GLTF_DIR + std::string(binary ? "/fuzz.glb" : "/fuzz.gltf");
    const caustic::Scene scene = caustic::parseGltfScene(bytes, name, &warnings);
    (void)scene;
    // The same file as a frame of a sequence (--frames): its animations read and sampled, at a
    // time the input chooses (scene/gltf_animation.h).
    const caustic::SceneFrame frame = caustic::SceneFrame::at(int(size % 97) - 8, 24.0);
    const caustic::Scene animated = caustic::parseGltfScene(bytes, name, &warnings, &frame);
    (void)animated;
  } catch (const caustic::InputError&) {
    // the documented outcome for bad input
  }
  return 0;
}
