// Dispersion (issue 14): index models against published values, the spectral colour pipeline's
// exactness, a prism's per-wavelength deviation against Snell's law, each wavelength's stripe on a
// wall against geometry, energy per wavelength, and the absence of bands.
//
// The prism scenes are built in a local frame (prism axis along y, apex up, the light below-left
// aiming at the entry face near minimum deviation, a wall to the right) and then turned by a
// random rotation of the whole scene, so lights and faces are off every axis.
#include "bake/baker.h"
#include "bake/light_paths.h"
#include "bake/spectral_response.h"
#include "bench/photon_tracer.h"
#include "scene/caustic_grids.h"
#include "scene/ray_tracer.h"
#include "scene/scene_json.h"
#include "scene/spectrum.h"

#include "bake_quietly.h"
#include "media_test_scenes.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <openvdb/openvdb.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <tuple>
#include <random>

namespace caustic {
namespace {

using Json = nlohmann::json;
using test::vec;

constexpr double kDeg = M_PI / 180.0;

// Schott's N-BK7 Sellmeier coefficients (its data sheet).
Dispersion bk7() {
  Dispersion d;
  d.model = Dispersion::Model::Sellmeier;
  d.sellmeierB = {1.03961212, 0.231792344, 1.01046945};
  d.sellmeierC = {0.00600069867, 0.0200179144, 103.560653};
  return d;
}

TEST(Dispersion, IndexModelsMatchPublishedValues) {
  // N-BK7 (Schott data sheet): n_d = 1.51680, n_F = 1.52238, n_C = 1.51432, V_d = 64.17; the
  // data sheet rounds to 5 decimals, so 1e-5.
  const Dispersion s = bk7();
  EXPECT_NEAR(s.ior(kFraunhoferD), 1.51680, 1e-5);
  EXPECT_NEAR(s.ior(kFraunhoferF), 1.52238, 1e-5);
  EXPECT_NEAR(s.ior(kFraunhoferC), 1.51432, 1e-5);
  EXPECT_NEAR((s.ior(kFraunhoferD) - 1.0) / (s.ior(kFraunhoferF) - s.ior(kFraunhoferC)), 64.17, 0.02);

  // The glTF (KHR_materials_dispersion) model: n_d and V_d exactly, and its README's rounded form
  // n_d + (n_d - 1) / V_d (523655 / l^2 - 1.5168) to the rounding of its constants (2e-5).
  Dispersion a;
  a.model = Dispersion::Model::Abbe;
  a.nd = 1.5168;
  a.abbe = 64.17;
  EXPECT_NEAR(a.ior(kFraunhoferD), 1.5168, 1e-12);
  EXPECT_NEAR((a.ior(kFraunhoferD) - 1.0) / (a.ior(kFraunhoferF) - a.ior(kFraunhoferC)), 64.17, 1e-9);
  for (double nm = 380.0; nm <= 780.0; nm += 10.0)
    EXPECT_NEAR(a.ior(nm), a.nd + (a.nd - 1.0) / a.abbe * (523655.0 / (nm * nm) - 1.5168), 2e-5) << nm;
  a.nd = 1.0001;  // the README's max(..., 1)
  a.abbe = 1.0;
  EXPECT_GE(a.ior(780.0), 1.0);

  // Cauchy with BK7's usual two-term fit (A = 1.5046, B = 0.00420 um^2): n_d within the fit's
  // 3e-4 of the data sheet.
  Dispersion c;
  c.model = Dispersion::Model::Cauchy;
  c.cauchy = {1.5046, 0.00420, 0.0};
  EXPECT_NEAR(c.ior(kFraunhoferD), 1.5168, 3e-4);
  EXPECT_NEAR(c.ior(500.0), 1.5046 + 0.0042 / 0.25, 1e-12);
}

TEST(Dispersion, SpectraAndColourMapsAreExact) {
  // The basis: bounded, a partition of unity (white is flat).
  for (double nm = 370.0; nm <= 790.0; nm += 0.7) {
    const Rgb b = spectralBasis(nm);
    for (int c = 0; c < 3; ++c) EXPECT_TRUE(b[c] >= 0.0 && b[c] <= 1.0) << nm;
    EXPECT_NEAR(b.r() + b.g() + b.b(), 1.0, 1e-9) << nm;
  }
  // A flat table is white; blackbodies go from red to blue.
  LightSpectrum flat;
  flat.kind = LightSpectrum::Kind::Table;
  flat.table = {{300.0, 2.0}, {1000.0, 2.0}};
  const Rgb white = spectrumColour(flat);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(white[c], 1.0, 1e-9);
  LightSpectrum warm;
  warm.kind = LightSpectrum::Kind::Blackbody;
  warm.kelvin = 2700.0;
  const Rgb w = spectrumColour(warm);
  EXPECT_GT(w.r(), w.g());
  EXPECT_GT(w.g(), w.b());
  warm.kelvin = 20000.0;
  const Rgb b = spectrumColour(warm);
  EXPECT_GT(b.b(), b.r());

  // Deposit maps: over the whole range, grey throughput gives exactly the light's colour, for
  // RGB and spectral lights; any partition adds up to the whole (cumulative table).
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 6; ++trial) {
    Light light;
    light.colour = Rgb(u(rng), u(rng), u(rng));
    if (trial >= 4) {
      light.spectrum.kind = LightSpectrum::Kind::Blackbody;
      light.spectrum.kelvin = 2000.0 + 8000.0 * u(rng);
      light.colour = spectrumColour(light.spectrum);
    }
    const double lo = 380.0 + 40.0 * u(rng), hi = 700.0 + 80.0 * u(rng);
    const bake::SpectralResponse r(light, lo, hi);
    const double tau = 0.3 + u(rng);
    const Rgb whole = r.between(lo, hi).apply(Rgb(tau));
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(whole[c], light.colour[c] * tau, 1e-9 * tau) << trial;  // rounding of 400-term sums
    Rgb sum(0.0);
    double a = lo;
    while (a < hi) {
      const double b2 = std::min(hi, a + 0.01 + 37.0 * u(rng));
      sum += r.between(a, b2).apply(Rgb(1.0));
      a = b2;
    }
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(sum[c], light.colour[c], 1e-9) << trial;
  }
  // Each sample's shares of a channel sum to 1.
  BakeSettings settings;
  settings.wavelengthSamples = 11;
  const std::vector<Rgb> shares = bake::wavelengthShares(bake::wavelengthSamples(settings));
  Rgb total(0.0);
  for (const Rgb& s : shares) total += s;
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(total[c], 1.0, 1e-9);
}

// ---- prism scenes ------------------------------------------------------------------------------

// A random rotation (uniform axis, angle) and its application.
struct Rotation {
  Vec3 axis{0, 0, 1};
  double angle = 0.0;
  Vec3 operator()(const Vec3& v) const {  // Rodrigues
    const double c = std::cos(angle), s = std::sin(angle);
    return v * c + axis.cross(v) * s + axis * (axis.dot(v) * (1.0 - c));
  }
};
Rotation randomRotation(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double z = 2.0 * u(rng) - 1.0, phi = 2.0 * M_PI * u(rng);
  return {Vec3(std::sqrt(1.0 - z * z) * std::cos(phi), std::sqrt(1.0 - z * z) * std::sin(phi), z), M_PI * u(rng)};
}

// In the local frame: an equilateral prism of side `side` in the x-z plane, centroid at the
// origin, apex up, extruded over |y| <= side; the entry face is the left one, its outward normal
// (-sin 60, 0, cos 60); the exit face's (sin 60, 0, cos 60). The light sits `lightDistance` from
// the entry face's centre, its axis making angle `incidence` with the face normal (the ray goes
// up and to the right), and a wall crosses the x axis at x = wallX, normal -x.
struct PrismSetup {
  double side = 0.4, incidence = 50.0 * kDeg, lightDistance = 1.0, wallX = 1.2;
  Rotation rotation;
  Vec3 entryNormal() const { return Vec3(-std::sin(M_PI / 3), 0, std::cos(M_PI / 3)); }
  Vec3 exitNormal() const { return Vec3(std::sin(M_PI / 3), 0, std::cos(M_PI / 3)); }
  Vec3 entryCentre() const {
    const double h = side * std::sqrt(3.0) / 2.0;
    return (Vec3(-side / 2, 0, -h / 3) + Vec3(0, 0, 2 * h / 3)) * 0.5;
  }
  // The light's axis: the entry normal's inward direction turned up by `incidence`.
  Vec3 axis() const {
    const Vec3 in = -entryNormal();  // (sin 60, 0, -cos 60): 30 degrees below horizontal
    const double a = std::atan2(in.z(), in.x()) + incidence;
    return Vec3(std::cos(a), 0, std::sin(a));
  }
  Vec3 lightPosition() const { return entryCentre() - axis() * lightDistance; }
};

// Vector Snell refraction of unit d at unit normal n (facing against d), index ratio eta = n1/n2.
Vec3 refract2(const Vec3& d, const Vec3& n, double eta) {
  const double cosI = -d.dot(n);
  const double k = 1.0 - eta * eta * (1.0 - cosI * cosI);
  return d * eta + n * (eta * cosI - std::sqrt(k));
}

// Where the light's axis ray at index n leaves the prism (local frame), and its direction then.
std::pair<Vec3, Vec3> predictedExit(const PrismSetup& p, double n) {
  const Vec3 d0 = p.axis();
  const Vec3 p1 = p.entryCentre();
  const Vec3 d1 = refract2(d0, p.entryNormal(), 1.0 / n);
  // The exit face: the plane through the apex with normal exitNormal.
  const double h = p.side * std::sqrt(3.0) / 2.0;
  const Vec3 apex(0, 0, 2 * h / 3);
  const double t = (apex - p1).dot(p.exitNormal()) / d1.dot(p.exitNormal());
  return {p1 + d1 * t, refract2(d1, -p.exitNormal(), n)};
}

// Where the light's axis ray at index n lands on the wall (local frame), and its direction there.
std::pair<Vec3, Vec3> predictedHit(const PrismSetup& p, double n) {
  const auto [p2, d2] = predictedExit(p, n);
  const double s = (p.wallX - p2.x()) / d2.x();
  return {p2 + d2 * s, d2};
}

std::string writePrismObj(const PrismSetup& p, const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / "caustic_dispersion_test";
  std::filesystem::create_directories(dir);
  const std::string path = (dir / (name + ".obj")).string();
  const double h = p.side * std::sqrt(3.0) / 2.0;
  const std::array<std::array<double, 2>, 3> tri = {{{-p.side / 2, -h / 3}, {p.side / 2, -h / 3}, {0.0, 2 * h / 3}}};
  std::ofstream f(path);
  f.precision(17);
  for (double y : {-p.side, p.side})
    for (const auto& v : tri) {
      const Vec3 w = p.rotation(Vec3(v[0], y, v[1]));
      f << "v " << w.x() << ' ' << w.y() << ' ' << w.z() << '\n';
    }
  f << "f 1 2 3\nf 4 6 5\nf 1 4 5\nf 1 5 2\nf 2 5 6\nf 2 6 3\nf 3 6 4\nf 3 4 1\n";
  return path;
}

// The prism scene: a spot of intensity `intensity` (cone 0.3 / 0.6 degrees) with `spectrum` (or
// white), the wall, grid bounds around where the stripe lands.
// `indexRange`: the glass's index at the range's ends, where the grid bounds look for the stripe.
Json prismScene(const PrismSetup& p, const std::string& obj, const Json& dispersion, const Json& lightExtra, int samples,
                double voxel, bool spread = true, double narrowBand = 2.0, std::array<double, 2> indexRange = {1.51, 1.535},
                double margin = 0.12) {
  const Rotation& R = p.rotation;
  Json light = {{"type", "spot"},        {"position", vec(R(p.lightPosition()))}, {"direction", vec(R(p.axis()))},
                {"intensity", 1.0e6},    {"inner_cone_angle", 0.3},              {"outer_cone_angle", 0.6}};
  for (auto& [k, v] : lightExtra.items()) light[k] = v;
  Json glass = {{"name", "glass"}, {"type", "dielectric"}};
  if (!dispersion.is_null()) glass["dispersion"] = dispersion;
  else glass["ior"] = 1.5168;
  // The wall: a square of side 1.6 at x = wallX, normal -x (edge1 x edge2 = -x).
  const Vec3 corner(p.wallX, -0.8, -0.8);
  // Bounds: around the hits of 380 and 780 nm, 0.12 beyond in every direction (the stripe is a
  // few centimetres long; the cone adds about 2 * 0.6 degrees * 2.5 = 5 cm).
  const Vec3 a = R(predictedHit(p, indexRange[1]).first), b = R(predictedHit(p, indexRange[0]).first);
  Vec3 lo = minComponent(a, b) - Vec3(margin), hi = maxComponent(a, b) + Vec3(margin);
  return {{"version", 3},
          {"lights", Json::array({light})},
          {"materials", Json::array({{{"name", "wall"}, {"type", "diffuse"}}, glass})},
          {"shapes", Json::array({{{"type", "quad"},
                                   {"corner", vec(R(corner))},
                                   {"edge1", vec(R(Vec3(0, 0, 1.6)))},
                                   {"edge2", vec(R(Vec3(0, 1.6, 0)))},
                                   {"material", "wall"}},
                                  {{"type", "mesh"}, {"file", obj}, {"material", "glass"}}})},
          {"camera", {{"eye", {0, -5, 2}}, {"look_at", {0, 0, 0}}, {"fov_y_degrees", 40}, {"width", 8}, {"height", 8}}},
          {"bake",
           {{"voxel_size", voxel},
            {"light_image_resolution", 512},
            {"light_image_max_level", 1},
            {"max_specular_events", 2},  // in and out: no inner reflections reach the wall
            {"narrow_band_voxels", narrowBand},
            {"wavelengths", {{"samples", samples}, {"spread", spread}}},
            {"bounds", {{"min", vec(lo)}, {"max", vec(hi)}}}}}};
}

// The fluence-weighted centroid of a grid's voxels (world), and the total.
std::pair<Vec3, double> centroid(const openvdb::FloatGrid& g) {
  Vec3 sum(0.0);
  double total = 0.0;
  for (auto it = g.cbeginValueOn(); it; ++it) {
    const openvdb::Vec3d p = g.indexToWorld(it.getCoord());
    sum += Vec3(p.x(), p.y(), p.z()) * double(*it);
    total += *it;
  }
  return {total > 0 ? sum / total : sum, total};
}

Json sellmeierJson() {
  return {{"sellmeier",
           {{"B", {1.03961212, 0.231792344, 1.01046945}}, {"C", {0.00600069867, 0.0200179144, 103.560653}}}}};
}

TEST(Dispersion, PrismDeviationPerWavelengthIsSnell) {
  // Each wavelength sample's supporting ray leaves the prism deviated by Snell's law with that
  // wavelength's index: delta = t1 + t4 - A, t2 = asin(sin t1 / n), t4 = asin(n sin(A - t2)).
  // Tolerance 0.01 degrees (the issue's); the tracer's float rounding is 1e-12 of that.
  for (uint64_t seed : {1u, 2u, 3u}) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    PrismSetup p;
    p.incidence = (40.0 + 25.0 * u(rng)) * kDeg;
    p.rotation = randomRotation(rng);
    const int samples = 3 + int(10 * u(rng));
    const Scene scene = parseScene(prismScene(p, writePrismObj(p, "snell" + std::to_string(seed)), sellmeierJson(), Json::object(),
                                              samples, 0.01)
                                       .dump(),
                                   "prism.json");
    const RayTracer tracer(scene);
    bake::PathTraceSettings settings;
    settings.maxSpecularEvents = 2;
    settings.wavelengthsNm = bake::wavelengthSamples(scene.bake);
    settings.wavelengthShares = bake::wavelengthShares(settings.wavelengthsNm);
    std::vector<bake::LightPath> paths;
    bake::traceSupportingRay(tracer, p.rotation(p.lightPosition()), p.rotation(p.axis()), settings, paths);
    int checked = 0;
    for (const bake::LightPath& path : paths) {
      if (path.nodes.size() != 3 || path.terminal() != bake::PathEvent::DiffuseReceiver) continue;
      const int w = bake::prefixWavelength(path.objectPath);
      ASSERT_GE(w, 0) << "the refracted paths carry a wavelength sample";
      const double n = bk7().ior(settings.wavelengthsNm[size_t(w)]);
      const double a = M_PI / 3, t1 = p.incidence, t2 = std::asin(std::sin(t1) / n), t4 = std::asin(n * std::sin(a - t2));
      const double expected = t1 + t4 - a;
      const double measured = std::acos(std::clamp(path.nodes[1].direction.dot(p.rotation(p.axis())), -1.0, 1.0));
      EXPECT_NEAR(measured / kDeg, expected / kDeg, 0.01) << "seed " << seed << " sample " << w;
      ++checked;
    }
    EXPECT_EQ(checked, samples) << "every sample refracts twice and reaches the wall";
  }
}

