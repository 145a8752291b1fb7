#include "grid_bounds.h"

#include "index_space.h"

#include "scene/errors.h"
#include "scene/voxel_index_range.h"

#include <cmath>
#include <sstream>

namespace caustic::bake {

openvdb::CoordBBox indexBoundsThatFit(const Bounds& b, double h, double limitGiB, const std::string& where) {
  const IndexSpace index(h);
  const Vec3 lo = index.toIndex(b.min), hi = index.toIndex(b.max);
  if (!voxelIndicesFit(b, h))
    throw ResourceError(where + ": grid bounds / voxel size exceed OpenVDB's index range (2^30 voxels per axis)");
  const Vec3 extent = hi - lo;
  const double voxels = std::max(1.0, extent.x()) * std::max(1.0, extent.y()) * std::max(1.0, extent.z());
  const double bytes = voxels * kBytesPerVoxel;
  if (bytes > limitGiB * 1073741824.0) {
    std::ostringstream msg;
    msg.precision(3);
    msg << where << ": the grid is too large: " << voxels << " voxels (" << extent.x() << " x " << extent.y() << " x "
        << extent.z() << ") need up to " << bytes / 1073741824.0 << " GiB when dense, over the limit of "
        << limitGiB << " GiB (bake.memory_limit_gib); increase bake.voxel_size or shrink bake.bounds";
    throw ResourceError(msg.str());
  }
  return index.voxelsCentredIn(b.min, b.max);
}

Bounds voxelCoverage(const openvdb::CoordBBox& ib, double h) {
  const IndexSpace index(h);
  return {index.toWorld(Vec3(ib.min().x() - 0.5, ib.min().y() - 0.5, ib.min().z() - 0.5)),
          index.toWorld(Vec3(ib.max().x() + 0.5, ib.max().y() + 0.5, ib.max().z() + 0.5))};
}

}  // namespace caustic::bake
