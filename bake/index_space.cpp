#include "index_space.h"

#include <openvdb/math/Maps.h>

#include <stdexcept>

namespace caustic::bake {

IndexSpace::IndexSpace(const openvdb::math::Transform& transform) : h_(transform.voxelSize()[0]) {
  const openvdb::Vec3d size = transform.voxelSize();
  if (!transform.isLinear() || size[0] != size[1] || size[0] != size[2] ||
      transform.indexToWorld(openvdb::Vec3d(0.0)) != openvdb::Vec3d(0.0))
    throw std::invalid_argument("IndexSpace: the baker's grids have a uniform linear transform with no translation");
}

}  // namespace caustic::bake
