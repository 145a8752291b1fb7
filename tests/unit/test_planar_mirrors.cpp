// PlanarMirrors: a seeded randomized property test of the baked voxel values behind one flat
// mirror, against an exact box-filtered image-source reference computed here. It checks the
// exact box filter of the section rasterizer (bake/section_raster.cpp): every voxel, partially
// covered ones included, must hold the average of the fluence over its cube.
//
// Scenes (std::mt19937_64, seed kSeedBase + scene index; rejected draws are redrawn from the same
// generator): one point light (white, 2-20 W/sr), one diffuse floor quad on z = 0 (10 m square
// under the patch), one rectangular mirror quad: sides 0.2-0.6 m, centre at x, y in [-0.3, 0.3],
// height 0.3-0.9 m, a uniformly random orientation (rejected when an edge or the normal lies
// within ~18 degrees of a world axis: skew, never axis-aligned), reflectance drawn per RGB channel
// in [0.5, 1]; the light 0.4-1.2 m from the mirror centre on its front side (the quad's normal
// edge1 x edge2 faces the light). A draw is rejected when the light is within ~17 degrees of the
// mirror plane (or ~11.5 degrees seen from a corner), when a reflected corner ray rises or meets
// the floor more than 65 degrees from its normal (the baker clamps the receiver extension at 78),
// when the mirror comes within 0.15 m of the floor, when the reflected patch is elongated
// (bounding box over 3x its square-root area) or would not fit well inside the floor. The voxel
// size makes the patch 20-60 voxels across (random); the bake bounds are explicit, the patch plus
// 4 voxels; narrow band and receiver extension are the defaults (2 and 2.5 voxels). Direct light
// is not in the grids, so the mirror's shadow on the floor does not matter.
//
// Reference (independent of the baker and of bench/mirror_reference): light after the mirror is
// the image source L' (the light mirrored in the mirror plane) with intensity rho I (RGB mean, as
// the fluence grid is the RGB mean), so the fluence rate is
//     phi(P) = rho I / |P - L'|^2
// for P in the reflected beam (the segment L' -> P crosses the mirror quad, P on the front side)
// and above the end of the receiver extension, z > -receiver_extension_voxels h (terminal
// sections extend past the floor by that depth along its normal: bake/light_paths.h
// extensionAlongRay). The voxel value is the box average (1/h^3) int_cube phi dV over the cube of
// side h centred at (i, j, k) h.
//
// How the reference integrates it: every band voxel lies below the mirror, where the beam's
// cross-section with the plane z = const is the convex quadrilateral of the mirror's corners
// projected from L' (the corners move linearly with z). A voxel whose 8 corners all lie in the
// beam is integrated by a 5x5x5 Gauss-Legendre product rule (degree 9). Any other voxel the beam
// can touch is cut into 128 midpoint slices in z (split exactly at the end of the extension); in
// each, the cross-section is clipped to the voxel's square (Sutherland-Hodgman) and 1/|P - L'|^2
// is integrated over the clipped polygon by Radon's 7-point degree-5 rule on its fan triangles.
// Its own error, relative to E_local = rho I / |c - L'|^2 (c the voxel centre):
//   * in-plane quadrature: degree 5 on triangles of diameter d <= sqrt(2) h at r >= 0.3 m from
//     L' (h <= 0.03 m), O((d/r)^6) < 1e-6; the interior product rule, O((h/r)^10);
//   * midpoint rule in z: the slice integral g(z) is smooth while the clipped polygon keeps its
//     shape, (dz^2/24) g''/g ~ (1/128)^2 (h/r)^2 < 1e-7; where it changes (a cone edge sweeping
//     past a voxel corner or along a voxel side) g stays continuous but g' may jump by at most
//     (chord <= sqrt(2) h) x (edge speed dx/dz <= tan 65 deg = 2.2) relative to a full slice, and
//     a midpoint cell with a kink errs by at most jump dz^2 / 8: 3.1 / 8 / 128^2 = 2.4e-5;
//   * the 1/r^2 factor is exact up to rounding; grids are float (6e-8 relative).
// So the reference is within ~3e-5 E_local of the exact box average, 30x below the tolerance.
// PlanarMirrorsReference.MatchesIndependentQuadratures validates it on scene 0, on outline,
// patch-corner and interior voxels, by (a) a different decomposition (the beam as five
// half-spaces, the z-integral in closed form with arctan, a 512 x 512 midpoint grid over the
// voxel's square) and (b) brute force (10^5 Halton points per voxel).
//
// Check, for every compared voxel (every active voxel of the baked fluence grid, and every voxel
// of the narrow band with a non-zero reference: a voxel missing from the grid reads 0):
//     |baked - ref| <= 1e-3 E_local,
// 0.1% of the local irradiance scale, so partially covered (outline) voxels are held to the same
// absolute standard as interior ones; and the total power: the sums over the compared voxels of
// baked and of ref agree to 1e-4 relative. Every scene is baked at light_image_max_level 0..5
// (one test per scene and level).
//
// What the light image contributes, and the settings that keep it below the tolerance (measured
// on these scenes; "at L" = light_image_max_level L):
//   * light_image_resolution 64. The triangle-area flux model is exact in power but carries one
//     flux density per beam cross-section, O(beam angle^2): on voxels far from the outline it
//     errs by up to 1.0e-3 (99th percentile) at 32 + 0 with a -2e-4 power bias, at 64 + 0 by
//     2.9e-4 and -5e-5; at 16 + 0 by 1.4e-3. Refinement (max_beam_width_voxels) removes it at
//     higher levels, not at level 0.
//   * edge_refine_levels 12 (the maximum). The outline of the beam follows the mirror's straight
//     edges exactly (gnomonic light image: straight lines through the light stay straight), but a
//     sliver 2^-edge_refine_levels of a cell edge wide is dropped along it: with the default 3 that
//     is ~1/8 of a cell, an error of several per cent in every outline voxel and 0.1-15% of the
//     power (levels 5 to 0 at resolution 16); with 12, 6e-5 of the power at 64 + 0 (an average
//     sliver of 7e-4 voxel), halving per level. (Measured before bake.boundary_bisections, which
//     now sets that bisection depth on its own; the test uses 16: with the default 12 the
//     baker's incoherent-remainder rays were off, and level 0 left outline voxels at 1.05e-3.)
//   * corner zones. Around a mirror corner the light image cannot follow the outline: a cell with
//     the corner inside but none of its rays on the mirror is not refined, and chords of edge
//     refinement cut across the corner. What a finest cell misplaces stays inside the cells that
//     touch the corner's direction; the cell holding it is at most one level coarser than the
//     maximum (the quadtree is balanced), so everything lies within its diagonal, 2 sqrt(2) < 3
//     finest cells, of the corner ray (the ray from L' through the mirror corner). Voxels whose
//     centre is closer to a corner ray than kCornerZoneCells finest-cell footprints plus the
//     voxel's own reach (sqrt(1/2) h across, tan(theta) h / 2 along the ray's tilt over its
//     height) are not compared (their count and worst error are reported). A finest cell
//     subtends at most alpha = 2 / (64 * 2^L) radians (gnomonic coordinates in [-1, 1], d angle =
//     du / (1 + u^2) <= du), so its footprint at distance D from L', arriving at theta from the
//     floor normal, is at most alpha D / cos(theta). (At level 0 every cell has the base size,
//     so 3 cells is twice what is needed there.) The zones hold 66-267 of the band voxels at
//     level 5 (about 1%), and 20-80% of them at level 0; errors in them reach 0.9 E_local at
//     level 0 and 4e-2 at level 5.
// Outside the zones, what is not the rasterizer's stays below the tolerance: the flux model, up
// to 3e-4 E_local at level 0 and less above; the edge slivers, up to ~7e-4 E_local in an outline
// voxel at level 0, halving per level; float storage, 6e-8. (Level 0 is the tight one: a base
// resolution of 128 would shift every figure above by one level, for ~1.7x the run time.) A
// point-sampling rasterizer (voxel centres decide coverage) fails at every level: a half-covered
// outline voxel reads 0 or E_local.
// Run time (Release, 2 cores): ~25-40 s for the 36 bakes and references.
#include "bake/baker.h"
#include "bake_quietly.h"
#include "scene/scene_json.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

