// Does a caustics file belong to the scene it is rendered with? (issue 12, item 10.) caustic-bake
// writes the scene's voxel size, grid bounds and content hash (scene/scene_hash.h) into the file's
// metadata (docs/grid-format.md); caustic-render compares them with the scene it is given and
// refuses a mismatch (exit 1) unless --force, which turns each into a warning.
#pragma once
#include "scene/scene.h"

#include <openvdb/openvdb.h>

#include <string>
#include <vector>

namespace caustic::render {

// Relative tolerance of the voxel size and bounds comparison: the values are written as doubles
// and read back exactly, so anything beyond rounding is a different setting.
inline constexpr double kMetadataRelativeTolerance = 1e-9;

// One message per field that differs ("caustic_voxel_size is 0.04 in FILE, but /bake/voxel_size
// is 0.02 in SCENE"), in a fixed order: voxel size, bounds, scene hash. Fields the file lacks
// (files from before the field existed, or grids from another program) are not compared.
std::vector<std::string> causticsMismatches(const openvdb::MetaMap& fileMeta, const std::string& causticsPath,
                                            const Scene& scene);

}  // namespace caustic::render
