// Small objects are not missed (issue: adaptive light image): a glass bead whose radius is a
// fiftieth of a base light-image cell's footprint still casts its caustic, and the power crossing
// a plane below it matches an independent quadrature within 2%.
#include "bake/baker.h"
#include "scene/scene_json.h"
#include "sphere_paths.h"

#include <gtest/gtest.h>

using namespace caustic;

namespace {

// Light 2 m above the bead. At base resolution 32 the centre cell of the -z face spans 2/32 of
// the unit face, 0.0625 rad, a 0.125 m footprint at the bead: radius 0.0025 m is 1/50 of it.
const char* kBead = R"({
  "version": 1,
  "lights": [{"name": "key", "position": [0, 0, 3.0], "intensity": 10.0}],
  "materials": [{"name": "glass", "type": "dielectric", "ior": 1.5}],
  "shapes": [{"name": "bead", "type": "sphere", "center": [0, 0, 1.0], "radius": 0.0025, "material": "glass"}],
  "camera": {"eye": [0, -3, 1], "look_at": [0, 0, 1], "fov_y_degrees": 40, "width": 64, "height": 64},
  "bake": {"bounds": {"min": [-0.08, -0.08, 0.93], "max": [0.08, 0.08, 1.01]}, "voxel_size": 0.002,
           "light_image_resolution": 32, "light_image_max_level": 14, "max_specular_events": 2,
           "narrow_band_voxels": 0}
})";

}  // namespace

TEST(Bead, TinySphereCastsItsCausticWithTheExpectedPower) {
  const Scene scene = parseScene(kBead, "bead.json");
  const RayTracer tracer(scene);
  bake::BakeOptions options;
  options.quiet = true;
  const auto result = bake::bakeCaustics(scene, tracer, options);
  ASSERT_GT(result.stats.beams, 0u) << "the bead was missed";
  const double h = scene.bake.voxelSize;
  const int layer = 475;  // z0 = 0.95, 5 cm below the bead's centre
  const double z0 = layer * h;
  double gridPower = 0.0;
  auto acc = result.flux->getConstAccessor();
  const openvdb::CoordBBox& box = result.flux->evalActiveVoxelBoundingBox();
  for (int x = box.min().x(); x <= box.max().x(); ++x)
    for (int y = box.min().y(); y <= box.max().y(); ++y)
      gridPower += -double(acc.getValue(openvdb::Coord(x, y, layer)).z()) * h * h;

  // The same paths in closed form: outer reflection and two refractions crossing z0 downwards
  // inside the grid's x-y extent (voxel faces at +-0.08 +- h/2 are within 0.5 h of the bounds).
  const Bounds& gb = result.stats.gridBounds;
  auto crossesInside = [&](const Vec3& p, const Vec3& d) {
    if (d.z() >= 0 || p.z() <= z0) return false;
    const Vec3 q = p + d * ((z0 - p.z()) / d.z());
    return std::abs(q.x()) <= gb.max.x() && std::abs(q.y()) <= gb.max.y();
  };
  double expected = 0.0;
  closed_form::forEachSpherePath(scene.lights[0].position, Vec3(0, 0, 1.0), 0.0025, 1.5, 2000, 360,
                             [&](const closed_form::SpherePathSample& s) {
                               if (crossesInside(s.entry, s.reflected)) expected += 10.0 * s.r1 * s.domega;
                               if (s.out && crossesInside(s.exit, *s.out))
                                 expected += 10.0 * (1 - s.r1) * (1 - s.r2) * s.domega;
                             });
  ASSERT_GT(expected, 0.0);
  EXPECT_NEAR(gridPower / expected, 1.0, 0.02) << "grid " << gridPower << " W, quadrature " << expected << " W";
  RecordProperty("grid_over_quadrature", std::to_string(gridPower / expected));
  RecordProperty("beams", std::to_string(result.stats.beams));
}
