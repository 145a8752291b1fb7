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
#include <random>
#include <string>

namespace caustic {
namespace {

using Json = nlohmann::json;

Json vec3(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

// A glass sphere of radius r at c over a floor, lit by `light`, with the given bake object.
Json sphereScene(const Vec3& c, double r, const Json& light, double scale, const Json& bake) {
  return {{"version", 1},
          {"lights", Json::array({light})},
          {"materials", Json::array({{{"name", "floor"}, {"type", "diffuse"}, {"albedo", {0.8, 0.8, 0.8}}},
                                     {{"name", "glass"}, {"type", "dielectric"}, {"ior", 1.5}}})},
          {"shapes", Json::array({{{"name", "floor"}, {"type", "quad"}, {"material", "floor"},
                                   {"corner", vec3(Vec3(-2, -2, 0) * scale)}, {"edge1", vec3(Vec3(4, 0, 0) * scale)},
                                   {"edge2", vec3(Vec3(0, 4, 0) * scale)}},
                                  {{"name", "ball"}, {"type", "sphere"}, {"material", "glass"}, {"center", vec3(c * scale)},
                                   {"radius", r * scale}}})},
          {"camera", {{"eye", vec3(Vec3(0, -3, 1.5) * scale)}, {"look_at", vec3(c * scale)}, {"up", {0, 0, 1}},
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
    Json light = {{"name", "key"}, {"type", spot ? "spot" : "point"}, {"position", vec3(position)}, {"intensity", 10.0}};
    if (spot) light["direction"] = vec3(centre - position);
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
        big["position"] = vec3(position * scale);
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
    const Json light = {{"name", "sun"}, {"type", "directional"}, {"direction", vec3(Vec3(u(rng), u(rng), -0.3 - unit(rng)))},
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

}  // namespace
}  // namespace caustic
