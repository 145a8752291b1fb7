// Stress suite (issue part 5): seeded random scenes, many of them cheap, written as scene JSON and
// read back through parseScene (so the loader, its transforms and the OBJ reader are exercised
// too), then baked twice (1 thread and 2 threads; once, with 2 threads, under AddressSanitizer).
//
// Scene families (one TEST each; every family also spans the scene scales): random spheres,
// ellipsoids, boxes and OBJ meshes of random sizes, positions and IORs in [1.0001, 3]; mirrors
// (corridors, closed mirror boxes, mirror spheres); glass inside glass; touching and coincident
// surfaces; lights inside glass; lights on a surface; grazing incidence; degenerate and needle
// triangles (through OBJ files, and directly in the scene model where the loader cannot drop
// them). In every family 20% of the dielectrics disperse (issue 14) and 15% of the scenes fill the
// air with a fog (issue 13). Lights are point lights, or (except where a light sits inside glass) 15% spots aimed
// near the scene's centre with random cones and 15% directional lights from random directions. Every scene is built in unit coordinates and multiplied by a scale s: the first two
// scenes of a family use s = 1e-3 and s = 1e4, the others s log-uniform in [1e-3, 1e4] (plus a
// random offset of the whole scene).
//
// Checked for every scene:
//  * no exception; the only expected one is the documented InputError for a mesh whose triangles
//    all have zero area (docs/scene-format.md), which those scenes must raise;
//  * every active value of fluence, fluence_rgb and flux is finite; fluence and fluence_rgb are
//    >= 0 (sums of E = I dOmega T / dA >= 0); fluence = mean of fluence_rgb and |flux| <= fluence
//    (|sum E d| <= sum E), both within float rounding (kGridRelTol); no active voxel lies outside
//    the grid bounds the bake reports;
//  * power, four bounds (all upper bounds on what the grids carry):
//    (P1) stats.specularPowerW + stats.incoherentPowerW <= emittedPowerW (1 + 1e-9). The baker
//         attributes each light-image triangle's power I dOmega times the terminal throughput of
//         each of its vertices' paths to beams or to "incoherent"; the triangles tile at most the
//         sphere of directions and at each dielectric split R + T = 1, mirrors reflect <= 1, so
//         the sum cannot exceed the emitted power. A Fresnel R + T > 1 bug, a path counted twice
//         or light-image triangles that overlap break it. For a light strictly inside a closed
//         lossless glass sphere (no mirror losses) every direction is specular, so the sum must
//         also be >= emittedPowerW (1 - kEnclosedLossTol): power is not lost either. A spot's
//         falloff, interpolated linearly across each triangle, may add up to a bound derived at
//         the check (found: 0.14% over at light_image_resolution 15 with a 26-69 degree ramp); the
//         emitted power of spots and suns is LightEmitter::emittedPowerW. (P3) is left out for
//         scenes with spots or suns (its Monte Carlo emits from points over the whole sphere).
//    (P2) track-length bound, by physics: sum(fluence) h^3 = sum_b Phi_b * (length of beam b in
//         the grid) (DESIGN.md), every path has at most max_specular_events sections, each a
//         straight segment inside the grid box (length <= its diagonal D), and the total power
//         of the paths at one depth is <= emitted. So sum(fluence) h^3 <= emitted * events * D.
//         Loose (observed ratios <= 0.22): it catches gross creation (runaway deposits) only.
//    (P3) the same integral estimated independently: a fixed-seed stratified Monte Carlo over
//         the sphere of directions (64^2 per light) follows the same specular paths with the
//         project's RayTracer and optics (reflect, splitAtDielectric) and sums Phi * (segment
//         length clipped to the grid box), each segment of a path tree once. Beams and their
//         voxels can only lose power against it (incoherent triangles, the narrow band), so
//         sum(fluence) h^3 <= kTrackLengthSlack * MC + 5 sigma_MC (used where >= 200 directions
//         reach the grid specularly). Tight enough to catch a double deposition (2x) that P2
//         misses - it found one (SharedSectionDepositedOnce below); the 1.3 slack covers the
//         light-image discretisation and the voxel-centre sampling of beam outlines (observed
//         ratios <= 0.97 on full-volume scenes).
//    (P4) sum(fluence) h^3 <= kSectionSlack * stats.trackLengthPowerWm, the baker's own sum
//         of Phi * length over the sections it rasterized: the rasterizer may not put more into
//         the voxels than the sections carry (works for small objects too, where P3 is skipped).
//  * determinism: the 1-thread and 2-thread bakes are compared voxel by voxel (same active
//    voxels, same bits; not under AddressSanitizer, kCompareThreadCounts). Bit equality is
//    required (kRequireBitIdentical). Each family prints a summary line (scenes, bit-identical
//    count, largest ratio to each bound, seconds).
//
// Seeds (issue 31, tools/soak): scene i of a family (i = 0, 1, ...) uses seed seedBase * 1000 + i
// for i < 1000 and seedBase * 10^9 + i above (seedFor), so every family's scenes are distinct.
// By default each family runs scenes 0 .. kScenesPerFamily - 1. The environment variable
// CAUSTICS_STRESS_SEEDS=FIRST:COUNT runs scenes FIRST .. FIRST + COUNT - 1 instead, and then each
// scene also prints a "stress-scene: begin ..." line before and a "stress-scene: end ... ok|FAILED"
// line after it (family, index, seed, lights, fog, dispersion), which tools/soak reads. Scenes that
// failed a soak are kept in tests/data/soak_regressions/ (one file each: family, index, seed) and
// replayed by StressScenes.SoakRegressions on every run.
#include "bake/baker.h"
#include "bake/light_emitter.h"
#include "bake/spectral_response.h"
#include "scene/errors.h"
#include "scene/optics.h"
#include "scene/ray_tracer.h"
#include "scene/scene.h"
#include "scene/scene_gltf.h"
#include "scene/scene_json.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <type_traits>
#include <unistd.h>
#include <vector>

#if defined(__SANITIZE_ADDRESS__)
#define CAUSTIC_STRESS_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define CAUSTIC_STRESS_SANITIZED 1
#endif
#endif
#ifndef CAUSTIC_STRESS_SANITIZED
#define CAUSTIC_STRESS_SANITIZED 0
#endif

namespace caustic {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

// Scenes per family: 10 families. Under AddressSanitizer (about 5x slower) fewer.
constexpr int kScenesPerFamily = CAUSTIC_STRESS_SANITIZED ? 6 : 24;
constexpr double kMinScale = 1e-3, kMaxScale = 1e4;
constexpr double kMinIor = 1.0001, kMaxIor = 3.0;
// Light image cells x 4^level x max_specular_events per scene (resolution is lowered to fit).
constexpr double kCostBudget = 1600.0;
// Float accumulation: values are sums of up to ~1e5 float terms in different orders per grid.
constexpr double kGridRelTol = 1e-3;
// (P1) rounding of the double sums; (P1') loss allowed for a light inside a glass sphere:
// branches below the tracer's minimum throughput (1e-6, at most 2^8 leaves) and vertex rays
// that graze the sphere numerically.
constexpr double kPowerRelTol = 1e-9;
constexpr double kEnclosedLossTol = 1e-2;
// (P3) slack on the Monte Carlo track-length estimate (see the header).
constexpr double kTrackLengthSlack = 1.3;
// Monte Carlo directions per light: kStrata^2 stratified. The estimate is used only when at least
// kMinContributingSamples of them reach the grid through a specular path (small or far objects
// are left to P1 and P2).
constexpr int kStrata = 64;
constexpr uint64_t kMinContributingSamples = 200;
// (P4) slack on the baker's section track length: it takes a section's length in the grid as the
// mean of its three rays' lengths, exact for narrow beams but not for wide ones (light image 8)
// cut by the grid boundary or converging; observed up to 1.31. A 2x double deposition fails.
constexpr double kSectionSlack = 1.5;
// Determinism across thread counts: bit equality is what the baker promises. Checked in the
// Release suite (24 scenes per family) and by tools/soak; under AddressSanitizer each scene is
// baked once, with 2 threads (the concurrent code is what ASan should see), since the second bake
// adds no memory-safety coverage and was half of the sanitizer stage's stress time (issue 31, CI
// within 40 minutes: StressScenes.LightInsideGlass 312 s of ASan test time at stop 43).
constexpr bool kCompareThreadCounts = !CAUSTIC_STRESS_SANITIZED;
constexpr bool kRequireBitIdentical = true;
// Used only if kRequireBitIdentical is false: relative to the voxel's fluence.
constexpr double kThreadRelTol = 1e-5;

// ---------------------------------------------------------------------------------------------
// Random numbers (std::mt19937_64, fixed seeds)

class Rng {
 public:
  explicit Rng(uint64_t seed) : engine_(seed) {}
  double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(engine_); }
  double logUniform(double a, double b) { return std::exp(uniform(std::log(a), std::log(b))); }
  int integer(int a, int b) { return std::uniform_int_distribution<int>(a, b)(engine_); }
  bool chance(double p) { return uniform(0.0, 1.0) < p; }
  Vec3 inBox(double r) { return Vec3(uniform(-r, r), uniform(-r, r), uniform(-r, r)); }
  Vec3 inBox(const Vec3& lo, const Vec3& hi) {
    return Vec3(uniform(lo.x(), hi.x()), uniform(lo.y(), hi.y()), uniform(lo.z(), hi.z()));
  }
  Vec3 unitVector() {
    const double z = uniform(-1.0, 1.0), phi = uniform(0.0, 2.0 * M_PI), r = std::sqrt(1.0 - z * z);
    return Vec3(r * std::cos(phi), r * std::sin(phi), z);
  }
  // IOR in [1.0001, 3]: the end points, values just above 1, and uniform ones.
  double ior() {
    switch (integer(0, 5)) {
      case 0: return kMinIor;
      case 1: return kMaxIor;
      case 2: return logUniform(kMinIor, 1.01);
      default: return uniform(kMinIor, kMaxIor);
    }
  }

 private:
  std::mt19937_64 engine_;
};

Json jsonVec(const Vec3& v) { return Json::array({v.x(), v.y(), v.z()}); }

