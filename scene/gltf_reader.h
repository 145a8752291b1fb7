// Reading a glTF file's data safely, for scene_gltf.cpp: messages that name the file and the JSON
// pointer (and warnings once per kind), checks of the JSON before tinygltf loads it (required
// extensions, index accessors, external buffer files: tinygltf's own messages name no place),
// and typed accessor reads with every bound checked (glTF 2.0 spec, 3.6.2 "Accessors", 3.6.2.4
// "Data Alignment", 4.4 "Binary glTF Layout").
#pragma once
#include "errors.h"
#include "vec.h"

#include <tiny_gltf.h>

#include <array>
#include <cstdint>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

namespace caustic::gltf {

// The extensions whose content is mapped; a file may require only these.
inline const std::set<std::string> kSupportedExtensions = {"KHR_lights_punctual", "KHR_materials_transmission",
                                                           "KHR_materials_ior", "KHR_materials_volume",
                                                           "KHR_materials_dispersion"};

class GltfReader {
 public:
  GltfReader(std::string file, std::vector<std::string>* warnings) : file_(std::move(file)), warnings_(warnings) {}

  // `pointer`: the JSON pointer into the glTF ("/meshes/0/primitives/1/indices").
  FileLoc loc(const std::string& pointer) const { return FileLoc{file_, pointer}; }
  [[noreturn]] void fail(const std::string& pointer, const std::string& message) const {
    throw InputError(loc(pointer), message);
  }
  // One warning per kind.
  void warn(const std::string& kind, const std::string& pointer, const std::string& message) {
    if (!warnings_ || !warned_.insert(kind).second) return;
    warnings_->push_back(toString(loc(pointer)) + ": " + message);
  }

 private:
  std::string file_;
  std::vector<std::string>* warnings_;
  std::set<std::string> warned_;
};

// The JSON of a .glb (the JSON chunk after the 12-byte header), or the text of a .gltf; empty when
// it cannot be found.
std::string jsonText(const std::string& bytes, bool binary);

// The external files a glTF names (glTF 2.0 spec 3.6.1 "Buffers", 3.8.2 "Images"), as tinygltf
// opens them: the file's folder joined with the uri, percent-decoded as tinygltf decodes it.
struct ExternalFiles {
  std::vector<std::string> buffers;
  std::vector<std::string> images;
};

// Arrays and objects nested deeper than this are refused before tinygltf reads the JSON (its
// recursive conversion of extras overflows the stack at some 10^5 levels); the scene and settings
// files have the same limit (scene_json.cpp).
inline constexpr std::size_t kMaxGltfNestingDepth = 64;

// Checks made on the JSON itself before tinygltf loads the file: the nesting depth,
// extensionsRequired, the index accessors of primitives and their buffer views, external buffer
// files that are missing, not regular files (a folder, a FIFO, a device) or over
// kMaxGltfFileBytes. Malformed JSON is left to tinygltf to report. Returns the external files.
ExternalFiles precheckJson(const std::string& text, const std::filesystem::path& baseDir, const GltfReader& reader);

// tinygltf's file-system callbacks for a file whose external files are `files` (which must outlive
// the load): whether a file exists is asked with stat, never by opening it (a FIFO would block);
// buffers are read with readInputFile (regular files only, at most kMaxGltfFileBytes); images are
// never read (textures are ignored): tinygltf is handed one placeholder byte for each.
tinygltf::FsCallbacks fileSystemCallbacks(const ExternalFiles& files);

// A float VEC3 accessor (POSITION, NORMAL), every component finite; `usedAt` is the pointer of
// the reference to it.
std::vector<Vec3> readVec3Accessor(const tinygltf::Model& model, int index, const std::string& usedAt, const GltfReader& reader);
// A float VEC2 accessor (TEXCOORD_n), every component finite.
std::vector<std::array<double, 2>> readVec2Accessor(const tinygltf::Model& model, int index, const std::string& usedAt,
                                                    const GltfReader& reader);
// An index accessor: SCALAR of UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT (3.7.2.1).
std::vector<uint32_t> readIndexAccessor(const tinygltf::Model& model, int index, const std::string& usedAt,
                                        const GltfReader& reader);
// A float SCALAR accessor (an animation sampler's input: key times in seconds), every element
// finite.
std::vector<double> readScalarAccessor(const tinygltf::Model& model, int index, const std::string& usedAt, const GltfReader& reader);
// A VEC4 accessor of rotation quaternions (x, y, z, w), an animation sampler's output: FLOAT, or
// normalized BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT (glTF 2.0 spec 3.11), decoded to doubles.
std::vector<std::array<double, 4>> readRotationAccessor(const tinygltf::Model& model, int index, const std::string& usedAt,
                                                        const GltfReader& reader);

}  // namespace caustic::gltf
