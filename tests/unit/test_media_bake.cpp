// Participating media in the baker (issue 13; the slow energy and photon checks are in
// test_media_energy.cpp; bake/medium_volume.h, the attenuation of
// section_raster.cpp and light_paths.cpp; paper section 3.2), against closed forms and
// conservation on seeded random scenes.
//
// MediaBake.MirrorBeamInFogIsImageSourceTimesBeerLambert: a point light of intensity I over a flat
// mirror of reflectance rho (random tilt and light position), the scene's air filled with a fog of
// random RGB sigma_a and sigma_s. After the mirror the light comes from the image source L', and
// the distance a photon has travelled from the light to P is |P - L'|, so the fluence at P is
//     phi(P) = rho I exp(-sigma_t |P - L'|) / |P - L'|^2   per band.
// Checked on every voxel whose cube lies wholly inside the reflected beam, whose centre is more
// than two voxels from the mirror and more than three from the rays through its corners (see
// below): its fluence_rgb against the box average of phi (a 3^3
// Gauss rule: phi varies by a few per cent over a voxel here, the rule's error is below 1e-6).
// Tolerance 0.5% (the issue's): the attenuation is the only part that is new; without media the
// same geometry reads within 1e-4 (the rasterizer's depth rule). Measured: see the test output.
//
#include "bake/baker.h"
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

