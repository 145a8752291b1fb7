// Directional (sun) and spot lights (issue 15, item 2; bake/light_emitter.h), against closed forms
// on seeded random scenes.
//
// SunLight.FlatMirrorPatchIsRhoTimesE: a sun of irradiance E on a flat mirror of reflectance rho
// sends a parallel beam whose flux density perpendicular to itself is exactly rho E (a plane wave
// reflected by a plane stays a plane wave of the same cross-section). So every voxel whose cube
// lies inside the reflected beam holds fluence rho E and flux rho E r (r the reflected direction),
// and the irradiance on the floor, -F.n, is rho E |r.n|. The rasterizer's box averages are exact
// for a constant field, the light image is planar and the mirror's edges are straight lines on it
// (edge refinement's chords follow them exactly), and the grids are floats: 1e-3 relative is
// the issue's tolerance and leaves three orders of magnitude to float rounding (6e-8). The power
// through a voxel layer below the floor (inside the receiver extension, which every beam crosses
// whole) is rho E A |d.n_m| (A the mirror's area, d the sun's direction): 1e-3 relative, of which
// the slivers edge refinement drops along the outline and the corners take about 1e-4.
//
// SpotLight.ConeEdgeLandsWhereItsAngleSays: a spot of intensity I above a horizontal mirror, its
// axis tilted at random, lights a ceiling through the mirror; after the mirror the light comes
// from the image source L' with the reflected axis a', so the fluence at P on the ceiling is
// rho I f(theta) / |P - L'|^2 with f glTF's falloff at the angle theta between P - L' and a'.
// Checked: (a) inside the inner cone (a voxel's cube more than one voxel's angle inside), the box
// average of that within 0.5% (1/|P - L'|^2 varies by < 1e-3 over a voxel at these distances, and
// the triangle-area model's one density per beam cross-section errs by O(beam angle^2) there);
// (b) along 12 directions on the ceiling from the axis' hit point, the distance at which the
// normalized profile phi |P - L'|^2 / (rho I) falls through 1/2 (trilinear between voxel
// centres) lies within 0.2 voxel of where f = 1/2 says, for a soft (5 degree) and a hard (0.2
// degree) edge. Measured: within 0.02 voxel everywhere (the falloff refines the light image,
// bake.refine_flux_variation, and a beam's one flux density per cross-section is its exact mean,
// so a profile of beam means crosses 1/2 where the true one does). A cone 3% wider (0.6 degree)
// moves the crossing by 0.55 voxel, which this catches; the interior errs by at most 1.2e-3.
//
// Measured for (a) of the sun test: the fluence inside the patch within 1.3e-4 of rho E (the
// depth rule of section_raster.cpp moves ~1e-4 between neighbouring voxels), the layer power
// within 1e-4 of rho E A |d.n| (at light_image_max_level 2 the mirror's corners, which no cell
// follows, lost 3-6e-4; at 4, the test's setting, 1e-4).
#include "bake/baker.h"
#include "bake/light_emitter.h"
#include "scene/gltf_units.h"
#include "scene/ray_tracer.h"
#include "scene/scene_gltf.h"
#include "scene/scene_json.h"

#include "bake_quietly.h"
#include "gltf_test_scene.h"
#include "expect_contains.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <openvdb/tools/Interpolation.h>

#include <cmath>
#include <random>