// ---------------------------------------------------------------------------------------------
// Scene builder: shapes are given in unit coordinates; world = scale * (unit + offset).

struct GeneratedScene {
  Json doc;
  bool expectInputError = false;   // documented rejection (a mesh with only zero-area triangles)
  bool lightInsideLosslessGlass = false;  // (P1') applies
  std::function<void(Scene&)> editModel;  // applied after parsing (shapes the loader would refuse)
  std::string note;                // what the generator built, for messages
};

class Builder {
 public:
  Builder(Rng& rng, double scale, const fs::path& dir) : rng_(rng), s_(scale), dir_(dir) {
    offset_ = rng.chance(0.5) ? rng.inBox(3.0) : Vec3(0.0);
  }
  double scale() const { return s_; }
  Vec3 world(const Vec3& unit) const { return (unit + offset_) * s_; }
  Rng& rng() { return rng_; }

  std::string diffuse() { return material({{"type", "diffuse"}, {"albedo", jsonVec(Vec3(rng_.uniform(0, 1)))}}); }
  std::string mirror(double reflectance = -1.0) {
    if (reflectance < 0.0) reflectance = rng_.chance(0.3) ? 1.0 : rng_.uniform(0.0, 1.0);
    Vec3 r(reflectance);
    if (rng_.chance(0.3)) r = Vec3(rng_.uniform(0, 1), rng_.uniform(0, 1), reflectance);
    maxMirrorLoss_ = std::max(maxMirrorLoss_, 1.0 - std::min({r.x(), r.y(), r.z()}));
    return material({{"type", "mirror"}, {"reflectance", jsonVec(r)}});
  }
  // A dielectric; 20% of them disperse (issue 14: an Abbe number in [15, 90] with the index as
  // n_d, glTF's model), where the index allows it (> 1).
  std::string glass(double ior = -1.0) {
    Json m = {{"type", "dielectric"}, {"ior", ior > 0 ? ior : rng_.ior()}};
    if (m["ior"].get<double>() > 1.0 && rng_.chance(0.2)) m["dispersion"] = {{"abbe", rng_.uniform(15.0, 90.0)}};
    return material(m);
  }
  // Mirror, glass or diffuse, mostly specular.
  std::string anyMaterial() {
    const double u = rng_.uniform(0, 1);
    return u < 0.3 ? mirror() : u < 0.85 ? glass() : diffuse();
  }
  bool lossyMirrors() const { return maxMirrorLoss_ > 0.0; }

  // A point light at worldPos; where other types are allowed, 15% of the time a spot there
  // aimed near the scene's centre (outer cone 5-90 degrees) and 15% a directional light from a
  // random direction (issue 15, item 2: lights off every axis).
  bool pointLightsOnly = false;
  void light(const Vec3& worldPos) {
    double intensity = rng_.logUniform(0.1, 1000.0);
    if (rng_.chance(0.03)) intensity = 0.0;
    Json l = {{"position", jsonVec(worldPos)}, {"intensity", intensity}};
    const double type = pointLightsOnly ? 1.0 : rng_.uniform(0, 1);
    if (type < 0.15) {
      Vec3 axis = world(Vec3(0.0)) - worldPos + rng_.unitVector() * (0.3 * s_);
      if (!(axis.length() > 1e-6 * s_)) axis = Vec3(0, 0, -1);
      const double outer = rng_.uniform(5.0, 90.0);
      l = {{"type", "spot"}, {"position", jsonVec(worldPos)}, {"direction", jsonVec(axis)}, {"intensity", intensity},
           {"outer_cone_angle", outer}, {"inner_cone_angle", rng_.uniform(0.0, 0.95) * outer}};
    } else if (type < 0.3) {
      l = {{"type", "directional"}, {"direction", jsonVec(rng_.unitVector())}, {"irradiance", intensity}};
    }
    if (rng_.chance(0.4)) l["colour"] = jsonVec(Vec3(rng_.uniform(0, 1), rng_.uniform(0, 1), rng_.chance(0.2) ? 0.0 : 1.0));
    lights_.push_back(l);
  }
  void lightAtUnit(const Vec3& unit) { light(world(unit)); }

  void sphere(const Vec3& c, double r, const std::string& m, bool allowEllipsoid = true) {
    if (allowEllipsoid && rng_.chance(0.2)) {  // an ellipsoid through the transform
      const Vec3 axes(rng_.uniform(0.5, 1.5), rng_.uniform(0.5, 1.5), rng_.uniform(0.5, 1.5));
      shapes_.push_back({{"type", "sphere"}, {"material", m}, {"center", jsonVec(Vec3(0.0))}, {"radius", r},
                         {"transform", {{"scale", jsonVec(axes * s_)}, {"rotate", randomRotation()}, {"translate", jsonVec(world(c))}}}});
      return;
    }
    shapes_.push_back({{"type", "sphere"}, {"material", m}, {"center", jsonVec(world(c))}, {"radius", r * s_}});
  }
  // Box [lo, hi] (unit space), axis-aligned or turned by a random rotation about its centre.
  void box(const Vec3& lo, const Vec3& hi, const std::string& m, bool rotated = false) {
    if (!rotated) {
      shapes_.push_back({{"type", "box"}, {"material", m}, {"min", jsonVec(world(lo))}, {"max", jsonVec(world(hi))}});
      return;
    }
    const Vec3 c = (lo + hi) * 0.5, half = (hi - lo) * 0.5;
    shapes_.push_back({{"type", "box"}, {"material", m}, {"min", jsonVec(-half)}, {"max", jsonVec(half)},
                       {"transform", {{"scale", s_}, {"rotate", randomRotation()}, {"translate", jsonVec(world(c))}}}});
  }
  void quad(const Vec3& corner, const Vec3& e1, const Vec3& e2, const std::string& m) {
    shapes_.push_back({{"type", "quad"}, {"material", m}, {"corner", jsonVec(world(corner))},
                       {"edge1", jsonVec(e1 * s_)}, {"edge2", jsonVec(e2 * s_)}});
  }
  // An OBJ file (unit coordinates about its own origin), placed with scale * size, a random
  // rotation and the translation to `c`.
  void mesh(const std::string& objText, const Vec3& c, double size, const std::string& m) {
    const std::string name = "mesh" + std::to_string(meshCount_++) + ".obj";
    std::ofstream(dir_ / name) << objText;
    Json xf = {{"scale", size * s_}, {"translate", jsonVec(world(c))}};
    if (rng_.chance(0.7)) xf["rotate"] = randomRotation();
    if (rng_.chance(0.1)) xf["scale"] = jsonVec(Vec3(-size * s_, size * s_, size * s_));  // mirrored
    shapes_.push_back({{"type", "mesh"}, {"material", m}, {"file", name}, {"transform", xf}});
  }
  void floor(double z = -1.0) { quad(Vec3(-1.5, -1.5, z), Vec3(3, 0, 0), Vec3(0, 3, 0), diffuse()); }

  Json randomRotation() { return {{"axis", jsonVec(rng_.unitVector())}, {"degrees", rng_.uniform(-180, 180)}}; }

  // The whole document, with cheap random bake settings and explicit bounds scaled with s.
  Json finish(bool adaptiveLightImage) {
    Vec3 lo(-1.1, -1.1, -1.05), hi(1.1, 1.1, 1.1);
    for (int a = 0; a < 3; ++a) {
      lo[a] += rng_.uniform(-0.1, 0.1);
      hi[a] += rng_.uniform(-0.1, 0.1);
    }
    if (rng_.chance(0.2)) {  // bounds that cut through the objects
      const Vec3 c = rng_.inBox(0.5);
      const Vec3 half(rng_.uniform(0.3, 0.8), rng_.uniform(0.3, 0.8), rng_.uniform(0.3, 0.8));
      lo = c - half;
      hi = c + half;
    }
    const Vec3 extent = hi - lo;
    const double longest = std::max({extent.x(), extent.y(), extent.z()});
    // Cost: light-image cells x 4^level x max_specular_events (resolution, then the level, lowered
    // to fit kCostBudget), and voxels per axis (fewer for long paths: thin and focused beams are
    // split into beamlets about a quarter voxel apart, so their cost grows with the voxel count).
    const int events = rng_.chance(0.05) ? 0 : rng_.integer(1, 8);
    int level = adaptiveLightImage && rng_.chance(0.4) ? 1 : 0;
    int resolution = rng_.integer(8, 24);
    const auto cost = [&] { return double(resolution) * resolution * (1 << (2 * level)) * std::max(1, events); };
    while (resolution > 8 && cost() > kCostBudget) --resolution;
    if (cost() > kCostBudget) level = 0;
    const double voxel = longest / rng_.integer(16, events <= 3 ? 40 : 28);  // <= 40^3 = 64000 voxels
    Json bake = {{"bounds", {{"min", jsonVec(world(lo))}, {"max", jsonVec(world(hi))}}},
                 {"voxel_size", voxel * s_},
                 {"light_image_resolution", resolution},
                 {"max_specular_events", events},
                 {"receiver_extension_voxels", rng_.uniform(0.0, 3.0)},
                 {"narrow_band_voxels", rng_.chance(0.5) ? 0.0 : rng_.uniform(1.0, 3.0)}};
    if (level > 0) bake["light_image_max_level"] = level;
    if (lights_.empty()) lightAtUnit(Vec3(0.0, 0.0, 0.9));
    Json doc = {{"version", 3},
                {"lights", lights_},
                {"materials", materials_},
                {"shapes", shapes_},
                {"camera", {{"eye", jsonVec(world(Vec3(0, -4, 2)))}, {"look_at", jsonVec(world(Vec3(0.0)))},
                            {"fov_y_degrees", 40}, {"width", 64}, {"height", 48}}},
                {"bake", bake}};
    // 15% of the scenes fill the air with a fog (issue 13): optical depth 0.05 to 1.5 across the
    // unit scene at every scale (coefficients per scene unit, so divided by s), any anisotropy.
    // Drawn last, so the rest of the scene is what it was without it.
    if (rng_.chance(0.15)) {
      const double a = rng_.uniform(0.0, 0.25) / s_, sc = rng_.uniform(0.02, 0.5) / s_;
      doc["media"] = Json::array({{{"name", "fog"}, {"sigma_a", a}, {"sigma_s", sc}, {"g", rng_.uniform(-0.8, 0.8)}}});
      doc["medium"] = "fog";
    }
    return doc;
  }