TEST(MediaBake, MirrorBeamInFogIsImageSourceTimesBeerLambert) {
  for (uint64_t seed : {1u, 2u, 3u}) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const double h = 0.04;
    const Square mirror = tiltedSquare(Vec3(0.0, 0.0, 0.0), 0.5, (5.0 + 20.0 * u(rng)) * M_PI / 180.0, 2.0 * M_PI * u(rng));
    const Vec3 light(0.6 * (u(rng) - 0.5), 0.6 * (u(rng) - 0.5), 1.6 + 0.4 * u(rng));
    const double intensity = 20.0, rho = 0.9;
    const Rgb sigmaA = randomRgb(rng, 0.05, 0.3), sigmaS = randomRgb(rng, 0.05, 0.3);
    const Json j = {
        {"version", 2},
        {"lights", Json::array({{{"position", vec(light)}, {"intensity", intensity}}})},
        {"media", Json::array({{{"name", "fog"}, {"sigma_a", test::rgb(sigmaA)}, {"sigma_s", test::rgb(sigmaS)}, {"g", 0.4}}})},
        {"medium", "fog"},
        {"materials", Json::array({{{"name", "chrome"}, {"type", "mirror"}, {"reflectance", {rho, rho, rho}}}})},
        {"shapes", Json::array({quadOf(mirror, "chrome")})},
        {"camera", {{"eye", {0, -5, 2}}, {"look_at", {0, 0, 0}}, {"fov_y_degrees", 40}, {"width", 8}, {"height", 8}}},
        {"bake",
         {{"voxel_size", h}, {"light_image_resolution", 32}, {"light_image_max_level", 1}, {"max_specular_events", 4},
          {"bounds", {{"min", {-1.2, -1.2, 0.3}}, {"max", {1.2, 1.2, 2.2}}}}}}};
    if (std::getenv("CAUSTIC_TEST_DUMP")) std::ofstream(std::string(std::getenv("CAUSTIC_TEST_DUMP")) + "/mirror_fog_" + std::to_string(seed) + ".json") << j.dump(2);
    const Scene scene = parseScene(j.dump(), "mirror_fog.json");
    const bake::BakeResult result = test::bakeQuietly(scene);
    ASSERT_TRUE(result.extinction) << "a fog scene writes its extinction grid";
    const Rgb sigmaT = sigmaA + sigmaS;
    // Image source and the beam: P is lit when the segment L' -> P crosses the mirror's square.
    const Vec3 imageSource = light - mirror.n * (2.0 * (light - mirror.c).dot(mirror.n));
    auto throughMirror = [&](const Vec3& p) {
      const Vec3 d = p - imageSource;
      const double t = (mirror.c - imageSource).dot(mirror.n) / d.dot(mirror.n);
      if (!(t > 0.0 && t < 1.0)) return false;
      const Vec3 q = imageSource + d * t - mirror.c;
      return std::abs(q.dot(mirror.e1)) < mirror.e1.lengthSqr() && std::abs(q.dot(mirror.e2)) < mirror.e2.lengthSqr();
    };
    auto phi = [&](const Vec3& p) {
      const double r = (p - imageSource).length();
      return Rgb(std::exp(-sigmaT.r() * r), std::exp(-sigmaT.g() * r), std::exp(-sigmaT.b() * r)) * (rho * intensity / (r * r));
    };
    const double gauss[3][2] = {{-0.7745966692414834, 5.0 / 18.0}, {0.0, 8.0 / 18.0}, {0.7745966692414834, 5.0 / 18.0}};
    const auto rgb = result.fluenceRgb->getConstAccessor();
    int checked = 0, failures = 0;
    double worst = 0.0;
    for (auto it = result.fluence->cbeginValueOn(); it; ++it) {
      const openvdb::Coord ijk = it.getCoord();
      const Vec3 centre(ijk.x() * h, ijk.y() * h, ijk.z() * h);
      if ((centre - mirror.c).dot(mirror.n) < 2.0 * h) continue;
      bool inside = true;
      for (int corner = 0; corner < 8 && inside; ++corner)
        inside = throughMirror(centre + Vec3(corner & 1 ? 0.5 : -0.5, corner & 2 ? 0.5 : -0.5, corner & 4 ? 0.5 : -0.5) * h);
      if (!inside) continue;
      // Not within 3 voxels of a corner's ray: a light-image triangle holding a mirror corner has
      // two boundaries, which edge refinement does not split (its rays carry its power); in clear
      // air the same voxels are off by up to 58% (measured, seeds 1 and 3, within 2.1 voxels).
      bool nearCorner = false;
      for (const Vec3& k : {mirror.c - mirror.e1 - mirror.e2, mirror.c + mirror.e1 - mirror.e2, mirror.c + mirror.e1 + mirror.e2,
                            mirror.c - mirror.e1 + mirror.e2}) {
        const Vec3 d = normalized(k - imageSource), v = centre - imageSource;
        nearCorner = nearCorner || (v - d * v.dot(d)).length() < 3.0 * h;
      }
      if (nearCorner) continue;
      Rgb expected(0.0);
      for (const auto& a : gauss)
        for (const auto& b : gauss)
          for (const auto& c : gauss) expected += phi(centre + Vec3(a[0], b[0], c[0]) * (0.5 * h)) * (a[1] * b[1] * c[1]);
      const openvdb::Vec3f got = rgb.getValue(ijk);
      for (int ch = 0; ch < 3; ++ch) {
        const double rel = std::abs(got[ch] / expected[ch] - 1.0);
        worst = std::max(worst, rel);
        if (rel >= 5e-3 && ++failures <= 10)
          ADD_FAILURE() << "seed " << seed << " voxel " << ijk << " (" << centre << ") band " << ch << ": " << got[ch] << " vs "
                        << expected[ch] << " W/m^2";
      }
      ++checked;
    }
    EXPECT_GT(checked, 2000) << "seed " << seed << ": the beam's inner voxels";
    EXPECT_EQ(failures, 0) << "seed " << seed << ": voxels off by more than 0.5%";
    std::printf("seed %llu: %d voxels inside the beam, worst relative error %.2e\n", (unsigned long long)seed, checked, worst);
  }
}

