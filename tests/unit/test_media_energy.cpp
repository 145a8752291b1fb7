// Participating media in the baker, the slower checks (issue 13; see test_media_bake.cpp for the
// closed forms):
//
// MediaEnergy.AbsorbedPlusArrivingIsEntering: a beam from a tilted mirror crosses a fog box (an
// index-matched "interface" box whose faces lie on voxel faces) onto a floor outside it. Energy:
// the power lost in the box, the integral of sigma_t phi over its voxels (extinction grid times
// fluence times h^3: the voxels inside the box are exactly those whose centre is inside), plus
// the power reaching the floor (its lightmap) equals the power the beams start with (at the
// mirror, or where the light's rays enter the box: the clear air around loses nothing). Tolerance 0.5% of the mirror's power (the issue's).
//
// MediaEnergy.PhotonsAgreeInFog: a glass sphere over a floor in fog; the baker's fluence and the
// photon baseline's (track-length deposits attenuated the same way, bench/photon_tracer.cpp),
// integrated over 8 coarse boxes of the volume under the sphere (the refracted cone and its
// focus), agree within 4 sigma of the photons' own noise plus 1% (the beams' refinement error at
// this light image).
#include "bake/baker.h"
#include "bench/photon_tracer.h"
#include "scene/caustic_grids.h"
#include "scene/ray_tracer.h"
#include "scene/scene_json.h"

#include "bake_quietly.h"
#include "media_test_scenes.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <random>