using namespace caustic;

namespace {

constexpr int kScenes = 6;
constexpr int kMaxLevel = 5;
constexpr int kBaseResolution = 64;       // light_image_resolution (see the header for why 64)
constexpr int kEdgeRefineLevels = 12;     // edge_refine_levels, the maximum (see the header)
// boundary_bisections: the sliver dropped along the outline is 2^-16 of a cell edge (with the
// default 12, level 0 left 4 outline voxels of 6 scenes at 1.03e-3 to 1.05e-3 of E_local).
constexpr int kBoundaryBisections = 16;
constexpr double kCornerZoneCells = 3.0;  // corner zones: radius in finest light-image cells
constexpr uint64_t kSeedBase = 0x9e3779b97f4a7c15ull;  // scene s uses kSeedBase + s
constexpr double kVoxelTolerance = 1e-3;  // of E_local, per voxel
constexpr double kPowerTolerance = 1e-4;  // relative, sum over the compared voxels
constexpr int kSlices = 128;              // reference: midpoint slices in z per partial voxel
constexpr double kFloorHalfSize = 5.0;    // the floor: a 10 m square centred under the patch

// ---------------------------------------------------------------------------------------------
// The random scene.

struct MirrorCase {
  uint64_t seed = 0;
  int draws = 0;            // draws until one was accepted
  Vec3 light{0.0};
  double intensity = 1.0;   // W/sr, white
  Rgb reflectance{1.0};
  std::array<Vec3, 4> quad; // mirror corners, counter-clockwise seen from the front (the light)
  Vec3 normal{0.0};         // unit, (quad[1]-quad[0]) x (quad[3]-quad[0]), towards the light
  Vec3 floorCentre{0.0};
  double h = 0.02;
  Bounds bounds;            // explicit bake bounds
  double patchWidth = 0.0;  // sqrt(area) of the reflected patch on z = 0, voxels
};

Vec3 mirrored(const Vec3& p, const Vec3& onPlane, const Vec3& n) { return p - n * (2.0 * (p - onPlane).dot(n)); }

// Where the ray from `from` through `through` meets the plane z = z0.
Vec3 onPlaneZ(const Vec3& from, const Vec3& through, double z0) {
  const Vec3 d = through - from;
  return from + d * ((z0 - from.z()) / d.z());
}

MirrorCase drawCase(int sceneIndex) {
  MirrorCase c;
  c.seed = kSeedBase + uint64_t(sceneIndex);
  std::mt19937_64 rng(c.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  auto U = [&](double a, double b) { return a + (b - a) * unit(rng); };
  auto randomDirection = [&] {
    for (;;) {
      const Vec3 v(gauss(rng), gauss(rng), gauss(rng));
      if (v.length() > 1e-6) return normalized(v);
    }
  };
  auto skew = [](const Vec3& v) {  // not within ~18 degrees of a world axis
    return std::max({std::abs(v.x()), std::abs(v.y()), std::abs(v.z())}) < 0.95;
  };
  for (c.draws = 1; c.draws < 100000; ++c.draws) {
    const Vec3 centre(U(-0.3, 0.3), U(-0.3, 0.3), U(0.3, 0.9));
    const double a = U(0.2, 0.6), b = U(0.2, 0.6);
    // Uniform random rotation (a normalised Gaussian quaternion): its first two columns.
    double q[4] = {gauss(rng), gauss(rng), gauss(rng), gauss(rng)};
    const double ql = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (double& x : q) x /= ql;
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    Vec3 u(1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y));
    Vec3 v(2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x));
    Vec3 n = u.cross(v);
    const Vec3 toLight = randomDirection();
    const double distance = U(0.4, 1.2);
    if (toLight.dot(n) < 0.0) n = -n, v = -v;  // the front side (normal u x v) faces the light
    if (!skew(u) || !skew(v) || !skew(n)) continue;
    if (toLight.dot(n) < 0.3) continue;  // light nearly in the mirror plane
    const Vec3 light = centre + toLight * distance;
    if (light.z() < 0.25) continue;
    const std::array<Vec3, 4> quad = {centre - u * (a / 2) - v * (b / 2), centre + u * (a / 2) - v * (b / 2),
                                      centre + u * (a / 2) + v * (b / 2), centre - u * (a / 2) + v * (b / 2)};
    const Vec3 image = mirrored(light, centre, n);
    bool ok = true;
    for (const Vec3& p : quad) {
      if (p.z() < 0.15) ok = false;                                          // mirror near the floor
      if ((light - p).dot(n) < 0.2 * (light - p).length()) ok = false;       // grazing at a corner
      const Vec3 d = normalized(p - image);                                  // reflected ray at p
      if (!(-d.z() >= std::cos(65.0 * M_PI / 180.0))) ok = false;            // rises, or grazes the floor
    }
    if (!ok) continue;
    // The reflected patch on the floor: its area, bounding box and aspect.
    std::array<Vec3, 4> foot;
    for (int k = 0; k < 4; ++k) foot[k] = onPlaneZ(image, quad[k], 0.0);
    double area2 = 0.0;
    Vec3 lo(1e300), hi(-1e300);
    for (int k = 0; k < 4; ++k) {
      const Vec3& p = foot[k];
      const Vec3& r = foot[(k + 1) % 4];
      area2 += p.x() * r.y() - r.x() * p.y();
      lo = minComponent(lo, p), hi = maxComponent(hi, p);
    }
    const double width = std::sqrt(0.5 * std::abs(area2));
    if (std::max(hi.x() - lo.x(), hi.y() - lo.y()) > 3.0 * width) continue;  // too elongated
    const double voxelsAcross = U(20.0, 60.0);
    const double h = width / voxelsAcross;
    if (h > 0.03 || h < 0.004) continue;  // keeps h/r small (reference error) and the grid modest
    c.light = light;
    c.intensity = U(2.0, 20.0);
    c.reflectance = Rgb(U(0.5, 1.0), U(0.5, 1.0), U(0.5, 1.0));
    c.quad = quad;
    c.normal = n;
    c.h = h;
    c.patchWidth = voxelsAcross;
    // Bounds: the patch between the ends of the band, padded by 4 voxels; z over +-6 voxels.
    Vec3 blo(1e300), bhi(-1e300);
    for (double zz : {-6.0 * h, 6.0 * h})
      for (const Vec3& p : quad) {
        const Vec3 f = onPlaneZ(image, p, zz);
        blo = minComponent(blo, f), bhi = maxComponent(bhi, f);
      }
    c.bounds.min = Vec3(blo.x() - 4 * h, blo.y() - 4 * h, -6 * h);
    c.bounds.max = Vec3(bhi.x() + 4 * h, bhi.y() + 4 * h, 6 * h);
    c.floorCentre = Vec3(0.5 * (lo.x() + hi.x()), 0.5 * (lo.y() + hi.y()), 0.0);
    // The patch (and the band around it) well inside the floor, so the band is |z| <= 2 h there.
    if (std::max(bhi.x() - blo.x(), bhi.y() - blo.y()) > kFloorHalfSize) continue;
    return c;
  }
  ADD_FAILURE() << "scene " << sceneIndex << ": no acceptable draw";
  return c;
}