// MediaBake.LinearDensityIsClosedFormTransmittance: the mirror-in-fog scene of the first test, the
// fog now heterogeneous (scene/density_field.h): a density grid rho(x) = a + b.x (a dense float
// grid of voxel 0.05, written to a .vdb file the scene names), trilinear interpolation being
// exact for it. Along the straight path light -> mirror -> P the optical depth is, per segment,
// its length times rho at its midpoint, so
//     phi(P) = rho_m I exp(-sigma_t [|M - L| rho((L + M)/2) + |P - M| rho((M + P)/2)]) / |P - L'|^2,
// M the mirror point on the line L' -> P. Stated error of the baker's quadrature (midpoint rule,
// exact for a linear density; D(s) interpolated linearly between steps of half a density voxel,
// at most sigma_t |b| step^2 / 8 = 1e-4 here) and of the in-section interpolation (as the
// homogeneous case): the same 0.5% per voxel and band.
TEST(MediaBake, LinearDensityIsClosedFormTransmittance) {
  openvdb::initialize();
  const double hd = 0.05;
  const Vec3 b(0.15, -0.1, 0.25);  // rho = 0.9 + b.x, positive over the grid
  auto rho = [&](const Vec3& x) { return 0.9 + b.dot(x); };
  openvdb::FloatGrid::Ptr density = openvdb::FloatGrid::create(0.0f);
  density->setTransform(openvdb::math::Transform::createLinearTransform(hd));
  density->setName("density");
  {
    auto acc = density->getAccessor();
    for (int i = -44; i <= 44; ++i)
      for (int j = -44; j <= 44; ++j)
        for (int k = -14; k <= 54; ++k) acc.setValue(openvdb::Coord(i, j, k), float(rho(Vec3(i, j, k) * hd)));
  }
  const std::string dir = ::testing::TempDir();
  const std::string file = dir + "/linear_density.vdb";
  openvdb::io::File(file).write({density});

  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double h = 0.04;
  const Square mirror = tiltedSquare(Vec3(0.0, 0.0, 0.0), 0.5, (5.0 + 20.0 * u(rng)) * M_PI / 180.0, 2.0 * M_PI * u(rng));
  const Vec3 light(0.6 * (u(rng) - 0.5), 0.6 * (u(rng) - 0.5), 1.6 + 0.4 * u(rng));
  const double intensity = 20.0, rhoM = 0.9;
  const Rgb sigmaA = randomRgb(rng, 0.05, 0.3), sigmaS = randomRgb(rng, 0.05, 0.3);
  const Json j = {
      {"version", 2},
      {"lights", Json::array({{{"position", vec(light)}, {"intensity", intensity}}})},
      {"media", Json::array({{{"name", "smoke"}, {"sigma_a", test::rgb(sigmaA)}, {"sigma_s", test::rgb(sigmaS)},
                              {"density", {{"file", file}, {"grid", "density"}}}}})},
      {"medium", "smoke"},
      {"materials", Json::array({{{"name", "chrome"}, {"type", "mirror"}, {"reflectance", {rhoM, rhoM, rhoM}}}})},
      {"shapes", Json::array({quadOf(mirror, "chrome")})},
      {"camera", {{"eye", {0, -5, 2}}, {"look_at", {0, 0, 0}}, {"fov_y_degrees", 40}, {"width", 8}, {"height", 8}}},
      {"bake",
       {{"voxel_size", h}, {"light_image_resolution", 32}, {"light_image_max_level", 1}, {"max_specular_events", 4},
        {"bounds", {{"min", {-1.2, -1.2, 0.3}}, {"max", {1.2, 1.2, 2.2}}}}}}};
  const Scene scene = parseScene(j.dump(), "linear_density.json");
  ASSERT_TRUE(scene.media[0].density);
  EXPECT_NEAR(scene.media[0].densityStep, 0.5 * hd, 1e-12);
  const bake::BakeResult result = test::bakeQuietly(scene);
  const Rgb sigmaT = sigmaA + sigmaS;
  const Vec3 imageSource = light - mirror.n * (2.0 * (light - mirror.c).dot(mirror.n));
  auto mirrorPoint = [&](const Vec3& p, Vec3& m) {
    const Vec3 d = p - imageSource;
    const double t = (mirror.c - imageSource).dot(mirror.n) / d.dot(mirror.n);
    if (!(t > 0.0 && t < 1.0)) return false;
    m = imageSource + d * t;
    const Vec3 q = m - mirror.c;
    return std::abs(q.dot(mirror.e1)) < mirror.e1.lengthSqr() && std::abs(q.dot(mirror.e2)) < mirror.e2.lengthSqr();
  };
  auto phi = [&](const Vec3& p) {
    Vec3 m;
    mirrorPoint(p, m);
    const double depth = (m - light).length() * rho((light + m) * 0.5) + (p - m).length() * rho((m + p) * 0.5);
    const double r = (p - imageSource).length();
    return Rgb(std::exp(-sigmaT.r() * depth), std::exp(-sigmaT.g() * depth), std::exp(-sigmaT.b() * depth)) * (rhoM * intensity / (r * r));
  };
  const double gauss[3][2] = {{-0.7745966692414834, 5.0 / 18.0}, {0.0, 8.0 / 18.0}, {0.7745966692414834, 5.0 / 18.0}};
  const auto rgb = result.fluenceRgb->getConstAccessor();
  int checked = 0, failures = 0;
  double worst = 0.0;
  for (auto it = result.fluence->cbeginValueOn(); it; ++it) {
    const openvdb::Coord ijk = it.getCoord();
    const Vec3 centre(ijk.x() * h, ijk.y() * h, ijk.z() * h);
    if ((centre - mirror.c).dot(mirror.n) < 2.0 * h) continue;
    bool inside = true;
    Vec3 m;
    for (int corner = 0; corner < 8 && inside; ++corner)
      inside = mirrorPoint(centre + Vec3(corner & 1 ? 0.5 : -0.5, corner & 2 ? 0.5 : -0.5, corner & 4 ? 0.5 : -0.5) * h, m);
    if (!inside) continue;
    bool nearCorner = false;  // as in MirrorBeamInFogIsImageSourceTimesBeerLambert
    for (const Vec3& k : {mirror.c - mirror.e1 - mirror.e2, mirror.c + mirror.e1 - mirror.e2, mirror.c + mirror.e1 + mirror.e2,
                          mirror.c - mirror.e1 + mirror.e2}) {
      const Vec3 d = normalized(k - imageSource), v = centre - imageSource;
      nearCorner = nearCorner || (v - d * v.dot(d)).length() < 3.0 * h;
    }
    if (nearCorner) continue;
    Rgb expected(0.0);
    for (const auto& x : gauss)
      for (const auto& y : gauss)
        for (const auto& z : gauss) expected += phi(centre + Vec3(x[0], y[0], z[0]) * (0.5 * h)) * (x[1] * y[1] * z[1]);
    const openvdb::Vec3f got = rgb.getValue(ijk);
    for (int ch = 0; ch < 3; ++ch) {
      const double rel = std::abs(got[ch] / expected[ch] - 1.0);
      worst = std::max(worst, rel);
      if (rel >= 5e-3 && ++failures <= 10)
        ADD_FAILURE() << "voxel " << ijk << " band " << ch << ": " << got[ch] << " vs " << expected[ch] << " W/m^2";
    }
    ++checked;
  }
  EXPECT_GT(checked, 2000);
  EXPECT_EQ(failures, 0);
  std::printf("linear density: %d voxels inside the beam, worst relative error %.2e\n", checked, worst);
  // The extinction grid holds sigma_t (band mean) times the density at voxel centres.
  ASSERT_TRUE(result.extinction);
  const auto ext = result.extinction->getConstAccessor();
  const openvdb::Coord probe(5, -3, 20);
  EXPECT_NEAR(ext.getValue(probe), meanComponent(sigmaT) * rho(Vec3(5, -3, 20) * h), 1e-4);
}