// A line spectrum of width 2 nm at `nm`.
Json lineSpectrum(double nm) {
  return {{"spectrum", {{"table", Json::array({{nm - 1.0, 0.0}, {nm, 1.0}, {nm + 1.0, 0.0}})}}}};
}

TEST(Dispersion, EachWavelengthsStripeLandsWhereGeometrySays) {
  // A light with a 2 nm line spectrum at l0 (between the wavelength samples): its stripe's
  // centroid, carried along the beam onto the wall plane, is where the light's axis ray lands
  // with n(l0), within one voxel (the tolerance): the sub-beams between two samples put
  // each wavelength where it goes, not at the nearest sample. Energy per wavelength: the beams
  // carry what the light emits (the lossless prism's Fresnel reflections leave as other paths),
  // and the grid holds what the sections carry (its integral against the track-length tally).
  const double voxel = 0.004;
  for (uint64_t seed : {4u, 5u}) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    PrismSetup p;
    p.incidence = (45.0 + 10.0 * u(rng)) * kDeg;
    p.rotation = randomRotation(rng);
    const std::string obj = writePrismObj(p, "stripe" + std::to_string(seed));
    for (double nm : {430.0 + 20.0 * u(rng), 530.0 + 20.0 * u(rng), 650.0 + 20.0 * u(rng)}) {
      // The full volume (no narrow band): the grid's integral then covers every section's length.
      const Json j = prismScene(p, obj, sellmeierJson(), lineSpectrum(nm), 8, voxel, true, 0.0);
      if (std::getenv("CAUSTIC_TEST_DUMP"))
        std::ofstream(std::string(std::getenv("CAUSTIC_TEST_DUMP")) + "/prism_line_" + std::to_string(seed) + "_" +
                      std::to_string(int(nm)) + ".json")
            << j.dump(2);
      const Scene scene = parseScene(j.dump(), "prism.json");
      const bake::BakeResult result = test::bakeQuietly(scene);
      const auto [hitLocal, dirLocal] = predictedHit(p, bk7().ior(nm));
      const Vec3 hit = p.rotation(hitLocal), dir = p.rotation(dirLocal), normal = p.rotation(Vec3(-1, 0, 0));
      const auto [c, total] = centroid(*result.fluence);
      ASSERT_GT(total, 0.0) << nm << " nm";
      const Vec3 onWall = c - dir * ((c - hit).dot(normal) / dir.dot(normal));
      EXPECT_LT((onWall - hit).length(), voxel) << "seed " << seed << ", " << nm << " nm: stripe at " << onWall << ", expected " << hit;
      // And within 0.01 degrees, seen from the prism's exit, of where the same line lands when a
      // wavelength sample sits on it (3 samples over [nm - 1, nm + 1]: the line's own section,
      // no sub-beam placement at all): each sub-beam sits at its wavelengths' flux-weighted
      // index (issue 31). Measured on these six lines: 0.00003-0.00030 degrees; with each sub-beam
      // at the middle of its index interval, as before, 0.016-0.054 degrees. (Against the axis ray itself the stripe's centroid is off by
      // up to 0.02 degrees either way: the prism maps the spot's cone asymmetrically.)
      Json onSample = j;
      onSample["bake"]["wavelengths"] = {{"samples", 3}, {"min_nm", nm - 1.0}, {"max_nm", nm + 1.0}};
      const bake::BakeResult exact = test::bakeQuietly(parseScene(onSample.dump(), "prism.json"));
      const Vec3 ce = centroid(*exact.fluence).first;
      const Vec3 exactOnWall = ce - dir * ((ce - hit).dot(normal) / dir.dot(normal));
      const double distance = (hit - p.rotation(predictedExit(p, bk7().ior(nm)).first)).length();
      const double offDegrees = std::atan((onWall - exactOnWall).length() / distance) / kDeg;
      std::printf("seed %llu, %.1f nm: stripe %.4f voxel from the axis ray, %.5f degrees from the line's own section\n",
                  (unsigned long long)seed, nm, (onWall - hit).length() / voxel, offDegrees);
      EXPECT_LT(offDegrees, 0.01) << "seed " << seed << ", " << nm << " nm";
      const auto& s = result.stats;
      EXPECT_NEAR(s.specularPowerW / s.emittedPowerW, 1.0, 2e-3) << nm << " nm";
      double integral = 0.0;
      for (auto it = result.fluence->cbeginValueOn(); it; ++it) integral += *it;
      integral *= voxel * voxel * voxel;
      EXPECT_NEAR(integral / s.trackLengthPowerWm, 1.0, 5e-3) << nm << " nm";
      // The sub-beams of wavelengths the line does not reach carry nothing and are not
      // rasterized (issue 31: 74% of such a bake's voxels held 0 when they were).
      uint64_t zero = 0;
      for (auto it = result.fluence->cbeginValueOn(); it; ++it) zero += *it == 0.0f;
      EXPECT_LE(double(zero), 0.01 * double(result.fluence->activeVoxelCount())) << nm << " nm: " << zero << " voxels at 0";
    }
  }
}

