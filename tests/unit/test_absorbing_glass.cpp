// Absorbing glass (issue 13, "absorbing glass": a dielectric with an attenuation colour and
// distance, Beer-Lambert inside, glTF KHR_materials_volume's parametrisation).
//
// AbsorbingGlass.FloorPowerIsTheQuadratureOfFresnelAndBeerLambert: a point light of intensity I
// above an absorbing glass sphere (radius R, index n, attenuation colour c over distance d, so
// sigma = -ln(c) / d per band; here c = (0.9, 0.7, 0.5) over d = 0.5 m) over a diffuse disk floor, max_specular_events 2, so that the floor
// receives exactly two kinds of paths: refracted in and out (T_in T_out exp(-sigma chord), chord
// = 2 R cos(theta_t)) and reflected off the outside (R_F), each where its ray meets the disk. Its
// power, per band, is the 1D quadrature over the angle alpha from the light's axis (the scene is
// axisymmetric): integral of I [T_in T_out exp(-sigma chord) 1(exit ray meets the disk) +
// R_F 1(reflected ray meets the disk)] 2 pi sin(alpha) d alpha, by the midpoint rule on 20,000
// intervals (its error ~1e-8; the indicators' edges move it by at most one interval, ~1e-4 of
// the power, there is none here: every ray meets the 6 m disk). The rays are followed in closed
// form (sphere intersections) with the project's splitAtDielectric for directions and Fresnel (R
// + T = 1 is tested on its own in test_optics.cpp); neither the tracer, the light image nor the
// beams are used. Against the baked floor lightmap's power per band (bake/lightmap.h, exact for
// the beams): within 0.5% (the issue's). A clear-glass twin must differ by the absorption (the
// blue band loses most), so a baker that ignored it fails.
//
// What limited it was not the absorption but the outer reflection near the sphere's silhouette,
// where the Fresnel reflectance climbs to 1 within a sliver of the light image: a beam that
// carried the mean of its corners' throughputs was above the average of that convex rise.
// AbsorbingGlass.BlackGlassReflectionIsTheQuadratureOfFresnel holds the reflection alone (the
// glass black: colour 1e-6 over 0.5 m, sigma 27.6 per metre, so what enters is gone within 0.2 m):
// 0.089787 W by quadrature; with the corners' mean the bake was 5.7%, 2.2% and 0.9% high at
// 32 + 4, 5 and 6 levels (first order in the cell size); with beam power by integration
// (bake/throughput_quadrature.h, issue 28) 0.17%, 0.10% and 0.07%. The issue's bound is 0.5%
// at 32 + 4; the test also holds that the corners' mean is more than 3% high there, so it sees
// what the integration fixes. The absorbing and clear bakes run at 32 + 4 too (they needed 32 + 6
// with the corners' mean): measured +0.05%, +0.08%, +0.14% per band (absorbing).
//
// AbsorbingGlass.BlackGlassReflectionLandsWhereFresnelPutsIt: where that reflection lands, ring
// by ring on the floor, against the same quadrature binned by each reflected ray's landing
// radius; the power integration alone gets the total right and the place wrong, the quadrature's
// sub-beams (throughput_quadrature.h) put it where the rays carrying it go.
#include "bake/baker.h"
#include "scene/optics.h"
#include "scene/ray_tracer.h"
#include "scene/scene_gltf.h"
#include "scene/scene_json.h"

#include "bake_quietly.h"
#include "gltf_test_scene.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <vector>