// A glass sphere (ior 1.5) of `radius` at `centre` over a 3 x 3 floor, in a grey fog (sigma_a 0.05,
// sigma_s 0.1) filling the air, lit by a point light of intensity 20 at `light`; baked in the box
// [-1.2, 1.2]^2 x [0, 2] with at most 4 specular events, and the keys of `bake` on top.
Scene glassSphereInFog(const Vec3& light, const Vec3& centre, double radius, const Json& bake) {
  Json settings = {{"max_specular_events", 4}, {"bounds", {{"min", {-1.2, -1.2, 0.0}}, {"max", {1.2, 1.2, 2.0}}}}};
  settings.update(bake);
  const Json j = {
      {"version", 2},
      {"lights", Json::array({{{"position", vec(light)}, {"intensity", 20.0}}})},
      {"media", Json::array({{{"name", "fog"}, {"sigma_a", {0.05, 0.05, 0.05}}, {"sigma_s", {0.1, 0.1, 0.1}}}})},
      {"medium", "fog"},
      {"materials", Json::array({{{"name", "floor"}, {"type", "diffuse"}, {"albedo", {0.8, 0.8, 0.8}}},
                                 {{"name", "glass"}, {"type", "dielectric"}, {"ior", 1.5}}})},
      {"shapes", Json::array({{{"name", "floor"}, {"type", "quad"}, {"corner", {-1.5, -1.5, 0.0}}, {"edge1", {3.0, 0.0, 0.0}},
                               {"edge2", {0.0, 3.0, 0.0}}, {"material", "floor"}},
                              {{"name", "ball"}, {"type", "sphere"}, {"center", vec(centre)}, {"radius", radius}, {"material", "glass"}}})},
      {"camera", {{"eye", {0, -5, 2}}, {"look_at", {0, 0, 0}}, {"fov_y_degrees", 40}, {"width", 8}, {"height", 8}}},
      {"bake", settings}};
  return parseScene(j.dump(), "glass_sphere_in_fog.json");
}