namespace caustic {
namespace {

using Json = nlohmann::json;

Json spotVec(const Vec3& v) { return Json::array({v.x(), v.y(), v.z()}); }

std::string spotErrorOf(const Json& scene) {
  try {
    parseScene(scene.dump(), "test.json");
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

Json sceneWith(const Json& light) {
  return Json{{"version", 1},
              {"lights", Json::array({light})},
              {"materials", Json::array({{{"name", "floor"}, {"type", "diffuse"}}})},
              {"shapes", Json::array()},
              {"camera", {{"eye", {0, -5, 2}}, {"look_at", {0, 0, 0}}, {"fov_y_degrees", 40}, {"width", 64}, {"height", 48}}}, 
              {"bake", {{"voxel_size", 0.05}, {"light_image_resolution", 8}, {"max_specular_events", 4}}}};
}

TEST(SunAndSpotFormat, ParsesAndChecksTheirKeys) {
  Scene s = parseScene(sceneWith({{"type", "directional"}, {"direction", {0, 3, -4}}, {"irradiance", 500}}).dump(), "t.json");
  ASSERT_EQ(s.lights.size(), 1u);
  EXPECT_EQ(s.lights[0].type, LightType::Directional);
  EXPECT_NEAR((s.lights[0].direction - Vec3(0, 0.6, -0.8)).length(), 0.0, 1e-15);
  EXPECT_EQ(s.lights[0].intensity, 500.0);

  s = parseScene(sceneWith({{"type", "spot"}, {"position", {1, 2, 3}}, {"direction", {0, 0, -2}}, {"intensity", 7},
                            {"inner_cone_angle", 10}, {"outer_cone_angle", 30}}).dump(), "t.json");
  EXPECT_EQ(s.lights[0].type, LightType::Spot);
  EXPECT_NEAR(s.lights[0].innerConeRadians, 10.0 * M_PI / 180.0, 1e-15);
  EXPECT_NEAR(s.lights[0].outerConeRadians, 30.0 * M_PI / 180.0, 1e-15);
  EXPECT_EQ(s.lights[0].direction, Vec3(0, 0, -1));
  // Defaults: glTF's inner 0 and outer 45 degrees.
  s = parseScene(sceneWith({{"type", "spot"}, {"position", {1, 2, 3}}, {"direction", {0, 0, -1}}, {"intensity", 7}}).dump(), "t.json");
  EXPECT_EQ(s.lights[0].innerConeRadians, 0.0);
  EXPECT_NEAR(s.lights[0].outerConeRadians, M_PI / 4.0, 1e-15);

  EXPECT_CONTAINS(spotErrorOf(sceneWith({{"type", "directional"}, {"direction", {0, 0, -1}}, {"intensity", 5}})),
                  "test.json: /lights/0/intensity: unknown key \"intensity\" in a directional light");
  EXPECT_CONTAINS(spotErrorOf(sceneWith({{"type", "directional"}, {"direction", {0, 0, 0}}, {"irradiance", 5}})),
                  "test.json: /lights/0/direction: expected a non-zero, finite [x, y, z] vector");
  EXPECT_CONTAINS(spotErrorOf(sceneWith({{"type", "directional"}, {"irradiance", 5}})), "test.json: /lights/0/direction:");
  EXPECT_CONTAINS(spotErrorOf(sceneWith({{"type", "spot"}, {"position", {0, 0, 1}}, {"direction", {0, 0, -1}}, {"intensity", 1},
                                     {"inner_cone_angle", 30}, {"outer_cone_angle", 20}})),
                  "test.json: /lights/0/inner_cone_angle: expected an angle smaller than outer_cone_angle (20.0 degrees)");
  EXPECT_CONTAINS(spotErrorOf(sceneWith({{"type", "spot"}, {"position", {0, 0, 1}}, {"direction", {0, 0, -1}}, {"intensity", 1},
                                     {"outer_cone_angle", 95}})),
                  "test.json: /lights/0/outer_cone_angle: expected an angle in degrees in [0, 90], got 95");
  EXPECT_CONTAINS(spotErrorOf(sceneWith({{"type", "area"}, {"position", {0, 0, 1}}})),
                  "test.json: /lights/0/type: expected a light type (one of \"point\", \"spot\", \"directional\")");
}

// glTF: a directional light's direction is its node's -Z through the node's rotation and the
// Y-up to Z-up change; lux / 683 = W/m^2; a spot keeps its cone angles.
TEST(SunAndSpotFormat, GltfLightsMapToTheScene) {
  // Rotation by alpha = -60 degrees about glTF's +X: -Z goes to (0, sin a, -cos a)_gltf
  // = (0, -sin a ... ) -> scene (x, -z, y) = (0, cos a, sin a) = (0, 0.5, -0.866).
  const double a = -M_PI / 3.0;
  const std::string node = R"({"translation": [0.0, 1.25, 1.5], "rotation": [)" + std::to_string(std::sin(a / 2)) +
                           R"(, 0, 0, )" + std::to_string(std::cos(a / 2)) + R"(], "extensions": {"KHR_lights_punctual": {"light": 0}}})";
  const std::vector<test::GltfQuad> quads = {{{-2.0f, 0.0f, 2.0f}, {4.0f, 0.0f, 0.0f}, {0.0f, 0.0f, -4.0f}}};
  const char* material = R"({"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1.0], "metallicFactor": 0.0}})";
  auto gltfWith = [&](const std::string& lights) {
    return test::quadGltfJson(quads, material, node.c_str(), lights.c_str(), test::dataUri(test::quadBuffer(quads)),
                              R"(, "extensionsUsed": ["KHR_lights_punctual"])");
  };
  Scene s = parseGltfScene(gltfWith(R"({"KHR_lights_punctual": {"lights": [{"type": "directional", "intensity": 68300.0}]}})"), "sun.gltf");
  ASSERT_EQ(s.lights.size(), 1u);
  EXPECT_EQ(s.lights[0].type, LightType::Directional);
  EXPECT_NEAR(s.lights[0].intensity, 100.0, 1e-12);
  EXPECT_NEAR((s.lights[0].direction - Vec3(0.0, std::cos(a), std::sin(a))).length(), 0.0, 1e-6);  // node floats
  s = parseGltfScene(gltfWith(R"({"KHR_lights_punctual": {"lights": [{"type": "spot", "intensity": 683.0,
                                  "spot": {"innerConeAngle": 0.25, "outerConeAngle": 0.5}}]}})"), "spot.gltf");
  EXPECT_EQ(s.lights[0].type, LightType::Spot);
  EXPECT_NEAR(s.lights[0].intensity, 1.0, 1e-15);
  EXPECT_EQ(s.lights[0].innerConeRadians, 0.25);
  EXPECT_EQ(s.lights[0].outerConeRadians, 0.5);
  EXPECT_EQ(s.lights[0].coneWidthFloor, Light::kGltfConeWidthFloor);  // the extension's falloff, clamp included
  EXPECT_NEAR((s.lights[0].position - Vec3(0.0, -1.5, 1.25)).length(), 0.0, 1e-6);
  EXPECT_EQ(gltf::luxToWattsPerSquareMetre(683.0), 1.0);
  // No light at all: the error names the exporter's checkbox a Blender user has to tick (issue 30).
  try {
    parseGltfScene(test::quadGltfJson(quads, material, "", "", test::dataUri(test::quadBuffer(quads))), "dark.gltf");
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), "the scene has no light");
    EXPECT_CONTAINS(e.what(), "Punctual Lights");
  }
}

