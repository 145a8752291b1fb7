// World space <-> index space of the baker's grids (DESIGN.md, grid conventions): voxel (i, j, k)
// is centred at (i, j, k) * h, which is OpenVDB's linear transform of voxel size h with no
// translation (openvdb::math::Transform::createLinearTransform(h)); the grid plan attaches that
// Transform to every grid (grid_plan.h), and every conversion in bake/ goes through this class,
// built from the same Transform.
//
// World to index divides by h. OpenVDB's ScaleMap multiplies by a stored 1/h instead, which differs
// in the last bit for most coordinates; the division is what the grids were always built with
// (their bits are kept). Neither is exact: a voxel centre i * h maps back to i within an ulp
// (tests/unit/test_index_space.cpp), so code that needs a voxel's own index rounds.
#pragma once
#include "scene/vec.h"

#include <openvdb/math/Coord.h>
#include <openvdb/math/Transform.h>

#include <cmath>

namespace caustic::bake {

class IndexSpace {
 public:
  explicit IndexSpace(double voxelSize) : h_(voxelSize) {}
  // The transform must be linear with a uniform voxel size and no translation (std::invalid_argument otherwise).
  explicit IndexSpace(const openvdb::math::Transform& transform);

  double voxelSize() const { return h_; }
  openvdb::math::Transform::Ptr transform() const { return openvdb::math::Transform::createLinearTransform(h_); }

  double toIndex(double world) const { return world / h_; }
  Vec3 toIndex(const Vec3& world) const { return world / h_; }
  double toWorld(double index) const { return index * h_; }
  Vec3 toWorld(const Vec3& index) const { return index * h_; }
  // The centre of voxel ijk.
  Vec3 centre(const openvdb::Coord& ijk) const { return Vec3(ijk.x() * h_, ijk.y() * h_, ijk.z() * h_); }
  Vec3 centre(int i, int j, int k) const { return Vec3(i * h_, j * h_, k * h_); }

  // The voxels whose centres lie in the world box [lo, hi] (ceil of lo, floor of hi). A centre
  // within kOnBoundIndex (relative) of a side counts as on it: a bound on a voxel centre (a
  // scene's bounds at a multiple of its voxel size) then gives the same voxels whatever the last
  // bits of the division, so that a scene scaled by any factor keeps its voxels.
  openvdb::CoordBBox voxelsCentredIn(const Vec3& lo, const Vec3& hi) const {
    return {openvdb::Coord(ceilIndex(lo.x() / h_), ceilIndex(lo.y() / h_), ceilIndex(lo.z() / h_)),
            openvdb::Coord(floorIndex(hi.x() / h_), floorIndex(hi.y() / h_), floorIndex(hi.z() / h_))};
  }
  // The voxels whose centres lie in the index box [lo, hi] rounded outwards by less than a voxel
  // (floor of lo, ceil of hi): every voxel a world box [lo, hi] touches, and the one beyond each
  // side whose centre is within a voxel of it (with the same tolerance on a side at a centre).
  openvdb::CoordBBox voxelsAround(const Vec3& lo, const Vec3& hi) const {
    return {openvdb::Coord(floorIndex(lo.x() / h_), floorIndex(lo.y() / h_), floorIndex(lo.z() / h_)),
            openvdb::Coord(ceilIndex(hi.x() / h_), ceilIndex(hi.y() / h_), ceilIndex(hi.z() / h_))};
  }

  // Relative distance (in index units) below which an index counts as the integer it is near.
  static constexpr double kOnBoundIndex = 1e-9;
  static int ceilIndex(double x) { return int(std::ceil(x - kOnBoundIndex * (1.0 + std::abs(x)))); }
  static int floorIndex(double x) { return int(std::floor(x + kOnBoundIndex * (1.0 + std::abs(x)))); }

 private:
  double h_;
};

}  // namespace caustic::bake
