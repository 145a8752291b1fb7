// Bounded fog (issue 32): an index-matched boundary ("interface") is no specular event. Light that
// has only crossed interfaces is direct light: the baker does not store it (bake/light_paths.cpp,
// and the photon baseline the same), and the renderer adds it, its shadow rays passing through
// interfaces with the transmittance of the media they cross (render/shadow_rays.h) and its single
// scattering inside the bounded medium (render/volume_scattering.h; Briere and Poulin section
// 3.2). bake.store_direct_light_in_media keeps the earlier behaviour (the grids carry that light,
// and the renderer adds none of it: RenderOptions::directLightStored).
//  * A fog ball alone: nothing is stored (the empty-grid warning says why), and the render's
//    single scattering matches an independent quadrature along each pixel's ray.
//  * A glass sphere in a fog ball: the render's in-scattered radiance equals that of the old
//    behaviour (grid-carried direct light) at a fraction of the voxels; the grid holds what the
//    photon baseline deposits (light with a specular event).
//  * Seeded random scenes with fog balls and boxes, lights inside and outside: the default and the
//    store-direct option render the same image, and the default's grid is the smaller.
#include "bake/bake_report.h"
#include "bake/baker.h"
#include "bench/photon_tracer.h"
#include "render/caustic_lookup.h"
#include "render/camera_rays.h"
#include "render/renderer.h"
#include "scene/medium.h"
#include "scene/ray_tracer.h"
#include "scene/scene_json.h"

#include "bake_quietly.h"
#include "media_test_scenes.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <string>
#include <vector>