TEST(Dispersion, PhotonsAgreeWithBeamsOnThePrism) {
  // The photon baseline (a wavelength per photon, bench/photon_tracer.cpp) and the beams on the
  // same prism: the RGB power in 6 bins along the spectrum on the wall. A 3-degree spot over a
  // dense flint (V_d 20), so that the stripe is wide and coloured. Tolerance: 4 photon standard
  // deviations (each bin's estimate from 4 independent photon seeds) plus 1% for the beams' own
  // error (the bins' edges cut beams; voxels 1 cm).
  std::mt19937_64 rng(21);
  PrismSetup p;
  p.rotation = randomRotation(rng);
  p.incidence = 68.0 * kDeg;  // 8 degrees from total internal reflection at the exit for the whole cone
  p.wallX = 1.0;
  const std::string obj = writePrismObj(p, "photons");
  Json j = prismScene(p, obj, {{"abbe", 20.0}}, {{"inner_cone_angle", 2.0}, {"outer_cone_angle", 3.0}, {"intensity", 200.0}}, 8,
                      0.01, true, 2.0, {1.735, 1.80}, 0.3);
  j["materials"][1]["ior"] = 1.75;
  if (std::getenv("CAUSTIC_TEST_DUMP")) std::ofstream(std::string(std::getenv("CAUSTIC_TEST_DUMP")) + "/prism_photons.json") << j.dump(2);
  const Scene scene = parseScene(j.dump(), "p.json");
  const Vec3 a = p.rotation(predictedHit(p, 1.80).first), b = p.rotation(predictedHit(p, 1.735).first);
  const Vec3 mid = (a + b) * 0.5, along = (b - a) / (b - a).length();
  const double binWidth = (b - a).length() / 4.0;  // 6 bins over 1.5 times the axis rays' spread
  auto bins = [&](const bake::BakeResult& r) {
    std::array<Rgb, 6> out{};
    for (auto it = r.fluenceRgb->cbeginValueOn(); it; ++it) {
      const openvdb::Vec3d w = r.fluenceRgb->indexToWorld(it.getCoord());
      const int bin = int(std::floor((Vec3(w.x(), w.y(), w.z()) - mid).dot(along) / binWidth)) + 3;
      if (bin >= 0 && bin < 6) out[size_t(bin)] += Rgb((*it)[0], (*it)[1], (*it)[2]);
    }
    return out;
  };
  const auto beams = bins(test::bakeQuietly(scene));
  const RayTracer tracer(scene);
  std::array<Rgb, 6> mean{}, square{};
  const int seeds = 4;
  for (int s = 1; s <= seeds; ++s) {
    bench::PhotonOptions options;
    options.photonCount = 400000;
    options.seed = uint64_t(s);
    const auto x = bins(bench::bakePhotons(scene, tracer, options));
    for (size_t i = 0; i < 6; ++i)
      for (int c = 0; c < 3; ++c) mean[i][c] += x[i][c] / seeds, square[i][c] += x[i][c] * x[i][c] / seeds;
  }
  double total = 0.0;
  for (const Rgb& v : beams) total += v.r() + v.g() + v.b();
  for (size_t i = 0; i < 6; ++i)
    for (int c = 0; c < 3; ++c) {
      const double sigma = std::sqrt(std::max(0.0, square[i][c] - mean[i][c] * mean[i][c]) / (seeds - 1));  // of the mean
      if (beams[i][c] < 0.01 * total / 3.0) continue;  // a faint channel of an edge bin
      std::printf("bin %zu channel %d: beams %.5g, photons %.5g +- %.2g (%.2f%%)\n", i, c, beams[i][c], mean[i][c], sigma,
                  100.0 * (mean[i][c] / beams[i][c] - 1.0));
      EXPECT_NEAR(mean[i][c], beams[i][c], 4.0 * sigma + 0.01 * beams[i][c]) << "bin " << i << " channel " << c;
    }
}