// A glass sphere of random radius (0.3..0.5) and centre (|x|, |y| <= 0.1, z in 0.9..1.1) under a
// light at height lightHeight, off the axis by up to lightSpread / 2 in x and y: the seeded
// random scenes of the fog tests below.
struct RandomSphereInFog {
  double radius;
  Vec3 centre, light;
};
RandomSphereInFog randomSphereInFog(uint64_t seed, double lightSpread, double lightHeight) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  RandomSphereInFog r;
  r.radius = 0.3 + 0.2 * u(rng);
  r.centre = Vec3(0.2 * (u(rng) - 0.5), 0.2 * (u(rng) - 0.5), 0.9 + 0.2 * u(rng));
  r.light = Vec3(lightSpread * (u(rng) - 0.5), lightSpread * (u(rng) - 0.5), lightHeight);
  return r;
}

// MediaBake.ClearGlassInFogStoresOnlyTheReceiverBand: where a fog fills the air, the sections
// inside clear glass deposit only into the receiver band, as in a scene without media (baker.cpp,
// TriangleContext::clearRegionGrid): a glass sphere of random radius and position over a floor,
// the light off the axis. No voxel deeper than 3 voxels inside the sphere holds fluence (the
// fog's sections end on the plane through their three rays' hits, which cuts into the sphere by
// the triangle's sagitta: up to 2.2 voxels at this coarse light image, measured), while the
// sphere's shell and the fog around it do.
TEST(MediaBake, ClearGlassInFogStoresOnlyTheReceiverBand) {
  for (uint64_t seed : {1u, 2u}) {
    const RandomSphereInFog placed = randomSphereInFog(seed, 0.8, 2.4);
    const double radius = placed.radius;
    const Vec3 centre = placed.centre, light = placed.light;
    const double h = 0.04;
    const Scene scene = glassSphereInFog(light, centre, radius,
                                         {{"voxel_size", h}, {"light_image_resolution", 32}, {"light_image_max_level", 0}});
    const bake::BakeResult result = test::bakeQuietly(scene);
    int inside = 0, insideLit = 0, shellLit = 0, fogLit = 0;
    double deepest = 0.0;
    for (auto it = result.fluence->cbeginValueOn(); it; ++it) {
      const openvdb::Coord ijk = it.getCoord();
      const Vec3 p(ijk.x() * h, ijk.y() * h, ijk.z() * h);
      const double depth = radius - (p - centre).length();  // > 0 inside the sphere
      const bool lit = *it > 0.0f;
      if (depth > 3.0 * h) {
        ++inside;
        insideLit += lit;
        if (lit) deepest = std::max(deepest, depth);
      } else if (std::abs(depth) < 0.5 * h) {
        shellLit += lit;
      } else if (depth < -2.0 * h) {
        fogLit += lit;
      }
    }
    EXPECT_EQ(insideLit, 0) << "seed " << seed << ": voxels inside the clear glass hold fluence (of " << inside << " active there), the deepest " << deepest / h << " voxels";
    EXPECT_GT(shellLit, 100) << "seed " << seed << ": the fog side of the sphere's shell";
    EXPECT_GT(fogLit, 10000) << "seed " << seed << ": the fog around the sphere";
  }
}