std::string vec(const Vec3& v) {
  std::ostringstream s;
  s.precision(17);
  s << "[" << v.x() << ", " << v.y() << ", " << v.z() << "]";
  return s.str();
}
std::string rgb(const Rgb& c) {
  std::ostringstream s;
  s.precision(17);
  s << "[" << c.r() << ", " << c.g() << ", " << c.b() << "]";
  return s.str();
}

std::string sceneJson(const MirrorCase& c, int level) {
  std::ostringstream s;
  s.precision(17);
  const Vec3 floorCorner = c.floorCentre - Vec3(kFloorHalfSize, kFloorHalfSize, 0.0);
  s << "{\"version\": 1,\n"
    << " \"lights\": [{\"name\": \"light\", \"position\": " << vec(c.light) << ", \"intensity\": " << c.intensity << "}],\n"
    << " \"materials\": [{\"name\": \"floor\", \"type\": \"diffuse\"},\n"
    << "               {\"name\": \"mirror\", \"type\": \"mirror\", \"reflectance\": " << rgb(c.reflectance) << "}],\n"
    << " \"shapes\": [{\"name\": \"floor\", \"type\": \"quad\", \"material\": \"floor\", \"corner\": " << vec(floorCorner)
    << ", \"edge1\": " << vec(Vec3(2 * kFloorHalfSize, 0, 0)) << ", \"edge2\": " << vec(Vec3(0, 2 * kFloorHalfSize, 0)) << "},\n"
    << "            {\"name\": \"mirror\", \"type\": \"quad\", \"material\": \"mirror\", \"corner\": " << vec(c.quad[0])
    << ", \"edge1\": " << vec(c.quad[1] - c.quad[0]) << ", \"edge2\": " << vec(c.quad[3] - c.quad[0]) << "}],\n"
    << " \"camera\": {\"eye\": [0, -3, 2], \"look_at\": [0, 0, 0], \"fov_y_degrees\": 40, \"width\": 64, \"height\": 64},\n"
    << " \"bake\": {\"bounds\": {\"min\": " << vec(c.bounds.min) << ", \"max\": " << vec(c.bounds.max) << "},\n"
    << "          \"voxel_size\": " << c.h << ", \"light_image_resolution\": " << kBaseResolution
    << ", \"light_image_max_level\": " << level << ", \"edge_refine_levels\": " << kEdgeRefineLevels
    << ", \"boundary_bisections\": " << kBoundaryBisections
    << ", \"max_specular_events\": 4}}\n";
  return s.str();
}