namespace caustic {
namespace {

using Json = nlohmann::json;
using test::vec;

render::RenderOptions renderOptions(bool direct, bool caustics, int spp, bool stored = false) {
  render::RenderOptions o;
  o.direct = direct;
  o.caustics = caustics;
  o.samplesPerPixel = spp;
  o.quiet = true;
  o.directLightStored = stored;
  return o;
}

std::unique_ptr<render::CausticLookup> lookupOf(const bake::BakeResult& r) {
  return std::make_unique<render::CausticLookup>(r.fluence, r.fluenceRgb, r.flux, "in-memory bake");
}

double fluenceIntegral(const bake::BakeResult& r, double h) {
  double sum = 0.0;
  for (auto it = r.fluence->cbeginValueOn(); it; ++it) sum += double(*it);
  return sum * h * h * h;
}

// Composite Simpson rule of f over [a, b] with n (even) intervals.
template <typename F>
double simpson(const F& f, double a, double b, int n) {
  const double step = (b - a) / n;
  double s = f(a) + f(b);
  for (int i = 1; i < n; ++i) s += f(a + i * step) * (i % 2 ? 4.0 : 2.0);
  return s * step / 3.0;
}

// The chord of the line o + t d (d unit) through the sphere (c, R): [t0, t1], false when it misses.
bool chord(const Vec3& o, const Vec3& d, const Vec3& c, double radius, double& t0, double& t1) {
  const Vec3 oc = o - c;
  const double b = oc.dot(d), q = oc.lengthSqr() - radius * radius, disc = b * b - q;
  if (!(disc > 0.0)) return false;
  t0 = -b - std::sqrt(disc), t1 = -b + std::sqrt(disc);
  return true;
}

// A fog ball: the interface sphere (centre c, radius 1) holding a homogeneous HG fog; optionally a
// glass sphere of radius `glass` at its centre. A point light outside at `light`. Camera on -y.
Json fogBall(const Vec3& light, double glass, int width, double voxel, double g = 0.3) {
  Json shapes = Json::array({{{"name", "ball"}, {"type", "sphere"}, {"center", {0, 0, 0}}, {"radius", 1.0}, {"material", "boundary"}, {"medium", "fog"}}});
  Json materials = Json::array({{{"name", "boundary"}, {"type", "interface"}}});
  if (glass > 0.0) {
    materials.push_back({{"name", "glass"}, {"type", "dielectric"}, {"ior", 1.5}});
    shapes.push_back({{"name", "glass"}, {"type", "sphere"}, {"center", {0, 0, 0}}, {"radius", glass}, {"material", "glass"}});
  }
  return {{"version", 2},
          {"lights", Json::array({{{"position", vec(light)}, {"intensity", 10.0}, {"colour", {1.0, 0.9, 0.8}}}})},
          {"media", Json::array({{{"name", "fog"}, {"sigma_a", {0.1, 0.15, 0.2}}, {"sigma_s", {0.5, 0.4, 0.3}}, {"g", g}}})},
          {"materials", materials},
          {"shapes", shapes},
          {"camera", {{"eye", {0, -3.5, 0}}, {"look_at", {0, 0, 0}}, {"up", {0, 0, 1}}, {"fov_y_degrees", 36}, {"width", width}, {"height", width}}},
          {"bake", {{"voxel_size", voxel}, {"light_image_resolution", 32}, {"light_image_max_level", 2}, {"max_specular_events", 4},
                    {"bounds", {{"min", {-1.05, -1.05, -1.05}}, {"max", {1.05, 1.05, 1.05}}}}}},
          {"render", {{"samples_per_pixel", 1}, {"background", {0, 0, 0}}}}};
}

// A fog ball with no mirror or glass: the bake stores nothing, and says so; the render's single
// scattering of the point light outside it matches, per pixel through the fog,
//   L_c = integral over the chord [t0, t1] of exp(-sigma_t,c (t - t0)) sigma_s,c p_HG(l . d)
//         I_c exp(-sigma_t,c s(x)) / r^2 dt,
// s(x) the length of the shadow ray inside the ball (the sphere's chord from x towards the light,
// closed form), r the distance to the light: a Simpson rule of 4000 intervals per chord, against
// the renderer's equiangular Gauss-Legendre rule with its shadow rays traced through the boundary.
// One sample per pixel (the centre) and no occluder: the visible fraction is exactly 1, so the
// estimate is deterministic. Tolerance 1% (the issue's); the integrand is smooth along the chord
// except for the shadow ray's tangency at the ball's terminator, where s(x) has a square-root
// corner.
TEST(BoundedFog, FogBallAloneStoresNothingAndRendersItsSingleScattering) {
  const Vec3 light(0.4, -0.6, 2.2);
  const Scene scene = parseScene(fogBall(light, 0.0, 15, 0.05).dump(), "fog_ball.json");
  const RayTracer tracer(scene);
  const bake::BakeResult baked = test::bakeQuietly(scene);
  EXPECT_EQ(baked.stats.activeVoxels, 0u);
  EXPECT_EQ(baked.stats.beams, 0u);
  const std::string why = bake::emptyGridReason(scene, baked.stats);
  EXPECT_NE(why.find("index-matched"), std::string::npos) << why;
  EXPECT_NE(why.find("no specular event"), std::string::npos) << why;
  std::printf("[ measured ] empty-grid warning: %s\n", why.c_str());

  const render::Image image = render::renderImage(scene, tracer, nullptr, renderOptions(true, false, 1));
  const render::PinholeCamera camera(scene.camera);
  const Medium& fog = scene.media[0];
  int checked = 0;
  double worst = 0.0;
  for (int y = 0; y < camera.height(); ++y)
    for (int x = 0; x < camera.width(); ++x) {
      const render::Ray ray = camera.rayThrough(x + 0.5, y + 0.5);
      double t0, t1;
      if (!chord(ray.origin, ray.direction, Vec3(0.0), 1.0, t0, t1) || t1 - t0 < 0.05) continue;
      for (int c = 0; c < 3; ++c) {
        const double sigmaT = fog.absorption[c] + fog.scattering[c];
        auto f = [&](double t) {
          const Vec3 p = ray.origin + ray.direction * t;
          const Vec3 toLight = light - p;
          const double r = toLight.length();
          const Vec3 l = toLight / r;
          double s0, s1;
          chord(p, l, Vec3(0.0), 1.0, s0, s1);
          return std::exp(-sigmaT * (t - t0)) * fog.scattering[c] * henyeyGreenstein(fog.g, l.dot(ray.direction)) *
                 scene.lights[0].intensityRgb()[c] * std::exp(-sigmaT * std::max(0.0, s1)) / (r * r);
        };
        const double expected = simpson(f, t0, t1, 4000);
        const double got = image.pixel(x, y)[c];
        EXPECT_NEAR(got, expected, 0.01 * expected) << "pixel " << x << ", " << y << " band " << c;
        worst = std::max(worst, std::abs(got / expected - 1.0));
      }
      ++checked;
    }
  EXPECT_GT(checked, 100);
  std::printf("[ measured ] fog ball alone: %d pixels through the fog, worst |render / quadrature - 1| %.4f%%\n", checked,
              100.0 * worst);
}

// A glass sphere (radius 0.35) in the fog ball, the light above it outside the ball. The default
// bake stores the glass's light only; the store-direct bake also the direct light in the ball.
// Rendered with each (the default adds the direct light itself; the store-direct grid's flag makes
// the renderer add none through the boundary), the in-scattered radiance summed over the pixels
// through the fog agrees within 3%, and per pixel within 5% at the median (the march's stratified
// voxel offsets and the voxel-blurred shadow of the glass are per-pixel differences of a few %).
// Why 3% and not the 1%: the old, grid-carried direct light is low by a bias linear in the
// voxel size (voxels straddling the ball's lit surface hold a partial box average), measured
// +2.45%, +1.67%, +1.14% (default over old) at h = 0.04, 0.03, 0.02, while the default's sum stays
// at 33.86 to 0.02% (its direct light is the closed form checked above); 1% needs h < 0.018, a
// bake too slow for a unit test. Isotropic fog (g = 0): the baked term's
// first-order Henyey-Greenstein expansion (volume_scattering.h) is exact only there; at g = 0.3 the
// old, grid-carried direct light is 18% brighter on this view (scattering angle near 90 degrees,
// where p_HG = 0.064/sr against the expansion's 1/(4 pi) = 0.080/sr), while the renderer's direct
// term is exact (the test above). The default grid holds the glass's light only: its fluence
// integral is at most 15% of the store-direct one's (measured 10%), with no more voxels (+2%: the
// glass's Fresnel reflection reaches every voxel of the ball, so the voxel count barely falls), and
// it is the photon baseline's (which skips interfaces the same way): within 3% (400k photons:
// ~0.3% noise on the integral; the beams' and tracks' estimators, weak-branch coarsening included,
// measured 1.6% apart here).
TEST(BoundedFog, GlassSphereInFogBallRendersAsTheStoredDirectLight) {
  const Vec3 light(0.1, -0.2, 2.5);
  const double h = 0.04;
  Json j = fogBall(light, 0.35, 24, h, 0.0);
  j["render"]["samples_per_pixel"] = 4;
  const Scene scene = parseScene(j.dump(), "fog_ball_glass.json");
  j["bake"]["store_direct_light_in_media"] = true;
  const Scene stored = parseScene(j.dump(), "fog_ball_glass_stored.json");
  ASSERT_TRUE(stored.bake.storeDirectLightInMedia);
  const RayTracer tracer(scene);
  const bake::BakeResult onlyCaustics = test::bakeQuietly(scene);
  const bake::BakeResult withDirect = test::bakeQuietly(stored);
  std::printf("[ measured ] active voxels: default %llu, store-direct %llu (%.1f%%); beams %llu vs %llu\n",
              (unsigned long long)onlyCaustics.stats.activeVoxels, (unsigned long long)withDirect.stats.activeVoxels,
              100.0 * double(onlyCaustics.stats.activeVoxels) / double(withDirect.stats.activeVoxels),
              (unsigned long long)onlyCaustics.stats.beams, (unsigned long long)withDirect.stats.beams);
  EXPECT_GT(onlyCaustics.stats.activeVoxels, 0u);
  EXPECT_LE(double(onlyCaustics.stats.activeVoxels), 1.02 * double(withDirect.stats.activeVoxels));
  EXPECT_LT(fluenceIntegral(onlyCaustics, h), 0.15 * fluenceIntegral(withDirect, h));

  const auto lookupNew = lookupOf(onlyCaustics), lookupOld = lookupOf(withDirect);
  const render::Image now = render::renderImage(scene, tracer, lookupNew.get(), renderOptions(true, true, 4));
  const render::Image old = render::renderImage(scene, tracer, lookupOld.get(), renderOptions(true, true, 4, true));
  // Without the stored flag the old grid's direct light is added twice: the test can fail.
  const render::Image twice = render::renderImage(scene, tracer, lookupOld.get(), renderOptions(true, true, 4));
  const render::PinholeCamera camera(scene.camera);
  double sumNow = 0.0, sumOld = 0.0, sumTwice = 0.0;
  std::vector<double> rel;
  for (int y = 0; y < camera.height(); ++y)
    for (int x = 0; x < camera.width(); ++x) {
      const render::Ray ray = camera.rayThrough(x + 0.5, y + 0.5);
      double t0, t1;
      if (!chord(ray.origin, ray.direction, Vec3(0.0), 1.0, t0, t1) || t1 - t0 < 0.2) continue;
      double a = 0.0, b = 0.0, c2 = 0.0;
      for (int c = 0; c < 3; ++c) a += now.pixel(x, y)[c], b += old.pixel(x, y)[c], c2 += twice.pixel(x, y)[c];
      sumNow += a, sumOld += b, sumTwice += c2;
      if (b > 0.0) rel.push_back(std::abs(a / b - 1.0));
    }
  ASSERT_GT(rel.size(), 100u);
  std::sort(rel.begin(), rel.end());
  const double median = rel[rel.size() / 2];
  std::printf("[ measured ] in-scattered over %zu fog pixels: default %.6g vs store-direct %.6g (%+.3f%%), per pixel median "
              "%.2f%%, 90th percentile %.2f%%; direct added twice %+.1f%%\n",
              rel.size(), sumNow, sumOld, 100.0 * (sumNow / sumOld - 1.0), 100.0 * median, 100.0 * rel[rel.size() * 9 / 10],
              100.0 * (sumTwice / sumOld - 1.0));
  EXPECT_NEAR(sumNow, sumOld, 0.03 * sumOld);
  EXPECT_LT(median, 0.05);
  EXPECT_GT(sumTwice, 1.2 * sumOld) << "the stored direct light must matter";

  bench::PhotonOptions po;
  po.photonCount = 400000;
  po.seed = 3;
  const bake::BakeResult photons = bench::bakePhotons(scene, tracer, po, nullptr);
  const double beams = fluenceIntegral(onlyCaustics, h), tracks = fluenceIntegral(photons, h);
  std::printf("[ measured ] fluence integral: beams %.6g, photons %.6g W m (%+.2f%%); store-direct beams %.6g\n", beams, tracks,
              100.0 * (beams / tracks - 1.0), fluenceIntegral(withDirect, h));
  EXPECT_NEAR(beams, tracks, 0.03 * tracks);
}

// Seeded random scenes: a diffuse floor, one or two fog volumes bounded by interface spheres or
// boxes (random homogeneous coefficients and g), a glass sphere in or beside one, a point light
// inside a volume or outside all. The default bake rendered by the default renderer, and the
// store-direct bake rendered with its flag, are the same light split differently between grid and
// renderer: their images (sums over all pixels, fog and floor, the floor inside the grid bounds)
// agree within 3% (the grid's box filter, receiver band and first-order HG expansion against the
// renderer's closed forms; measured -2.0% to +0.8%),
// no value is NaN/Inf, and the default grid's fluence integral is at most the store-direct one's
// (its light is a subset) and lower wherever the light starts outside a volume it lights.
TEST(BoundedFog, RandomScenesRenderTheSameWithAndWithoutStoredDirectLight) {
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    std::mt19937_64 rng(seed * 7919);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const bool lightInside = seed % 2 == 0;
    const Vec3 centre(0.4 * (u(rng) - 0.5), 0.4 * (u(rng) - 0.5), 0.9 + 0.2 * u(rng));
    const double radius = 0.6 + 0.2 * u(rng);
    const Vec3 light = lightInside ? centre + Vec3(0.1 * u(rng), 0.1 * u(rng), 0.3 * radius)
                                   : Vec3(0.6 * (u(rng) - 0.5), 0.6 * (u(rng) - 0.5), 2.4 + 0.4 * u(rng));
    const bool box = seed % 3 == 0;
    Json volume = {{"name", "volume"}, {"material", "boundary"}, {"medium", "fog"}};
    if (box) {
      volume["type"] = "box";
      volume["min"] = vec(centre - Vec3(radius));
      volume["max"] = vec(centre + Vec3(radius));
    } else {
      volume["type"] = "sphere";
      volume["center"] = vec(centre);
      volume["radius"] = radius;
    }
    const Vec3 glass = centre + Vec3(0.2 * (u(rng) - 0.5), 0.2 * (u(rng) - 0.5), -0.35 * radius);
    Json shapes = Json::array({volume,
                               {{"name", "glass"}, {"type", "sphere"}, {"center", vec(glass)}, {"radius", 0.2}, {"material", "glass"}},
                               {{"name", "floor"}, {"type", "quad"}, {"corner", {-1.45, -1.45, 0}}, {"edge1", {2.9, 0, 0}}, {"edge2", {0, 2.9, 0}}, {"material", "floor"}}});
    if (seed >= 4)  // a second, smaller fog box off to the side
      shapes.push_back({{"name", "smoke"}, {"type", "box"}, {"min", {1.1, -0.3, 0.1}}, {"max", {1.45, 0.3, 0.7}}, {"material", "boundary"}, {"medium", "smoke"}});
    const Json j = {
        {"version", 2},
        {"lights", Json::array({{{"position", vec(light)}, {"intensity", 8.0}}})},
        {"media", Json::array({{{"name", "fog"}, {"sigma_a", test::rgb(test::randomRgb(rng, 0.05, 0.3))}, {"sigma_s", test::rgb(test::randomRgb(rng, 0.2, 0.8))}, {"g", 0.6 * (u(rng) - 0.5)}},
                               {{"name", "smoke"}, {"sigma_a", 0.3}, {"sigma_s", 0.9}, {"g", -0.2}}})},
        {"materials", Json::array({{{"name", "boundary"}, {"type", "interface"}},
                                   {{"name", "glass"}, {"type", "dielectric"}, {"ior", 1.5}},
                                   {{"name", "floor"}, {"type", "diffuse"}, {"albedo", {0.7, 0.7, 0.7}}}})},
        {"shapes", shapes},
        {"camera", {{"eye", {0.3, -4.0, 1.4}}, {"look_at", {0.2, 0, 0.8}}, {"up", {0, 0, 1}}, {"fov_y_degrees", 45}, {"width", 24}, {"height", 18}}},
        {"bake", {{"voxel_size", 0.05}, {"light_image_resolution", 24}, {"light_image_max_level", 1}, {"max_specular_events", 4},
                  {"bounds", {{"min", {-1.5, -1.5, -0.1}}, {"max", {1.5, 1.5, 2.0}}}}}},
        {"render", {{"samples_per_pixel", 2}, {"background", {0, 0, 0}}}}};
    const Scene scene = parseScene(j.dump(), "random_fog_" + std::to_string(seed) + ".json");
    Json js = j;
    js["bake"]["store_direct_light_in_media"] = true;
    const Scene stored = parseScene(js.dump(), "random_fog_stored.json");
    const RayTracer tracer(scene);
    const bake::BakeResult a = test::bakeQuietly(scene), b = test::bakeQuietly(stored);
    const auto la = lookupOf(a), lb = lookupOf(b);
    render::RenderStats sa, sb;
    const render::Image ia = render::renderImage(scene, tracer, la.get(), renderOptions(true, true, 2), &sa);
    const render::Image ib = render::renderImage(scene, tracer, lb.get(), renderOptions(true, true, 2, true), &sb);
    double suma = 0.0, sumb = 0.0;
    for (size_t i = 0; i < ia.rgb.size(); ++i) {
      ASSERT_TRUE(std::isfinite(ia.rgb[i]) && std::isfinite(ib.rgb[i]));
      suma += ia.rgb[i], sumb += ib.rgb[i];
    }
    EXPECT_EQ(sa.nonFiniteSamples + sb.nonFiniteSamples, 0u);
    const double fa = fluenceIntegral(a, 0.05), fb = fluenceIntegral(b, 0.05);
    std::printf("[ measured ] seed %llu (%s, light %s): image %.6g vs stored %.6g (%+.2f%%); voxels %llu vs %llu; fluence "
                "integral %.4g vs %.4g\n",
                (unsigned long long)seed, box ? "box" : "ball", lightInside ? "inside" : "outside", suma, sumb,
                100.0 * (suma / sumb - 1.0), (unsigned long long)a.stats.activeVoxels, (unsigned long long)b.stats.activeVoxels,
                fa, fb);
    EXPECT_GT(sumb, 0.0);
    EXPECT_NEAR(suma, sumb, 0.03 * sumb) << "seed " << seed;
    EXPECT_LE(fa, fb * (1.0 + 1e-3)) << "seed " << seed;
    if (!lightInside) {
      EXPECT_LT(fa, 0.9 * fb) << "seed " << seed;
    }
  }
}

}  // namespace
}  // namespace caustic