TEST(Dispersion, WhiteThroughNonDispersiveGlassStaysWhite) {
  // White light through non-dispersive glass: R = G = B to 1e-6 (no spectral work at all), and
  // through glass that disperses with a zero slope (Cauchy B = 0: the rays split, every
  // wavelength takes the same path): still white, and the same fluence as the clear glass.
  std::mt19937_64 rng(9);
  PrismSetup p;
  p.rotation = randomRotation(rng);
  const std::string obj = writePrismObj(p, "white");
  const bake::BakeResult clear = test::bakeQuietly(parseScene(prismScene(p, obj, Json(), Json::object(), 8, 0.004).dump(), "p.json"));
  const bake::BakeResult flat = test::bakeQuietly(
      parseScene(prismScene(p, obj, {{"cauchy", {{"A", 1.5168}, {"B", 0.0}}}}, Json::object(), 8, 0.004).dump(), "p.json"));
  for (const bake::BakeResult* r : {&clear, &flat}) {
    double peak = 0.0;
    for (auto it = r->fluenceRgb->cbeginValueOn(); it; ++it) peak = std::max(peak, double((*it)[0]));
    ASSERT_GT(peak, 0.0);
    for (auto it = r->fluenceRgb->cbeginValueOn(); it; ++it) {
      const openvdb::Vec3f v = *it;
      const double scale = std::max(double(v[0]), 1e-3 * peak);
      EXPECT_NEAR(v[1] / scale, v[0] / scale, 1e-6);
      EXPECT_NEAR(v[2] / scale, v[0] / scale, 1e-6);
    }
  }
  auto acc = flat.fluence->getConstAccessor();
  double peak = 0.0, worst = 0.0;
  for (auto it = clear.fluence->cbeginValueOn(); it; ++it) peak = std::max(peak, double(*it));
  for (auto it = clear.fluence->cbeginValueOn(); it; ++it) worst = std::max(worst, std::abs(double(acc.getValue(it.getCoord())) - *it));
  EXPECT_LT(worst / peak, 1e-5) << "the split beams add up to the unsplit one";
}

