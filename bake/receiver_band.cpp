#include "receiver_band.h"

#include "index_space.h"

#include <openvdb/math/Proximity.h>
#include <openvdb/tools/Composite.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <cmath>

namespace caustic::bake {
namespace {

openvdb::CoordBBox voxelsAround(const Vec3& lo, const Vec3& hi, double radius, double h,
                                const openvdb::CoordBBox& indexBounds) {
  openvdb::CoordBBox box = IndexSpace(h).voxelsCentredIn(lo - Vec3(radius), hi + Vec3(radius));
  box.intersect(indexBounds);
  return box;
}

// Marks voxels of `box` whose centre has distance <= radius from the surface given by `distance`.
template <typename DistanceFn>
void markBox(const openvdb::CoordBBox& box, double h, double radius, DistanceFn distance,
             openvdb::MaskGrid::Accessor& acc) {
  if (box.empty()) return;
  const IndexSpace index(h);
  for (int x = box.min().x(); x <= box.max().x(); ++x)
    for (int y = box.min().y(); y <= box.max().y(); ++y)
      for (int z = box.min().z(); z <= box.max().z(); ++z)
        if (distance(index.centre(x, y, z)) <= radius) acc.setValueOn(openvdb::Coord(x, y, z));
}

}  // namespace

openvdb::MaskGrid::Ptr receiverBandMask(const Scene& scene, double h, double bandVoxels,
                                        const openvdb::CoordBBox& indexBounds) {
  const double radius = bandVoxels * h;
  // One work item per diffuse triangle or analytic shape; per-thread masks merged at the end.
  struct Item {
    int shape, triangle;
  };
  std::vector<Item> items;
  for (size_t s = 0; s < scene.shapes.size(); ++s) {
    if (scene.materialOf(int(s)).isSpecular()) continue;
    const Shape& shape = scene.shapes[s];
    if (shape.kind == ShapeKind::TriangleMesh)
      for (size_t t = 0; t < shape.mesh.triangles.size(); ++t) items.push_back({int(s), int(t)});
    else
      items.push_back({int(s), -1});
  }
  tbb::enumerable_thread_specific<openvdb::MaskGrid::Ptr> masks([] { return openvdb::MaskGrid::create(); });
  tbb::parallel_for(tbb::blocked_range<size_t>(0, items.size(), 16), [&](const auto& r) {
    openvdb::MaskGrid::Ptr& mask = masks.local();
    auto acc = mask->getAccessor();
    for (size_t k = r.begin(); k != r.end(); ++k) {
      const Shape& shape = scene.shapes[items[k].shape];
      if (shape.kind == ShapeKind::TriangleMesh) {
        const auto& tri = shape.mesh.triangles[items[k].triangle];
        const Vec3 &a = shape.mesh.positions[tri[0]], &b = shape.mesh.positions[tri[1]], &c = shape.mesh.positions[tri[2]];
        const openvdb::CoordBBox box = voxelsAround(minComponent(a, minComponent(b, c)),
                                                    maxComponent(a, maxComponent(b, c)), radius, h, indexBounds);
        markBox(box, h, radius, [&](const Vec3& p) {
          Vec3 uvw;
          return (openvdb::math::closestPointOnTriangleToPoint(a, b, c, p, uvw) - p).length();
        }, acc);
      } else {
        const Vec3 centre = shape.objectToWorld.transform(shape.center);
        const double scale = std::cbrt(std::abs(shape.objectToWorld.getMat3().det()));
        const double r = shape.radius * scale;
        if (shape.kind == ShapeKind::Sphere) {
          markBox(voxelsAround(centre - Vec3(r), centre + Vec3(r), radius, h, indexBounds), h, radius,
                  [&](const Vec3& p) { return std::abs((p - centre).length() - r); }, acc);
        } else {
          const Vec3 n = normalized(shape.objectToWorld.transform3x3(shape.normal));
          markBox(voxelsAround(centre - Vec3(r), centre + Vec3(r), radius, h, indexBounds), h, radius,
                  [&](const Vec3& p) {
                    const Vec3 w = p - centre;
                    const double axial = w.dot(n);
                    const double radial = std::max(0.0, (w - n * axial).length() - r);
                    return std::sqrt(axial * axial + radial * radial);
                  }, acc);
        }
      }
    }
  });
  openvdb::MaskGrid::Ptr band = openvdb::MaskGrid::create();
  for (auto& m : masks) band->tree().topologyUnion(m->tree());
  return band;
}

RasterGrid voxelBandGrid(RasterGrid grid, const openvdb::MaskGrid& band) {
  grid.band = grid.voxelBand = &band;
  grid.bandBounds = band.evalActiveVoxelBoundingBox();
  return grid;
}

bool bandTouches(const openvdb::MaskGrid& band, const openvdb::CoordBBox& box) {
  using Leaf = openvdb::MaskGrid::TreeType::LeafNodeType;
  const int dim = int(Leaf::DIM);
  const openvdb::Coord lo = box.min() & ~(dim - 1), hi = box.max() & ~(dim - 1);
  const auto& tree = band.tree();
  for (int x = lo.x(); x <= hi.x(); x += dim)
    for (int y = lo.y(); y <= hi.y(); y += dim)
      for (int z = lo.z(); z <= hi.z(); z += dim)
        if (tree.probeConstLeaf(openvdb::Coord(x, y, z)) || tree.isValueOn(openvdb::Coord(x, y, z))) return true;
  return false;
}

}  // namespace caustic::bake