 private:
  std::string material(Json m) {
    const std::string name = "m" + std::to_string(materials_.size());
    m["name"] = name;
    materials_.push_back(m);
    return name;
  }
  Rng& rng_;
  double s_;
  fs::path dir_;
  Vec3 offset_{0.0};
  Json lights_ = Json::array(), materials_ = Json::array(), shapes_ = Json::array();
  int meshCount_ = 0;
  double maxMirrorLoss_ = 0.0;
};

// ---------------------------------------------------------------------------------------------
// OBJ meshes (unit size about the origin)

std::string objText(const std::vector<Vec3>& v, const std::vector<std::array<int, 3>>& f,
                    const std::vector<Vec3>& normals = {}) {
  std::ostringstream o;
  o.precision(9);
  for (const Vec3& p : v) o << "v " << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
  for (const Vec3& n : normals) o << "vn " << n.x() << ' ' << n.y() << ' ' << n.z() << '\n';
  for (const auto& t : f) {
    o << 'f';
    for (int k = 0; k < 3; ++k) {
      o << ' ' << t[k] + 1;
      if (!normals.empty()) o << "//" << t[k] + 1;
    }
    o << '\n';
  }
  return o.str();
}

// Orients every face of a star-shaped closed mesh outwards (about the origin).
void orientOutwards(const std::vector<Vec3>& v, std::vector<std::array<int, 3>>& f) {
  for (auto& t : f) {
    const Vec3 n = (v[t[1]] - v[t[0]]).cross(v[t[2]] - v[t[0]]);
    if (n.dot(v[t[0]] + v[t[1]] + v[t[2]]) < 0.0) std::swap(t[1], t[2]);
  }
}