// White stays white where many deposits meet (issue 31): at a glass sphere's focus a voxel sums
// thousands of sub-beams, each coloured by its own wavelength's map (only their sum is white).
// Summed in float, the channels drifted apart with the number of deposits (hold-out: 9e-7 at 2
// samples, 4e-6 at 8, 2e-5 at 128 + 1 levels); the accumulator sums in double
// (grid_accumulator.h), so the channels of every voxel above 1e-3 of the peak agree to 1e-6 and
// the focus voxel's to float rounding (the grids are float: 1.2e-7 relative per channel).
TEST(Dispersion, WhiteStaysWhiteAtAFocus) {
  const Json j = {
      {"version", 3},
      {"lights", Json::array({{{"position", {0, 0, 3.0}}, {"intensity", 10.0}}})},
      {"materials", Json::array({{{"name", "floor"}, {"type", "diffuse"}},
                                 {{"name", "glass"}, {"type", "dielectric"}, {"dispersion", {{"cauchy", {{"A", 1.5}, {"B", 0.0}}}}}}})},
      {"shapes", Json::array({{{"type", "quad"}, {"corner", {-1, -1, 0}}, {"edge1", {2, 0, 0}}, {"edge2", {0, 2, 0}}, {"material", "floor"}},
                              {{"type", "sphere"}, {"center", {0, 0, 0.9}}, {"radius", 0.5}, {"material", "glass"}}})},
      {"camera", {{"eye", {0, -5, 2}}, {"look_at", {0, 0, 0}}, {"fov_y_degrees", 40}, {"width", 8}, {"height", 8}}},
      {"bake", {{"voxel_size", 0.02},
                {"light_image_resolution", 128},
                {"light_image_max_level", 1},
                {"max_specular_events", 2},
                {"wavelengths", {{"samples", 16}}},
                {"bounds", {{"min", {-0.6, -0.6, -0.05}}, {"max", {0.6, 0.6, 0.45}}}}}}};
  const bake::BakeResult r = test::bakeQuietly(parseScene(j.dump(), "white_sphere.json"));
  ASSERT_TRUE(r.fluenceRgb);
  double peak = 0.0;
  openvdb::Vec3f atPeak(0.0f);
  for (auto it = r.fluenceRgb->cbeginValueOn(); it; ++it)
    if ((*it)[0] > peak) peak = (*it)[0], atPeak = *it;
  ASSERT_GT(peak, 0.0);
  double worst = 0.0;
  for (auto it = r.fluenceRgb->cbeginValueOn(); it; ++it) {
    const openvdb::Vec3f v = *it;
    if (v[0] < 1e-3 * peak) continue;
    worst = std::max({worst, std::abs(double(v[1]) / v[0] - 1.0), std::abs(double(v[2]) / v[0] - 1.0)});
  }
  std::printf("white at the focus: peak %.6g, worst channel ratio off 1 by %.3g\n", peak, worst);
  EXPECT_LT(worst, 1e-6);
  EXPECT_NEAR(double(atPeak[1]) / atPeak[0], 1.0, 3e-7);
  EXPECT_NEAR(double(atPeak[2]) / atPeak[0], 1.0, 3e-7);
}