// MediaBake.WeakBranchesInFogAreCoarsenedOnlyBelowOnePercent: a branch whose sections run through
// fog is rasterized over coarse fans only below 1% throughput (adaptive_light_image.cpp,
// kMediaWeakBranchThroughput), since in fog it is seen over its whole volume: a glass sphere of
// random radius and position in a fog filling the air, the light off the axis, an adaptive light
// image. The sphere's outer reflection (about 4%) lights the fog above the sphere; there the bake
// with the default weak_branch_throughput (0.2) must agree with a bake that coarsens nothing to
// 1% relative L1 (measured 0.02%: only the inner reflections below 1% are coarse), while
// coarsening every branch below 0.2, as in clear scenes, puts it 8.4% and 13% off (measured). Fans are still made (of the inner
// reflections), so the rule is not simply off.
TEST(MediaBake, WeakBranchesInFogAreCoarsenedOnlyBelowOnePercent) {
  for (uint64_t seed : {3u, 4u}) {
    const RandomSphereInFog placed = randomSphereInFog(seed, 0.6, 2.6);
    const double radius = placed.radius;
    const Vec3 centre = placed.centre, light = placed.light;
    const double h = 0.04;
    auto sceneWith = [&](double weak) {
      return glassSphereInFog(light, centre, radius,
                              {{"voxel_size", h}, {"light_image_resolution", 8}, {"light_image_max_level", 3},
                               {"weak_branch_throughput", weak}});
    };
    const bake::BakeResult coarse = test::bakeQuietly(sceneWith(0.2));
    const bake::BakeResult fine = test::bakeQuietly(sceneWith(0.0));
    EXPECT_GT(coarse.stats.coarseBeams, 0u) << "seed " << seed << ": the inner reflections are still coarsened";
    EXPECT_EQ(fine.stats.coarseBeams, 0u);
    // Above the sphere, outside it: the outer reflection's fog.
    double diff = 0.0, sum = 0.0;
    auto acc = coarse.fluence->getConstAccessor();
    for (auto it = fine.fluence->cbeginValueOn(); it; ++it) {
      const openvdb::Coord ijk = it.getCoord();
      const Vec3 p(ijk.x() * h, ijk.y() * h, ijk.z() * h);
      if (p.z() < centre.z() + 0.2 * radius || (p - centre).length() < radius + 2.0 * h) continue;
      sum += *it;
      diff += std::abs(double(acc.getValue(ijk)) - double(*it));
    }
    ASSERT_GT(sum, 0.0) << "seed " << seed << ": the reflection lights the fog above the sphere";
    EXPECT_LT(diff / sum, 0.01) << "seed " << seed;
    std::printf("[ measured ] seed %llu: %llu coarse beams; above the sphere relative L1 %.3f%% against no coarsening\n",
                static_cast<unsigned long long>(seed), static_cast<unsigned long long>(coarse.stats.coarseBeams), 100.0 * diff / sum);
  }
}