// A jittered icosahedron (closed, star-shaped), optionally smooth shaded.
std::string icosahedronObj(Rng& rng, double jitter, bool smooth) {
  const double p = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Vec3> v = {{-1, p, 0}, {1, p, 0}, {-1, -p, 0}, {1, -p, 0}, {0, -1, p}, {0, 1, p},
                         {0, -1, -p}, {0, 1, -p}, {p, 0, -1}, {p, 0, 1}, {-p, 0, -1}, {-p, 0, 1}};
  std::vector<std::array<int, 3>> f = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                       {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
                                       {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  for (Vec3& q : v) q = normalized(q) * (1.0 + rng.uniform(-jitter, jitter));
  orientOutwards(v, f);
  std::vector<Vec3> normals;
  if (smooth)
    for (const Vec3& q : v) normals.push_back(normalized(q));
  return objText(v, f, normals);
}

// A random tetrahedron around the origin.
std::string tetrahedronObj(Rng& rng) {
  std::vector<Vec3> v = {{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
  for (Vec3& q : v) q = q * 0.6 + rng.inBox(0.25);
  std::vector<std::array<int, 3>> f = {{0, 1, 2}, {0, 1, 3}, {0, 2, 3}, {1, 2, 3}};
  orientOutwards(v, f);
  return objText(v, f);
}

// An open soup of random triangles.
std::string soupObj(Rng& rng, int count) {
  std::vector<Vec3> v;
  std::vector<std::array<int, 3>> f;
  for (int i = 0; i < count; ++i) {
    const Vec3 c = rng.inBox(0.7);
    for (int k = 0; k < 3; ++k) v.push_back(c + rng.inBox(0.3));
    f.push_back({3 * i, 3 * i + 1, 3 * i + 2});
  }
  return objText(v, f);
}

// Degenerate and needle triangles around one ordinary triangle (unless `onlyDegenerate`):
// repeated vertices, collinear vertices, needles (aspect ~1e5) and slivers at every angle.
std::string degenerateObj(Rng& rng, bool onlyDegenerate) {
  std::vector<Vec3> v;
  std::vector<std::array<int, 3>> f;
  auto tri = [&](const Vec3& a, const Vec3& b, const Vec3& c) {
    const int i = int(v.size());
    v.push_back(a), v.push_back(b), v.push_back(c);
    f.push_back({i, i + 1, i + 2});
  };
  const int count = rng.integer(3, 12);
  for (int i = 0; i < count; ++i) {
    const Vec3 a = rng.inBox(0.8), b = rng.inBox(0.8);
    // Only exact duplicates stay degenerate after the OBJ's decimal text and single precision.
    switch (onlyDegenerate ? 2 * rng.integer(0, 1) : rng.integer(0, 5)) {
      case 0: tri(a, a, b); break;                              // repeated vertex
      case 1: tri(a, b, a + (b - a) * rng.uniform(-1, 2)); break;  // collinear (up to rounding)
      case 2: tri(a, b, b); break;                              // repeated vertex
      case 3: {                                                 // needle
        Vec3 t, u;
        orthonormalBasis(normalized(b - a), t, u);
        tri(a, b, b + t * (1e-5 * (b - a).length()));
        break;
      }
      case 4: tri(a, b, (a + b) * 0.5 + rng.unitVector() * 1e-4); break;  // sliver
      default: tri(a, b, rng.inBox(0.8)); break;                // ordinary
    }
  }
  if (!onlyDegenerate) tri(Vec3(-0.5, -0.5, 0), Vec3(0.5, -0.5, 0.1), Vec3(0, 0.6, -0.1));
  return objText(v, f);
}

// ---------------------------------------------------------------------------------------------
// Families

using Family = void (*)(Builder&, GeneratedScene&);

void familySpheres(Builder& b, GeneratedScene& g) {
  Rng& r = b.rng();
  b.floor();
  for (int i = r.integer(1, 6); i > 0; --i) b.sphere(r.inBox(0.7), r.logUniform(0.02, 0.6), b.anyMaterial());
  for (int i = r.integer(1, 3); i > 0; --i) b.lightAtUnit(r.inBox(Vec3(-0.9, -0.9, 0.3), Vec3(0.9, 0.9, 1.0)));
  g.note = "random spheres and ellipsoids";
}

void familyBoxes(Builder& b, GeneratedScene& g) {
  Rng& r = b.rng();
  b.floor();
  for (int i = r.integer(1, 6); i > 0; --i) {
    const Vec3 c = r.inBox(0.6), half(r.logUniform(0.01, 0.4), r.logUniform(0.01, 0.4), r.logUniform(0.01, 0.4));
    b.box(c - half, c + half, b.anyMaterial(), r.chance(0.6));
  }
  for (int i = r.integer(1, 2); i > 0; --i) b.lightAtUnit(r.inBox(Vec3(-0.9, -0.9, 0.4), Vec3(0.9, 0.9, 1.0)));
  g.note = "random boxes";
}

void familyMeshes(Builder& b, GeneratedScene& g) {
  Rng& r = b.rng();
  b.floor();
  for (int i = r.integer(1, 4); i > 0; --i) {
    std::string obj;
    switch (r.integer(0, 3)) {
      case 0: obj = icosahedronObj(r, r.uniform(0.0, 0.2), r.chance(0.5)); break;
      case 1: obj = tetrahedronObj(r); break;
      case 2: obj = soupObj(r, r.integer(1, 20)); break;
      default: obj = icosahedronObj(r, 0.0, true); break;
    }
    b.mesh(obj, r.inBox(0.6), r.logUniform(0.05, 0.5), b.anyMaterial());
  }
  for (int i = r.integer(1, 2); i > 0; --i) b.lightAtUnit(r.inBox(Vec3(-0.9, -0.9, 0.4), Vec3(0.9, 0.9, 1.0)));
  g.note = "random OBJ meshes (icosahedra flat and smooth, tetrahedra, triangle soups)";
}

void familyMirrors(Builder& b, GeneratedScene& g) {
  Rng& r = b.rng();
  b.floor();
  switch (r.integer(0, 2)) {
    case 0: {  // a corridor of two parallel mirrors, light between them
      const double w = r.uniform(0.1, 0.8);
      b.quad(Vec3(-w, -1, -1), Vec3(0, 2, 0), Vec3(0, 0, 2), b.mirror());
      b.quad(Vec3(w, -1, -1), Vec3(0, 0, 2), Vec3(0, 2, 0), b.mirror());
      b.lightAtUnit(Vec3(r.uniform(-w, w) * 0.9, r.uniform(-0.5, 0.5), r.uniform(-0.5, 0.9)));
      g.note = "mirror corridor";
      break;
    }
    case 1: {  // a closed mirror box with the light inside: bounces until max_specular_events
      const Vec3 half(r.uniform(0.2, 0.9), r.uniform(0.2, 0.9), r.uniform(0.2, 0.9));
      b.box(-half, half, b.mirror(), r.chance(0.5));
      b.lightAtUnit(r.inBox(0.15));
      if (r.chance(0.5)) b.sphere(r.inBox(0.1), r.uniform(0.02, 0.1), b.anyMaterial(), false);
      g.note = "light inside a closed mirror box";
      break;
    }
    default: {  // mirror spheres and quads
      for (int i = r.integer(1, 5); i > 0; --i) {
        if (r.chance(0.5)) b.sphere(r.inBox(0.6), r.logUniform(0.05, 0.5), b.mirror());
        else b.quad(r.inBox(0.6), r.unitVector() * r.uniform(0.1, 1), r.unitVector() * r.uniform(0.1, 1), b.mirror());
      }
      b.lightAtUnit(r.inBox(Vec3(-0.9, -0.9, 0.3), Vec3(0.9, 0.9, 1.0)));
      g.note = "mirror spheres and quads";
    }
  }
}

void familyNestedGlass(Builder& b, GeneratedScene& g) {
  Rng& r = b.rng();
  b.floor();
  const Vec3 c = r.inBox(0.3);
  double radius = r.uniform(0.3, 0.6);
  const int levels = r.integer(2, 4);
  for (int i = 0; i < levels; ++i) {
    const std::string m = b.glass();
    if (r.chance(0.3)) b.box(c - Vec3(radius * 0.7), c + Vec3(radius * 0.7), m, r.chance(0.5));  // a box inside the previous
    else b.sphere(c + (i ? r.inBox(0.1 * radius) : Vec3(0.0)), radius, m, false);
    radius *= r.uniform(0.3, 0.75);
  }
  b.lightAtUnit(r.chance(0.8) ? r.inBox(Vec3(-0.5, -0.5, 0.8), Vec3(0.5, 0.5, 1.0)) : c);
  g.note = std::to_string(levels) + " levels of glass inside glass";
}

void familyTouching(Builder& b, GeneratedScene& g) {
  Rng& r = b.rng();
  b.floor();
  switch (r.integer(0, 5)) {
    case 0: {  // stacked boxes sharing a face, standing on the floor
      const double w = r.uniform(0.1, 0.5), h1 = r.uniform(0.1, 0.6), h2 = r.uniform(0.1, 0.6);
      b.box(Vec3(-w, -w, -1), Vec3(w, w, -1 + h1), b.anyMaterial());
      b.box(Vec3(-w * 0.8, -w, -1 + h1), Vec3(w, w * 0.8, -1 + h1 + h2), b.anyMaterial());
      g.note = "stacked boxes sharing a face";
      break;
    }
    case 1: {  // coincident quads (same plane, same or opposite orientation, different materials)
      const Vec3 corner = r.inBox(0.5), e1 = r.unitVector() * 0.7, e2 = r.unitVector() * 0.7;
      b.quad(corner, e1, e2, b.anyMaterial());
      if (r.chance(0.5)) b.quad(corner, e1, e2, b.anyMaterial());
      else b.quad(corner, e2, e1, b.anyMaterial());
      g.note = "coincident quads";
      break;
    }
    case 2: {  // identical spheres
      const Vec3 c = r.inBox(0.4);
      const double rad = r.uniform(0.1, 0.5);
      b.sphere(c, rad, b.anyMaterial(), false);
      b.sphere(c, rad, b.anyMaterial(), false);
      g.note = "coincident spheres";
      break;
    }
    case 3: {  // sphere on the floor, and a sphere touching it
      const double r1 = r.uniform(0.1, 0.4), r2 = r.uniform(0.05, 0.4);
      const Vec3 c1(r.uniform(-0.3, 0.3), r.uniform(-0.3, 0.3), -1 + r1);
      b.sphere(c1, r1, b.anyMaterial(), false);
      b.sphere(c1 + r.unitVector() * (r1 + r2), r2, b.anyMaterial(), false);
      g.note = "tangent spheres on the floor";
      break;
    }
    case 4: {  // a sphere inscribed in a box (tangent to all six faces)
      const Vec3 c = r.inBox(0.3);
      const double rad = r.uniform(0.1, 0.5);
      b.box(c - Vec3(rad), c + Vec3(rad), b.anyMaterial());
      b.sphere(c, rad, b.anyMaterial(), false);
      g.note = "sphere inscribed in a box";
      break;
    }
    default: {  // a quad coincident with a box face, and the floor under the box
      const Vec3 lo(r.uniform(-0.5, 0), r.uniform(-0.5, 0), -1), hi = lo + Vec3(r.uniform(0.2, 0.6));
      b.box(lo, hi, b.anyMaterial());
      b.quad(Vec3(lo.x(), lo.y(), hi.z()), Vec3(hi.x() - lo.x(), 0, 0), Vec3(0, hi.y() - lo.y(), 0), b.anyMaterial());
      g.note = "quad coincident with a box face";
    }
  }
  for (int i = r.integer(1, 2); i > 0; --i) b.lightAtUnit(r.inBox(Vec3(-0.9, -0.9, 0.3), Vec3(0.9, 0.9, 1.0)));
}

void familyLightInsideGlass(Builder& b, GeneratedScene& g) {
  Rng& r = b.rng();
  b.pointLightsOnly = true;  // (P1') needs every direction of the light inside the glass
  b.floor();
  const Vec3 c = r.inBox(0.3);
  const double radius = r.uniform(0.2, 0.6);
  const int kind = r.integer(0, 3);
  if (kind == 0 || kind == 1) {  // a glass sphere (with a second glass sphere or box inside for kind 1)
    b.sphere(c, radius, b.glass(), false);
    if (kind == 1) {
      if (r.chance(0.5)) b.sphere(c + r.inBox(0.2 * radius), radius * 0.4, b.glass(), false);
      else b.box(c - Vec3(radius * 0.3), c + Vec3(radius * 0.3), b.glass(), true);
    }
    // Strictly inside, at least 5% of the radius from the surface.
    const Vec3 p = c + r.unitVector() * (radius * r.uniform(0.0, 0.95));
    b.lightAtUnit(p);
    g.lightInsideLosslessGlass = true;
    g.note = kind == 0 ? "light inside a glass sphere" : "light inside nested glass";
  } else if (kind == 2) {  // a glass box or mesh
    if (r.chance(0.5)) b.box(c - Vec3(radius), c + Vec3(radius), b.glass(), r.chance(0.5));
    else b.mesh(icosahedronObj(r, 0.1, r.chance(0.5)), c, radius, b.glass());
    b.lightAtUnit(c + r.inBox(0.3 * radius));
    g.note = "light inside a glass box or mesh";
  } else {  // two lights, both inside different glass objects, plus a mirror sphere
    b.sphere(c, radius, b.glass(), false);
    b.lightAtUnit(c + r.inBox(0.3 * radius));
    const Vec3 c2 = -c + Vec3(0, 0, 0.3);
    b.sphere(c2, 0.2, b.glass(), false);
    b.lightAtUnit(c2 + r.inBox(0.05));
    b.sphere(Vec3(0.7, 0.7, 0.0), 0.2, b.mirror());
    g.note = "two lights inside two glass spheres";
  }
}

void familyLightOnSurface(Builder& b, GeneratedScene& g) {
  Rng& r = b.rng();
  b.floor();
  const Vec3 c = r.inBox(0.3);
  const double radius = r.uniform(0.1, 0.5);
  switch (r.integer(0, 4)) {
    case 0: {  // on a sphere, in double precision (within an ulp of the surface)
      b.sphere(c, radius, b.anyMaterial(), false);
      b.light(b.world(c) + r.unitVector() * (radius * b.scale()));
      g.note = "light on a sphere";
      break;
    }
    case 1: {  // on the floor
      b.sphere(c, radius, b.anyMaterial());
      b.lightAtUnit(Vec3(r.uniform(-0.8, 0.8), r.uniform(-0.8, 0.8), -1.0));
      g.note = "light on the floor";
      break;
    }
    case 2: {  // at the centre of a box face, on an edge or at a corner
      const Vec3 lo = c - Vec3(radius), hi = c + Vec3(radius);
      b.box(lo, hi, b.anyMaterial());
      const int where = r.integer(0, 2);
      const Vec3 p = where == 0 ? Vec3(c.x(), c.y(), hi.z()) : where == 1 ? Vec3(c.x(), hi.y(), hi.z()) : hi;
      b.lightAtUnit(p);
      g.note = "light on a box face, edge or corner";
      break;
    }
    case 3: {  // on a mirror quad
      const Vec3 corner = r.inBox(0.4), e1(0.6, 0, 0), e2(0, 0.6, 0.2);
      b.quad(corner, e1, e2, b.mirror());
      b.lightAtUnit(corner + e1 * r.uniform(0, 1) + e2 * r.uniform(0, 1));
      b.sphere(r.inBox(0.6), 0.2, b.anyMaterial());
      g.note = "light on a mirror";
      break;
    }
    default: {  // on the shared face of two touching glass boxes
      b.box(c - Vec3(radius), c + Vec3(radius, radius, 0), b.glass());
      b.box(c - Vec3(radius, radius, 0), c + Vec3(radius), b.glass());
      b.lightAtUnit(c + Vec3(r.uniform(-radius, radius), r.uniform(-radius, radius), 0) * 0.5);
      g.note = "light on the shared face of two glass boxes";
    }
  }
}

void familyGrazing(Builder& b, GeneratedScene& g) {
  Rng& r = b.rng();
  b.floor();
  switch (r.integer(0, 3)) {
    case 0: {  // light in the plane of a mirror (and of a glass slab's top face)
      const double z = r.uniform(-0.5, 0.5);
      b.quad(Vec3(-0.5, -0.5, z), Vec3(1, 0, 0), Vec3(0, 1, 0), b.mirror());
      b.box(Vec3(0.6, -0.5, z - 0.1), Vec3(0.9, 0.5, z), b.glass());
      b.lightAtUnit(Vec3(-0.9, r.uniform(-0.5, 0.5), z));
      g.note = "light in the plane of a mirror and a slab face";
      break;
    }
    case 1: {  // a mirror nearly edge-on to the light (incidence 89.9 - 90 degrees)
      const double a = (90.0 - r.logUniform(1e-4, 0.1)) * M_PI / 180.0;
      const Vec3 e1(0, 1, 0), e2(std::cos(a), 0, std::sin(a));
      b.quad(Vec3(-0.2, -0.5, -0.3), e1, e2 * 0.8, b.mirror());
      b.lightAtUnit(Vec3(-0.2, 0.0, -0.3) + e2 * -0.5);
      g.note = "mirror edge-on to the light";
      break;
    }
    case 2: {  // a high-IOR slab far to the side of the light: grazing incidence and TIR
      b.box(Vec3(-0.9, -0.5, -0.6), Vec3(0.9, 0.5, -0.5), b.glass(r.uniform(2.0, kMaxIor)));
      b.lightAtUnit(Vec3(-0.9 - 1e-3, 0, -0.5 + r.logUniform(1e-6, 1e-2)));
      g.note = "grazing incidence on a glass slab";
      break;
    }
    default: {  // a far light (nearly parallel rays) grazing a sphere and a box
      b.sphere(Vec3(0, 0, -0.5), 0.4, b.anyMaterial());
      b.box(Vec3(-0.3, -0.3, -1), Vec3(0.3, 0.3, -0.1), b.anyMaterial());
      b.lightAtUnit(Vec3(r.uniform(-100, 100), r.uniform(-100, 100), -0.1 + r.uniform(-0.05, 0.05)));
      g.note = "far light grazing a sphere and a box";
    }
  }
}

void familyDegenerate(Builder& b, GeneratedScene& g) {
  Rng& r = b.rng();
  b.floor();
  const bool onlyDegenerate = r.chance(0.1);
  b.mesh(degenerateObj(r, onlyDegenerate), r.inBox(0.3), r.uniform(0.3, 1.0), b.anyMaterial());
  if (onlyDegenerate) {
    g.expectInputError = true;
    g.note = "OBJ mesh with only zero-area triangles (rejected)";
    return;
  }
  b.sphere(r.inBox(0.5), 0.15, b.anyMaterial());
  b.lightAtUnit(r.inBox(Vec3(-0.9, -0.9, 0.5), Vec3(0.9, 0.9, 1.0)));
  g.note = "OBJ mesh with degenerate and needle triangles";
  if (r.chance(0.5)) {
    // The same kinds in the scene model directly (bypassing the loader, which drops zero-area
    // triangles): the tracer and baker must cope with them too.
    const double s = b.scale();
    const Vec3 a = b.world(r.inBox(0.5)), d = b.world(r.inBox(0.5)) - a;
    const std::string glassName = b.glass();
    g.editModel = [a, d, s, glassName](Scene& scene) {
      int glass = -1;
      for (size_t i = 0; i < scene.materials.size(); ++i)
        if (scene.materials[i].name == glassName) glass = int(i);
      Shape shape;
      shape.name = "raw_degenerate";
      shape.kind = ShapeKind::TriangleMesh;
      shape.material = glass;
      Vec3 t, u;
      orthonormalBasis(normalized(d), t, u);
      shape.mesh.positions = {a, a + d, a + d * 0.5, a + d + t * (1e-12 * s), a + t * (0.3 * s), a + u * (0.3 * s)};
      shape.mesh.triangles = {{0, 1, 2}, {0, 0, 1}, {0, 1, 3}, {1, 0, 3}, {0, 4, 5}, {2, 2, 2}};
      scene.shapes.push_back(shape);
    };
    g.note += " (+ raw zero-area and 1e-12 needle triangles in the model)";
  }
}

struct FamilyInfo {
  const char* name;
  Family generate;
  uint64_t seedBase;
};

// ---------------------------------------------------------------------------------------------
// Checks

struct GridSums {
  double fluence = 0.0;  // sum of fluence over active voxels
  uint64_t voxels = 0;
};

template <typename GridT>
uint64_t countNonFinite(const GridT& grid) {
  uint64_t bad = 0;
  for (auto it = grid.cbeginValueOn(); it; ++it) {
    const auto v = *it;
    if constexpr (std::is_same_v<typename GridT::ValueType, float>) {
      if (!std::isfinite(v)) ++bad;
    } else {
      if (!std::isfinite(v.x()) || !std::isfinite(v.y()) || !std::isfinite(v.z())) ++bad;
    }
  }
  return bad;
}

// Grid invariants; returns the fluence sum.
GridSums checkGrids(const bake::BakeResult& r, const std::string& where) {
  GridSums sums;
  EXPECT_EQ(countNonFinite(*r.fluence), 0u) << where << ": non-finite fluence values";
  EXPECT_EQ(countNonFinite(*r.fluenceRgb), 0u) << where << ": non-finite fluence_rgb values";
  EXPECT_EQ(countNonFinite(*r.flux), 0u) << where << ": non-finite flux values";
  const auto rgb = r.fluenceRgb->getConstAccessor();
  const auto flux = r.flux->getConstAccessor();
  uint64_t negative = 0, rgbMismatch = 0, fluxTooLong = 0, missing = 0;
  std::string firstProblem;
  for (auto it = r.fluence->cbeginValueOn(); it; ++it) {
    const double phi = *it;
    const openvdb::Coord ijk = it.getCoord();
    ++sums.voxels;
    if (std::isfinite(phi)) sums.fluence += phi * double(it.getVoxelCount());
    openvdb::Vec3f c, f;
    if (!rgb.probeValue(ijk, c) || !flux.probeValue(ijk, f)) {
      ++missing;
      continue;
    }
    const double mean = (double(c.x()) + c.y() + c.z()) / 3.0;
    const double tol = kGridRelTol * std::abs(phi) + 1e-30;
    if (phi < 0.0 || c.x() < 0.0f || c.y() < 0.0f || c.z() < 0.0f) ++negative;
    if (std::abs(mean - phi) > tol) ++rgbMismatch;
    // In double: a float length squares the components, which underflows below about 1e-19 (a
    // tiny beam in a scene hundreds of units across) and turns the test into rounding noise.
    if (openvdb::Vec3d(f.x(), f.y(), f.z()).length() > phi + tol) ++fluxTooLong;
    if ((negative || rgbMismatch || fluxTooLong) && firstProblem.empty()) {
      std::ostringstream o;
      o << "voxel " << ijk << ": fluence " << phi << ", fluence_rgb " << c << ", flux " << f;
      firstProblem = o.str();
    }
  }
  EXPECT_EQ(negative, 0u) << where << ": negative fluence; first: " << firstProblem;
  EXPECT_EQ(rgbMismatch, 0u) << where << ": fluence != mean(fluence_rgb); first: " << firstProblem;
  EXPECT_EQ(fluxTooLong, 0u) << where << ": |flux| > fluence; first: " << firstProblem;
  EXPECT_EQ(missing, 0u) << where << ": voxels active in fluence but not in fluence_rgb/flux";
  EXPECT_EQ(r.fluenceRgb->activeVoxelCount(), r.fluence->activeVoxelCount()) << where;
  EXPECT_EQ(r.flux->activeVoxelCount(), r.fluence->activeVoxelCount()) << where;
  return sums;
}

// Index box of the voxels whose centres lie in world bounds `b` at voxel size h.
openvdb::CoordBBox indexBox(const Bounds& b, double h) {
  return openvdb::CoordBBox(
      openvdb::Coord(int(std::ceil(b.min.x() / h)), int(std::ceil(b.min.y() / h)), int(std::ceil(b.min.z() / h))),
      openvdb::Coord(int(std::floor(b.max.x() / h)), int(std::floor(b.max.y() / h)), int(std::floor(b.max.z() / h))));
}

// Length of segment p0 -> p1 inside the box [lo, hi].
double clippedLength(const Vec3& p0, const Vec3& p1, const Vec3& lo, const Vec3& hi) {
  const Vec3 d = p1 - p0;
  double t0 = 0.0, t1 = 1.0;
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0.0) {
      if (p0[a] < lo[a] || p0[a] > hi[a]) return 0.0;
      continue;
    }
    double ta = (lo[a] - p0[a]) / d[a], tb = (hi[a] - p0[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  return t1 > t0 ? (t1 - t0) * d.length() : 0.0;
}

// (P3) Monte Carlo estimate of sum_paths Phi * (length inside the box), over all lights, with
// the same path rules as the beams: the segment from the light to the first specular event is
// direct light (not counted), paths end at a diffuse surface (extended by `extension`), after
// max_specular_events events at a specular surface, or escape; branches below 1e-6 throughput
// are dropped.
struct TrackEstimate {
  double value = 0.0, sigma = 0.0;  // W m
  uint64_t contributingSamples = 0;  // directions whose paths reach the grid
};

class TrackLengthMonteCarlo {
 public:
  TrackLengthMonteCarlo(const Scene& scene, const RayTracer& tracer, const Vec3& lo, const Vec3& hi,
                        double extension)
      : scene_(scene), tracer_(tracer), lo_(lo), hi_(hi), extension_(extension) {}

  // m x m strata (z, phi) per light, each jittered once.
  TrackEstimate estimate(uint64_t seed, int m) const {
    TrackEstimate out;
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    const double weight = 4.0 * M_PI / (double(m) * m);
    double variance = 0.0;
    for (const Light& light : scene_.lights) {
      const Rgb intensity = light.intensityRgb();
      double sum = 0.0, sum2 = 0.0;
      for (int i = 0; i < m; ++i)
        for (int j = 0; j < m; ++j) {
          const double z = 1.0 - 2.0 * (i + u01(rng)) / m, phi = 2.0 * M_PI * (j + u01(rng)) / m;
          const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
          const Vec3 dir(r * std::cos(phi), r * std::sin(phi), z);
          const double x = weight * follow(light.position, dir, intensity, Rgb(1.0), 0);
          if (x > 0.0) ++out.contributingSamples;
          sum += x;
          sum2 += x * x;
        }
      const double n = double(m) * m;
      out.value += sum;
      variance += std::max(0.0, sum2 - sum * sum / n);  // n * variance of one sample (iid bound)
    }
    out.sigma = std::sqrt(variance);
    return out;
  }

 private:
  // Track length of the tree of paths after `origin`, each segment once, weighted by the
  // band-averaged power I * T it carries; `events` specular events so far (0: the direct
  // segment, not counted).
  double follow(const Vec3& origin, const Vec3& dir, const Rgb& intensity, const Rgb& throughput, int events) const {
    const double weight = events == 0 ? 0.0 : meanComponent(intensity * throughput);
    const auto hit = tracer_.intersect(origin, dir, tracer_.epsilonAt(origin));
    if (!hit) {
      const double far = 4.0 * ((origin - (lo_ + hi_) * 0.5).length() + (hi_ - lo_).length());
      return weight * clippedLength(origin, origin + dir * far, lo_, hi_);
    }
    const Material& material = scene_.materialOf(hit->shape);
    if (material.kind == MaterialKind::Diffuse)
      return weight * clippedLength(origin, hit->position + dir * extension_, lo_, hi_);
    double sum = weight * clippedLength(origin, hit->position, lo_, hi_);
    if (events >= scene_.bake.maxSpecularEvents) return sum;
    const auto branch = [&](const Vec3& newDir, const Rgb& t) {
      if (maxComponent(t) >= 1e-6) sum += follow(hit->position, newDir, intensity, t, events + 1);  // as the tracer
    };
    if (material.kind == MaterialKind::Mirror) {
      Vec3 r = normalized(reflect(dir, hit->shadingNormal));
      if (r.dot(hit->geometricNormal) * dir.dot(hit->geometricNormal) > 0.0)
        r = normalized(reflect(dir, hit->geometricNormal));
      branch(r, throughput * material.reflectance);
    } else {
      const DielectricSplit split = splitAtDielectric(dir, hit->shadingNormal, material.ior);
      branch(split.reflected, throughput * split.reflectance);
      if (split.refracted) branch(*split.refracted, throughput * (1.0 - split.reflectance));
    }
    return sum;
  }

  const Scene& scene_;
  const RayTracer& tracer_;
  Vec3 lo_, hi_;
  double extension_;
};

struct GridDiff {
  uint64_t onlyInOne = 0, differentBits = 0;
  double maxRel = 0.0;  // |a - b| relative to the larger of |a|, |b| and the voxel's fluence
};

bool sameBits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool sameBits(const openvdb::Vec3f& a, const openvdb::Vec3f& b) { return std::memcmp(&a, &b, sizeof a) == 0; }
double magnitude(float a) { return std::abs(double(a)); }
double magnitude(const openvdb::Vec3f& a) { return double(a.length()); }
double difference(float a, float b) { return std::abs(double(a) - double(b)); }
double difference(const openvdb::Vec3f& a, const openvdb::Vec3f& b) { return double((a - b).length()); }

template <typename GridT>
GridDiff compareGrids(const GridT& a, const GridT& b, const openvdb::FloatGrid& fluenceA) {
  GridDiff d;
  const auto accA = a.getConstAccessor();
  const auto accB = b.getConstAccessor();
  const auto accPhi = fluenceA.getConstAccessor();
  for (auto it = a.cbeginValueOn(); it; ++it) {
    typename GridT::ValueType vb;
    if (!accB.probeValue(it.getCoord(), vb)) {
      ++d.onlyInOne;
      continue;
    }
    if (!sameBits(*it, vb)) {
      ++d.differentBits;
      const double scale = std::max({magnitude(*it), magnitude(vb), double(std::abs(accPhi.getValue(it.getCoord())))});
      if (scale > 0.0) d.maxRel = std::max(d.maxRel, difference(*it, vb) / scale);
    }
  }
  for (auto it = b.cbeginValueOn(); it; ++it)
    if (!accA.isValueOn(it.getCoord())) ++d.onlyInOne;
  return d;
}

// ---------------------------------------------------------------------------------------------
// Running a family

struct Summary {
  int scenes = 0, baked = 0, rejectedAsDocumented = 0, bitIdentical = 0, p3Checked = 0;
  double minP3Full = 1e300, maxP3Full = 0.0;  // bake / MC where the full volume is stored
  double bakeSeconds = 0.0, monteCarloSeconds = 0.0;
  double maxP4 = 0.0, minP4Full = 1e300;
  double maxThreadRelDiff = 0.0;
  double maxP1 = 0.0, maxP2 = 0.0, maxP3 = 0.0;  // largest ratio bake / bound seen
  double minEnclosed = 1.0;                    // smallest (specular + incoherent) / emitted, light inside glass
  double seconds = 0.0;
};

// Whether the scene format has the adaptive light image keys (they are exercised if so).
bool parserHasAdaptiveLightImage() {
  static const bool has = [] {
    const char* text = R"({"version": 1, "lights": [{"position": [0, 0, 1], "intensity": 1}],
      "camera": {"eye": [0, -5, 2], "look_at": [0, 0, 0], "fov_y_degrees": 40, "width": 8, "height": 8},
      "bake": {"voxel_size": 0.1, "light_image_resolution": 8, "max_specular_events": 2, "light_image_max_level": 1}})";
    try {
      parseScene(text, "probe.json");
      return true;
    } catch (const InputError&) {
      return false;
    }
  }();
  return has;
}

class StressDir {
 public:
  explicit StressDir(const std::string& family) {
    static int counter = 0;
    path_ = fs::temp_directory_path() /
            ("caustic_stress_" + family + "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    fs::create_directories(path_);
  }
  ~StressDir() {
    if (keep_) {
      std::cerr << "stress: kept the scenes of failed cases in " << path_ << "\n";
      return;
    }
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }
  void keep() { keep_ = true; }

 private:
  fs::path path_;
  bool keep_ = false;
};

// The seed of scene `index` of a family (see the header): the first 1000 as they always were,
// then a range of their own per family.
uint64_t seedFor(const FamilyInfo& family, uint64_t index) {
  return index < 1000 ? family.seedBase * 1000 + index : family.seedBase * 1000000000ull + index;
}

// The scenes a family runs: CAUSTICS_STRESS_SEEDS=FIRST:COUNT, else 0:kScenesPerFamily.
struct SceneRange {
  uint64_t first = 0, count = kScenesPerFamily;
  bool fromEnvironment = false;
};

SceneRange sceneRange() {
  SceneRange r;
  const char* env = std::getenv("CAUSTICS_STRESS_SEEDS");
  if (!env || !*env) return r;
  const std::string text(env);
  const auto colon = text.find(':');
  const auto number = [](const std::string& t, uint64_t& out) {
    if (t.empty() || t.size() > 12 || t.find_first_not_of("0123456789") != std::string::npos) return false;
    out = std::stoull(t);
    return true;
  };
  if (colon == std::string::npos || !number(text.substr(0, colon), r.first) || !number(text.substr(colon + 1), r.count) ||
      r.first + r.count > 999000000ull) {
    ADD_FAILURE() << "CAUSTICS_STRESS_SEEDS='" << text << "': expected FIRST:COUNT, whole numbers, FIRST + COUNT < 999000000";
    r.count = 0;
  }
  r.fromEnvironment = true;
  return r;
}

// Failed assertions recorded so far in the running test (to tell which scene failed).
int failuresSoFar() {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  if (!info) return 0;
  const ::testing::TestResult* result = info->result();
  int failed = 0;
  for (int i = 0; i < result->total_part_count(); ++i) failed += result->GetTestPartResult(i).failed();
  return failed;
}

// What a scene held, for tools/soak's summary ("rejected" when it was refused as documented).
std::string sceneFeatures(const Scene* scene) {
  if (!scene) return "rejected";
  int point = 0, spot = 0, sun = 0;
  for (const Light& l : scene->lights) (l.type == LightType::Point ? point : l.type == LightType::Spot ? spot : sun)++;
  std::ostringstream s;
  s << "point " << point << " spot " << spot << " sun " << sun << " fog " << (scene->media.empty() ? 0 : 1) << " dispersive "
    << (bake::sceneIsDispersive(*scene) ? 1 : 0);
  return s.str();
}

void runCase(const FamilyInfo& family, uint64_t index, const fs::path& dir, Summary& summary,
             std::string* features = nullptr) {
  const uint64_t seed = seedFor(family, index);
  Rng rng(seed);
  const double scale = index == 0 ? kMinScale : index == 1 ? kMaxScale : rng.logUniform(kMinScale, kMaxScale);
  const fs::path caseDir = dir / ("seed" + std::to_string(seed));
  fs::create_directories(caseDir);
  Builder builder(rng, scale, caseDir);
  GeneratedScene gen;
  family.generate(builder, gen);
  gen.doc = builder.finish(parserHasAdaptiveLightImage());
  const std::string text = gen.doc.dump(1);
  const fs::path sceneFile = caseDir / "scene.json";
  std::ofstream(sceneFile) << text;
  std::ostringstream whereStream;
  whereStream << family.name << " seed " << seed << " (scale " << scale << ", " << gen.note << "; scene "
              << sceneFile.string() << ")";
  const std::string where = whereStream.str();
  SCOPED_TRACE(where);
  ++summary.scenes;

  Scene scene;
  try {
    scene = parseScene(text, sceneFile.string());
  } catch (const InputError& e) {
    EXPECT_TRUE(gen.expectInputError) << "unexpected InputError: " << e.what();
    if (features) *features = "rejected";
    if (gen.expectInputError) {
      EXPECT_NE(std::string(e.what()).find("zero area"), std::string::npos) << e.what();
      ++summary.rejectedAsDocumented;
    }
    return;
  }
  ASSERT_FALSE(gen.expectInputError) << "the scene should have been rejected with an InputError";
  if (gen.editModel) gen.editModel(scene);
  if (features) *features = sceneFeatures(&scene);

  bake::BakeResult one, two;
  try {
    const auto tBake = std::chrono::steady_clock::now();
    const RayTracer tracer(scene);
    bake::BakeOptions options;
    options.quiet = true;
    options.threads = kCompareThreadCounts ? 1 : 2;
    one = bake::bakeCaustics(scene, tracer, options);
    if (kCompareThreadCounts) {
      options.threads = 2;
      two = bake::bakeCaustics(scene, tracer, options);
    }
    summary.bakeSeconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - tBake).count();
    ++summary.baked;

    // Grids.
    ASSERT_TRUE(one.fluence && one.fluenceRgb && one.flux);
    if (kCompareThreadCounts) {
      ASSERT_TRUE(two.fluence && two.fluenceRgb && two.flux);
    }
    const GridSums sums = checkGrids(one, where);
    const bake::BakeStats& st = one.stats;
    const double h = st.voxelSize;
    EXPECT_GT(h, 0.0);
    if (!one.fluence->empty()) {
      const openvdb::CoordBBox active = one.fluence->evalActiveVoxelBoundingBox();
      const openvdb::CoordBBox allowed = indexBox(st.gridBounds, h);
      EXPECT_TRUE(allowed.isInside(active)) << "active voxels " << active << " outside the grid bounds " << allowed;
    }

    // (P1) power attributed to beams.
    const double emitted = st.emittedPowerW;
    double expectedEmitted = 0.0;
    // The Monte Carlo of (P3) emits from points over the sphere, and is wavelength-blind and
    // does not attenuate.
    bool pointLights = !bake::sceneIsDispersive(scene) && scene.media.empty();
    // A spot's falloff f = t^2, t linear in cos(theta), is a ray weight: a light-image triangle
    // carries I dOmega times the mean of f at its corners, which exceeds the mean of f over the
    // triangle by (1/12) sum_{i<j} (t_i - t_j)^2 <= dt^2 / 4 (t linear across it; f convex), dt
    // the variation of t over the triangle: at most delta / (cos inner - cos outer) for a
    // triangle spanning delta radians (|d cos/d theta| <= 1), and t is clamped to [0, 1]. Only
    // triangles that reach into the ramp (the band of the cone from inner - delta to outer +
    // delta) carry it. delta <= 2 sqrt(2) / light_image_resolution (a base cell's diagonal in
    // face units, at most that many radians; refined cells are smaller). So (P1) allows the
    // spots' sum of I Omega_band min(1, dt^2) / 4 more.
    double spotBias = 0.0;
    for (const Light& l : scene.lights) {
      // A spot's and a sun's power is what their light images emit (test_sun_and_spot.cpp checks
      // the spot's against its closed form).
      expectedEmitted += l.type == LightType::Point ? 4.0 * M_PI * meanComponent(l.intensityRgb())
                                                    : bake::LightEmitter(scene, l).emittedPowerW();
      pointLights = pointLights && l.type == LightType::Point;
      if (l.type == LightType::Spot) {
        const double delta = 2.0 * std::sqrt(2.0) / scene.bake.lightImageResolution;
        const double ramp = std::max(1e-3, std::cos(l.innerConeRadians) - std::cos(l.outerConeRadians));
        const double dt = delta / ramp;
        const double band = 2.0 * M_PI * (std::cos(std::max(0.0, l.innerConeRadians - delta)) -
                                          std::cos(std::min(M_PI, l.outerConeRadians + delta)));
        spotBias += meanComponent(l.intensityRgb()) * band * std::min(1.0, dt * dt) / 4.0;
      }
    }
    EXPECT_NEAR(emitted, expectedEmitted, 1e-12 * expectedEmitted);
    const double attributed = st.specularPowerW + st.incoherentPowerW;
    EXPECT_GE(st.specularPowerW, 0.0);
    EXPECT_GE(st.incoherentPowerW, 0.0);
    EXPECT_LE(attributed, emitted * (1.0 + kPowerRelTol) + spotBias)
        << "power created: specular " << st.specularPowerW << " W + incoherent " << st.incoherentPowerW
        << " W > emitted " << emitted << " W";
    if (emitted > 0.0) summary.maxP1 = std::max(summary.maxP1, attributed / emitted);
    // (Not in fog: the beams' power is what reaches their far ends, which the fog attenuates.)
    if (gen.lightInsideLosslessGlass && !builder.lossyMirrors() && scene.media.empty() && scene.bake.maxSpecularEvents > 0 &&
        emitted > 0.0) {
      EXPECT_GE(attributed, emitted * (1.0 - kEnclosedLossTol))
          << "power lost by a light inside lossless glass: specular " << st.specularPowerW << " W + incoherent "
          << st.incoherentPowerW << " W < emitted " << emitted << " W";
      summary.minEnclosed = std::min(summary.minEnclosed, attributed / emitted);
    }

    // (P2) and (P3): the fluence integral over the grid (W m).
    const double integral = sums.fluence * h * h * h;
    const openvdb::CoordBBox gridIndex = indexBox(st.gridBounds, h);
    const Vec3 lo = (Vec3(gridIndex.min().x(), gridIndex.min().y(), gridIndex.min().z()) - Vec3(0.5)) * h;
    const Vec3 hi = (Vec3(gridIndex.max().x(), gridIndex.max().y(), gridIndex.max().z()) + Vec3(0.5)) * h;
    const double diagonal = gridIndex.empty() ? 0.0 : (hi - lo).length();
    const double p2 = emitted * scene.bake.maxSpecularEvents * diagonal;
    EXPECT_LE(integral, p2 * (1.0 + 1e-6)) << "sum(fluence) h^3 = " << integral << " W m exceeds emitted x events x diagonal";
    if (p2 > 0.0) summary.maxP2 = std::max(summary.maxP2, integral / p2);
    if (!gridIndex.empty() && emitted > 0.0 && pointLights) {
      const auto tMc = std::chrono::steady_clock::now();
      const TrackLengthMonteCarlo mc(scene, tracer, lo, hi, scene.bake.receiverExtension * h);
      const TrackEstimate est = mc.estimate(seed ^ 0x5eed, kStrata);
      summary.monteCarloSeconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - tMc).count();
      if (est.contributingSamples >= kMinContributingSamples) {
        const double p3 = kTrackLengthSlack * est.value + 5.0 * est.sigma + 1e-12 * emitted * diagonal;
        EXPECT_LE(integral, p3) << "sum(fluence) h^3 = " << integral << " W m exceeds the Monte Carlo track length "
                                << est.value << " +- " << est.sigma << " W m (x" << kTrackLengthSlack << ")";
        ++summary.p3Checked;
        if (est.value > 0.0) {
          summary.maxP3 = std::max(summary.maxP3, integral / est.value);
          if (scene.bake.narrowBandVoxels == 0.0) {
            summary.minP3Full = std::min(summary.minP3Full, integral / est.value);
            summary.maxP3Full = std::max(summary.maxP3Full, integral / est.value);
          }
        }
      }
    }

    // (P4) the baker's own track-length statistic (sum over rasterized sections of Phi times the
    // mean length of its three rays inside the grid): the voxels may not hold more than it.
    EXPECT_LE(integral, kSectionSlack * st.trackLengthPowerWm + 1e-12 * emitted * diagonal)
        << "sum(fluence) h^3 = " << integral << " W m exceeds the baker's section track length "
        << st.trackLengthPowerWm << " W m (x" << kSectionSlack << ")";
    if (st.trackLengthPowerWm > 0.0) {
      summary.maxP4 = std::max(summary.maxP4, integral / st.trackLengthPowerWm);
      if (scene.bake.narrowBandVoxels == 0.0)
        summary.minP4Full = std::min(summary.minP4Full, integral / st.trackLengthPowerWm);
    }

    // Determinism: 1 thread against 2 threads.
    if (!kCompareThreadCounts) return;
    const auto dPhi = compareGrids(*one.fluence, *two.fluence, *one.fluence);
    const auto dRgb = compareGrids(*one.fluenceRgb, *two.fluenceRgb, *one.fluence);
    const auto dFlux = compareGrids(*one.flux, *two.flux, *one.fluence);
    EXPECT_EQ(dPhi.onlyInOne + dRgb.onlyInOne + dFlux.onlyInOne, 0u) << "active voxels differ between 1 and 2 threads";
    const bool identical = dPhi.differentBits + dRgb.differentBits + dFlux.differentBits == 0 &&
                           dPhi.onlyInOne + dRgb.onlyInOne + dFlux.onlyInOne == 0;
    const double rel = std::max({dPhi.maxRel, dRgb.maxRel, dFlux.maxRel});
    summary.maxThreadRelDiff = std::max(summary.maxThreadRelDiff, rel);
    if (identical) ++summary.bitIdentical;
    if (kRequireBitIdentical) {
      EXPECT_TRUE(identical) << "1 and 2 threads differ: " << dPhi.differentBits << " fluence, " << dRgb.differentBits
                             << " fluence_rgb, " << dFlux.differentBits << " flux voxels (largest relative difference "
                             << rel << ")";
    } else {
      EXPECT_LE(rel, kThreadRelTol) << "1 and 2 threads differ by more than the stated tolerance";
    }
    EXPECT_EQ(one.stats.beams, two.stats.beams);
    EXPECT_EQ(one.stats.sections, two.stats.sections);
    EXPECT_EQ(one.stats.activeVoxels, two.stats.activeVoxels);
  } catch (const std::exception& e) {
    ADD_FAILURE() << "exception while baking: " << e.what();
  }
}

void runFamily(const FamilyInfo& family) {
  StressDir dir(family.name);
  Summary summary;
  const SceneRange range = sceneRange();
  const auto t0 = std::chrono::steady_clock::now();
  for (uint64_t i = range.first; i < range.first + range.count; ++i) {
    if (!range.fromEnvironment) {
      runCase(family, i, dir.path(), summary);
    } else {
      // One line before and one after each scene, flushed: tools/soak reads them (a scene that
      // crashes the process is the one begun and not ended).
      std::cout << "stress-scene: begin " << family.name << " index " << i << " seed " << seedFor(family, i) << std::endl;
      const int before = failuresSoFar();
      const auto tCase = std::chrono::steady_clock::now();
      std::string features = "not run";
      runCase(family, i, dir.path(), summary, &features);
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - tCase).count();
      std::cout << "stress-scene: end " << family.name << " index " << i << " seed " << seedFor(family, i) << " "
                << (failuresSoFar() > before ? "FAILED" : "ok") << " (" << features << "; " << seconds << " s)" << std::endl;
    }
    if (::testing::Test::HasFailure()) dir.keep();
  }
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::ostringstream line;
  line << "stress " << family.name << ": " << summary.scenes << " scenes, " << summary.baked << " baked, "
       << summary.rejectedAsDocumented << " rejected as documented; ";
  if (kCompareThreadCounts)
    line << "1 vs 2 threads bit-identical in " << summary.bitIdentical << "/" << summary.baked << " (max relative difference "
         << summary.maxThreadRelDiff << ")";
  else
    line << "threads not compared (sanitizer build)";
  line << "; max ratios P1 " << summary.maxP1 << ", P2 " << summary.maxP2 << ", P3 " << summary.maxP3
       << " (checked in " << summary.p3Checked << "; full-volume bake/MC in [" << summary.minP3Full << ", "
       << summary.maxP3Full << "]), P4 " << summary.maxP4 << " (full-volume min " << summary.minP4Full << ")";
  if (summary.minEnclosed < 1.0) line << "; enclosed light min " << summary.minEnclosed;
  line << "; " << summary.seconds << " s (bakes " << summary.bakeSeconds << " s, Monte Carlo "
       << summary.monteCarloSeconds << " s)";
  std::cout << line.str() << std::endl;
  ::testing::Test::RecordProperty("summary", line.str());
}

const FamilyInfo kSpheres{"spheres", familySpheres, 1};
const FamilyInfo kBoxes{"boxes", familyBoxes, 2};
const FamilyInfo kMeshes{"meshes", familyMeshes, 3};
const FamilyInfo kMirrors{"mirrors", familyMirrors, 4};
const FamilyInfo kNestedGlass{"nested_glass", familyNestedGlass, 5};
const FamilyInfo kTouching{"touching", familyTouching, 6};
const FamilyInfo kLightInsideGlass{"light_inside_glass", familyLightInsideGlass, 7};
const FamilyInfo kLightOnSurface{"light_on_surface", familyLightOnSurface, 8};
const FamilyInfo kGrazing{"grazing", familyGrazing, 9};
const FamilyInfo kDegenerate{"degenerate", familyDegenerate, 10};

}  // namespace

