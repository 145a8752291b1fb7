// Shadowing inside beams (paper section 3.1): an occluder thinner than the caustic it sits in must
// cast its shadow into it. A bar 1 voxel wide and 1 voxel thick, along y, hangs between the glass
// sphere and the floor (x = 0.06 m, z = 0.29 m, 0.11 m under the sphere). Its shadow on the
// floor, along the line y = 0, is compared with an independent closed-form quadrature of the
// sphere's two-refraction paths (sphere_paths.h, not the baker's tracer): a floor voxel is in the
// shadow where the power landing in it with the bar is less than half of that without. The baked
// shadow (fluence with the bar below half the fluence without) must have the quadrature's width
// within one voxel, and lie at the same place within one voxel.
//
// How the baker does it: supporting rays that hit the bar end there (a different object path),
// so the light-image cells around the bar's shadow refine to the maximum level and the triangles
// still straddling it are split further by edge refinement (bake.edge_refine_levels); no shadow
// ray is needed where no ray sees the bar. The test reports how many edge rays that took.
#include "bake/baker.h"
#include "bake_quietly.h"
#include "scene/scene_json.h"
#include "sphere_paths.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <vector>

using namespace caustic;

namespace {

constexpr double kBarX = 0.06, kBarZ = 0.29;  // bar centre (m); the bar is h x h in x and z

Scene glassSphere(bool withBar) {
  const std::string path = std::string(CAUSTICS_DATA_DIR) + "/scenes/glass_sphere.json";
  std::ifstream in(path);
  nlohmann::json j = nlohmann::json::parse(in);
  j["bake"]["light_image_max_level"] = 3;
  j["bake"]["max_specular_events"] = 2;  // the outer reflection and the two refractions
  const double h = j["bake"]["voxel_size"].get<double>();
  if (withBar) {
    j["materials"].push_back({{"name", "bar"}, {"type", "diffuse"}, {"albedo", {0.5, 0.5, 0.5}}});
    j["shapes"].push_back({{"name", "bar"}, {"type", "box"}, {"material", "bar"},
                           {"min", {kBarX - h / 2, -1.2, kBarZ - h / 2}}, {"max", {kBarX + h / 2, 1.2, kBarZ + h / 2}}});
  }
  return parseScene(j.dump(), path);
}

// [first, last] indices of the longest run of true values.
std::pair<int, int> longestRun(const std::vector<bool>& mask) {
  std::pair<int, int> best{-1, -2};
  for (int i = 0; i < int(mask.size());) {
    if (!mask[i]) { ++i; continue; }
    int j = i;
    while (j + 1 < int(mask.size()) && mask[j + 1]) ++j;
    if (j - i > best.second - best.first) best = {i, j};
    i = j + 1;
  }
  return best;
}

}  // namespace