// The hue angle of an RGB colour in the r-g chromaticity plane around white (radians).
double hue(const openvdb::Vec3f& c) {
  const double s = double(c[0]) + c[1] + c[2];
  return std::atan2(c[1] / s - 1.0 / 3.0, c[0] / s - 1.0 / 3.0);
}

// Along the spectrum on the wall (voxels binned by their position along it, one voxel per bin),
// the hue of each bin where the stripe is bright (> 5% of its peak).
std::map<int, double> hueProfile(const bake::BakeResult& r, const PrismSetup& p, std::array<double, 2> indexRange) {
  const Vec3 a = p.rotation(predictedHit(p, indexRange[1]).first), b = p.rotation(predictedHit(p, indexRange[0]).first);
  const Vec3 along = (b - a) / (b - a).length();
  const double h = r.fluenceRgb->voxelSize()[0];
  std::map<int, openvdb::Vec3f> bins;
  for (auto it = r.fluenceRgb->cbeginValueOn(); it; ++it) {
    const openvdb::Vec3d w = r.fluenceRgb->indexToWorld(it.getCoord());
    bins[int(std::floor((Vec3(w.x(), w.y(), w.z()) - a).dot(along) / h))] += *it;
  }
  double peak = 0.0;
  for (const auto& [bin, c] : bins) peak = std::max(peak, double(c[0] + c[1] + c[2]));
  std::map<int, double> hues;
  for (const auto& [bin, c] : bins)
    if (c[0] + c[1] + c[2] > 0.05 * peak) hues[bin] = hue(c);
  return hues;
}

