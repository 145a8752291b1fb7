// See weak_media_grid.h.
#include "weak_media_grid.h"

#include "grid_bounds.h"

#include <cmath>

namespace caustic::bake {

WeakMediaGrid weakMediaGrid(const RasterGrid& fine, int factor, double throughput) {
  WeakMediaGrid w;
  w.factor = factor;
  w.throughput = throughput;
  w.grid.voxelSize = fine.voxelSize * factor;
  w.grid.model = fine.model;
  // Coarse voxel I is centred at I * factor * h: the coarse voxels whose centres are nearest the
  // fine box's corner voxels, so every fine voxel's trilinear stencil is inside the coarse box.
  openvdb::Coord lo, hi;
  for (int a = 0; a < 3; ++a) {
    lo[a] = int(std::floor(double(fine.indexBounds.min()[a]) / factor));
    hi[a] = int(std::ceil(double(fine.indexBounds.max()[a]) / factor));
  }
  w.grid.indexBounds = openvdb::CoordBBox(lo, hi);
  w.grid.worldBox = voxelCoverage(w.grid.indexBounds, w.grid.voxelSize);
  return w;
}

}  // namespace caustic::bake