// The spot's emitted power: 2 pi I integral of f over cos(theta), in closed form for glTF's
// falloff: t = (c - cos o) / (cos i - cos o) rises linearly in c, so the ramp contributes a third
// of its width: P = 2 pi I [(1 - cos i) + (cos i - cos o) / 3].
TEST(SpotLight, EmittedPowerIsTheFalloffIntegral) {
  Scene scene = parseScene(sceneWith({{"type", "spot"}, {"position", {0, 0, 1}}, {"direction", {0.3, 0, -1}}, {"intensity", 5},
                                      {"inner_cone_angle", 12}, {"outer_cone_angle", 35}}).dump(), "t.json");
  const double ci = std::cos(12.0 * M_PI / 180.0), co = std::cos(35.0 * M_PI / 180.0);
  const double expected = 2.0 * M_PI * 5.0 * ((1.0 - ci) + (ci - co) / 3.0);
  EXPECT_NEAR(bake::LightEmitter(scene, scene.lights[0]).emittedPowerW(), expected, 1e-6 * expected);
  // The falloff itself: 1 inside, 0 outside, 1/4 half-way through the ramp in cos.
  const Light& l = scene.lights[0];
  EXPECT_EQ(l.spotFactor(l.direction), 1.0);
  Vec3 t, b;
  orthonormalBasis(l.direction, t, b);
  const double cmid = 0.5 * (ci + co);
  EXPECT_NEAR(l.spotFactor(l.direction * cmid + t * std::sqrt(1 - cmid * cmid)), 0.25, 1e-12);
  EXPECT_EQ(l.spotFactor(l.direction * 0.5 + t * std::sqrt(0.75)), 0.0);
}