TEST(StressScenes, Spheres) { runFamily(kSpheres); }
TEST(StressScenes, Boxes) { runFamily(kBoxes); }
TEST(StressScenes, Meshes) { runFamily(kMeshes); }
TEST(StressScenes, Mirrors) { runFamily(kMirrors); }
TEST(StressScenes, NestedGlass) { runFamily(kNestedGlass); }
TEST(StressScenes, TouchingAndCoincident) { runFamily(kTouching); }
TEST(StressScenes, LightInsideGlass) { runFamily(kLightInsideGlass); }
TEST(StressScenes, LightOnSurface) { runFamily(kLightOnSurface); }
TEST(StressScenes, GrazingIncidence) { runFamily(kGrazing); }
TEST(StressScenes, DegenerateAndNeedleTriangles) { runFamily(kDegenerate); }

// Scenes that failed in a soak (tools/soak), kept as regression cases: every file in
// tests/data/soak_regressions/ names a family, a scene index and its seed ("family NAME",
// "index N", "seed S" lines; '#' starts a comment), and that scene is run again with every check
// of its family. Passes when the folder holds no case.
TEST(StressScenes, SoakRegressions) {
  const std::map<std::string, const FamilyInfo*> families = {
      {kSpheres.name, &kSpheres},       {kBoxes.name, &kBoxes},
      {kMeshes.name, &kMeshes},         {kMirrors.name, &kMirrors},
      {kNestedGlass.name, &kNestedGlass}, {kTouching.name, &kTouching},
      {kLightInsideGlass.name, &kLightInsideGlass}, {kLightOnSurface.name, &kLightOnSurface},
      {kGrazing.name, &kGrazing},       {kDegenerate.name, &kDegenerate}};
  const fs::path folder = fs::path(CAUSTICS_TEST_DATA_DIR) / "soak_regressions";
  std::vector<fs::path> files;
  std::error_code ec;
  if (fs::is_directory(folder, ec))
    for (const auto& entry : fs::directory_iterator(folder))
      if (entry.is_regular_file() && entry.path().extension() == ".txt") files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  StressDir dir("soak_regressions");
  Summary summary;
  for (const fs::path& file : files) {
    std::ifstream in(file);
    std::string line, familyName;
    uint64_t index = 0, seed = 0;
    bool haveIndex = false, haveSeed = false;
    while (std::getline(in, line)) {
      if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
      std::istringstream words(line);
      std::string key;
      if (!(words >> key)) continue;
      if (key == "family") words >> familyName;
      else if (key == "index") haveIndex = bool(words >> index);
      else if (key == "seed") haveSeed = bool(words >> seed);
    }
    const auto family = families.find(familyName);
    if (family == families.end() || !haveIndex) {
      ADD_FAILURE() << file << ": expected a line 'family NAME' (a stress family) and a line 'index N'";
      continue;
    }
    if (haveSeed && seed != seedFor(*family->second, index)) {
      ADD_FAILURE() << file << ": seed " << seed << " is not the seed of " << familyName << " scene " << index << " ("
                    << seedFor(*family->second, index) << ")";
      continue;
    }
    std::cout << "soak regression " << file.filename().string() << ": " << familyName << " index " << index << " seed "
              << seedFor(*family->second, index) << std::endl;
    runCase(*family->second, index, dir.path(), summary);
    if (::testing::Test::HasFailure()) dir.keep();
  }
  RecordProperty("soak_regressions", int(files.size()));
  std::cout << "soak regressions: " << files.size() << " case(s) in " << folder << std::endl;
}