// ---------------------------------------------------------------------------------------------
// The reference: box averages of the image-source fluence.

struct Poly {
  std::array<double, 2 * 12> xy;  // up to 12 vertices (a quad clipped by 4 half-planes has <= 8)
  int n = 0;
  void push(double x, double y) { xy[2 * n] = x, xy[2 * n + 1] = y, ++n; }
};

// Sutherland-Hodgman against the half-plane s * coord[axis] <= s * bound (s = +-1).
Poly clip(const Poly& in, int axis, double bound, double s) {
  Poly out;
  for (int k = 0; k < in.n; ++k) {
    const int l = (k + 1) % in.n;
    const double pk = s * (in.xy[2 * k + axis] - bound), pl = s * (in.xy[2 * l + axis] - bound);
    if (pk <= 0.0) out.push(in.xy[2 * k], in.xy[2 * k + 1]);
    if ((pk < 0.0 && pl > 0.0) || (pk > 0.0 && pl < 0.0)) {
      const double t = pk / (pk - pl);
      out.push(in.xy[2 * k] + t * (in.xy[2 * l] - in.xy[2 * k]), in.xy[2 * k + 1] + t * (in.xy[2 * l + 1] - in.xy[2 * k + 1]));
    }
  }
  return out;
}

class ImageSourceReference {
 public:
  ImageSourceReference(const MirrorCase& c, double extensionVoxels)
      : quad_(c.quad), normal_(c.normal), h_(c.h), zEnd_(-extensionVoxels * c.h) {
    image_ = mirrored(c.light, c.quad[0], c.normal);
    power_ = c.intensity * meanComponent(c.reflectance);  // W/sr after the mirror, RGB mean
    mirrorLow_ = 1e300;
    for (const Vec3& p : quad_) mirrorLow_ = std::min(mirrorLow_, p.z());
    // The beam's side planes through L' and each mirror edge, oriented inwards.
    const Vec3 centre = (quad_[0] + quad_[1] + quad_[2] + quad_[3]) * 0.25;
    for (int k = 0; k < 4; ++k) {
      Vec3 m = (quad_[k] - image_).cross(quad_[(k + 1) % 4] - image_);
      if (m.dot(centre - image_) < 0.0) m = -m;
      side_[k] = m;
    }
  }

  const Vec3& image() const { return image_; }
  double h() const { return h_; }
  double zEnd() const { return zEnd_; }
  double mirrorLow() const { return mirrorLow_; }
  double fluence(const Vec3& p) const { return power_ / (p - image_).lengthSqr(); }
  // The fully covered value at a voxel centre, the scale of the tolerance.
  double localScale(const openvdb::Coord& c) const { return fluence(centre(c)); }
  Vec3 centre(const openvdb::Coord& c) const { return Vec3(c.x() * h_, c.y() * h_, c.z() * h_); }

  // P in the reflected beam, ignoring its end: inside the four side planes, on the front side.
  bool inBeam(const Vec3& p) const {
    for (int k = 0; k < 4; ++k)
      if (side_[k].dot(p - image_) < 0.0) return false;
    return (p - quad_[0]).dot(normal_) > 0.0;
  }
  bool lit(const Vec3& p) const { return p.z() > zEnd_ && inBeam(p); }

  // The beam's cross-section with the plane z (below the mirror): the mirror's corners projected
  // from L'.
  Poly section(double z) const {
    Poly p;
    for (const Vec3& q : quad_) {
      const Vec3 s = onPlaneZ(image_, q, z);
      p.push(s.x(), s.y());
    }
    return p;
  }