// Spot lights that mean what they say (issue 30, item 6): a native spot reaches `intensity` on
// its axis for any cone (prism.json's 0.3-0.6 degree cone was 3000x dimmer there under glTF's
// clamp), and its power is the unclamped closed form; a glTF spot keeps the extension's clamp
// max(0.001, cos inner - cos outer): on the axis ((1 - cos outer) / 0.001)^2, power
// 2 pi I (1 - cos outer)^3 / (3 * 0.001^2) (docs/scene-format.md, "Lights"). Power to 1e-6
// (emittedPowerW's midpoint rule on 4096 intervals of a quadratic: ~1e-8).
TEST(SpotLight, NativeConesReachTheirIntensityGltfConesKeepTheClamp) {
  Scene scene = parseScene(sceneWith({{"type", "spot"}, {"position", {0, 0, 1}}, {"direction", {0.2, -0.1, -1}}, {"intensity", 5},
                                      {"inner_cone_angle", 0.3}, {"outer_cone_angle", 0.6}}).dump(), "narrow.json");
  Light& l = scene.lights[0];
  EXPECT_EQ(l.coneWidthFloor, 0.0);
  EXPECT_NEAR(l.spotFactor(l.direction), 1.0, 1e-12);
  const double ci = std::cos(0.3 * M_PI / 180.0), co = std::cos(0.6 * M_PI / 180.0);
  const double native = 2.0 * M_PI * 5.0 * ((1.0 - ci) + (ci - co) / 3.0);
  EXPECT_NEAR(bake::LightEmitter(scene, l).emittedPowerW(), native, 1e-6 * native);
  l.coneWidthFloor = Light::kGltfConeWidthFloor;
  const double w = Light::kGltfConeWidthFloor;
  EXPECT_NEAR(l.spotFactor(l.direction), std::pow((1.0 - co) / w, 2), 1e-9);
  const double gltf = 2.0 * M_PI * 5.0 * std::pow(1.0 - co, 3) / (3.0 * w * w);
  EXPECT_NEAR(bake::LightEmitter(scene, l).emittedPowerW(), gltf, 1e-6 * gltf);
  EXPECT_LT(gltf, 1e-2 * native);
  // A wide cone is the same either way: the clamp only bites below 0.001 in cosine.
  Scene wide = parseScene(sceneWith({{"type", "spot"}, {"position", {0, 0, 1}}, {"direction", {0, 0, -1}}, {"intensity", 5},
                                     {"inner_cone_angle", 12}, {"outer_cone_angle", 35}}).dump(), "wide.json");
  const Vec3 d = normalized(Vec3(0.3, 0.0, -1.0));
  const double before = wide.lights[0].spotFactor(d);
  wide.lights[0].coneWidthFloor = Light::kGltfConeWidthFloor;
  EXPECT_EQ(wide.lights[0].spotFactor(d), before);
}

// A random unit vector within `maxAngle` of `axis`.
Vec3 randomNear(std::mt19937_64& rng, const Vec3& axis, double maxAngle) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Vec3 t, b;
  orthonormalBasis(axis, t, b);
  const double theta = maxAngle * std::sqrt(u(rng)), phi = 2.0 * M_PI * u(rng);
  return normalized(axis * std::cos(theta) + (t * std::cos(phi) + b * std::sin(phi)) * std::sin(theta));
}

constexpr uint64_t kSeedBase = 0x5a17'2026;

