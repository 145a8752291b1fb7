// bake.quality (issue 30, item 1; bake/light_image_levels.h): each light's maximum light-image
// level from the voxel size. Checked against the closed form over seeded random scenes (lights
// off every axis, spheres anywhere, other scales), scale invariance, the settings' precedence
// (a level given turns the quality off; both in one object is an error), the glTF default, and
// the memory limit lowering the levels instead of refusing the bake.
#include "bake/bake_lights.h"
#include "bake/light_emitter.h"
#include "bake/light_image_budget.h"
#include "bake/light_image_levels.h"

#include "bake_quietly.h"

#include "scene/errors.h"
#include "scene/ray_tracer.h"
#include "scene/scene.h"
#include "scene/scene_gltf.h"
#include "scene/scene_json.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>

namespace caustic {
namespace {

using Json = nlohmann::json;

Json levelsVec(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

// A glass sphere of radius r at c over a floor, lit by `light`, with the given bake object.
Json sphereScene(const Vec3& c, double r, const Json& light, double scale, const Json& bake) {
  return {{"version", 1},
          {"lights", Json::array({light})},
          {"materials", Json::array({{{"name", "floor"}, {"type", "diffuse"}, {"albedo", {0.8, 0.8, 0.8}}},
                                     {{"name", "glass"}, {"type", "dielectric"}, {"ior", 1.5}}})},
          {"shapes", Json::array({{{"name", "floor"}, {"type", "quad"}, {"material", "floor"},
                                   {"corner", levelsVec(Vec3(-2, -2, 0) * scale)}, {"edge1", levelsVec(Vec3(4, 0, 0) * scale)},
                                   {"edge2", levelsVec(Vec3(0, 4, 0) * scale)}},
                                  {{"name", "ball"}, {"type", "sphere"}, {"material", "glass"}, {"center", levelsVec(c * scale)},
                                   {"radius", r * scale}}})},
          {"camera", {{"eye", levelsVec(Vec3(0, -3, 1.5) * scale)}, {"look_at", levelsVec(c * scale)}, {"up", {0, 0, 1}},
                      {"fov_y_degrees", 40.0}, {"width", 32}, {"height", 24}}},
          {"bake", bake}};
}

int levelOf(const Scene& scene, size_t light = 0) {
  const RayTracer tracer(scene);
  const bake::LightEmitter emitter(scene, scene.lights.at(light), &tracer);
  return bake::qualityLevel(scene, emitter, scene.bake);
}

// The closed form of light_image_levels.h for a base cell `baseWidth` wide.
int expectedLevel(double baseWidth, double cellVoxels, double voxel) {
  if (baseWidth <= cellVoxels * voxel) return 0;
  return std::min(bake::kMaxQualityLevel, int(std::ceil(std::log2(baseWidth / (cellVoxels * voxel)) - 1e-9)));
}

TEST(LightImageLevels, PointAndSpotLevelsFollowTheDistanceAndTheVoxelSize) {
  std::mt19937_64 rng(3011);
  std::uniform_real_distribution<double> u(-1.0, 1.0), unit(0.0, 1.0);
  for (int k = 0; k < 24; ++k) {
    const Vec3 centre(0.5 * u(rng), 0.5 * u(rng), 0.3 + 0.4 * unit(rng));
    const double radius = 0.1 + 0.3 * unit(rng);
    // A light off every axis, 1 to 4 m from the sphere.
    Vec3 dir(u(rng), u(rng), 0.2 + unit(rng));
    dir = dir / dir.length();
    const Vec3 position = centre + dir * (1.0 + 3.0 * unit(rng));
    const double voxel = 0.005 + 0.03 * unit(rng);
    const int resolution = 16 << (k % 3);
    const bool spot = k % 2 == 1;
    Json light = {{"name", "key"}, {"type", spot ? "spot" : "point"}, {"position", levelsVec(position)}, {"intensity", 10.0}};
    if (spot) light["direction"] = levelsVec(centre - position);
    for (const char* quality : {"draft", "default", "final"}) {
      const Json bake = {{"voxel_size", voxel}, {"light_image_resolution", resolution}, {"max_specular_events", 4},
                         {"quality", quality}};
      const Scene s = parseScene(sphereScene(centre, radius, light, 1.0, bake).dump(), "levels.json");
      ASSERT_NE(s.bake.quality, LightImageQuality::Fixed);
      // The farthest point of the sphere's bounding sphere (the box's half diagonal, sqrt(3) r).
      const double far = (centre - position).length() + std::sqrt(3.0) * radius;
      const int expected = expectedLevel(2.0 * far / resolution, qualityCellVoxels(s.bake.quality), voxel);
      EXPECT_EQ(levelOf(s), expected) << "scene " << k << " quality " << quality;
      // Scale invariance: the same scene 1000 times larger (or 100 times smaller) chooses the same level.
      for (double scale : {1e3, 1e-2}) {
        Json big = light;
        big["position"] = levelsVec(position * scale);
        Json bakeScaled = bake;
        bakeScaled["voxel_size"] = voxel * scale;
        const Scene t = parseScene(sphereScene(centre, radius, big, scale, bakeScaled).dump(), "scaled.json");
        EXPECT_EQ(levelOf(t), expected) << "scene " << k << " scale " << scale;
      }
    }
  }
}

TEST(LightImageLevels, SunLevelsFollowTheLightImageSide) {
  std::mt19937_64 rng(3012);
  std::uniform_real_distribution<double> u(-1.0, 1.0), unit(0.0, 1.0);
  for (int k = 0; k < 12; ++k) {
    const Vec3 centre(0.3 * u(rng), 0.3 * u(rng), 0.5);
    const double radius = 0.1 + 0.4 * unit(rng), voxel = 0.005 + 0.02 * unit(rng);
    const Json light = {{"name", "sun"}, {"type", "directional"}, {"direction", levelsVec(Vec3(u(rng), u(rng), -0.3 - unit(rng)))},
                        {"irradiance", 100.0}};
    const Json bake = {{"voxel_size", voxel}, {"light_image_resolution", 32}, {"max_specular_events", 4}, {"quality", "default"}};
    const Scene s = parseScene(sphereScene(centre, radius, light, 1.0, bake).dump(), "sun.json");
    const RayTracer tracer(s);
    const bake::LightEmitter emitter(s, s.lights[0], &tracer);
    const double side = emitter.rectangle().edgeU.length();
    // The rectangle covers the sphere's bounding sphere (sqrt(3) r) and is 2% wider.
    EXPECT_NEAR(side, 2.0 * std::sqrt(3.0) * radius * 1.02, 1e-9 * side);
    EXPECT_EQ(bake::qualityLevel(s, emitter, s.bake), expectedLevel(side / 32, 1.0, voxel)) << "scene " << k;
  }
}

TEST(LightImageLevels, ALevelGivenIsUsedAndBothInOneObjectIsAnError) {
  const Json light = {{"name", "key"}, {"type", "point"}, {"position", {0.3, 0.2, 2.0}}, {"intensity", 10.0}};
  Json bake = {{"voxel_size", 0.02}, {"light_image_resolution", 32}, {"max_specular_events", 4}};
  // A native scene without "quality" keeps its fixed level (0 when not given), as before.
  EXPECT_EQ(parseScene(sphereScene({0, 0, 0.5}, 0.3, light, 1.0, bake).dump(), "a.json").bake.quality, LightImageQuality::Fixed);
  bake["quality"] = "final";
  bake["light_image_max_level"] = 3;
  try {
    parseScene(sphereScene({0, 0, 0.5}, 0.3, light, 1.0, bake).dump(), "b.json");
    ADD_FAILURE() << "quality and light_image_max_level together were accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("b.json: /bake/quality: expected either \"quality\""), std::string::npos) << e.what();
  }
  bake["quality"] = "best";
  bake.erase("light_image_max_level");
  try {
    parseScene(sphereScene({0, 0, 0.5}, 0.3, light, 1.0, bake).dump(), "c.json");
    ADD_FAILURE() << "quality 'best' was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("c.json: /bake/quality: expected \"draft\", \"default\" or \"final\", got \"best\""),
              std::string::npos)
        << e.what();
  }
  // A settings file's level over a quality turns it off; its quality over a level turns it on.
  bake["quality"] = "draft";
  const Scene s = parseScene(sphereScene({0, 0, 0.5}, 0.3, light, 1.0, bake).dump(), "d.json");
  const BakeSettings fixed = parseBakeSettings(R"({"light_image_max_level": 2})", "s.json", s.bake);
  EXPECT_EQ(fixed.quality, LightImageQuality::Fixed);
  EXPECT_EQ(fixed.lightImageMaxLevel, 2);
  EXPECT_EQ(parseBakeSettings(R"({"quality": "final"})", "s.json", fixed).quality, LightImageQuality::Final);
}