TEST(PoleShadow, ThinBarShadowsTheCausticWithTheExpectedWidth) {
  const Scene plain = glassSphere(false), barred = glassSphere(true);
  const double h = plain.bake.voxelSize;
  const bake::BakeResult without = test::bakeQuietly(plain), with = test::bakeQuietly(barred);

  // Floor voxels along y = 0, x in [-kHalf, kHalf] voxels: baked fluence with and without the bar.
  constexpr int kHalf = 30;
  std::vector<double> bakedWith(2 * kHalf + 1), bakedWithout(2 * kHalf + 1);
  auto a = with.fluence->getConstAccessor();
  auto b = without.fluence->getConstAccessor();
  for (int i = -kHalf; i <= kHalf; ++i) {
    bakedWith[i + kHalf] = a.getValue(openvdb::Coord(i, 0, 0));
    bakedWithout[i + kHalf] = b.getValue(openvdb::Coord(i, 0, 0));
  }

  // Quadrature: power of the two-refraction paths landing in each floor voxel of the row
  // (|y| < h/2), with and without the bar (a ray is blocked when its exit -> floor segment
  // crosses the bar's x-z square; the bar spans all y).
  int sphere = -1;
  for (size_t s = 0; s < plain.shapes.size(); ++s)
    if (plain.shapes[s].kind == ShapeKind::Sphere) sphere = int(s);
  ASSERT_GE(sphere, 0);
  const Vec3 c = plain.shapes[sphere].objectToWorld.transform(plain.shapes[sphere].center);
  const double r = plain.shapes[sphere].radius, n = plain.materials[plain.shapes[sphere].material].ior;
  std::vector<double> expWith(2 * kHalf + 1, 0.0), expWithout(2 * kHalf + 1, 0.0);
  closed_form::forEachSpherePath(plain.lights[0].position, c, r, n, 2000, 1600, [&](const closed_form::SpherePathSample& s) {
    if (!s.out || s.out->z() >= 0.0) return;
    const Vec3& p = s.exit;
    const Vec3& d = *s.out;
    const Vec3 floor = p + d * (-p.z() / d.z());
    if (std::abs(floor.y()) >= h / 2) return;
    const int bin = int(std::floor(floor.x() / h + 0.5));
    if (bin < -kHalf || bin > kHalf) return;
    const double power = (1 - s.r1) * (1 - s.r2) * s.domega;
    expWithout[bin + kHalf] += power;
    // Segment against the bar's square [kBarX +- h/2] x [kBarZ +- h/2] in the x-z plane.
    double t0 = 0.0, t1 = -p.z() / d.z();
    const double lo[2] = {kBarX - h / 2, kBarZ - h / 2}, hi[2] = {kBarX + h / 2, kBarZ + h / 2};
    const double o[2] = {p.x(), p.z()}, dir[2] = {d.x(), d.z()};
    for (int k = 0; k < 2; ++k) {
      if (dir[k] == 0.0) {
        if (o[k] < lo[k] || o[k] > hi[k]) t1 = -1.0;
        continue;
      }
      double ta = (lo[k] - o[k]) / dir[k], tb = (hi[k] - o[k]) / dir[k];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
    }
    if (!(t0 <= t1)) expWith[bin + kHalf] += power;
  });

  std::vector<bool> bakedShadow(2 * kHalf + 1), expectedShadow(2 * kHalf + 1);
  for (int k = 0; k <= 2 * kHalf; ++k) {
    bakedShadow[k] = bakedWithout[k] > 0.0 && bakedWith[k] < 0.5 * bakedWithout[k];
    expectedShadow[k] = expWithout[k] > 0.0 && expWith[k] < 0.5 * expWithout[k];
  }
  const auto [e0, e1] = longestRun(expectedShadow);
  const auto [b0, b1] = longestRun(bakedShadow);
  ASSERT_GE(e1 - e0 + 1, 2) << "the quadrature sees no shadow: the test geometry is wrong";
  ASSERT_GE(b1 - b0 + 1, 1) << "no shadow of the bar in the baked caustic";
  const int expectedWidth = e1 - e0 + 1, bakedWidth = b1 - b0 + 1;
  EXPECT_LE(std::abs(bakedWidth - expectedWidth), 1)
      << "shadow width: baked " << bakedWidth << " voxels (x = " << (b0 - kHalf) * h << " .. " << (b1 - kHalf) * h
      << "), expected " << expectedWidth << " (x = " << (e0 - kHalf) * h << " .. " << (e1 - kHalf) * h << ")";
  EXPECT_LE(std::abs((b0 + b1) - (e0 + e1)), 2) << "shadow centre moved by more than one voxel";
  EXPECT_GT(with.stats.edgeRays, without.stats.edgeRays);
  ::testing::Test::RecordProperty("expected_width_voxels", std::to_string(expectedWidth));
  ::testing::Test::RecordProperty("baked_width_voxels", std::to_string(bakedWidth));
  ::testing::Test::RecordProperty("edge_rays_without", std::to_string(without.stats.edgeRays));
  ::testing::Test::RecordProperty("edge_rays_with", std::to_string(with.stats.edgeRays));
}
