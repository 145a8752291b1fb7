// The grid plan (bake/grid_plan.h) is shared by the baker and the photon baseline: on every scene
// of data/scenes and on seeded random scenes with automatic bounds, both estimators' grids have
// the same transform, the same world bounds and band, and store only voxels the plan allows
// (issue 27: the benchmark compares two estimators on one grid definition).
#include "bake/grid_plan.h"

#include "bake/baker.h"
#include "bench/photon_tracer.h"
#include "scene/ray_tracer.h"
#include "scene/scene_json.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <random>

namespace caustic {
namespace {

// Both estimators on `scene`, checked against the plan benchGridPlan gives.
void expectSameLayout(const Scene& scene, const std::string& what) {
  SCOPED_TRACE(what);
  const RayTracer tracer(scene);
  bake::BakeOptions bo;
  bo.quiet = true;
  const bake::BakeResult beams = bake::bakeCaustics(scene, tracer, bo);
  bench::PhotonOptions po;
  po.photonCount = 20000;
  const bake::BakeResult photons = bench::bakePhotons(scene, tracer, po);
  const bake::GridPlan plan = bench::benchGridPlan(scene, tracer);

  // Same transform: voxel (i, j, k) centred at (i, j, k) h on both.
  EXPECT_TRUE(*beams.fluence->transformPtr() == *photons.fluence->transformPtr());
  EXPECT_TRUE(*beams.fluence->transformPtr() == *plan.transform);
  EXPECT_EQ(beams.fluence->transform().voxelSize()[0], scene.bake.voxelSize);
  // Same world bounds (exactly: the same arithmetic on the same inputs) and the same band.
  for (int a = 0; a < 3; ++a) {
    EXPECT_EQ(beams.stats.gridBounds.min[a], photons.stats.gridBounds.min[a]) << "axis " << a;
    EXPECT_EQ(beams.stats.gridBounds.max[a], photons.stats.gridBounds.max[a]) << "axis " << a;
    EXPECT_EQ(beams.stats.gridBounds.min[a], plan.bounds.min[a]) << "axis " << a;
  }
  EXPECT_EQ(beams.stats.bandVoxels, photons.stats.bandVoxels);
  // Every stored voxel is one the plan stores: in the band where there is one, in the index
  // bounds always.
  auto storable = [&](const openvdb::FloatGrid& g, const char* who) {
    uint64_t outside = 0;
    for (auto it = g.cbeginValueOn(); it; ++it) {
      const openvdb::Coord c = it.getCoord();
      if (!plan.fine.indexBounds.isInside(c) || (plan.band && !plan.band->tree().isValueOn(c))) ++outside;
    }
    EXPECT_EQ(outside, 0u) << who << ": voxels outside the plan";
  };
  storable(*beams.fluence, "baker");
  storable(*photons.fluence, "photons");
  // Both deposit: a layout test over empty grids would prove nothing.
  EXPECT_GT(beams.fluence->activeVoxelCount(), 0u);
  EXPECT_GT(photons.fluence->activeVoxelCount(), 0u);
}

bool hasDirectionalLight(const Scene& scene) {
  for (const Light& l : scene.lights)
    if (l.isDirectional()) return true;
  return false;
}

TEST(GridPlan, PhotonBaselineHasTheBakersLayoutOnEveryDataScene) {
  int scenes = 0;
  for (const auto& entry : std::filesystem::directory_iterator(std::string(CAUSTICS_DATA_DIR) + "/scenes")) {
    if (entry.path().extension() != ".json") continue;
    Scene scene = loadScene(entry.path().string());
    if (hasDirectionalLight(scene)) continue;  // the photon baseline emits from point and spot lights
    // Coarse light images: the layout, not the accuracy, is under test. A scene that bakes a
    // uniform light image (prism.json: 2048, for a narrow spot) keeps 256 cells, enough for some
    // beams to reach its receiver with light in them.
    scene.bake.lightImageResolution = std::min(scene.bake.lightImageResolution, scene.bake.lightImageMaxLevel == 0 ? 256 : 32);
    scene.bake.lightImageMaxLevel = 0;
    expectSameLayout(scene, entry.path().filename().string());
    ++scenes;
  }
  EXPECT_GE(scenes, 10);
}

// Automatic bounds: both take the lit region from the light images (they differed before: the
// photons padded the geometry's bounds, ±2.09 m against the baker's ±2.02 m on glass_sphere).
TEST(GridPlan, AutomaticBoundsAreTheSameForBothEstimatorsOnRandomScenes) {
  std::mt19937 rng(2027);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 4; ++i) {
    const double radius = 0.2 + 0.2 * (u(rng) + 1.0);
    const nlohmann::json sphereCentre = {0.3 * u(rng), 0.3 * u(rng), radius + 0.5 * (u(rng) + 1.0) * radius};
    const nlohmann::json light = {1.5 * u(rng), 1.5 * u(rng), 2.0 + u(rng)};
    const nlohmann::json j = {
        {"version", 1},
        {"lights", nlohmann::json::array({{{"position", light}, {"intensity", 10.0}}})},
        {"materials", nlohmann::json::array({{{"name", "glass"}, {"type", "dielectric"}, {"ior", 1.5}}, {{"name", "floor"}, {"type", "diffuse"}}})},
        {"shapes", nlohmann::json::array({{{"type", "sphere"}, {"center", sphereCentre}, {"radius", radius}, {"material", "glass"}},
                                          {{"name", "floor"}, {"type", "quad"}, {"corner", {-2, -2, 0}}, {"edge1", {4, 0, 0}},
                                           {"edge2", {0, 4, 0}}, {"material", "floor"}}})},
        {"camera", {{"eye", {0, -5, 2}}, {"look_at", {0, 0, 0}}, {"fov_y_degrees", 40}, {"width", 8}, {"height", 8}}},
        {"bake", {{"voxel_size", 0.04}, {"light_image_resolution", 8}, {"light_image_max_level", 1}, {"max_specular_events", 4}}}};
    const Scene scene = parseScene(j.dump(), "random_sphere_" + std::to_string(i) + ".json");
    ASSERT_TRUE(scene.bake.autoBounds);
    expectSameLayout(scene, scene.sourcePath);
  }
}

}  // namespace
}  // namespace caustic