// The power a spot sends into beams is I times the integral of its falloff over the light
// image (issue 28, item 1: beam power by integration, not by the mean of the corners' falloff).
// A spot above a mirror that catches its whole cone, a ceiling that catches the whole
// reflection: the ceiling lightmap's power (exact for the beams, bake/lightmap.h) is rho times
// the closed form above, within 0.1% (the issue's) at light_image_max_level 2, for a soft ramp
// (12-35 degrees) and a hard one (19.8-20), the axis tilted at random. Measured: +0.054% (soft)
// and +0.013% (hard) with the integration (the same at 1 to 6 splits for the soft ramp, so what
// is left there is not the quadrature), +0.051% and -0.016% with the corners' mean: at this
// level the falloff's refinement already resolves the ramp, and neither rule is what limits it.
TEST(SpotLight, BeamPowerIsTheFalloffIntegral) {
  struct Cone {
    double inner, outer;
  };
  for (const Cone cone : {Cone{12.0, 35.0}, Cone{19.8, 20.0}}) {
    SCOPED_TRACE("cone " + std::to_string(cone.inner) + "-" + std::to_string(cone.outer));
    std::mt19937_64 rng(kSeedBase + 300 + uint64_t(cone.inner));
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const double hs = 0.8 + 0.4 * u(rng), rho = 0.7 + 0.25 * u(rng), I = 2.0 + 8.0 * u(rng);
    const Vec3 axis = randomNear(rng, Vec3(0, 0, -1), 10.0 * M_PI / 180.0);
    const Json j = {
        {"version", 1},
        {"lights", Json::array({{{"type", "spot"}, {"position", {0, 0, hs}}, {"direction", spotVec(axis)}, {"intensity", I},
                                 {"inner_cone_angle", cone.inner}, {"outer_cone_angle", cone.outer}}})},
        {"materials", Json::array({{{"name", "ceiling"}, {"type", "diffuse"}},
                                   {{"name", "mirror"}, {"type", "mirror"}, {"reflectance", {rho, rho, rho}}}})},
        {"shapes", Json::array({{{"name", "mirror"}, {"type", "quad"}, {"material", "mirror"}, {"corner", {-4, -4, 0}}, {"edge1", {8, 0, 0}}, {"edge2", {0, 8, 0}}},
                                {{"name", "ceiling"}, {"type", "quad"}, {"material", "ceiling"}, {"corner", {-4, -4, 2.0}}, {"edge1", {0, 8, 0}}, {"edge2", {8, 0, 0}}}})},
        {"camera", {{"eye", {0, -5, 2}}, {"look_at", {0, 0, 0}}, {"fov_y_degrees", 40}, {"width", 64}, {"height", 48}}},
        {"bake", {{"voxel_size", 0.04}, {"light_image_resolution", 32}, {"light_image_max_level", 2}, {"max_specular_events", 2}}}};
    const Scene s = parseScene(j.dump(), "spot.json");
    const double ci = std::cos(cone.inner * M_PI / 180.0), co = std::cos(cone.outer * M_PI / 180.0);
    const double expected = rho * 2.0 * M_PI * I * ((1.0 - ci) + (ci - co) / 3.0);
    const double integrated = meanComponent(test::lightmapPower(s, "ceiling", 64));
    EXPECT_NEAR(integrated, expected, 1e-3 * expected);
  }
}