  // The box average (1/h^3) int_voxel phi dV; `interior` tells whether the whole cube is lit.
  double voxelAverage(const openvdb::Coord& c, bool* interior = nullptr) const {
    if (interior) *interior = false;
    const double h = h_;
    const double x0 = (c.x() - 0.5) * h, x1 = (c.x() + 0.5) * h, y0 = (c.y() - 0.5) * h, y1 = (c.y() + 0.5) * h;
    double z0 = (c.z() - 0.5) * h, z1 = (c.z() + 0.5) * h;
    if (z1 >= mirrorLow_) throw std::logic_error("reference voxel above the mirror's lowest corner");
    z0 = std::max(z0, zEnd_);
    if (!(z0 < z1)) return 0.0;
    // Quick rejection: cross-section corners move linearly with z, so the sections at z0 and z1
    // bound every section between.
    double lx = 1e300, ly = 1e300, hx = -1e300, hy = -1e300;
    for (double z : {z0, z1}) {
      const Poly p = section(z);
      for (int k = 0; k < p.n; ++k)
        lx = std::min(lx, p.xy[2 * k]), hx = std::max(hx, p.xy[2 * k]), ly = std::min(ly, p.xy[2 * k + 1]),
        hy = std::max(hy, p.xy[2 * k + 1]);
    }
    if (hx <= x0 || lx >= x1 || hy <= y0 || ly >= y1) return 0.0;
    // Whole cube inside the (convex) beam: its 8 corners are.
    bool whole = z0 == (c.z() - 0.5) * h;
    for (int k = 0; k < 8 && whole; ++k)
      whole = inBeam(Vec3(k & 1 ? x1 : x0, k & 2 ? y1 : y0, k & 4 ? z1 : z0));
    if (whole) {
      if (interior) *interior = true;
      // 5-point Gauss-Legendre on [-1, 1].
      static const double gx[5] = {-0.9061798459386640, -0.5384693101056831, 0.0, 0.5384693101056831, 0.9061798459386640};
      static const double gw[5] = {0.2369268850561891, 0.4786286704993665, 0.5688888888888889, 0.4786286704993665,
                                   0.2369268850561891};
      const Vec3 m = centre(c);
      double sum = 0.0;
      for (int i = 0; i < 5; ++i)
        for (int j = 0; j < 5; ++j)
          for (int k = 0; k < 5; ++k)
            sum += gw[i] * gw[j] * gw[k] * fluence(m + Vec3(gx[i], gx[j], gx[k]) * (0.5 * h));
      return sum / 8.0;
    }
    // Slices: the cross-section clipped to the voxel's square, 7-point rule on fan triangles.
    const double dz = (z1 - z0) / kSlices;
    double total = 0.0;
    for (int s = 0; s < kSlices; ++s) {
      const double z = z0 + (s + 0.5) * dz;
      Poly p = section(z);
      p = clip(p, 0, x1, 1.0);
      p = clip(p, 0, x0, -1.0);
      p = clip(p, 1, y1, 1.0);
      p = clip(p, 1, y0, -1.0);
      if (p.n < 3) continue;
      total += polygonIntegral(p, z) * dz;
    }
    return total / (h * h * h);
  }

 private:
  // int over the polygon (in the plane z) of phi, by Radon's 7-point degree-5 rule per fan triangle.
  double polygonIntegral(const Poly& p, double z) const {
    static const double s15 = std::sqrt(15.0);
    static const double a1 = (6.0 - s15) / 21.0, b1 = (9.0 + 2.0 * s15) / 21.0, w1 = (155.0 - s15) / 1200.0;
    static const double a2 = (6.0 + s15) / 21.0, b2 = (9.0 - 2.0 * s15) / 21.0, w2 = (155.0 + s15) / 1200.0;
    static const double w0 = 9.0 / 40.0;
    const double dz2 = (z - image_.z()) * (z - image_.z());
    auto f = [&](double x, double y) {
      const double dx = x - image_.x(), dy = y - image_.y();
      return power_ / (dx * dx + dy * dy + dz2);
    };
    double sum = 0.0;
    const double ax = p.xy[0], ay = p.xy[1];
    for (int k = 1; k + 1 < p.n; ++k) {
      const double bx = p.xy[2 * k], by = p.xy[2 * k + 1], cx = p.xy[2 * k + 2], cy = p.xy[2 * k + 3];
      const double area = 0.5 * std::abs((bx - ax) * (cy - ay) - (cx - ax) * (by - ay));
      if (area == 0.0) continue;
      // Barycentric (l0, l1, l2) -> point.
      auto at = [&](double l0, double l1, double l2) { return f(l0 * ax + l1 * bx + l2 * cx, l0 * ay + l1 * by + l2 * cy); };
      double t = w0 * at(1.0 / 3, 1.0 / 3, 1.0 / 3);
      t += w1 * (at(a1, a1, b1) + at(a1, b1, a1) + at(b1, a1, a1));
      t += w2 * (at(a2, a2, b2) + at(a2, b2, a2) + at(b2, a2, a2));
      sum += t * area;
    }
    return sum;
  }

  std::array<Vec3, 4> quad_;
  Vec3 normal_;
  double h_, zEnd_;
  Vec3 image_{0.0};
  double power_ = 0.0, mirrorLow_ = 0.0;
  std::array<Vec3, 4> side_;
};