namespace caustic {
namespace {

using Json = nlohmann::json;
using test::quadOf;
using test::randomRgb;
using test::Square;
using test::tiltedSquare;
using test::vec;

// Solid angle of triangle abc seen from o (Van Oosterom and Strackee 1983).
double triangleSolidAngle(const Vec3& o, const Vec3& a0, const Vec3& b0, const Vec3& c0) {
  const Vec3 a = a0 - o, b = b0 - o, c = c0 - o;
  const double la = a.length(), lb = b.length(), lc = c.length();
  const double num = std::abs(a.dot(b.cross(c)));
  const double den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
  return 2.0 * std::atan2(num, den);
}
double quadSolidAngle(const Vec3& o, const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  return triangleSolidAngle(o, a, b, c) + triangleSolidAngle(o, a, c, d);
}

TEST(MediaEnergy, AbsorbedPlusArrivingIsEntering) {
  for (uint64_t seed : {4u, 5u}) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const double h = 0.04;
    // The light above a mirror facing down-ish at z = 2; the reflected beam goes down through a
    // fog box (faces on voxel faces) onto the floor at z = 0.
    const Square mirror = tiltedSquare(Vec3(0.0, 0.0, 2.0), 0.3, M_PI - (3.0 + 7.0 * u(rng)) * M_PI / 180.0, 2.0 * M_PI * u(rng));
    const Vec3 light(0.2 * (u(rng) - 0.5), 0.2 * (u(rng) - 0.5), 0.9 + 0.2 * u(rng));
    const Rgb sigmaA = randomRgb(rng, 0.2, 0.8), sigmaS = randomRgb(rng, 0.02, 0.1);
    const double lo = -40.5 * h, hi = 40.5 * h;  // x, y in [-1.62, 1.62]
    const double boxLo = 7.5 * h, boxHi = 17.5 * h;  // z in [0.3, 0.7], below the light
    const Json j = {
        {"version", 2},
        {"lights", Json::array({{{"position", vec(light)}, {"intensity", 10.0}}})},
        {"media", Json::array({{{"name", "ink"}, {"sigma_a", test::rgb(sigmaA)}, {"sigma_s", test::rgb(sigmaS)}}})},
        {"materials", Json::array({{{"name", "chrome"}, {"type", "mirror"}},
                                   {{"name", "floor"}, {"type", "diffuse"}},
                                   {{"name", "boundary"}, {"type", "interface"}}})},
        {"shapes", Json::array({quadOf(mirror, "chrome"),
                                {{"name", "floor"}, {"type", "quad"}, {"corner", {-10, -10, 0}}, {"edge1", {20, 0, 0}}, {"edge2", {0, 20, 0}}, {"material", "floor"}},
                                {{"name", "box"}, {"type", "box"}, {"min", {lo, lo, boxLo}}, {"max", {hi, hi, boxHi}}, {"material", "boundary"}, {"medium", "ink"}}})},
        {"camera", {{"eye", {0, -5, 2}}, {"look_at", {0, 0, 0}}, {"fov_y_degrees", 40}, {"width", 8}, {"height", 8}}},
        // The grid covers the box only (the floor's band is not needed: its lightmap is).
        {"bake", {{"voxel_size", h}, {"light_image_resolution", 32}, {"light_image_max_level", 2}, {"max_specular_events", 4},
                  {"bounds", {{"min", {lo - 2.0 * h, lo - 2.0 * h, boxLo - 2.0 * h}}, {"max", {hi + 2.0 * h, hi + 2.0 * h, boxHi + 2.0 * h}}}}}}};
    // Issue 32: seed 4 bakes the default (the light's own rays crossing the box's interface are
    // direct light, not stored), seed 5 with bake.store_direct_light_in_media (they are beams).
    const bool storeDirect = seed == 5;
    Json withOption = j;
    withOption["bake"]["store_direct_light_in_media"] = storeDirect;
    const Scene scene = parseScene(withOption.dump(), "box_fog.json");
    const RayTracer tracer(scene);
    bake::BakeOptions options;
    options.quiet = true;
    options.lightmaps.push_back({"floor", "unused.exr", 128, 128});
    const bake::BakeResult result = bake::bakeCaustics(scene, tracer, options);
    ASSERT_TRUE(result.extinction);
    ASSERT_EQ(result.lightmaps.size(), 1u);
    double lost = 0.0;
    const auto sigma = result.extinction->getConstAccessor();
    for (auto it = result.fluence->cbeginValueOn(); it; ++it) lost += double(sigma.getValue(it.getCoord())) * double(*it) * h * h * h;
    // sigma_t is written as the band mean: the band-mean fluence times it is the lost power only
    // where the bands agree; so compare per band through fluence_rgb and the per-band sigma_t.
    double lostRgb = 0.0;
    const Rgb sigmaT = sigmaA + sigmaS;
    const auto rgb = result.fluenceRgb->getConstAccessor();
    for (auto it = result.fluence->cbeginValueOn(); it; ++it) {
      if (!sigma.isValueOn(it.getCoord())) continue;  // the box's voxels (active tiles or voxels)
      const openvdb::Vec3f f = rgb.getValue(it.getCoord());
      lostRgb += (sigmaT.r() * f.x() + sigmaT.g() * f.y() + sigmaT.b() * f.z()) / 3.0 * h * h * h;
    }
    // Every beam starts in clear air, at the mirror (I times its solid angle, reflectance 1) or,
    // with the store-direct option, where the light's rays enter the box's top face (the option
    // turns the light that crosses an interface into beams; the light sees no other face of the
    // box); all of it ends on the floor or in the box.
    const Vec3 m0 = mirror.c - mirror.e1 - mirror.e2, m1 = mirror.c + mirror.e1 - mirror.e2, m2 = mirror.c + mirror.e1 + mirror.e2,
               m3 = mirror.c - mirror.e1 + mirror.e2;
    const Vec3 t0(lo, lo, boxHi), t1(hi, lo, boxHi), t2(hi, hi, boxHi), t3(lo, hi, boxHi);
    const double entering =
        10.0 * (quadSolidAngle(light, m0, m1, m2, m3) + (storeDirect ? quadSolidAngle(light, t0, t1, t2, t3) : 0.0));
    const double arriving = result.lightmaps[0].powerW;
    // The box absorbs a good part: sigma_t >= 0.22 (sigma_a >= 0.2, sigma_s >= 0.02) over at least its
    // 0.4 thickness takes at least 1 - exp(-0.088) = 8.4% of what crosses it.
    EXPECT_GT(lostRgb, 0.08 * entering) << "the box absorbs a good part";
    EXPECT_NEAR(lostRgb + arriving, entering, 5e-3 * entering)
        << "seed " << seed << ": lost in the box " << lostRgb << " W + on the floor " << arriving << " W vs leaving the mirror "
        << entering << " W";
    std::printf("seed %llu: lost %.5f + arriving %.5f = %.5f W vs entering %.5f W (%.2e); band-mean extinction x fluence %.5f\n",
                (unsigned long long)seed, lostRgb, arriving, lostRgb + arriving, entering, (lostRgb + arriving) / entering - 1.0,
                lost);
  }
}

TEST(MediaEnergy, PhotonsAgreeInFog) {
  const double h = 0.04;
  const Json j = {
      {"version", 2},
      {"lights", Json::array({{{"position", {0.1, -0.05, 3.0}}, {"intensity", 20.0}}})},
      {"media", Json::array({{{"name", "fog"}, {"sigma_a", 0.05}, {"sigma_s", {0.2, 0.25, 0.3}}}})},
      {"medium", "fog"},
      {"materials", Json::array({{{"name", "glass"}, {"type", "dielectric"}, {"ior", 1.5}}, {{"name", "floor"}, {"type", "diffuse"}}})},
      {"shapes", Json::array({{{"type", "sphere"}, {"center", {0, 0, 1.4}}, {"radius", 0.4}, {"material", "glass"}},
                              {{"name", "floor"}, {"type", "quad"}, {"corner", {-2, -2, 0}}, {"edge1", {4, 0, 0}}, {"edge2", {0, 4, 0}}, {"material", "floor"}}})},
      {"camera", {{"eye", {0, -5, 2}}, {"look_at", {0, 0, 0}}, {"fov_y_degrees", 40}, {"width", 8}, {"height", 8}}},
      {"bake",
       {{"voxel_size", h}, {"light_image_resolution", 32}, {"light_image_max_level", 3}, {"max_specular_events", 4},
        {"bounds", {{"min", {-0.8, -0.8, 0.04}}, {"max", {0.8, 0.8, 1.0}}}}}}};
  const Scene scene = parseScene(j.dump(), "sphere_fog.json");
  const bake::BakeResult beams = test::bakeQuietly(scene);
  const RayTracer tracer(scene);
  bench::PhotonOptions po;
  po.photonCount = 400000;
  po.seed = 7;
  bench::PhotonStats ps;
  const bake::BakeResult photons = bench::bakePhotons(scene, tracer, po, &ps);
  // 8 boxes: 2 x 2 quadrants in x, y around the axis, times 2 heights (the focus is near z = 0.8).
  auto binsOf = [&](const openvdb::FloatGrid& g) {
    std::array<double, 8> bins{};
    for (auto it = g.cbeginValueOn(); it; ++it) {
      const openvdb::Coord c = it.getCoord();
      const Vec3 p(c.x() * h, c.y() * h, c.z() * h);
      if (std::abs(p.x()) > 0.6 || std::abs(p.y()) > 0.6 || p.z() < 0.1 || p.z() > 0.98) continue;
      const int b = (p.x() > 0.0 ? 1 : 0) + (p.y() > 0.0 ? 2 : 0) + (p.z() > 0.55 ? 4 : 0);
      bins[size_t(b)] += double(*it) * h * h * h;
    }
    return bins;
  };
  const auto b = binsOf(*beams.fluence), p = binsOf(*photons.fluence);
  // The photons' noise per bin: each bin's integral is a sum over ~N_bin photon tracks of nearly
  // equal weight (Russian roulette at the glass keeps weights equal), so sigma ~ value / sqrt(N_bin),
  // N_bin ~ N * (bin's share of the track-length integral).
  double total = 0.0;
  for (double v : p) total += v;
  for (int k = 0; k < 8; ++k) {
    const double nBin = double(po.photonCount) * p[size_t(k)] / total;
    const double sigma = p[size_t(k)] / std::sqrt(std::max(1.0, nBin));
    EXPECT_NEAR(b[size_t(k)], p[size_t(k)], 4.0 * sigma + 0.01 * p[size_t(k)]) << "bin " << k;
    std::printf("bin %d: beams %.6f, photons %.6f W m (%+.2f%%, photon sigma %.2f%%)\n", k, b[size_t(k)], p[size_t(k)],
                100.0 * (b[size_t(k)] / p[size_t(k)] - 1.0), 100.0 * sigma / p[size_t(k)]);
  }
}

}  // namespace
}  // namespace caustic