// Regression case of the first finding of this suite (fixed in the baker, commit 18610ec): every
// path of a vertex ray's tree rasterized all its sections from the first, so a section shared by
// several paths (the chord inside glass before an internal reflect/refract split) was deposited
// once per path below it, at its full throughput; P3 caught it at up to 2.4x the physical track
// length. The glass sphere of data/scenes/glass_sphere.json (IOR 1.5), three specular events,
// the full volume stored: a baker that deposits per path gives ~2x the physical track length
// (Monte Carlo, 256^2 directions, sigma ~3%); the correct one gives it less the power of
// incoherent light-image triangles (~15% at resolution 64). Accepted: [0.75, 1.1] x physical.
TEST(StressScenes, SharedSectionDepositedOnce) {
  const std::string text = R"({"version": 1,
    "lights": [{"position": [0, 0, 3], "intensity": 10}],
    "materials": [{"name": "floor", "type": "diffuse"}, {"name": "glass", "type": "dielectric", "ior": 1.5}],
    "shapes": [
      {"type": "quad", "material": "floor", "corner": [-2, -2, 0], "edge1": [4, 0, 0], "edge2": [0, 4, 0]},
      {"type": "sphere", "material": "glass", "center": [0, 0, 0.9], "radius": 0.5}],
    "camera": {"eye": [0, -3, 2], "look_at": [0, 0, 0.4], "fov_y_degrees": 40, "width": 8, "height": 8},
    "bake": {"bounds": {"min": [-1.5, -1.5, -0.1], "max": [1.5, 1.5, 1.5]}, "voxel_size": 0.03,
             "light_image_resolution": 64, "max_specular_events": 3, "narrow_band_voxels": 0}})";
  const Scene scene = parseScene(text, "glass_sphere_3_events.json");
  const RayTracer tracer(scene);
  bake::BakeOptions options;
  options.quiet = true;
  const bake::BakeResult r = bake::bakeCaustics(scene, tracer, options);
  const double h = r.stats.voxelSize;
  double sum = 0.0;
  for (auto it = r.fluence->cbeginValueOn(); it; ++it) sum += double(*it) * double(it.getVoxelCount());
  const openvdb::CoordBBox gi = indexBox(r.stats.gridBounds, h);
  const Vec3 lo = (Vec3(gi.min().x(), gi.min().y(), gi.min().z()) - Vec3(0.5)) * h;
  const Vec3 hi = (Vec3(gi.max().x(), gi.max().y(), gi.max().z()) + Vec3(0.5)) * h;
  const TrackLengthMonteCarlo mc(scene, tracer, lo, hi, scene.bake.receiverExtension * h);
  const TrackEstimate est = mc.estimate(7, 256);
  const double integral = sum * h * h * h;
  std::ostringstream msg;
  msg << "sum(fluence) h^3 = " << integral << " W m; physical track length " << est.value << " +- " << est.sigma
      << " W m";
  std::cout << "shared section: " << msg.str() << std::endl;
  RecordProperty("ratio_to_physical", std::to_string(integral / est.value));
  EXPECT_LE(integral, 1.1 * est.value + 3.0 * est.sigma) << msg.str();
  EXPECT_GE(integral, 0.75 * est.value - 3.0 * est.sigma) << msg.str();
}