// Distance from p to the floor square (z = 0).
double distanceToFloor(const MirrorCase& c, const Vec3& p) {
  const double dx = std::max(0.0, std::abs(p.x() - c.floorCentre.x()) - kFloorHalfSize);
  const double dy = std::max(0.0, std::abs(p.y() - c.floorCentre.y()) - kFloorHalfSize);
  return std::sqrt(dx * dx + dy * dy + p.z() * p.z());
}

struct RefVoxel {
  double value = 0.0;
  bool interior = false;  // the whole cube lies in the beam
};

// One scene, its reference over the band, computed once and shared by its six levels.
struct Prepared {
  MirrorCase c;
  std::unique_ptr<ImageSourceReference> ref;
  std::map<openvdb::Coord, RefVoxel> band;  // band voxels (in the index bounds) with a non-zero reference
  double seconds = 0.0;
};

const Prepared& prepared(int sceneIndex) {
  static std::map<int, std::unique_ptr<Prepared>> cache;
  auto it = cache.find(sceneIndex);
  if (it != cache.end()) return *it->second;
  const auto t0 = std::chrono::steady_clock::now();
  auto p = std::make_unique<Prepared>();
  p->c = drawCase(sceneIndex);
  // Parsed once for the defaults the reference uses (receiver extension, narrow band).
  const Scene scene = parseScene(sceneJson(p->c, 0), "planar_mirror_" + std::to_string(sceneIndex) + ".json");
  const double h = p->c.h;
  const BakeSettings& bs = scene.bake;
  p->ref = std::make_unique<ImageSourceReference>(p->c, bs.receiverExtension);
  // Voxels whose centres lie in the bounds (the baker's convention, bake/grid_bounds.cpp).
  const openvdb::CoordBBox ib(
      openvdb::Coord(int(std::ceil(bs.bounds.min.x() / h)), int(std::ceil(bs.bounds.min.y() / h)), int(std::ceil(bs.bounds.min.z() / h))),
      openvdb::Coord(int(std::floor(bs.bounds.max.x() / h)), int(std::floor(bs.bounds.max.y() / h)), int(std::floor(bs.bounds.max.z() / h))));
  const double bandRadius = bs.narrowBandVoxels * h;
  for (int i = ib.min().x(); i <= ib.max().x(); ++i)
    for (int j = ib.min().y(); j <= ib.max().y(); ++j)
      for (int k = ib.min().z(); k <= ib.max().z(); ++k) {
        const openvdb::Coord xyz(i, j, k);
        // The band: centre within narrow_band_voxels h of the floor (a hair of slack for rounding).
        if (distanceToFloor(p->c, p->ref->centre(xyz)) > bandRadius * (1.0 + 1e-9)) continue;
        RefVoxel v;
        v.value = p->ref->voxelAverage(xyz, &v.interior);
        if (v.value > 0.0) p->band[xyz] = v;
      }
  p->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const Prepared& out = *p;
  cache[sceneIndex] = std::move(p);
  return out;
}

// True if the voxel's centre lies in a corner zone at this light_image_max_level (see the header):
// closer to a corner ray than kCornerZoneCells finest-cell footprints plus the voxel's reach.
bool inCornerZone(const Prepared& p, int level, const openvdb::Coord& xyz) {
  const ImageSourceReference& ref = *p.ref;
  const double alpha = 2.0 / (kBaseResolution * std::ldexp(1.0, level));
  const Vec3 centre = ref.centre(xyz);
  for (const Vec3& q : p.c.quad) {
    const Vec3 onRay = onPlaneZ(ref.image(), q, centre.z());
    const Vec3 d = normalized(onRay - ref.image());
    const double cosTheta = std::abs(d.z()), tanTheta = std::sqrt(std::max(0.0, 1.0 - cosTheta * cosTheta)) / cosTheta;
    const double footprint = alpha * (onRay - ref.image()).length() / cosTheta;
    const double reach = (std::sqrt(0.5) + 0.5 * tanTheta) * p.c.h;
    if (std::hypot(centre.x() - onRay.x(), centre.y() - onRay.y()) < kCornerZoneCells * footprint + reach) return true;
  }
  return false;
}

class PlanarMirrors : public ::testing::TestWithParam<std::tuple<int, int>> {};