namespace caustic {
namespace {

using Json = nlohmann::json;

constexpr double kR = 0.5, kCentreZ = 0.9, kLightZ = 3.0, kIor = 1.5, kDistance = 0.5, kFloorRadius = 3.0, kI = 10.0;
const Rgb kColour(0.9, 0.7, 0.5);

Scene scene(bool absorbing, const Rgb& colour = kColour, int maxLevel = 4) {
  Json glass = {{"name", "glass"}, {"type", "dielectric"}, {"ior", kIor}};
  if (absorbing) glass["attenuation_colour"] = {colour.r(), colour.g(), colour.b()}, glass["attenuation_distance"] = kDistance;
  const Json j = {
      {"version", 1},
      {"lights", Json::array({{{"position", {0, 0, kLightZ}}, {"intensity", kI}}})},
      {"materials", Json::array({{{"name", "floor"}, {"type", "diffuse"}}, glass})},
      {"shapes", Json::array({{{"name", "floor"}, {"type", "disk"}, {"center", {0, 0, 0}}, {"normal", {0, 0, 1}}, {"radius", kFloorRadius}, {"material", "floor"}},
                              {{"name", "sphere"}, {"type", "sphere"}, {"center", {0, 0, kCentreZ}}, {"radius", kR}, {"material", "glass"}}})},
      {"camera", {{"eye", {0, -5, 2}}, {"look_at", {0, 0, 0}}, {"fov_y_degrees", 40}, {"width", 64}, {"height", 48}}},
      {"bake", {{"voxel_size", 0.02}, {"light_image_resolution", 32}, {"light_image_max_level", maxLevel}, {"max_specular_events", 2}}}};
  return parseScene(j.dump(), absorbing ? "absorbing.json" : "clear.json");
}

// Where the ray o + t d (t > 0) leaves the floor plane z = 0 inside the disk.
bool meetsFloor(const Vec3& o, const Vec3& d) {
  if (!(d.z() < 0.0)) return false;
  const Vec3 p = o + d * (-o.z() / d.z());
  return std::hypot(p.x(), p.y()) <= kFloorRadius;
}

// Far intersection (t > 0) of o + t d with the sphere, from inside.
double exitDistance(const Vec3& o, const Vec3& d) {
  const Vec3 oc = o - Vec3(0, 0, kCentreZ);
  const double b = oc.dot(d), c = oc.lengthSqr() - kR * kR;
  return -b + std::sqrt(std::max(0.0, b * b - c));
}

// The midpoint rule over the angle alpha from the light's axis on n intervals: for each ray that
// meets the sphere, f(entry point, the split there, I 2 pi sin(alpha) d alpha).
template <class F>
void forEachSphereEntry(int n, F&& f) {
  const double distance = kLightZ - kCentreZ, alphaMax = std::asin(kR / distance);
  const Vec3 light(0, 0, kLightZ), centre(0, 0, kCentreZ);
  for (int k = 0; k < n; ++k) {
    const double alpha = alphaMax * (k + 0.5) / n;
    const Vec3 d(std::sin(alpha), 0.0, -std::cos(alpha));
    // Entry point: the near intersection with the sphere.
    const Vec3 oc = light - centre;
    const double b = oc.dot(d), c = oc.lengthSqr() - kR * kR, disc = b * b - c;
    if (disc <= 0.0) continue;
    const Vec3 p = light + d * (-b - std::sqrt(disc));
    f(p, splitAtDielectric(d, normalized(p - centre), kIor), kI * 2.0 * M_PI * std::sin(alpha) * alphaMax / n);
  }
}

Rgb quadratureFloorPower(bool absorbing, const Rgb& colour = kColour) {
  const Rgb sigma = absorbing ? Rgb(-std::log(colour.r()), -std::log(colour.g()), -std::log(colour.b())) / kDistance : Rgb(0.0);
  const Vec3 centre(0, 0, kCentreZ);
  Rgb power(0.0);
  forEachSphereEntry(20000, [&](const Vec3& p, const DielectricSplit& in, double weight) {
    Rgb reaching(0.0);
    if (meetsFloor(p, in.reflected)) reaching += Rgb(in.reflectance);
    if (in.refracted) {
      const Vec3 t = *in.refracted;
      const double chord = exitDistance(p, t);
      const Vec3 q = p + t * chord;
      const DielectricSplit out = splitAtDielectric(t, normalized(q - centre), kIor);
      if (out.refracted && meetsFloor(q, *out.refracted)) {
        const double tt = (1.0 - in.reflectance) * (1.0 - out.reflectance);
        reaching += Rgb(tt * std::exp(-sigma.r() * chord), tt * std::exp(-sigma.g() * chord), tt * std::exp(-sigma.b() * chord));
      }
    }
    power += reaching * weight;
  });
  return power;
}

Rgb bakedFloorPower(const Scene& s, int quadratureDepth = bake::ThroughputQuadratureSettings{}.maxDepth) {
  return test::lightmapPower(s, "floor", 128, quadratureDepth);
}

TEST(AbsorbingGlass, FloorPowerIsTheQuadratureOfFresnelAndBeerLambert) {
  const Scene absorbing = scene(true);
  EXPECT_TRUE(absorbing.materials[1].absorbs());
  EXPECT_NEAR(absorbing.materials[1].transmittance(kDistance).b(), 0.5, 1e-15);
  const Rgb baked = bakedFloorPower(absorbing), expected = quadratureFloorPower(true);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(baked[c], expected[c], 5e-3 * expected[c]) << "band " << c;
  // Clear glass: the same quadrature without absorption, and the baker with it.
  const Rgb clear = bakedFloorPower(scene(false)), clearExpected = quadratureFloorPower(false);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(clear[c], clearExpected[c], 5e-3 * clearExpected[c]) << "clear, band " << c;
  EXPECT_LT(expected.b(), 0.5 * clearExpected.b());  // the blue band loses most of its power
}

TEST(AbsorbingGlass, BlackGlassReflectionIsTheQuadratureOfFresnel) {
  const Rgb black(1e-6, 1e-6, 1e-6);
  const Scene s = scene(true, black, 4);
  const double expected = meanComponent(quadratureFloorPower(true, black));
  EXPECT_NEAR(expected, 0.089787, 1e-5);  // the reflection alone (the transmitted part is < 1e-9 W)
  const double integrated = meanComponent(bakedFloorPower(s));
  EXPECT_NEAR(integrated, expected, 5e-3 * expected);
  const double cornerMean = meanComponent(bakedFloorPower(s, 0));
  EXPECT_GT(cornerMean, 1.03 * expected);
}

TEST(AbsorbingGlass, SceneKeysAreChecked) {
  auto errorOf = [](const Json& material) {
    const Json j = {{"version", 1},
                    {"lights", Json::array({{{"position", {0, 0, 3}}, {"intensity", 1}}})},
                    {"materials", Json::array({material})},
                    {"shapes", Json::array()},
                    {"camera", {{"eye", {0, -5, 2}}, {"look_at", {0, 0, 0}}, {"fov_y_degrees", 40}, {"width", 8}, {"height", 8}}},
                    {"bake", {{"voxel_size", 0.1}, {"light_image_resolution", 8}, {"max_specular_events", 2}}}};
    try {
      parseScene(j.dump(), "t.json");
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const Json glass = {{"name", "g"}, {"type", "dielectric"}};
  Json m = glass;
  m["attenuation_colour"] = {0.5, 0.5, 0.5};
  EXPECT_NE(errorOf(m).find("t.json: /materials/0/attenuation_distance: absorbing glass needs both"), std::string::npos) << errorOf(m);
  m["attenuation_distance"] = 0.0;
  EXPECT_NE(errorOf(m).find("t.json: /materials/0/attenuation_distance: expected a distance > 0"), std::string::npos) << errorOf(m);
  m["attenuation_distance"] = 1.0;
  m["attenuation_colour"] = {0.5, 0.0, 0.5};
  EXPECT_NE(errorOf(m).find("t.json: /materials/0/attenuation_colour/1: expected a number in (0, 1]"), std::string::npos) << errorOf(m);
  m = {{"name", "d"}, {"type", "diffuse"}, {"attenuation_distance", 1.0}};
  EXPECT_NE(errorOf(m).find("unknown key \"attenuation_distance\" in a diffuse material"), std::string::npos) << errorOf(m);
}

// glTF: KHR_materials_volume's attenuationColor and attenuationDistance map one to one.
TEST(AbsorbingGlass, GltfVolumeExtensionMapsOneToOne) {
  const std::vector<test::GltfQuad> quads = {{{-2.0f, 0.0f, 2.0f}, {4.0f, 0.0f, 0.0f}, {0.0f, 0.0f, -4.0f}}};
  auto gltfWith = [&](const std::string& volume) {
    const std::string material = R"({"name": "glass", "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0},
        "KHR_materials_volume": )" + volume + "}}";
    return test::quadGltfJson(quads, material, R"({"translation": [0, 2, 0], "extensions": {"KHR_lights_punctual": {"light": 0}}})",
                              R"({"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 683.0}]}})",
                              test::dataUri(test::quadBuffer(quads)),
                              R"(, "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_transmission", "KHR_materials_volume"])");
  };
  const Scene s = parseGltfScene(gltfWith(R"({"attenuationColor": [0.9, 0.5, 0.25], "attenuationDistance": 0.2, "thicknessFactor": 1})"), "v.gltf");
  ASSERT_EQ(s.materials.size(), 1u);
  EXPECT_EQ(s.materials[0].kind, MaterialKind::Dielectric);
  EXPECT_EQ(s.materials[0].attenuationColour, Rgb(0.9, 0.5, 0.25));
  EXPECT_EQ(s.materials[0].attenuationDistance, 0.2);
  EXPECT_NEAR(s.materials[0].absorption().b(), std::log(4.0) / 0.2, 1e-12);
  try {
    parseGltfScene(gltfWith(R"({"attenuationColor": [0.9, 0.5, 0.25], "attenuationDistance": -1})"), "v.gltf");
    ADD_FAILURE() << "a negative distance must be refused";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("v.gltf: /materials/0/extensions/KHR_materials_volume/attenuationDistance: expected a number > 0"),
              std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace caustic

// The floor reflection's power in rings about the axis, against the quadrature above binned by
// where each reflected ray meets the floor (the reflection lands in the annulus
// r in [0.5, 3] m from rays within a few degrees of the silhouette, where the Fresnel
// reflectance climbs from 0.04 to 1). The total power is right with the power integration alone;
// where it lands is what the quadrature's sub-beams change (bake/throughput_quadrature.h): a
// beam across that climb spreads its power over its footprint, the sub-beams put it near the
// silhouette's rays that carry it.
std::vector<double> quadratureReflectionRings(const std::vector<double>& edges) {
  std::vector<double> rings(edges.size() - 1, 0.0);
  forEachSphereEntry(200000, [&](const Vec3& p, const DielectricSplit& in, double weight) {
    if (!meetsFloor(p, in.reflected)) return;
    const Vec3 f = p + in.reflected * (-p.z() / in.reflected.z());
    const double r = std::hypot(f.x(), f.y());
    for (size_t i = 0; i + 1 < edges.size(); ++i)
      if (r >= edges[i] && r < edges[i + 1]) rings[i] += in.reflectance * weight;
  });
  return rings;
}

// The baked lightmap's power per ring (each texel by its centre's radius: u = 0.5 + 0.5 x / r,
// v = 0.5 - 0.5 y / r on a disk, scene/surface_uv.h).
std::vector<double> bakedReflectionRings(const Scene& s, bool subBeams, const std::vector<double>& edges) {
  const RayTracer tracer(s);
  bake::BakeOptions options;
  options.quiet = true;
  options.powerQuadrature.subBeams = subBeams;
  const int w = 512;
  options.lightmaps.push_back({"floor", "unused.exr", w, w});
  const bake::BakeResult result = bake::bakeCaustics(s, tracer, options);
  const std::vector<Rgb>& power = result.lightmaps.at(0).power;
  std::vector<double> rings(edges.size() - 1, 0.0);
  for (int j = 0; j < w; ++j)
    for (int i = 0; i < w; ++i) {
      const double x = (2.0 * (i + 0.5) / w - 1.0) * kFloorRadius, y = (2.0 * (j + 0.5) / w - 1.0) * kFloorRadius;
      const double r = std::hypot(x, y);
      for (size_t e = 0; e + 1 < edges.size(); ++e)
        if (r >= edges[e] && r < edges[e + 1]) rings[e] += meanComponent(power[size_t(j) * w + i]);
    }
  return rings;
}

TEST(AbsorbingGlass, BlackGlassReflectionLandsWhereFresnelPutsIt) {
  const Scene s = scene(true, Rgb(1e-6, 1e-6, 1e-6), 2);
  const std::vector<double> edges = {0.0, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.9, 1.0, 1.5, 3.0};
  const std::vector<double> expected = quadratureReflectionRings(edges);
  const std::vector<double> withSubBeams = bakedReflectionRings(s, true, edges);
  const std::vector<double> without = bakedReflectionRings(s, false, edges);
  double total = 0.0, errorSub = 0.0, errorWithout = 0.0;
  for (size_t i = 0; i < expected.size(); ++i) {
    total += expected[i];
    errorSub += std::abs(withSubBeams[i] - expected[i]);
    errorWithout += std::abs(without[i] - expected[i]);
  }
  // Misplaced power (sum over rings of |baked - quadrature|, over the whole), measured at 32 + 2,
  // 3, 4 levels: 2.7%, 2.1%, 1.9% with the sub-beams; 13.8%, 10.2%, 6.8% without. What stays
  // with them is mostly the texel binning (0.012 m texels by their centres against 0.05 m rings
  // where the density climbs steeply). Bounds: 4% with them, and more than 8% without (so the
  // test sees what they change).
  EXPECT_NEAR(total, 0.089787, 1e-5);
  EXPECT_LT(errorSub / total, 0.04) << "misplaced with sub-beams";
  EXPECT_GT(errorWithout / total, 0.08) << "misplaced without sub-beams";
}