// Fuzzer findings kept as regression cases (tools/fuzz): every file in fuzz/regressions/ must
// parse or throw InputError, nothing else. Mesh paths resolve in fuzz/meshes/, as in the fuzzer.
// Passes when the folder is empty or absent.
TEST(FuzzRegressions, EveryFileParsesOrThrowsInputError) {
  const fs::path root = fs::path(CAUSTICS_DATA_DIR).parent_path() / "fuzz";
  const fs::path dir = root / "regressions";
  const std::string sourceName = (root / "meshes" / "fuzz.json").string();
  int files = 0;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) GTEST_SKIP() << "no " << dir;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_regular_file() || entry.path().filename().string().front() == '.') continue;
    if (entry.path().filename() == "README.md") continue;
    std::ifstream in(entry.path(), std::ios::binary);
    std::ostringstream text;
    text << in.rdbuf();
    ++files;
    try {
      parseScene(text.str(), sourceName);
    } catch (const InputError&) {
      // the documented outcome for bad input
    } catch (const std::exception& e) {
      ADD_FAILURE() << entry.path() << ": parseScene threw something other than InputError: " << e.what();
    } catch (...) {
      ADD_FAILURE() << entry.path() << ": parseScene threw a non-std exception";
    }
  }
  RecordProperty("regression_files", files);
  std::cout << "fuzz regressions: " << files << " file(s) in " << dir << std::endl;
}