TEST_P(PlanarMirrors, BoxAverageMatchesImageSource) {
  const int sceneIndex = std::get<0>(GetParam()), level = std::get<1>(GetParam());
  const Prepared& p = prepared(sceneIndex);
  const MirrorCase& c = p.c;
  const ImageSourceReference& ref = *p.ref;
  ASSERT_FALSE(p.band.empty());

  const Scene scene = parseScene(sceneJson(c, level), "planar_mirror_" + std::to_string(sceneIndex) + ".json");
  ASSERT_EQ(scene.bake.lightImageMaxLevel, level);
  const auto t0 = std::chrono::steady_clock::now();
  const bake::BakeResult result = test::bakeQuietly(scene);
  const double bakeSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(result.fluence);
  ASSERT_NEAR(result.stats.voxelSize, c.h, 1e-15);

  // The voxels: the band's non-zero reference voxels and every active baked voxel.
  std::map<openvdb::Coord, std::pair<double, RefVoxel>> voxels;  // baked, reference
  for (const auto& [xyz, v] : p.band) voxels[xyz] = {0.0, v};
  for (auto it = result.fluence->cbeginValueOn(); it; ++it) {
    auto found = voxels.find(it.getCoord());
    if (found == voxels.end()) {
      RefVoxel v;
      v.value = ref.voxelAverage(it.getCoord(), &v.interior);
      found = voxels.emplace(it.getCoord(), std::make_pair(0.0, v)).first;
    }
    found->second.first = double(*it);
  }

  struct Worst {
    double rel = 0.0, baked = 0.0, ref = 0.0;
    openvdb::Coord at{0};
  };
  Worst worst, worstZone;
  double maxInterior = 0.0, maxOutline = 0.0, sumBaked = 0.0, sumRef = 0.0;
  int compared = 0, interior = 0, over = 0, missing = 0, zone = 0, zoneOver = 0;
  for (const auto& [xyz, bv] : voxels) {
    const double baked = bv.first;
    const RefVoxel& v = bv.second;
    const double rel = std::abs(baked - v.value) / ref.localScale(xyz);
    if (inCornerZone(p, level, xyz)) {
      ++zone;
      zoneOver += rel > kVoxelTolerance;
      if (rel > worstZone.rel) worstZone = {rel, baked, v.value, xyz};
      continue;
    }
    ++compared;
    sumBaked += baked;
    sumRef += v.value;
    missing += v.value > 0.0 && !result.fluence->tree().isValueOn(xyz);
    over += rel > kVoxelTolerance;
    if (v.interior) ++interior, maxInterior = std::max(maxInterior, rel);
    else maxOutline = std::max(maxOutline, rel);
    if (rel > worst.rel) worst = {rel, baked, v.value, xyz};
  }
  const double powerRatio = sumRef > 0.0 ? sumBaked / sumRef : 0.0;

  std::printf("[PlanarMirrors] scene %d level %d: h %.4f m, patch %.0f voxels across; %d voxels compared (%d interior, "
              "%d missing): max |err|/E_local %.2e (interior %.2e, outline %.2e), %d over %.0e; power ratio %.7f; "
              "corner zones: %d voxels, max %.2e, %d over; %llu beams, bake %.2f s\n",
              sceneIndex, level, c.h, c.patchWidth, compared, interior, missing, worst.rel, maxInterior, maxOutline, over,
              kVoxelTolerance, powerRatio, zone, worstZone.rel, zoneOver, (unsigned long long)result.stats.beams,
              bakeSeconds);
  RecordProperty("max_relative_error", std::to_string(worst.rel));
  RecordProperty("voxels_over_tolerance", std::to_string(over));
  RecordProperty("voxels_compared", std::to_string(compared));
  RecordProperty("power_ratio", std::to_string(powerRatio));
  RecordProperty("corner_zone_voxels", std::to_string(zone));
  RecordProperty("corner_zone_max_relative_error", std::to_string(worstZone.rel));
  RecordProperty("bake_seconds", std::to_string(bakeSeconds));

  EXPECT_GT(compared, 1000);
  EXPECT_EQ(over, 0) << over << " of " << compared << " voxels differ from the box-averaged image source by more than "
                     << kVoxelTolerance << " E_local; worst at (" << worst.at.x() << ", " << worst.at.y() << ", "
                     << worst.at.z() << "): baked " << worst.baked << ", reference " << worst.ref << ", E_local "
                     << ref.localScale(worst.at) << " W/m^2 (scene seed " << c.seed << ", level " << level << ")";
  EXPECT_LE(std::abs(powerRatio - 1.0), kPowerTolerance)
      << "sum of baked / sum of reference over the compared voxels = " << powerRatio;
}

INSTANTIATE_TEST_SUITE_P(PlanarMirrorsSeeded, PlanarMirrors,
                         ::testing::Combine(::testing::Range(0, kScenes), ::testing::Range(0, kMaxLevel + 1)),
                         [](const ::testing::TestParamInfo<std::tuple<int, int>>& info) {
                           return "scene" + std::to_string(std::get<0>(info.param)) + "_level" +
                                  std::to_string(std::get<1>(info.param));
                         });

// ---------------------------------------------------------------------------------------------
// Validation of the reference on scene 0 by two independent quadratures.

double radicalInverse(uint64_t i, uint64_t base) {
  double f = 1.0, r = 0.0;
  while (i > 0) {
    f /= double(base);
    r += f * double(i % base);
    i /= base;
  }
  return r;
}

// (a) The beam as half-spaces (four side planes through L' and the front side of the mirror
// plane, and z > zEnd), which are linear in z along a vertical line: the lit z-interval of each
// (x, y) in closed form, int dz / (rho^2 + (z - z')^2) = [atan((z - z') / rho)] / rho, and an
// n x n midpoint grid over the voxel's square (the integrand is continuous in (x, y), with kinks
// along lines: O(1/n^2)).
double planesAndArctan(const ImageSourceReference& ref, const MirrorCase& c, const openvdb::Coord& xyz, int n) {
  const double h = c.h;
  const Vec3 L = ref.image();
  const Vec3 centre = (c.quad[0] + c.quad[1] + c.quad[2] + c.quad[3]) * 0.25;
  // Half-spaces a . P >= b.
  std::vector<std::pair<Vec3, double>> halfSpaces;
  for (int k = 0; k < 4; ++k) {
    Vec3 m = (c.quad[k] - L).cross(c.quad[(k + 1) % 4] - L);
    if (m.dot(centre - L) < 0.0) m = -m;
    halfSpaces.push_back({m, m.dot(L)});
  }
  halfSpaces.push_back({c.normal, c.normal.dot(c.quad[0])});
  const double power = c.intensity * meanComponent(c.reflectance);
  double sum = 0.0;
  for (int a = 0; a < n; ++a)
    for (int b = 0; b < n; ++b) {
      const double x = (xyz.x() - 0.5 + (a + 0.5) / n) * h, y = (xyz.y() - 0.5 + (b + 0.5) / n) * h;
      double z0 = std::max((xyz.z() - 0.5) * h, ref.zEnd()), z1 = (xyz.z() + 0.5) * h;
      for (const auto& [m, off] : halfSpaces) {
        // m.x x + m.y y + m.z z >= off.
        const double rest = off - m.x() * x - m.y() * y;
        if (m.z() > 0.0) z0 = std::max(z0, rest / m.z());
        else if (m.z() < 0.0) z1 = std::min(z1, rest / m.z());
        else if (rest > 0.0) z1 = z0;
      }
      if (!(z0 < z1)) continue;
      const double rho = std::hypot(x - L.x(), y - L.y());
      sum += power * (std::atan((z1 - L.z()) / rho) - std::atan((z0 - L.z()) / rho)) / rho;
    }
  return sum / (double(n) * n) / h;  // (1/h^3) * (h/n)^2 per cell
}

