#include "scene_file.h"

#include "errors.h"
#include "scene_gltf.h"
#include "scene_json.h"
#include "voxel_index_range.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <iostream>
#include <sstream>

namespace caustic {
namespace {

std::string lowerExtension(const std::string& path) {
  const auto slash = path.find_last_of('/');
  const auto dot = path.rfind('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return {};
  std::string ext = path.substr(dot);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return ext;
}

// The same grid region: automatic in both, or the same explicit bounds.
bool sameRegion(const BakeSettings& a, const BakeSettings& b) {
  if (a.autoBounds || b.autoBounds) return a.autoBounds == b.autoBounds;
  for (int i = 0; i < 3; ++i)
    if (a.bounds.min[i] != b.bounds.min[i] || a.bounds.max[i] != b.bounds.max[i]) return false;
  return true;
}

}  // namespace

bool isGltfPath(const std::string& path) {
  const std::string ext = lowerExtension(path);
  return ext == ".gltf" || ext == ".glb";
}

Scene loadSceneFile(const std::string& path, const char* program, const SceneFrame* frame,
                    std::set<std::string>* printedWarnings) {
  if (!isGltfPath(path)) {
    Scene scene = loadScene(path);
    if (frame) scene.frame = *frame;
    return scene;
  }
  std::vector<std::string> warnings;
  Scene scene = loadGltfScene(path, &warnings, frame);
  for (const std::string& w : warnings)
    if (!printedWarnings || printedWarnings->insert(w).second) std::cerr << program << ": warning: " << w << "\n";
  return scene;
}

void applyBakeOverrides(Scene& scene, const BakeOverrides& overrides) {
  FileLoc where;
  std::string what;  // what the place holds, when it is not the voxel size's own key
  if (!overrides.settingsPath.empty()) {
    const BakeSettings before = scene.bake;
    scene.bake = loadBakeSettings(overrides.settingsPath, before);
    scene.inputFiles.push_back(overrides.settingsPath);
    scene.bakeSettingsFromScene = false;
    // The index range below depends on the voxel size and the bounds: the file is the place only
    // where it changed one of them (else the scene's own settings, already checked, or a glTF
    // scene's derived voxel size are).
    const BakeSettings& after = scene.bake;
    if (after.voxelSize != before.voxelSize)
      where = FileLoc{overrides.settingsPath, "/voxel_size"};
    else if (!sameRegion(after, before))
      where = FileLoc{overrides.settingsPath, "/bounds"};
  }
  if (overrides.voxelSize != 0.0) {
    if (!(overrides.voxelSize >= kMinVoxelSize) || !std::isfinite(overrides.voxelSize))
      throw InputError(FileLoc{"", "--voxel-size"},
                       "expected a number >= 1.5e-05 (world units; OpenVDB's grid transform needs voxel_size^3 >= 3e-15)");
    scene.bake.voxelSize = overrides.voxelSize;
    scene.bakeSettingsFromScene = false;
    where = FileLoc{"", "--voxel-size"};
  }
  if (where.empty()) where = FileLoc{scene.sourcePath}, what = "the voxel size derived from the scene's size: ";
  const BakeSettings& b = scene.bake;
  const Bounds region = b.autoBounds ? scene.geometryBounds() : b.bounds;
  if (!region.hasPoints() || voxelIndicesFit(region, b.voxelSize)) return;
  const double reach = voxelIndexReach(region);
  std::ostringstream msg;
  msg.precision(6);
  msg << what << "the voxel size " << b.voxelSize << " puts voxel indices outside OpenVDB's range (the "
      << (b.autoBounds ? "geometry" : "bounds") << " reach " << reach << " from the origin, " << reach / b.voxelSize
      << " voxels; at most 2^30)";
  throw InputError(where, msg.str());
}

}  // namespace caustic