// A glTF scene bakes at quality "default" with no settings, and the bake reports the levels it
// chose per light (stats, metadata); the level is the closed form's.
TEST(LightImageLevels, GltfDefaultBakesAtQualityDefault) {
  const std::string path = std::string(CAUSTICS_DATA_DIR) + "/scenes/blender/blender_glass_sphere.gltf";
  const Scene s = loadGltfScene(path);
  EXPECT_EQ(s.bake.quality, LightImageQuality::Default);
  const int level = levelOf(s);
  EXPECT_GE(level, 2);  // a uniform 64 light image (the old default) left the caustic 26% off
  EXPECT_LE(level, 4);
  Scene quick = s;
  quick.bake.lightImageResolution = 16;  // the same choice, on a smaller light image
  const bake::BakeResult r = test::bakeQuietly(quick);
  EXPECT_EQ(r.stats.quality, "default");
  ASSERT_EQ(r.stats.lightMaxLevels.size(), 1u);
  EXPECT_EQ(r.stats.lightMaxLevels[0], levelOf(quick));
  EXPECT_EQ(r.stats.lightMaxLevels, r.stats.lightLevelsAsked);
  EXPECT_EQ(r.stats.lightImageMaxLevel, levelOf(quick));
  EXPECT_GT(r.stats.beams, 0u);
}

