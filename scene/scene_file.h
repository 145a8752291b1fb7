// The one place that picks a scene loader by the file's extension: ".gltf" and ".glb" are glTF 2.0
// (scene_gltf.h), anything else is the native JSON format (scene_json.h). Both programs load their
// scene through loadSceneFile, and caustic-bake applies its bake-settings overrides here.
#pragma once
#include "scene.h"

#include <string>
#include <vector>

namespace caustic {

bool isGltfPath(const std::string& path);

// Loads the scene; warnings about ignored glTF features go to stderr as "PROGRAM: warning: ...".
Scene loadSceneFile(const std::string& path, const char* program);

// Bake settings given on caustic-bake's command line: a settings file (a JSON object with any of
// the keys of a scene's "bake" object, docs/scene-format.md) replaces the keys it gives, over the
// scene's bake settings (a glTF scene's defaults), then a voxel size (> 0) replaces theirs. Either
// clears Scene::bakeSettingsFromScene. The other options of caustic-bake (--tolerance, ...) apply
// after these (bake/bake_command_line.h: BakeCommandLine::applyTo).
struct BakeOverrides {
  std::string settingsPath;
  double voxelSize = 0.0;  // 0: not given
};
// Applies them and checks the voxel indices stay within OpenVDB's range. Throws InputError.
void applyBakeOverrides(Scene& scene, const BakeOverrides& overrides);

}  // namespace caustic
