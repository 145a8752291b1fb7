// The voxel layout shared by the baker and the photon baseline (bench/photon_tracer): which voxels
// a bake's world bounds give, the refusal of grids that cannot fit, and the world region those
// voxels cover. Voxel (i, j, k) is centred at (i, j, k) * h (docs/grid-format.md).
#pragma once
#include "scene/scene.h"

#include <openvdb/openvdb.h>

#include <string>

namespace caustic::bake {

// Bytes per active voxel summed over the three grids (float + 2 x Vec3f), for the dense estimate.
constexpr double kBytesPerVoxel = 4.0 + 12.0 + 12.0;

// Index bounds of the voxel centres inside world bounds `b` at voxel size h. Throws ResourceError,
// naming `where` (the scene file and place), when the grid could need more than `limitGiB` when
// dense or when it leaves OpenVDB's index range.
openvdb::CoordBBox indexBoundsThatFit(const Bounds& b, double h, double limitGiB, const std::string& where);

// The world region the voxels of `indexBounds` cover: voxel i spans [(i - 1/2) h, (i + 1/2) h].
Bounds voxelCoverage(const openvdb::CoordBBox& indexBounds, double h);

}  // namespace caustic::bake