// Over the memory limit, a quality's levels are lowered until the light-image estimate fits, and
// the bake runs (a fixed level over the limit is refused, test_memory_limits.cpp).
TEST(LightImageLevels, TheMemoryLimitLowersTheLevelsInsteadOfRefusing) {
  const Json light = {{"name", "key"}, {"type", "point"}, {"position", {0.3, 0.2, 2.0}}, {"intensity", 10.0}};
  const Json bake = {{"voxel_size", 0.002}, {"light_image_resolution", 32}, {"max_specular_events", 4},
                     {"quality", "final"}, {"memory_limit_gib", 0.05}, {"bounds", {{"min", {-0.5, -0.5, -0.02}}, {"max", {0.5, 0.5, 0.02}}}}};
  const Scene s = parseScene(sphereScene({0, 0, 0.5}, 0.3, light, 1.0, bake).dump(), "tight.json");
  const int asked = levelOf(s);
  ASSERT_EQ(asked, bake::kMaxQualityLevel);
  const RayTracer tracer(s);
  const bake::BakeLights lights(s, tracer);
  const bake::LightImageLevels levels = bake::chooseLightImageLevels(s, tracer, lights, bake::refinementSettings(s.bake));
  ASSERT_EQ(levels.asked, std::vector<int>{asked});
  EXPECT_TRUE(levels.lowered());
  EXPECT_LT(levels.maxLevel[0], asked);
  EXPECT_GE(levels.maxLevel[0], 0);
  // The levels chosen fit: one more level would not have.
  bake::RefinementSettings r = bake::refinementSettings(s.bake);
  r.maxLevel = levels.maxLevel[0];
  EXPECT_LE(bake::estimateLightImages(s, tracer, r, lights.trace()).bytes() / 1073741824.0, 0.05);
  r.maxLevel = levels.maxLevel[0] + 1;
  EXPECT_GT(bake::estimateLightImages(s, tracer, r, lights.trace()).bytes() / 1073741824.0, 0.05);
}

// The fluence of `b` times `factor`, against `a`, voxel by voxel in index space: sum |a - factor b|
// over both grids' active voxels, over sum |a|.
double relL1InIndexSpace(const openvdb::FloatGrid& a, const openvdb::FloatGrid& b, double factor) {
  auto ab = b.getConstAccessor(), aa = a.getConstAccessor();
  double diff = 0.0, norm = 0.0;
  for (auto it = a.cbeginValueOn(); it; ++it) {
    diff += std::abs(double(*it) - factor * double(ab.getValue(it.getCoord())));
    norm += std::abs(double(*it));
  }
  for (auto it = b.cbeginValueOn(); it; ++it)
    if (!aa.isValueOn(it.getCoord())) diff += std::abs(factor * double(*it));
  return norm > 0.0 ? diff / norm : diff;
}

