// The one home of the check that a grid's voxel indices stay within OpenVDB's index range, made
// by the scene loader (bake.voxel_size, scene_json.cpp), by caustic-bake's overrides
// (--voxel-size and --settings, scene_file.cpp) and by the baker before it allocates
// (bake/grid_bounds.cpp). Each names its own place in its message.
#pragma once
#include "scene.h"

#include <algorithm>
#include <cmath>

namespace caustic {

// |world coordinate| / voxel size along every axis is held to 2^30: OpenVDB's Coord is 32-bit,
// and the baker's index arithmetic (padding, tile origins, differences of indices) keeps a factor
// of two of room below 2^31.
inline constexpr double kMaxVoxelIndex = double(1 << 30);

// The largest |coordinate| of `region` along any axis (the distance in world units, per axis,
// from the origin to the voxel index farthest from it).
inline double voxelIndexReach(const Bounds& region) {
  double reach = 0.0;
  for (int axis = 0; axis < 3; ++axis) reach = std::max({reach, std::abs(region.min[axis]), std::abs(region.max[axis])});
  return reach;
}

// Whether every voxel index of `region` at `voxelSize` is within kMaxVoxelIndex (false for a
// voxel size of 0 or NaN; the region's coordinates are finite, checked where they are read).
inline bool voxelIndicesFit(const Bounds& region, double voxelSize) {
  return voxelIndexReach(region) / voxelSize <= kMaxVoxelIndex;
}

}  // namespace caustic
