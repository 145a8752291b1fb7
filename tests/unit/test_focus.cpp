// Focus (issue: adaptive, energy-exact beams): a ball lens focuses a point light inside the grid.
// No NaN or Inf anywhere; the box-filtered voxels satisfy the track-length identity
//   sum_voxels fluence * h^3 = sum_sections Phi * (length inside the grid)   within 0.5%,
// and that sum matches an independent quadrature of the same paths with closed-form optics.
#include "bake/baker.h"
#include "scene/scene_json.h"
#include "sphere_paths.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace caustic;

namespace {

const char* kBallLens = R"({
  "version": 1,
  "lights": [{"name": "key", "position": [0, 0, 2.0], "intensity": 10.0}],
  "materials": [{"name": "glass", "type": "dielectric", "ior": 1.5}],
  "shapes": [{"name": "lens", "type": "sphere", "center": [0, 0, 0], "radius": 0.3, "material": "glass"}],
  "camera": {"eye": [0, -3, 0], "look_at": [0, 0, 0], "fov_y_degrees": 40, "width": 64, "height": 64},
  "bake": {"bounds": {"min": [-0.5, -0.5, -1.0], "max": [0.5, 0.5, 0.5]}, "voxel_size": 0.02,
           "light_image_resolution": 32, "light_image_max_level": 6, "max_specular_events": 2,
           "narrow_band_voxels": 0}
})";

// Length of a -> a + t d (t in [0, tMax]) inside the box.
double lengthInBox(const Vec3& a, const Vec3& d, double tMax, const Bounds& box) {
  double t0 = 0.0, t1 = tMax;
  for (int axis = 0; axis < 3; ++axis) {
    if (d[axis] == 0.0) {
      if (a[axis] < box.min[axis] || a[axis] > box.max[axis]) return 0.0;
      continue;
    }
    double ta = (box.min[axis] - a[axis]) / d[axis], tb = (box.max[axis] - a[axis]) / d[axis];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  return t1 > t0 ? t1 - t0 : 0.0;
}

}  // namespace

TEST(Focus, BallLensIsFiniteAndConservesTrackLength) {
  const Scene scene = parseScene(kBallLens, "ball_lens.json");
  const RayTracer tracer(scene);
  bake::BakeOptions options;
  options.quiet = true;
  const auto result = bake::bakeCaustics(scene, tracer, options);
  const double h = scene.bake.voxelSize;

  // 1. Finite everywhere, and a focus that is large but finite.
  double sum = 0.0, peak = 0.0;
  for (auto it = result.fluence->cbeginValueOn(); it; ++it) {
    ASSERT_TRUE(std::isfinite(*it)) << "fluence at " << it.getCoord();
    sum += *it;
    peak = std::max(peak, double(*it));
  }
  for (auto it = result.flux->cbeginValueOn(); it; ++it)
    ASSERT_TRUE(std::isfinite(it->x()) && std::isfinite(it->y()) && std::isfinite(it->z()));
  for (auto it = result.fluenceRgb->cbeginValueOn(); it; ++it)
    ASSERT_TRUE(std::isfinite(it->x()) && std::isfinite(it->y()) && std::isfinite(it->z()));
  // The paraxial focus (thick lens, EFL n R / (2 (n - 1)) = 0.45 from the centre, object at 2)
  // lies at z = -1 / (1/0.45 - 1/2) = -0.58, inside the grid: the peak is far above the fluence
  // the lens would give without focusing (I / d^2 = 2.5 W/m^2 at the lens).
  EXPECT_GT(peak, 100.0);
  EXPECT_EQ(result.stats.nonFiniteSamples, 0u);

  // 2. Track-length identity, voxel by voxel summed: the box filter deposits exactly
  //    Phi * length. Tolerance 0.5% (issue): smooth slabs are centre-sampled (error ~rho^2/16
  //    per voxel, see section_raster.cpp), the rest is exact up to float sums.
  const double voxelSum = sum * h * h * h;
  const double trackLength = result.stats.trackLengthPowerWm;
  ASSERT_GT(trackLength, 0.0);
  EXPECT_NEAR(voxelSum / trackLength, 1.0, 0.005) << "sum fluence h^3 " << voxelSum << ", sum Phi l " << trackLength;
  RecordProperty("voxel_sum_over_track_length", std::to_string(voxelSum / trackLength));

  // 3. Independent quadrature of the same paths (max 2 events): outer reflection R; the chord
  //    inside (1 - R1); leaving (1 - R1)(1 - R2); the internal reflection (1 - R1) R2 up to the
  //    next hit (where the second event ends the path). Tolerance 2%: light-image triangles on
  //    the lens's outline are dropped (their power is reported as incoherent), 6 levels of
  //    refinement there leave well under 1%.
  const Vec3 light = scene.lights[0].position, c(0.0);
  const double r = 0.3, n = 1.5, intensity = 10.0;
  const Bounds& box = {result.stats.gridBounds.min, result.stats.gridBounds.max};
  Bounds voxelBox{Vec3(std::ceil(box.min.x() / h) - 0.5, std::ceil(box.min.y() / h) - 0.5, std::ceil(box.min.z() / h) - 0.5) * h,
                  Vec3(std::floor(box.max.x() / h) + 0.5, std::floor(box.max.y() / h) + 0.5, std::floor(box.max.z() / h) + 0.5) * h};
  const double far = 100.0;
  double expected = 0.0;
  // Axisymmetric scene in a square box: phi matters only near the box walls.
  closed_form::forEachSpherePath(light, c, r, n, 3000, 64, [&](const closed_form::SpherePathSample& s) {
    const double w = intensity * s.domega;
    expected += w * s.r1 * lengthInBox(s.entry, s.reflected, far, voxelBox);
    expected += w * (1 - s.r1) * lengthInBox(s.entry, s.inside, s.chord, voxelBox);
    if (s.out) expected += w * (1 - s.r1) * (1 - s.r2) * lengthInBox(s.exit, *s.out, far, voxelBox);
    expected += w * (1 - s.r1) * s.r2 * lengthInBox(s.exit, s.reflectedInside, s.chord2, voxelBox);
  });
  EXPECT_NEAR(trackLength / expected, 1.0, 0.02) << "baker " << trackLength << " W m, quadrature " << expected;
  RecordProperty("track_length_over_quadrature", std::to_string(trackLength / expected));
}