// The glTF fuzzer's findings (tools/fuzz, fuzz/gltf_fuzzer.cpp): every file in
// fuzz/regressions/gltf/ must load or throw InputError, nothing else. A file starting with the
// .glb magic is read as a .glb; buffer uris resolve in fuzz/gltf_files/, as in the fuzzer.
// Passes when the folder is empty or absent.
TEST(FuzzRegressions, EveryGltfFileLoadsOrThrowsInputError) {
  const fs::path root = fs::path(CAUSTICS_DATA_DIR).parent_path() / "fuzz";
  const fs::path dir = root / "regressions" / "gltf";
  int files = 0;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) GTEST_SKIP() << "no " << dir;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_regular_file() || entry.path().filename().string().front() == '.') continue;
    if (entry.path().filename() == "README.md") continue;
    std::ifstream in(entry.path(), std::ios::binary);
    std::ostringstream bytes;
    bytes << in.rdbuf();
    const bool binary = bytes.str().compare(0, 4, "glTF") == 0;
    ++files;
    try {
      parseGltfScene(bytes.str(), (root / "gltf_files" / (binary ? "fuzz.glb" : "fuzz.gltf")).string());
    } catch (const InputError&) {
      // the documented outcome for bad input
    } catch (const std::exception& e) {
      ADD_FAILURE() << entry.path() << ": parseGltfScene threw something other than InputError: " << e.what();
    } catch (...) {
      ADD_FAILURE() << entry.path() << ": parseGltfScene threw a non-std exception";
    }
  }
  RecordProperty("regression_files", files);
  std::cout << "fuzz regressions (glTF): " << files << " file(s) in " << dir << std::endl;
}

}  // namespace caustic
