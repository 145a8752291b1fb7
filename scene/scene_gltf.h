// Loading a glTF 2.0 scene (.gltf with its buffers, or .glb) into the scene model, with tinygltf
// (Debian's libtinygltf). What is mapped, what is refused and what is ignored with a warning is
// documented in docs/scene-format.md ("glTF 2.0 scenes"); the unit and axis conventions are in
// gltf_units.h.
#pragma once
#include "scene.h"

#include <string>
#include <vector>

namespace caustic {

// Every glTF file is read up to this size (the .gltf or .glb, and each external buffer).
inline constexpr std::uintmax_t kMaxGltfFileBytes = std::uintmax_t(2) << 30;

// Loads the scene; the bake settings are derived from its size (defaultBakeSettings) and
// Scene::bakeSettingsFromScene is false. Each kind of ignored feature adds one line to `warnings`
// ("FILE: /json/pointer: ... is ignored"). Throws InputError "FILE: /json/pointer: ..." for input
// that cannot be used.
//
// With a `frame`, the file's animations are read and sampled at frame->timeSeconds
// (gltf_animation.h; their errors are InputErrors too) and Scene::frame is set; the derived voxel
// size is that of the rest pose (the nodes' own transforms), so every frame gets the same one.
// Without, animations are ignored with a warning (the rest pose).
Scene loadGltfScene(const std::string& path, std::vector<std::string>* warnings = nullptr, const SceneFrame* frame = nullptr);

// The same from the bytes of a .gltf or .glb file; `sourceName` names it in messages and its folder
// resolves external buffers.
Scene parseGltfScene(const std::string& bytes, const std::string& sourceName, std::vector<std::string>* warnings = nullptr,
                     const SceneFrame* frame = nullptr);

// Bake settings for a scene that gives none: BakeSettings' defaults with automatic bounds and a
// voxel size of kDefaultVoxelsAcross voxels across the largest extent of the geometry's bounds.
inline constexpr double kDefaultVoxelsAcross = 256.0;
BakeSettings defaultBakeSettings(const Bounds& geometry);

}  // namespace caustic