// Scale invariance of the whole bake (issue 31): the same scene in other units (every length, the
// voxel size and the bounds times s) makes the same beams and, in index space, the same grids
// (the fluence of a point or spot light of the same intensity times s^2), and moving the light by
// 1e-9 of its distance changes neither the beam count nor the edge rays by more than rounding.
// Seeded random scenes: a light off every axis, 1 to 4 m from a sphere anywhere over the floor,
// explicit bounds on voxel centres or automatic ones. Before the tracer's refinement window was
// scale-free and unconfirmed float hits were dropped (scene/ray_tracer.cpp), rays leaving the
// sphere at a grazing angle hit it again depending on the last bits of the coordinates: scaled by
// 1e4, data/scenes/glass_sphere.json made 1.5% more beams and differed by 0.40%; 1e-9 of the
// light's height moved 2% of its edge rays. Measured now (these scenes): beams equal to 1.4e-3,
// fluence to 4.5e-4 rel. L1, the light moved by 1e-9 changes no edge ray; explicit bounds keep
// every voxel, automatic ones (the lit region's box, from traced positions) to 0.5%.
// Tolerances: 2e-3 of the beams and 1e-3 rel. L1 (above the largest seen, four times below the
// failure), 1e-3 of the edge rays for the nudged light, 1% of the voxels with automatic bounds.
TEST(LightImageLevels, BakesTheSameInOtherUnitsOnSeededRandomScenes) {
  std::mt19937_64 rng(20261224);
  std::uniform_real_distribution<double> u(-1.0, 1.0), unit(0.0, 1.0);
  for (int k = 0; k < 3; ++k) {
    const Vec3 centre(0.4 * u(rng), 0.4 * u(rng), 0.45 + 0.3 * unit(rng));
    const double radius = 0.25 + 0.2 * unit(rng);
    Vec3 dir(u(rng), u(rng), 0.3 + unit(rng));
    dir = dir / dir.length();
    const Vec3 position = centre + dir * (1.0 + 3.0 * unit(rng));
    const bool spot = k == 1;
    const double voxel = 0.025;
    auto sceneAt = [&](double scale, double lightNudge) {
      Json light = {{"name", "key"}, {"type", spot ? "spot" : "point"}, {"position", levelsVec(position * scale * (1.0 + lightNudge))},
                    {"intensity", 10.0}};
      if (spot) light["direction"] = levelsVec(centre - position), light["outer_cone_angle"] = 30.0;
      Json bake = {{"voxel_size", voxel * scale}, {"light_image_resolution", 32}, {"light_image_max_level", 2},
                   {"max_specular_events", 6}};
      if (k != 2) bake["bounds"] = {{"min", levelsVec(Vec3(-1.5, -1.5, -0.1) * scale)}, {"max", levelsVec(Vec3(1.5, 1.5, 1.5) * scale)}};
      return parseScene(sphereScene(centre, radius, light, scale, bake).dump(), "units.json");
    };
    const bake::BakeResult one = test::bakeQuietly(sceneAt(1.0, 0.0));
    ASSERT_GT(one.stats.beams, 1000u);
    for (double scale : {1e4, 1e-3, 3.0}) {
      const bake::BakeResult other = test::bakeQuietly(sceneAt(scale, 0.0));
      const double beams = double(one.stats.beams);
      EXPECT_LE(std::abs(double(other.stats.beams) - beams), 2e-3 * beams) << "scene " << k << " scale " << scale;
      const double voxels = double(one.fluence->activeVoxelCount());
      if (k != 2)
        EXPECT_EQ(other.fluence->activeVoxelCount(), one.fluence->activeVoxelCount()) << "scene " << k << " scale " << scale;
      else
        EXPECT_LE(std::abs(double(other.fluence->activeVoxelCount()) - voxels), 1e-2 * voxels) << "scene " << k << " scale " << scale;
      const double rel = relL1InIndexSpace(*one.fluence, *other.fluence, scale * scale);
      EXPECT_LE(rel, 1e-3) << "scene " << k << " scale " << scale;
      std::printf("units: scene %d scale %g: beams %zu vs %zu, edge rays %zu vs %zu, rel. L1 in index space %.3g\n", k, scale,
                  size_t(other.stats.beams), size_t(one.stats.beams), size_t(other.stats.edgeRays),
                  size_t(one.stats.edgeRays), rel);
    }
    const bake::BakeResult nudged = test::bakeQuietly(sceneAt(1.0, 1e-9));
    EXPECT_LE(std::abs(double(nudged.stats.edgeRays) - double(one.stats.edgeRays)), 1e-3 * double(one.stats.edgeRays))
        << "scene " << k;
    EXPECT_LE(relL1InIndexSpace(*one.fluence, *nudged.fluence, 1.0), 1e-3) << "scene " << k;
    std::printf("units: scene %d light moved by 1e-9: edge rays %zu vs %zu\n", k, size_t(nudged.stats.edgeRays),
                size_t(one.stats.edgeRays));
  }
}

}  // namespace
}  // namespace caustic