TEST(SunLight, FlatMirrorPatchIsRhoTimesE) {
  for (int seed = 0; seed < 3; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    std::mt19937_64 rng(kSeedBase + seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    // Mirror facing sideways and down (n.z in [-0.5, -0.05]), the sun from above onto its front,
    // the reflection down to the floor no more grazing than 65 degrees from its normal.
    Vec3 n, d, r;
    for (;;) {
      const double phi = 2.0 * M_PI * u(rng), nz = -0.05 - 0.45 * u(rng);
      n = Vec3(std::cos(phi) * std::sqrt(1 - nz * nz), std::sin(phi) * std::sqrt(1 - nz * nz), nz);
      d = randomNear(rng, normalized(Vec3(-n.x(), -n.y(), -1.0)), 0.6);
      r = d - n * (2.0 * d.dot(n));
      if (d.dot(n) < -0.3 && d.z() < -0.3 && r.z() < -std::cos(65.0 * M_PI / 180.0)) break;
    }
    Vec3 e1, e2;
    orthonormalBasis(n, e1, e2);
    const double side = 0.3 + 0.2 * u(rng), rho = 0.6 + 0.35 * u(rng), E = 50.0 + 950.0 * u(rng), h = 0.02;
    const Vec3 centre(0.0, 0.0, 0.75);
    const Vec3 corner = centre - (e1 + e2) * (0.5 * side);
    // quad's normal edge1 x edge2 = e1 x e2 = n.
    const Json scene = {
        {"version", 1},
        {"lights", Json::array({{{"type", "directional"}, {"direction", spotVec(d)}, {"irradiance", E}}})},
        {"materials", Json::array({{{"name", "floor"}, {"type", "diffuse"}},
                                   {{"name", "mirror"}, {"type", "mirror"}, {"reflectance", {rho, rho, rho}}}})},
        {"shapes", Json::array({{{"type", "quad"}, {"material", "floor"}, {"corner", {-4, -4, 0}}, {"edge1", {8, 0, 0}}, {"edge2", {0, 8, 0}}},
                                {{"type", "quad"}, {"material", "mirror"}, {"corner", spotVec(corner)}, {"edge1", spotVec(e1 * side)}, {"edge2", spotVec(e2 * side)}}})},
        {"camera", {{"eye", {0, -5, 2}}, {"look_at", {0, 0, 0}}, {"fov_y_degrees", 40}, {"width", 64}, {"height", 48}}},
        {"bake", {{"voxel_size", h}, {"light_image_resolution", 16}, {"light_image_max_level", 4}, {"max_specular_events", 4}}}};
    const Scene s = parseScene(scene.dump(), "sun.json");
    const bake::BakeResult result = test::bakeQuietly(s);
    ASSERT_TRUE(result.fluence && result.flux);
    // The beam: points X with X - t r on the mirror for some t >= 0, at mirror coordinates (a, b).
    auto inBeam = [&](const Vec3& x) {
      const double t = (x - corner).dot(n) / r.dot(n);  // back along r to the mirror plane
      if (t < 0.0) return false;  // behind the mirror plane: upstream of the reflection
      const Vec3 m = x - r * t - corner;
      const double a = m.dot(e1) / side, b = m.dot(e2) / side;
      return a > 1e-9 && a < 1 - 1e-9 && b > 1e-9 && b < 1 - 1e-9;
    };
    const auto flux = result.flux->getConstAccessor();
    int inside = 0;
    double worst = 0.0, worstIrradiance = 0.0, layerPower = 0.0;
    for (auto it = result.fluence->cbeginValueOn(); it; ++it) {
      const openvdb::Coord c = it.getCoord();
      const double value = *it;
      ASSERT_TRUE(std::isfinite(value));
      EXPECT_LE(value, rho * E * (1.0 + 1e-3)) << c;
      const openvdb::Vec3f f = flux.getValue(c);
      if (c.z() == -1) layerPower += -double(f.z()) * h * h;
      bool whole = c.z() >= -2;  // the extension reaches 2.5 h below the floor: layer -2 ends at -2.5 h
      for (int k = 0; k < 8 && whole; ++k)
        whole = inBeam(Vec3((c.x() + ((k & 1) ? 0.5 : -0.5)) * h, (c.y() + ((k & 2) ? 0.5 : -0.5)) * h,
                            (c.z() + ((k & 4) ? 0.5 : -0.5)) * h));
      if (!whole) continue;
      ++inside;
      worst = std::max(worst, std::abs(value / (rho * E) - 1.0));
      worstIrradiance = std::max(worstIrradiance, std::abs(-double(f.z()) / (rho * E * std::abs(r.z())) - 1.0));
    }
    EXPECT_GT(inside, 100);
    EXPECT_LT(worst, 1e-3) << "fluence off rho E";
    EXPECT_LT(worstIrradiance, 1e-3) << "floor irradiance off rho E |cos|";
    const double power = rho * E * side * side * std::abs(d.dot(n));
    EXPECT_NEAR(layerPower, power, 1e-3 * power);
  }
}

TEST(SpotLight, ConeEdgeLandsWhereItsAngleSays) {
  struct Cone {
    double inner, outer;
  };
  const Cone cones[] = {{15.0, 20.0}, {19.8, 20.0}};
  for (int seed = 0; seed < 2; ++seed) {
    for (const Cone& cone : cones) {
      SCOPED_TRACE("seed " + std::to_string(seed) + ", cone " + std::to_string(cone.inner) + "-" + std::to_string(cone.outer));
      std::mt19937_64 rng(kSeedBase + 100 + seed);
      std::uniform_real_distribution<double> u(0.0, 1.0);
      const double hs = 0.8 + 0.4 * u(rng), ceiling = 1.6 + 0.4 * u(rng), rho = 0.7 + 0.25 * u(rng), I = 2.0 + 8.0 * u(rng);
      const Vec3 axis = randomNear(rng, Vec3(0, 0, -1), 15.0 * M_PI / 180.0);
      const double h = 0.02;
      const Json scene = {
          {"version", 1},
          {"lights", Json::array({{{"type", "spot"}, {"position", {0, 0, hs}}, {"direction", spotVec(axis)}, {"intensity", I},
                                   {"inner_cone_angle", cone.inner}, {"outer_cone_angle", cone.outer}}})},
          {"materials", Json::array({{{"name", "ceiling"}, {"type", "diffuse"}},
                                     {{"name", "mirror"}, {"type", "mirror"}, {"reflectance", {rho, rho, rho}}}})},
          {"shapes", Json::array({{{"type", "quad"}, {"material", "mirror"}, {"corner", {-3, -3, 0}}, {"edge1", {6, 0, 0}}, {"edge2", {0, 6, 0}}},
                                  {{"type", "quad"}, {"material", "ceiling"}, {"corner", {-3, -3, ceiling}}, {"edge1", {0, 6, 0}}, {"edge2", {6, 0, 0}}}})},
          {"camera", {{"eye", {0, -5, 2}}, {"look_at", {0, 0, 0}}, {"fov_y_degrees", 40}, {"width", 64}, {"height", 48}}},
          {"bake", {{"voxel_size", h}, {"light_image_resolution", 32}, {"light_image_max_level", 4}, {"max_specular_events", 2}}}};
      const Scene s = parseScene(scene.dump(), "spot.json");
      const bake::BakeResult result = test::bakeQuietly(s);
      ASSERT_TRUE(result.fluence);
      const Vec3 source(0, 0, -hs), axisAfter(axis.x(), axis.y(), -axis.z());
      const Light& light = s.lights[0];
      // f is evaluated with the light's own axis: mirror the direction back (z -> -z).
      auto falloff = [&](const Vec3& p) {
        const Vec3 w = normalized(p - source);
        return light.spotFactor(Vec3(w.x(), w.y(), -w.z()));
      };
      const auto acc = result.fluence->getConstAccessor();
      // (a) Interior voxels of the layer behind the ceiling (its cube wholly above z = ceiling).
      const int layer = int(std::floor(ceiling / h + 0.5)) + 1;  // centre (layer) h >= ceiling + h/2
      ASSERT_GE((layer - 0.5) * h, ceiling);
      int interior = 0;
      double worst = 0.0;
      for (auto it = result.fluence->cbeginValueOn(); it; ++it) {
        const openvdb::Coord c = it.getCoord();
        if (c.z() != layer) continue;
        bool allInside = true;
        for (int k = 0; k < 8 && allInside; ++k) {
          const Vec3 q((c.x() + ((k & 1) ? 1.5 : -1.5)) * h, (c.y() + ((k & 2) ? 1.5 : -1.5)) * h, (c.z() + ((k & 4) ? 0.5 : -0.5)) * h);
          const Vec3 w = normalized(q - source);
          allInside = std::acos(std::clamp(w.dot(axisAfter), -1.0, 1.0)) < cone.inner * M_PI / 180.0;
        }
        if (!allInside) continue;
        // Box average of rho I / d^2 by a 4^3 midpoint rule (f = 1 on the whole cube).
        double ref = 0.0;
        for (int q = 0; q < 64; ++q) {
          const Vec3 p((c.x() - 0.375 + 0.25 * (q & 3)) * h, (c.y() - 0.375 + 0.25 * ((q >> 2) & 3)) * h,
                       (c.z() - 0.375 + 0.25 * (q >> 4)) * h);
          ref += rho * I / (p - source).lengthSqr() / 64.0;
        }
        ++interior;
        worst = std::max(worst, std::abs(double(*it) / ref - 1.0));
      }
      EXPECT_GT(interior, 200);
      EXPECT_LT(worst, 5e-3) << "inner cone";
      // (b) The half-power crossing along 12 directions from the axis' hit point on the ceiling
      // plane through the layer's centres.
      const double z = layer * h;
      const Vec3 hit = source + axisAfter * ((z - source.z()) / axisAfter.z());
      openvdb::tools::GridSampler<openvdb::FloatGrid::ConstAccessor, openvdb::tools::BoxSampler> sampler(acc, result.fluence->transform());
      for (int k = 0; k < 12; ++k) {
        const Vec3 dir(std::cos(k * M_PI / 6.0), std::sin(k * M_PI / 6.0), 0.0);
        auto profile = [&](double s) {
          const Vec3 p = hit + dir * s;
          return double(sampler.wsSample(openvdb::Vec3d(p.x(), p.y(), p.z()))) * (p - source).lengthSqr() / (rho * I);
        };
        auto crossing = [&](auto&& g) {  // first s where g falls through 1/2, stepping h/8
          double s = 0.0;
          while (g(s + h / 8) >= 0.5 && s < 5.0) s += h / 8;
          double lo = s, hi = s + h / 8;
          for (int it = 0; it < 40; ++it) (g(0.5 * (lo + hi)) >= 0.5 ? lo : hi) = 0.5 * (lo + hi);
          return 0.5 * (lo + hi);
        };
        const double sTrue = crossing([&](double s) { return falloff(hit + dir * s); });
        const double sBaked = crossing(profile);
        EXPECT_NEAR(sBaked, sTrue, 0.2 * h) << "direction " << k;
      }
    }
  }
}

}  // namespace
}  // namespace caustic