// The largest hue difference from a reference profile over their common bins (radians), and
// whether the profile turns one way only (steps of one sign, allowing 0.01 rad of noise).
std::pair<double, bool> compareHues(const std::map<int, double>& x, const std::map<int, double>& ref) {
  double worst = 0.0, previous = 0.0, direction = 0.0;
  bool monotone = true, first = true;
  for (const auto& [bin, value] : x) {
    if (const auto it = ref.find(bin); it != ref.end()) {
      double d = value - it->second;
      d -= 2 * M_PI * std::round(d / (2 * M_PI));
      worst = std::max(worst, std::abs(d));
    }
    if (!first) {
      double step = value - previous;
      step -= 2 * M_PI * std::round(step / (2 * M_PI));
      if (direction == 0.0) direction = step;
      if (step * (direction > 0 ? 1.0 : -1.0) < -0.01) monotone = false;
    }
    previous = value;
    first = false;
  }
  return {worst, monotone};
}

TEST(Dispersion, SpectrumHasNoBandsAtTheDefaultSampleCount) {
  // White light through the prism. Bands show as a hue that stays put across a sample's stripe
  // and jumps at the next: against the converged spectrum (48 samples, spread), the hue along the
  // wall at the default 8 samples with the spread between samples must turn one way and stay
  // within 0.1 rad (6 degrees of hue) everywhere the stripe is bright. Without the spread (each
  // sample alone over its half-intervals), the same 8 samples must be visibly worse (the test
  // checks that it can see bands).
  // A dense flint (n_d 1.75, V_d 20, glTF dispersion 1) at 65 degrees incidence: the spectrum
  // fans over 7 degrees, three times the beam's width, so that bands would show.
  std::mt19937_64 rng(11);
  PrismSetup p;
  p.rotation = randomRotation(rng);
  p.incidence = 65.0 * kDeg;
  Dispersion flint;
  flint.model = Dispersion::Model::Abbe;
  flint.nd = 1.75;
  flint.abbe = 20.0;
  const std::array<double, 2> range = {flint.ior(780.0), flint.ior(380.0)};
  const std::string obj = writePrismObj(p, "bands");
  auto profile = [&](int samples, bool spread) {
    Json j = prismScene(p, obj, {{"abbe", 20.0}}, Json::object(), samples, 0.004, spread, 2.0, range);
    j["materials"][1]["ior"] = 1.75;
    return hueProfile(test::bakeQuietly(parseScene(j.dump(), "p.json")), p, range);
  };
  const auto reference = profile(48, true);
  if (std::getenv("CAUSTIC_DISPERSION_SWEEP"))  // the measurement behind the default sample count
    for (int k : {3, 4, 5, 6, 8, 12, 16}) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto [e, mono] = compareHues(profile(k, true), reference);
      std::printf("samples %2d: hue error %.4f rad, monotone %d, %.2f s\n", k, e, int(mono),
                  std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
  const int samples = BakeSettings{}.wavelengthSamples;
  const auto [smoothError, smoothMonotone] = compareHues(profile(samples, true), reference);
  const auto [bandedError, bandedMonotone] = compareHues(profile(samples, false), reference);
  std::printf("hue against 48 samples: spread %.4f rad (monotone %d), without spread %.4f rad (monotone %d), %zu bins\n", smoothError,
              int(smoothMonotone), bandedError, int(bandedMonotone), reference.size());
  ASSERT_GE(reference.size(), 12u);
  EXPECT_TRUE(smoothMonotone);
  EXPECT_LT(smoothError, 0.1);
  EXPECT_GT(bandedError, 2.0 * smoothError) << "the bands the spread removes are visible without it";
}

}  // namespace
}  // namespace caustic
