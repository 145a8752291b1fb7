// The scene's media on the bake's voxels (medium_volume.h).
#include "medium_volume.h"

#include "index_space.h"

#include "scene/medium.h"

#include <openvdb/tools/Morphology.h>

#include <algorithm>
#include <optional>
#include <cmath>
#include <vector>

namespace caustic::bake {
namespace {

bool regionScatters(const Scene& scene, int shape) { return regionMedium(scene, shape).scatters(); }

// Calls inside(ijk) for the voxels of indexBounds whose centre lies inside closed shape `s`.
template <typename F>
void forEachVoxelInside(const Scene& scene, const RayTracer& tracer, int s, double h, const openvdb::CoordBBox& indexBounds,
                        F&& inside) {
  const Bounds b = worldBounds(scene.shapes[size_t(s)]);
  const IndexSpace index(h);
  openvdb::CoordBBox box = index.voxelsAround(b.min, b.max);
  box.intersect(indexBounds);
  if (box.empty()) return;
  // Columns just off the voxel centres' lines, so that a column does not run inside an
  // axis-aligned face that passes through voxel centres.
  const double offX = 1.2345e-6 * h, offY = 2.3456e-6 * h;
  const double z0 = b.min.z() - 2.0 * h;
  const Vec3 up(0.0, 0.0, 1.0);
  std::vector<double> crossings;
  for (int i = box.min().x(); i <= box.max().x(); ++i)
    for (int j = box.min().y(); j <= box.max().y(); ++j) {
      crossings.clear();
      Vec3 origin(index.toWorld(i) + offX, index.toWorld(j) + offY, z0);
      double travelled = 0.0;
      for (int guard = 0; guard < 1 << 16; ++guard) {
        const auto hit = tracer.intersect(origin, up, tracer.epsilonAt(origin));
        if (!hit) break;
        travelled += hit->t;
        if (hit->shape == s) crossings.push_back(z0 + travelled);
        origin = hit->position;
        if (origin.z() > b.max.z() + h) break;
      }
      for (size_t c = 0; c + 1 < crossings.size(); c += 2) {
        const int k0 = std::max(box.min().z(), int(std::ceil(index.toIndex(crossings[c]))));
        const int k1 = std::min(box.max().z(), int(std::floor(index.toIndex(crossings[c + 1]))));
        for (int k = k0; k <= k1; ++k) inside(openvdb::Coord(i, j, k));
      }
    }
}

}  // namespace

Bounds scatteringRegionBounds(const Scene& scene, const Bounds& air) {
  Bounds b = Bounds::none();
  if (regionScatters(scene, -1)) b.grow(air);
  for (size_t s = 0; s < scene.shapes.size(); ++s)
    if (scene.materialOf(int(s)).kind == MaterialKind::Dielectric && regionScatters(scene, int(s)))
      b.grow(worldBounds(scene.shapes[s]));
  return b;
}

MediumVoxels mediumVoxels(const Scene& scene, const RayTracer& tracer, double h, const openvdb::CoordBBox& indexBounds) {
  MediumVoxels v;
  v.airScatters = regionScatters(scene, -1);
  const MediumProperties air = regionMedium(scene, -1);
  // Dielectric shapes with a region of their own to write: any, when the air holds a medium
  // (clear glass in fog is a hole in it); otherwise those with a medium or absorbing glass.
  std::vector<int> shapes;
  for (size_t s = 0; s < scene.shapes.size(); ++s) {
    if (scene.materialOf(int(s)).kind != MaterialKind::Dielectric) continue;
    if (air.attenuates() || regionMedium(scene, int(s)).attenuates()) shapes.push_back(int(s));
  }
  if (!air.attenuates() && shapes.empty()) return v;
  // Outer shapes first, so that a shape inside another overwrites it (by bounding-box volume).
  auto volume = [&](int s) {
    const Bounds b = worldBounds(scene.shapes[size_t(s)]);
    const Vec3 e = b.max - b.min;
    return e.x() * e.y() * e.z();
  };
  std::stable_sort(shapes.begin(), shapes.end(), [&](int a, int b) { return volume(a) > volume(b); });

  v.extinction = openvdb::FloatGrid::create(0.0f);
  auto acc = v.extinction->getAccessor();
  if (air.attenuates() && !indexBounds.empty()) {
    if (!air.density) {
      v.extinction->tree().fill(indexBounds, float(meanComponent(air.extinction())), true);
    } else {  // heterogeneous: sigma_t times the density at the voxel centres of its bounds
      openvdb::CoordBBox box = IndexSpace(h).voxelsAround(air.density->boundsMin(), air.density->boundsMax());
      box.intersect(indexBounds);
      const float sigma = float(meanComponent(air.extinction()));
      if (!box.empty())
        for (auto ijk = box.begin(); ijk; ++ijk) {
          const double rho = air.density->density(IndexSpace(h).centre(*ijk));
          if (rho > 0.0) acc.setValueOn(*ijk, float(sigma * rho));
        }
    }
  }
  openvdb::MaskGrid::Ptr scattering;
  openvdb::MaskGrid::Ptr holes;
  std::optional<openvdb::MaskGrid::Accessor> holeAcc;
  if (v.airScatters) {
    holes = openvdb::MaskGrid::create(false);
    holeAcc.emplace(holes->getAccessor());
  }
  for (int s : shapes) {
    const MediumProperties m = regionMedium(scene, s);
    const float sigma = float(meanComponent(m.extinction()));
    if (m.scatters() && !scattering) scattering = openvdb::MaskGrid::create(false);
    openvdb::MaskGrid::Accessor* mask = nullptr;
    std::optional<openvdb::MaskGrid::Accessor> maskAcc;
    if (m.scatters()) mask = &maskAcc.emplace(scattering->getAccessor());
    forEachVoxelInside(scene, tracer, s, h, indexBounds, [&](const openvdb::Coord& ijk) {
      const float value = m.density ? float(sigma * m.density->density(IndexSpace(h).centre(ijk))) : sigma;
      if (value > 0.0f) acc.setValueOn(ijk, value);
      else acc.setValueOff(ijk, 0.0f);
      if (mask) mask->setValueOn(ijk, true);
      if (holeAcc) holeAcc->setValue(ijk, !m.scatters());  // a shape inside another overwrites it
    });
  }
  if (scattering) {
    openvdb::tools::dilateActiveValues(scattering->tree(), 1, openvdb::tools::NN_FACE_EDGE_VERTEX);
    v.scattering = scattering;
  }
  if (holes) {
    holeAcc.reset();
    openvdb::tools::erodeActiveValues(holes->tree(), 1, openvdb::tools::NN_FACE_EDGE_VERTEX);
    holes->pruneGrid();
    if (!holes->empty()) v.holes = holes;
  }
  v.extinction->pruneGrid();
  return v;
}

}  // namespace caustic::bake