// MediaBake.WeakSectionsInFogGoToACoarserGrid: in a fog, the sections of branches below 1%
// throughput are rasterized on voxels twice as large and interpolated onto the grid
// (bake/weak_media_grid.h, bake.weak_media_coarsening): a glass sphere of random radius and
// position in a fog filling the air, the light off the axis. Against the same bake with every
// section on the grid's own voxels (weak_media_coarsening 1):
//  * the stored power, sum of fluence times the voxel volume, agrees to 0.1% (the coarse box's
//    edge, a voxel beyond the grid's, and the tents cut at the sphere's inside are all that move
//    it; measured 0.001%);
//  * the grids agree to 0.3% relative L1 (the inner reflections carry about 0.4% of the fog's
//    fluence and are blurred over two voxels; measured 0.13% and 0.11%);
//  * the voxel samples fall by at least a fourth (the point of it; measured 32% and 30%);
//  * so does the flux vector (relative L1 of the vectors' differences, 0.3%).
TEST(MediaBake, WeakSectionsInFogGoToACoarserGrid) {
  for (uint64_t seed : {5u, 6u}) {
    const RandomSphereInFog placed = randomSphereInFog(seed, 0.6, 2.6);
    const double radius = placed.radius;
    const Vec3 centre = placed.centre, light = placed.light;
    const double h = 0.04;
    auto sceneWith = [&](int coarsening) {
      return glassSphereInFog(light, centre, radius,
                              {{"voxel_size", h}, {"light_image_resolution", 8}, {"light_image_max_level", 3},
                               {"max_specular_events", 6}, {"weak_media_coarsening", coarsening}});
    };
    const bake::BakeResult coarse = test::bakeQuietly(sceneWith(2));
    const bake::BakeResult fine = test::bakeQuietly(sceneWith(1));
    EXPECT_GT(coarse.stats.weakMediaSections, 100u) << "seed " << seed;
    EXPECT_EQ(fine.stats.weakMediaSections, 0u) << "seed " << seed;
    double sumFine = 0.0, sumCoarse = 0.0, diff = 0.0;
    double fluxSum = 0.0, fluxDiff = 0.0;
    auto acc = coarse.fluence->getConstAccessor();
    for (auto it = fine.fluence->cbeginValueOn(); it; ++it) {
      sumFine += *it;
      diff += std::abs(double(acc.getValue(it.getCoord())) - double(*it));
    }
    for (auto it = coarse.fluence->cbeginValueOn(); it; ++it) {
      sumCoarse += *it;
      if (!fine.fluence->tree().isValueOn(it.getCoord())) diff += std::abs(double(*it));
    }
    auto fluxAcc = coarse.flux->getConstAccessor();
    for (auto it = fine.flux->cbeginValueOn(); it; ++it) {
      fluxSum += it->length();
      fluxDiff += (fluxAcc.getValue(it.getCoord()) - *it).length();
    }
    ASSERT_GT(sumFine, 0.0);
    EXPECT_NEAR(sumCoarse / sumFine, 1.0, 1e-3) << "seed " << seed;
    EXPECT_LT(diff / sumFine, 3e-3) << "seed " << seed;
    EXPECT_LT(fluxDiff / fluxSum, 3e-3) << "seed " << seed;
    EXPECT_LT(double(coarse.stats.voxelSamples), 0.75 * double(fine.stats.voxelSamples)) << "seed " << seed;
    std::printf("[ measured ] seed %llu: %llu weak sections on the coarse grid; power ratio %.6f, relative L1 %.3f%%, "
                "flux vector relative L1 %.3f%%, voxel samples %llu -> %llu\n",
                static_cast<unsigned long long>(seed), static_cast<unsigned long long>(coarse.stats.weakMediaSections),
                sumCoarse / sumFine, 100.0 * diff / sumFine, 100.0 * fluxDiff / fluxSum,
                static_cast<unsigned long long>(fine.stats.voxelSamples), static_cast<unsigned long long>(coarse.stats.voxelSamples));
  }
}

}  // namespace
}  // namespace caustic