// (b) Brute force: N Halton points (bases 2, 3, 5) in the cube, phi where lit, 0 elsewhere.
double haltonAverage(const ImageSourceReference& ref, const openvdb::Coord& xyz, int count) {
  const double h = ref.h();
  double sum = 0.0;
  for (int i = 1; i <= count; ++i) {
    const Vec3 p((xyz.x() - 0.5 + radicalInverse(i, 2)) * h, (xyz.y() - 0.5 + radicalInverse(i, 3)) * h,
                 (xyz.z() - 0.5 + radicalInverse(i, 5)) * h);
    if (ref.lit(p)) sum += ref.fluence(p);
  }
  return sum / count;
}

TEST(PlanarMirrorsReference, MatchesIndependentQuadratures) {
  const Prepared& p = prepared(0);
  const ImageSourceReference& ref = *p.ref;
  // Voxels to check: partially covered ones spread along the outline (every few), the voxels
  // holding the patch's corners on z = 0, and a few interior ones.
  std::vector<openvdb::Coord> partial, interior;
  for (const auto& [xyz, v] : p.band) {
    const double cover = v.value / ref.localScale(xyz);
    if (v.interior) interior.push_back(xyz);
    else if (cover > 0.02 && cover < 0.98) partial.push_back(xyz);
  }
  ASSERT_GE(partial.size(), 20u);
  ASSERT_GE(interior.size(), 4u);
  std::vector<openvdb::Coord> check;
  for (size_t i = 0; i < 16; ++i) check.push_back(partial[i * partial.size() / 16]);
  for (int k = 0; k < 4; ++k) {  // the voxels holding the patch corners on z = 0 and on z = -2 h
    const Vec3 f = onPlaneZ(ref.image(), p.c.quad[k], 0.0);
    check.push_back(openvdb::Coord(int(std::lround(f.x() / p.c.h)), int(std::lround(f.y() / p.c.h)), 0));
    const Vec3 g = onPlaneZ(ref.image(), p.c.quad[k], -2.0 * p.c.h);
    check.push_back(openvdb::Coord(int(std::lround(g.x() / p.c.h)), int(std::lround(g.y() / p.c.h)), -2));
  }
  for (size_t i = 0; i < 4; ++i) check.push_back(interior[i * interior.size() / 4]);

  // Tolerances: (a) is accurate to ~1e-5 E_local (512^2 cells, kinks O(1/n^2)), so the two agree
  // to the reference's own error budget, 3e-5 E_local; (b) 10^5 Halton points on a discontinuous
  // integrand err by ~N^(-2/3) ~ 5e-4 (measured below), checked at 3e-3.
  double worstPlanes = 0.0, worstHalton = 0.0;
  for (const openvdb::Coord& xyz : check) {
    const double scale = ref.localScale(xyz);
    const double r = ref.voxelAverage(xyz);
    const double a = planesAndArctan(ref, p.c, xyz, 512);
    const double b = haltonAverage(ref, xyz, 100000);
    worstPlanes = std::max(worstPlanes, std::abs(r - a) / scale);
    worstHalton = std::max(worstHalton, std::abs(r - b) / scale);
    std::printf("[PlanarMirrorsReference] voxel (%d, %d, %d): cover %.4f, reference %.8g, planes+arctan %.8g (%.2e), "
                "Halton 1e5 %.8g (%.2e) [/E_local]\n",
                xyz.x(), xyz.y(), xyz.z(), r / scale, r, a, (r - a) / scale, b, (r - b) / scale);
    EXPECT_LE(std::abs(r - a), 3e-5 * scale) << "voxel (" << xyz.x() << ", " << xyz.y() << ", " << xyz.z() << ")";
    EXPECT_LE(std::abs(r - b), 3e-3 * scale) << "voxel (" << xyz.x() << ", " << xyz.y() << ", " << xyz.z() << ")";
  }
  std::printf("[PlanarMirrorsReference] %zu voxels: worst |ref - planes+arctan| %.2e E_local, worst |ref - Halton| "
              "%.2e E_local; reference of scene 0 took %.2f s\n",
              check.size(), worstPlanes, worstHalton, p.seconds);
  RecordProperty("worst_planes_arctan", std::to_string(worstPlanes));
  RecordProperty("worst_halton", std::to_string(worstHalton));
}

}  // namespace
