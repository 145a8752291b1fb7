// Section rasterization: the exact box filter (issue 11), built on the paper's flux density of a
// light-beam section (Brière and Poulin, "Adaptive Representation of Specular Light Flux",
// Graphics Interface 2000; section 3, Fig. 5: E = I dOmega / dA, or the barycentric interpolation
// of the supporting rays' wavefronts).
//
// Every voxel receives (1/V) int_voxel E dV of the section, with E the perpendicular flux density.
//
// The slicing model. The section is cut by the planes w = const perpendicular to the dominant axis
// of its mean direction (w: that world coordinate). Each plane meets the three supporting rays at
// X_i(w), linear in w, so the slice is the triangle X_0 X_1 X_2 (clipped by the section's end
// caps, the planes through the A_i and through the B_i), and the beam is the family of straight
// beamlets sum_i b_i X_i(w) with the light's flux spread in b as the rays' throughputs
// interpolated, sum_i b_i T_i (uniformly where they are equal). The power through the
// slice is Phi = I dOmega T and the track length per unit w of the beamlets is |u| = |dX/dw|, so
//     (1/V) int_voxel E dV = (1/h^3) int dw int_{slice(w) ∩ pixel} E_perp dA,
// with E_perp distributed over each slice by the paper's models and normalized so that every
// slice carries exactly Phi |u| dw: for the triangle-area model E_perp ~ 1 / A_perp(tau), A_perp
// the area of the beam's cross-section perpendicular to its mean direction n at tau = P.n (the
// plane through P along the beam, Fig. 5; a constant density per oblique w-slice would be off to
// first order in the beam width), normalized by the pieces' own sum of 1 / A_perp where they are
// the whole slice triangle (so the slice carries exactly its power) and by the 7-point mean of
// 1 / A_perp over the uncut triangle where a cap or the grid edge cuts it; for the wavefront model E_perp = I sum_i b_i T_i |fluxFactor_i(t_i)|, linear
// in b, normalized exactly. Summed over voxels this is Phi |u| (w1 - w0) = Phi times the beam
// length: the track-length identity holds exactly, for any beam width, thin or focusing.
//
// The inner integral is exact: polygon_coverage.h clips each slice polygon against the pixel
// footprints of the voxels and returns each piece's area and centroid (a linear density is
// integrated exactly by its value at the centroid). The outer integral over w uses the midpoint
// rule on pieces between breakpoints: voxel layer boundaries, the w of every A_i and B_i (where a
// cap starts or stops sweeping the slice) and the roots of the slice area A(w) (a focus). Between
// breakpoints each pixel's share of the slice is continuous and bounded by the slice's power (a
// focus stays finite; pieces on a focal plane are floored at kMinPerpAreaRatio); its derivative
// jumps where a slice edge parallel to a pixel side crosses it (elsewhere it is C1). For slice vertices
// moving at most s pixels per voxel of w, n sub-slices per voxel of depth err by at most s/(8 n^2)
// of a fully lit voxel per kink crossed, and by (rho^2 / 12 n^2) relative on a smooth interior
// where the slice area changes by the fraction rho per voxel; n = kSubslicesBase + kSubslicesPerSlope*s
// keeps the kink term near 1e-4 at s ~ 1 (see kSubslicesPerSlope; inside media, where whole
// volumes are rasterized, a coarser rate, kMediaSubslicesPerSlope). The shares of one sub-slice sum to
// its power, so the rule never changes the power, only where inside a voxel layer it is put.
// A layer the caps do not cut whose footprint lies in one pixel (a beam thinner than a voxel) is
// not sliced at all: its whole share, the layer's depth, goes to that voxel, exactly.
#include "section_raster.h"

#include "polygon_coverage.h"
#include "receiver_band.h"
#include "scene/medium.h"
#include "track_length.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <vector>

namespace caustic::bake {
namespace {

// Rays within this cosine of the mean direction only (about 87 degrees); wider beams have no
// meaningful slicing and go to the fallback (counted as degenerate). Only sections in
// heterogeneous regions get here wider than 30 degrees: other fans are deposited as their
// beamlets (depositFanBeamlets, below).
constexpr double kMinCosToMean = 0.05;
// Every ray must advance along the slicing axis by at least this fraction of its length.
constexpr double kMinAxisCosine = 0.02;
// A cap plane (through the A_i or the B_i) is used when every ray crosses it forwards at least at
// this cosine; otherwise the cap is the plane w = mean w of its points.
constexpr double kMinCapCosine = 1e-3;
// Sub-slices per voxel of depth: n = kSubslicesBase + kSubslicesPerSlope * s, s the largest slice
// vertex speed (pixels per voxel of w), capped at kMaxSubslices. Per kink the midpoint rule errs by
// at most s / (8 n^2) of a fully lit voxel; with n >= 11 s that is below 1e-3 s^-1 / 8 ~ 1e-4 for
// s ~ 1, and at s -> 0 (a beam along the axis, no vertex moves) two sub-slices are exact.
constexpr double kSubslicesBase = 2.0;
constexpr double kSubslicesPerSlope = 11.0;
constexpr int kMaxSubslices = 48;
// Inside media (the attenuating rasterizer below) every section is rasterized over its whole
// volume, and the rate above is far finer than a volume needs: n = kMediaSubslicesBase +
// kMediaSubslicesPerSlope * s errs per kink by at most s / (8 (3 + s)^2) <= 1/96 of a fully lit
// voxel (at s = 3), on the voxels a slice edge or corner crosses only (inside a beam, the edges
// between its sections); the shares of a sub-slice still sum to its power, so nothing is gained
// or lost. Base 3 is the lowest base at which the worst voxel of MediaBake.MirrorBeamInFog...
// stays within the test's tolerance (base 2 does not); against a fine light image it leaves the
// fog's error about where the clear rate does, for a fraction of the bake time (measurements:
// docs/design-measurements.md, "Media sub-slice rate").
constexpr double kMediaSubslicesBase = 3.0;
constexpr double kMediaSubslicesPerSlope = 1.0;
// Slice triangles smaller than this (pixels^2) are a focus point: their power goes to the pixel
// of their centroid.
constexpr double kPointSliceArea = 1e-18;
// Floor of A_perp relative to the slice's mean perpendicular area, for pieces on a focus plane.
constexpr double kMinPerpAreaRatio = 1e-4;
// Where 1 / A_perp varies by more than this factor over a slice (a focal plane crosses it), the
// slice's normalization is the sum over its pieces instead of the quadrature over the triangle.
constexpr double kMaxInversePerpSpread = 4.0;
// Dunavant's 7-point rule, exact for polynomials of degree 5 on a triangle: barycentric
// coordinates and weight (summing to 1).
constexpr double kTriangleRule[7][4] = {
    {1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0, 0.225},
    {0.0597158717, 0.4701420641, 0.4701420641, 0.1323941527},
    {0.4701420641, 0.0597158717, 0.4701420641, 0.1323941527},
    {0.4701420641, 0.4701420641, 0.0597158717, 0.1323941527},
    {0.7974269853, 0.1012865073, 0.1012865073, 0.1259391805},
    {0.1012865073, 0.7974269853, 0.1012865073, 0.1259391805},
    {0.1012865073, 0.1012865073, 0.7974269853, 0.1259391805}};

// Depths where the integrand of the depth rule has a kink or a jump: 6 ray ends, 2 fallback caps,
// 2 roots of the slice area (fixed capacity: no allocation per section).
struct Breaks {
  std::array<double, 12> v{};
  int n = 0;
  void push_back(double w) {
    if (n < int(v.size()) && std::isfinite(w)) v[size_t(n++)] = w;
  }
  double* begin() { return v.data(); }
  double* end() { return v.data() + n; }
};

// One cap as a half-plane of the slice at w, in pixel coordinates: a x + b y <= c0 + c1 w.
struct CapLine {
  double a = 0.0, b = 0.0, c0 = 0.0, c1 = 0.0;
};

struct SliceFrame {
  int axis = 2, uAxis = 0, vAxis = 1;
  double sign = 1.0;  // the section advances along +axis (1) or -axis (-1)
  // Ray i in pixel coordinates of the slice at world coordinate w: (pu + qu w, pv + qv w).
  std::array<double, 3> pu{}, qu{}, pv{}, qv{};
  std::array<double, 3> startW{}, lengthPerW{};  // A_i's w; distance along ray i per unit of w
  CapLine start, end;
  Point2 ray(int i, double w) const { return {pu[i] + qu[i] * w, pv[i] + qv[i] * w}; }
};

// The plane through a section's three start (or end) points q, its unit normal m turned along the
// rays: planar when every ray crosses it forwards at cosine >= kMinCapCosine (the rasterizer's
// caps, capLine, and the tally's beamlets, SlicedBeamlets).
struct CapPlane {
  bool planar = false;
  Vec3 m{0.0};
};
CapPlane capPlane(const std::array<Vec3, 3>& q, const std::array<Vec3, 3>& dir) {
  CapPlane c;
  c.m = (q[1] - q[0]).cross(q[2] - q[0]);
  const double len = c.m.length();
  c.planar = len > 0.0 && std::isfinite(len);
  if (c.planar) {
    c.m /= len;
    if (c.m.dot(dir[0] + dir[1] + dir[2]) < 0.0) c.m = -c.m;
    for (int i = 0; i < 3 && c.planar; ++i) c.planar = c.m.dot(dir[i]) >= kMinCapCosine;
  }
  return c;
}

// Half-plane of points on the forward side of the plane through q (start) or on its near side
// (end), or the axis plane through their mean when the plane is not crossed forwards by every ray.
CapLine capLine(const std::array<Vec3, 3>& q, const std::array<Vec3, 3>& dir, bool isStart, const SliceFrame& f,
                double h, Breaks& breaks) {
  const CapPlane plane = capPlane(q, dir);
  const bool planar = plane.planar;
  const Vec3& m = plane.m;
  CapLine c;
  if (!planar) {  // w on the forward side of the mean w (start) or before it (end)
    const double wMean = (q[0][f.axis] + q[1][f.axis] + q[2][f.axis]) / 3.0;
    breaks.push_back(wMean);
    const double s = isStart ? f.sign : -f.sign;  // inside: s (w - wMean) >= 0, i.e. 0 <= s w - s wMean
    c.c0 = -s * wMean;
    c.c1 = s;
    return c;
  }
  const double offset = (q[0].dot(m) + q[1].dot(m) + q[2].dot(m)) / 3.0;
  // World point (h (x - 1/2), h (y - 1/2), w) on the slice: m.X = h mu x + h mv y + ma w - h (mu + mv) / 2.
  const double mu = m[f.uAxis], mv = m[f.vAxis], ma = m[f.axis];
  const double s = isStart ? -1.0 : 1.0;  // start: m.X >= offset; end: m.X <= offset
  c.a = s * mu * h;
  c.b = s * mv * h;
  c.c0 = s * (offset + 0.5 * h * (mu + mv));
  c.c1 = -s * ma;
  return c;
}

// The section's slice polygon at w: the ray triangle, counter-clockwise, clipped by both caps.
// Returns the triangle's signed area (pixels^2).
double slicePolygon(const SliceFrame& f, double w, Polygon2& out, Polygon2& scratch) {
  Polygon2 tri;
  for (int i = 0; i < 3; ++i) tri.add(f.ray(i, w));
  const double a2 = doubleSignedArea(tri);
  if (a2 < 0.0) std::swap(tri.v[1], tri.v[2]);
  clipHalfPlane(tri, f.start.a, f.start.b, f.start.c0 + f.start.c1 * w, scratch);
  clipHalfPlane(scratch, f.end.a, f.end.b, f.end.c0 + f.end.c1 * w, out);
  return 0.5 * a2;
}

// Scratch buffers of one layer, reused across sections by each thread.
struct Piece {
  size_t index;     // pixel in the layer buffer
  double weight;    // covered / A_perp at the centroid
  double covered;   // area of slice ∩ pixel, pixels
  Point2 centroid;  // of that piece, pixel coordinates
  Rgb wave{0.0};    // covered * E_wavefront at the centroid (wavefront model only)
};
struct LayerBuffers {
  std::vector<Piece> pieces;     // of the current sub-slice
  std::vector<double> fraction;  // int dw of area(slice ∩ pixel) / A(w), world length
  std::vector<Rgb> wave;         // the same with the wavefront model's weights, per channel
  std::vector<Rgb> attenuated;   // fraction with each sub-slice weighted by exp(-sigma_t s(w)) (media only)
};
thread_local LayerBuffers tlsBuffers;

// Barycentric coordinates (b1, b2) of a point in the slice triangle X0 X1 X2, as affine functions
// of the point set up once per sub-slice (the attenuation of every piece is interpolated with
// them), clamped to the triangle against rounding (every piece's centroid lies inside it).
struct SliceBarycentrics {
  bool valid = false;
  double c1 = 0.0, x1 = 0.0, y1 = 0.0, c2 = 0.0, x2 = 0.0, y2 = 0.0;
  SliceBarycentrics() = default;
  SliceBarycentrics(const Point2& p0, const Point2& p1, const Point2& p2) {
    const double a2 = (p1.x - p0.x) * (p2.y - p0.y) - (p2.x - p0.x) * (p1.y - p0.y);
    valid = a2 != 0.0;
    if (!valid) return;
    x1 = (p2.y - p0.y) / a2, y1 = -(p2.x - p0.x) / a2, c1 = -(x1 * p0.x + y1 * p0.y);
    x2 = -(p1.y - p0.y) / a2, y2 = (p1.x - p0.x) / a2, c2 = -(x2 * p0.x + y2 * p0.y);
  }
  void at(const Point2& c, double& b1, double& b2) const {
    b1 = std::clamp(c1 + x1 * c.x + y1 * c.y, 0.0, 1.0);
    b2 = std::clamp(c2 + x2 * c.x + y2 * c.y, 0.0, 1.0 - b1);
  }
};

// FluxModel::Auto: the wavefront model where the three rays' flux densities T_i |fluxFactor_i|
// stay within kAutoWavefrontSpread of each other at both ends of the section, the triangle-area
// model elsewhere. Near a point focus the interpolation of three nearly singular values misplaces
// power (the glass sphere's central focus: far more of the fluence misplaced with the wavefront
// model than with the triangle-area model), while across smooth wide beams it follows the
// gradient the triangle-area model flattens. Against fine bakes at the defaults, auto takes most
// of the wavefront model's gain on the ring and stays near the triangle-area model on the glass
// sphere, where the wavefront model is worse. A stricter rule (factor 1.5, and no focus inside
// the section) lost the ring's gain: its line foci are inside most sections and harmless there
// (measurements: docs/design-measurements.md, "Auto flux model").
constexpr double kAutoWavefrontSpread = 4.0;
bool wavefrontWellConditioned(const SectionGeometry& sec) {
  for (int end = 0; end < 2; ++end) {
    double lo = 1e300, hi = 0.0;
    for (int i = 0; i < 3; ++i) {
      const double length = end ? (sec.end[i] - sec.start[i]).length() : 0.0;
      const double spread = 1.0 + length * sec.curvatureTrace[i] + length * length * sec.curvatureDet[i];
      const double e = meanComponent(sec.throughput[i]) * std::abs(sec.fluxFactor[i] / spread);
      if (!std::isfinite(e) || !(e > 0.0)) return false;
      lo = std::min(lo, e), hi = std::max(hi, e);
    }
    if (hi > kAutoWavefrontSpread * lo) return false;
  }
  return true;
}

// Fallback for a section in a heterogeneous region (whose optical-depth tables are per ray) too
// wide to slice: its whole power along the beamlet through the centroids of its ends, by exact
// track length.
void depositFallback(const SectionGeometry& sec, const Rgb& iOmega, const RasterGrid& grid, GridAccumulator& out,
                     RasterCounters& counters) {
  ++counters.degenerateSections;
  const Vec3 a = (sec.start[0] + sec.start[1] + sec.start[2]) / 3.0;
  const Vec3 b = (sec.end[0] + sec.end[1] + sec.end[2]) / 3.0;
  const Rgb t = (sec.throughput[0] + sec.throughput[1] + sec.throughput[2]) / 3.0;
  const Rgb power = iOmega * t;
  if (isFinite(a) && isFinite(b) && isFinite(power)) depositTrackLength(a, b, power, grid, out, counters, sec.extinction,
                                                                   sec.depth ? &(*sec.depth)[0] : nullptr);
}

// Whether the box of the section's six points misses every voxel that can be stored (the narrow
// band's box, or the grid): such a section deposits nothing and is dropped before any set-up (a
// glass sphere's inner chords). NaN bounds fall through to the set-up's checks.
bool missesStorableVoxels(const SectionGeometry& sec, const RasterGrid& grid) {
  const IndexSpace index = grid.indexSpace();
  openvdb::CoordBBox box = grid.indexBounds;
  if (grid.band) {
    if (grid.bandBounds.empty()) return true;
    box.intersect(grid.bandBounds);
  }
  for (int a = 0; a < 3; ++a) {
    double lo = 1e300, hi = -1e300;
    for (int i = 0; i < 3; ++i) {
      lo = std::min({lo, sec.start[i][a], sec.end[i][a]});
      hi = std::max({hi, sec.start[i][a], sec.end[i][a]});
    }
    // Voxel k covers [(k - 1/2) h, (k + 1/2) h].
    if (hi < index.toWorld(box.min()[a] - 0.5) || lo > index.toWorld(box.max()[a] + 0.5)) return true;
  }
  return false;
}

// How a section is sliced: its frame, its breakpoints in w and the quadratic of its perpendicular
// cross-section (the per-section constants of the rasterizer).
struct SectionSlicing {
  SliceFrame f;
  Vec3 n;                   // the rays' mean direction (unit): the perpendicular cross-section's normal
  Vec3 d;                   // the centroid beamlet's direction (unit): the flux vector's direction
  double lengthPerW = 0.0;  // |u|: the centroid beamlet's length per unit w
  double speed = 0.0;       // the largest slice vertex speed, pixels per voxel of w
  Breaks breaks;            // sorted
  // Depths (times sign, so increasing along the beam) between which no cap cuts a slice.
  double uncutLo = -1e300, uncutHi = 1e300;
  std::array<double, 3> perpArea{};  // A_perp(tau) = perpArea[0] + tau perpArea[1] + tau^2 perpArea[2]
  double wLo = 1e300, wHi = -1e300;  // the section's w range, clipped to the grid
};

enum class Slicing { Sliced, Degenerate, Fallback };

// The slicing axis (the dominant axis of the rays' mean direction n) and the rays in pixel
// coordinates (x = world / h + 1/2: pixel i is voxel i's footprint). Non-finite rays are
// degenerate; rays too far from n or from the axis cannot be sliced (Fallback).
Slicing sliceFrame(const SectionGeometry& sec, const IndexSpace& index, SectionSlicing& s, std::array<Vec3, 3>& edge,
                   std::array<Vec3, 3>& dir) {
  Vec3 meanDir(0.0);
  for (int i = 0; i < 3; ++i) {
    edge[i] = sec.end[i] - sec.start[i];
    if (!isFinite(edge[i]) || !isFinite(sec.start[i])) return Slicing::Degenerate;
    dir[i] = normalized(edge[i]);
    meanDir += dir[i];
  }
  s.n = normalized(meanDir);
  SliceFrame& f = s.f;
  f.axis = 0;
  for (int a = 1; a < 3; ++a)
    if (std::abs(s.n[a]) > std::abs(s.n[f.axis])) f.axis = a;
  f.uAxis = (f.axis + 1) % 3;
  f.vAxis = (f.axis + 2) % 3;
  f.sign = s.n[f.axis] >= 0.0 ? 1.0 : -1.0;
  for (int i = 0; i < 3; ++i)
    if (dir[i].dot(s.n) < kMinCosToMean || f.sign * dir[i][f.axis] < kMinAxisCosine) return Slicing::Fallback;
  Vec3 u(0.0);  // d(beamlet)/dw of the centroid beamlet, world units per unit w (u[axis] = sign)
  for (int i = 0; i < 3; ++i) {
    const double ea = edge[i][f.axis];
    const Vec3 perW = edge[i] / ea;  // the ray's displacement per unit w
    f.qu[i] = index.toIndex(perW[f.uAxis]);
    f.qv[i] = index.toIndex(perW[f.vAxis]);
    f.startW[i] = sec.start[i][f.axis];
    f.pu[i] = index.toIndex(sec.start[i][f.uAxis]) + 0.5 - f.qu[i] * f.startW[i];
    f.pv[i] = index.toIndex(sec.start[i][f.vAxis]) + 0.5 - f.qv[i] * f.startW[i];
    f.lengthPerW[i] = perW.length();
    u += perW * (f.sign / 3.0);
    s.speed = std::max(s.speed, index.toWorld(std::hypot(f.qu[i], f.qv[i])));
  }
  s.lengthPerW = u.length();
  s.d = u / s.lengthPerW;
  return Slicing::Sliced;
}

// The roots of the slice triangle's signed area, a quadratic in w: a focus or an inversion.
void addSliceAreaRoots(const SliceFrame& f, Breaks& breaks) {
  const double d1u = f.pu[1] - f.pu[0], d1v = f.pv[1] - f.pv[0], e1u = f.qu[1] - f.qu[0], e1v = f.qv[1] - f.qv[0];
  const double d2u = f.pu[2] - f.pu[0], d2v = f.pv[2] - f.pv[0], e2u = f.qu[2] - f.qu[0], e2v = f.qv[2] - f.qv[0];
  const double c = d1u * d2v - d1v * d2u;
  const double b = d1u * e2v - d1v * e2u + e1u * d2v - e1v * d2u;
  const double a = e1u * e2v - e1v * e2u;
  if (a != 0.0) {
    const double disc = b * b - 4.0 * a * c;
    if (disc >= 0.0) {
      const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
      breaks.push_back(q / a);
      if (q != 0.0) breaks.push_back(c / q);
    }
  } else if (b != 0.0) {
    breaks.push_back(-c / b);
  }
}

// Area of the cross-section perpendicular to n at tau = P.n, a quadratic in tau: the rays meet
// that plane at A_i + e_i (tau - A_i.n) / (e_i.n).
std::array<double, 3> perpendicularArea(const SectionGeometry& sec, const std::array<Vec3, 3>& edge, const Vec3& n) {
  std::array<Vec3, 3> p0, p1;  // P_i(tau) = p0_i + tau p1_i
  for (int i = 0; i < 3; ++i) {
    const double en = edge[i].dot(n);
    p1[i] = edge[i] / en;
    p0[i] = sec.start[i] - p1[i] * sec.start[i].dot(n);
  }
  const Vec3 d1 = p0[1] - p0[0], g1 = p1[1] - p1[0], d2 = p0[2] - p0[0], g2 = p1[2] - p1[0];
  return {0.5 * d1.cross(d2).dot(n), 0.5 * (d1.cross(g2) + g1.cross(d2)).dot(n), 0.5 * g1.cross(g2).dot(n)};
}

// The whole slicing set-up of a section (sliceFrame, the caps, the breakpoints, the
// perpendicular area and the w range clipped to the grid).
Slicing setUpSlicing(const SectionGeometry& sec, const RasterGrid& grid, SectionSlicing& s) {
  const IndexSpace index = grid.indexSpace();
  const double h = index.voxelSize();
  std::array<Vec3, 3> edge, dir;
  const Slicing frame = sliceFrame(sec, index, s, edge, dir);
  if (frame != Slicing::Sliced) return frame;
  SliceFrame& f = s.f;
  for (int i = 0; i < 3; ++i) {
    s.breaks.push_back(sec.start[i][f.axis]);
    s.breaks.push_back(sec.end[i][f.axis]);
  }
  f.start = capLine(sec.start, dir, true, f, h, s.breaks);
  f.end = capLine(sec.end, dir, false, f, h, s.breaks);
  // No cap cuts a slice past every A_i and before every B_i (a planar cap is crossed forwards by
  // every ray, so a slice past all its points lies wholly on the inner side; the fallback cap is
  // the plane w = mean, between the points' extremes).
  for (int i = 0; i < 3; ++i) {
    s.uncutLo = std::max(s.uncutLo, f.sign * sec.start[i][f.axis]);
    s.uncutHi = std::min(s.uncutHi, f.sign * sec.end[i][f.axis]);
  }
  addSliceAreaRoots(f, s.breaks);
  s.perpArea = perpendicularArea(sec, edge, s.n);
  // The w range of the section (every beamlet runs between the planes through the A_i and the
  // B_i, which each ray crosses forwards), clipped to the grid.
  for (int i = 0; i < 3; ++i)
    for (double w : {sec.start[i][f.axis], sec.end[i][f.axis]}) s.wLo = std::min(s.wLo, w), s.wHi = std::max(s.wHi, w);
  const openvdb::Coord& gMin = grid.indexBounds.min();
  const openvdb::Coord& gMax = grid.indexBounds.max();
  s.wLo = std::max(s.wLo, index.toWorld(gMin[f.axis] - 0.5));
  s.wHi = std::min(s.wHi, index.toWorld(gMax[f.axis] + 0.5));
  std::sort(s.breaks.begin(), s.breaks.end());
  return Slicing::Sliced;
}

// Attenuation inside the section (media, absorbing glass; paper 3.2: "its attenuation at the
// beginning of this section is interpolated from the attenuations of the supporting light
// rays"). Each ray i carries T_i exp(-sigma_t s_i(w)) to the slice at w, s_i its distance from its
// start A_i, and a piece of the slice gets the barycentric interpolation of those at its
// centroid, relative to the section's mean start throughput (which the section power carries): both the
// attenuation along the section and its variation across the beam (the rays' paths to their
// starts differ in length) are kept to first order in the beam's width. A focus point and a
// one-pixel layer take the rays' mean (the beam is inside one voxel there).
struct SectionAttenuation {
  std::array<Rgb, 3> relativeStart{};  // T_i / mean T, per band (0 where the mean is 0)
  std::array<double, 3> rayLength{};
  bool grey = false;  // the same sigma_t in every band: one exp per ray, not three (the same values)

  SectionAttenuation(const SectionGeometry& sec, bool attenuating) {
    grey = sec.extinction.r() == sec.extinction.g() && sec.extinction.r() == sec.extinction.b();
    if (!attenuating) return;
    const Rgb tm = (sec.throughput[0] + sec.throughput[1] + sec.throughput[2]) / 3.0;
    for (int i = 0; i < 3; ++i) {
      for (int ch = 0; ch < 3; ++ch) relativeStart[i][ch] = tm[ch] > 0.0 ? sec.throughput[i][ch] / tm[ch] : 0.0;
      rayLength[i] = (sec.end[i] - sec.start[i]).length();
    }
  }
  // Ray r's attenuated throughput at the slice w, relative to the mean start throughput.
  Rgb ray(const SectionGeometry& sec, const SliceFrame& f, int r, double w) const {
    const double s = std::clamp((w - f.startW[r]) * f.sign * f.lengthPerW[r], 0.0, rayLength[r]);
    const double depth = sec.depth ? (*sec.depth)[size_t(r)].at(s) : s;
    return relativeStart[r] * (grey ? Rgb(std::exp(-sec.extinction.r() * depth)) : beerLambert(sec.extinction, depth));
  }
};

// One voxel layer k of the section: its w range and the pixels its slices can reach.
struct LayerFootprint {
  int k = 0;
  double w0 = 0.0, w1 = 0.0;
  double xMin = 1e300, xMax = -1e300, yMin = 1e300, yMax = -1e300;  // the slices' pixel bounds
  int i0 = 0, i1 = 0, j0 = 0, j1 = 0, nu = 0, nv = 0;               // clipped to the storable voxels
  size_t index(int i, int j) const { return size_t(j - j0) * nu + (i - i0); }
};

// The rasterizer of one section, compiled twice: with attenuation inside the section (media,
// absorbing glass) and without, so that a clear scene's sections run exactly the code they ran
// before media existed. run() walks the voxel layers along the slicing axis; each layer's shares
// are integrated (integrateThinLayer or integrateSlices, one sub-slice at a time) into the
// thread's layer buffers and then deposited (depositLayer).
template <bool kAttenuating>
class SectionRasterizer {
 public:
  SectionRasterizer(const SectionGeometry& sec, const Rgb& iOmega, const RasterGrid& grid, GridAccumulator& out,
                    RasterCounters& counters)
      : sec_(sec), iOmega_(iOmega), grid_(grid), out_(out), counters_(counters), h_(grid.voxelSize), att_(sec, kAttenuating) {}

  // The section must touch the storable voxels (missesStorableVoxels, tested before the set-up).
  void run() {
    const Slicing slicing = setUpSlicing(sec_, grid_, s_);
    if (slicing == Slicing::Degenerate) {
      ++counters_.degenerateSections;
      return;
    }
    if (slicing == Slicing::Fallback) {
      depositFallback(sec_, iOmega_, grid_, out_, counters_);
      return;
    }
    if (!(s_.wLo < s_.wHi)) return;
    const Rgb tMean = (sec_.throughput[0] + sec_.throughput[1] + sec_.throughput[2]) / 3.0;
    sectionPower_ = iOmega_ * tMean;
    // Clear sections whose rays carry different throughputs spread the power across the beam as
    // their barycentric interpolation, like the beamlets of the fans and of the track-length
    // tally (track_length_sink.cpp) and like the attenuating rasterizer (SectionAttenuation): a
    // uniform spread put the bright ray's share into the box where only the dim one enters it
    // (tools/soak's mirrors-4700000205: a spot's falloff across a coarse beam cut by the grid's
    // edge, 1.8x the tally). Equal throughputs keep the uniform shares bit for bit.
    if (!kAttenuating) {
      const double m = meanComponent(tMean);
      for (int r = 0; r < 3; ++r) tRel_[r] = m > 0.0 ? meanComponent(sec_.throughput[r]) / m : 1.0;
      tWeighted_ = m > 0.0 && std::isfinite(m) && !(tRel_[0] == tRel_[1] && tRel_[0] == tRel_[2]);
    }
    useWave_ = grid_.model == FluxModel::Wavefront || (grid_.model == FluxModel::Auto && wavefrontWellConditioned(sec_));
    needWave_ = useWave_ || grid_.modelErrorGrid;
    perVoxel_ = kAttenuating ? std::min(double(kMaxSubslices), std::ceil(kMediaSubslicesBase + kMediaSubslicesPerSlope * s_.speed))
                             : std::min(double(kMaxSubslices), std::ceil(kSubslicesBase + kSubslicesPerSlope * s_.speed));
    // Only the voxels of the narrow band's bounding box can be stored.
    vMin_ = grid_.indexBounds.min(), vMax_ = grid_.indexBounds.max();
    if (grid_.band) {
      if (grid_.bandBounds.empty()) return;
      vMin_ = openvdb::Coord::maxComponent(vMin_, grid_.bandBounds.min());
      vMax_ = openvdb::Coord::minComponent(vMax_, grid_.bandBounds.max());
    }
    const int axis = s_.f.axis;
    const int kLo = std::max(vMin_[axis], int(std::floor(s_.wLo / h_ + 0.5)));
    const int kHi = std::min(vMax_[axis], int(std::floor(s_.wHi / h_ + 0.5)));
    for (int k = kLo; k <= kHi; ++k) {
      LayerFootprint layer;
      if (!footprint(k, layer)) continue;
      clearBuffers(layer);
      if (!integrateThinLayer(layer)) integrateSlices(layer);
      depositLayer(layer);
    }
  }

 private:
  // Layer k's w range and pixel footprint: the ray triangles at both ends bound the slices between
  // (each vertex moves linearly), clipped to the storable voxels. False when nothing can be stored.
  bool footprint(int k, LayerFootprint& L) const {
    const SliceFrame& f = s_.f;
    L.k = k;
    L.w0 = std::max(s_.wLo, (k - 0.5) * h_), L.w1 = std::min(s_.wHi, (k + 0.5) * h_);  // within the band box
    if (!(L.w0 < L.w1)) return false;
    for (int i = 0; i < 3; ++i)
      for (double w : {L.w0, L.w1}) {
        const Point2 p = f.ray(i, w);
        L.xMin = std::min(L.xMin, p.x), L.xMax = std::max(L.xMax, p.x), L.yMin = std::min(L.yMin, p.y), L.yMax = std::max(L.yMax, p.y);
      }
    L.i0 = std::max(vMin_[f.uAxis], int(std::floor(L.xMin))), L.i1 = std::min(vMax_[f.uAxis], int(std::floor(L.xMax)));
    L.j0 = std::max(vMin_[f.vAxis], int(std::floor(L.yMin))), L.j1 = std::min(vMax_[f.vAxis], int(std::floor(L.yMax)));
    if (L.i0 > L.i1 || L.j0 > L.j1) return false;
    openvdb::Coord cMin, cMax;
    cMin[f.axis] = cMax[f.axis] = k;
    cMin[f.uAxis] = L.i0, cMax[f.uAxis] = L.i1, cMin[f.vAxis] = L.j0, cMax[f.vAxis] = L.j1;
    if (grid_.band && !bandTouches(*grid_.band, openvdb::CoordBBox(cMin, cMax))) return false;
    L.nu = L.i1 - L.i0 + 1, L.nv = L.j1 - L.j0 + 1;
    return true;
  }

  void clearBuffers(const LayerFootprint& L) {
    const size_t pixels = size_t(L.nu) * size_t(L.nv);
    buf_.fraction.assign(pixels, 0.0);
    if (needWave_) buf_.wave.assign(pixels, Rgb(0.0));
    if (kAttenuating) buf_.attenuated.assign(pixels, Rgb(0.0));
    if (buf_.pieces.size() < pixels) buf_.pieces.resize(pixels);
  }

  // A layer the caps do not cut, whose footprint lies in one pixel (a beam thinner than a voxel):
  // every sub-slice puts its whole normalized share, dw, into that pixel under either model, so the
  // integral is w1 - w0 exactly, without slicing. False (nothing done) for any other layer.
  bool integrateThinLayer(const LayerFootprint& L) {
    const SliceFrame& f = s_.f;
    const double w0 = L.w0, w1 = L.w1;
    const bool onePixel = L.nu == 1 && L.nv == 1 && int(std::floor(L.xMin)) == int(std::floor(L.xMax)) &&
                          int(std::floor(L.yMin)) == int(std::floor(L.yMax));
    if (!(onePixel && std::min(f.sign * w0, f.sign * w1) >= s_.uncutLo && std::max(f.sign * w0, f.sign * w1) <= s_.uncutHi))
      return false;
    buf_.fraction[0] = w1 - w0;
    if (needWave_) buf_.wave[0] = Rgb(w1 - w0);
    if (kAttenuating && sec_.depth) {  // heterogeneous: Simpson's rule on the rays' mean
      const double wm = 0.5 * (w0 + w1);
      buf_.attenuated[0] = Rgb(0.0);
      for (int r = 0; r < 3; ++r)
        buf_.attenuated[0] += (att_.ray(sec_, f, r, w0) + att_.ray(sec_, f, r, wm) * 4.0 + att_.ray(sec_, f, r, w1)) * ((w1 - w0) / 18.0);
      if (needWave_) buf_.wave[0] = buf_.attenuated[0];
    } else if (kAttenuating) {  // the rays' mean of int_w0^w1 T_r exp(-sigma s_r(w)) dw, s_r linear here (uncut)
      buf_.attenuated[0] = Rgb(0.0);
      for (int r = 0; r < 3; ++r) {
        const Rgb start = att_.ray(sec_, f, r, w0);
        const double slope = f.sign * f.lengthPerW[r];
        for (int ch = 0; ch < 3; ++ch) {
          const double x = sec_.extinction[ch] * slope * (w1 - w0);
          buf_.attenuated[0][ch] += start[ch] * (x != 0.0 ? -std::expm1(-x) / x : 1.0) * (w1 - w0) / 3.0;
        }
      }
      if (needWave_) buf_.wave[0] = buf_.attenuated[0];
    }
    return true;
  }

  // The midpoint rule on the pieces between breakpoints inside the layer's [w0, w1].
  void integrateSlices(const LayerFootprint& L) {
    const Breaks& breaks = s_.breaks;
    double a = L.w0;
    auto next = std::upper_bound(breaks.v.data(), breaks.v.data() + breaks.n, a);
    const double* end = breaks.v.data() + breaks.n;
    while (a < L.w1) {
      const double b = (next != end && *next < L.w1) ? *next : L.w1;
      if (next != end && *next < L.w1) ++next;
      if (!(b > a)) continue;
      const int m = std::max(1, int(std::ceil(perVoxel_ * (b - a) / h_)));
      const double dw = (b - a) / m;
      for (int q = 0; q < m; ++q) subSlice(L, a + (q + 0.5) * dw, dw);
      a = b;
    }
  }

  // The rays' attenuated throughputs at one slice: their mean and their barycentric interpolation
  // at a piece's centroid (kAttenuating only; otherwise 1).
  struct SliceAttenuation {
    std::array<Rgb, 3> ray;  // (left uninitialized unless attenuating: the rasterizer's hottest loop)
    Rgb mean{1.0};
    SliceBarycentrics bary;
    Rgb at(const Point2& c) const {
      if (!bary.valid) return mean;
      double b1, b2;
      bary.at(c, b1, b2);
      return ray[0] * (1.0 - b1 - b2) + ray[1] * b1 + ray[2] * b2;
    }
  };

  // One sub-slice at w of thickness dw: its polygon's pixel shares under the triangle-area model
  // (and the wavefront model where it is used), added to the layer buffers.
  void subSlice(const LayerFootprint& L, double w, double dw) {
    const SliceFrame& f = s_.f;
    const double area = std::abs(slicePolygon(f, w, poly_, scratch_));
    if (poly_.n < 3) return;
    SliceAttenuation sa;
    if (kAttenuating) {
      for (int r = 0; r < 3; ++r) sa.ray[r] = att_.ray(sec_, f, r, w);
      sa.mean = (sa.ray[0] + sa.ray[1] + sa.ray[2]) / 3.0;
      sa.bary = SliceBarycentrics(f.ray(0, w), f.ray(1, w), f.ray(2, w));
    }
    if (!(area > kPointSliceArea)) {  // a focus point: the slice's whole flux in one pixel
      Point2 c;
      areaAndCentroid(poly_, c);
      const int i = int(std::floor(c.x)), j = int(std::floor(c.y));
      if (i >= L.i0 && i <= L.i1 && j >= L.j0 && j <= L.j1) {
        buf_.fraction[L.index(i, j)] += dw;
        if (needWave_) buf_.wave[L.index(i, j)] += Rgb(dw) * sa.mean;
        if (kAttenuating) buf_.attenuated[L.index(i, j)] += sa.mean * dw;
      }
      return;
    }
    size_t nPieces = 0;
    const double norm = areaModelShares(L, w, dw, area, sa, nPieces);
    if (needWave_) wavefrontShares(w, dw, area, norm, sa, nPieces);
  }

  // Triangle-area model: E = Phi / A_perp(tau) at each piece's centroid, tau its position along
  // the mean direction n (the paper's plane through P along the beam, Fig. 5), normalized so the
  // slice carries exactly Phi |u| dw (the pieces' share of the b-weights, sum_i b_i T_i / mean T
  // where the rays' throughputs differ, uniform where they do not): the track
  // length is exact and the 1/A_perp variation across an oblique slice, first order in the beam
  // width, is kept. A piece on a focus plane (A_perp -> 0) is floored at kMinPerpAreaRatio of the
  // slice's mean, so the rule stays finite. Returns the normalization (0: the uniform shares).
  double areaModelShares(const LayerFootprint& L, double w, double dw, double area, const SliceAttenuation& sa, size_t& nPieces) {
    const SliceFrame& f = s_.f;
    Piece* const pieces = buf_.pieces.data();
    const double perpFloor = kMinPerpAreaRatio * area * h_ * h_ / s_.lengthPerW;
    auto inversePerp = [&](const Point2& c) {
      Vec3 x;
      x[f.axis] = w;
      x[f.uAxis] = h_ * (c.x - 0.5);
      x[f.vAxis] = h_ * (c.y - 0.5);
      const double tau = x.dot(s_.n);
      return 1.0 / std::max(perpFloor, std::abs(s_.perpArea[0] + tau * (s_.perpArea[1] + tau * s_.perpArea[2])));
    };
    // The rays' relative throughputs interpolated at a point of this slice (1 when they are equal).
    // It is affine in the pixel coordinates: t0 + tx x + ty y (floored at 0 against rounding).
    const SliceBarycentrics tBary = tWeighted_ ? SliceBarycentrics(f.ray(0, w), f.ray(1, w), f.ray(2, w)) : SliceBarycentrics();
    const double d1 = tRel_[1] - tRel_[0], d2 = tRel_[2] - tRel_[0];
    const double t0 = tRel_[0] + d1 * tBary.c1 + d2 * tBary.c2, tx = d1 * tBary.x1 + d2 * tBary.x2, ty = d1 * tBary.y1 + d2 * tBary.y2;
    auto throughputAt = [&](const Point2& c) { return std::max(0.0, t0 + tx * c.x + ty * c.y); };
    double uniform = 0.0, weighted = 0.0;
    forEachPixelCoverage(poly_, L.i0, L.i1, L.j0, L.j1, [&](int i, int j, double covered, const Point2& c) {
      const double wgt = tBary.valid ? covered * inversePerp(c) * throughputAt(c) : covered * inversePerp(c);
      Piece& pc = pieces[nPieces++];  // at most one piece per pixel of the layer's footprint
      pc.index = L.index(i, j);
      pc.weight = wgt;
      pc.covered = covered;
      pc.centroid = c;
      uniform += covered;
      weighted += wgt;
    });
    // The mean of 1 / A_perp over the whole slice triangle. Where the pieces are the whole
    // triangle (no cap or grid edge cuts it), their own sum: the slice then carries exactly its
    // power, whatever 1 / A_perp does inside a piece. Where it is cut, the 7-point degree-5 rule
    // over the uncut triangle (1 / A_perp is smooth there unless a focal plane crosses the slice,
    // where the pieces' own sum stands in again).
    double meanInverse = weighted > 0.0 ? weighted / uniform : 0.0;
    if (!(std::abs(uniform - area) <= 1e-9 * area)) {
      double quadrature = 0.0, lo = 1e300, hi = 0.0;
      const Point2 t0 = f.ray(0, w), t1 = f.ray(1, w), t2 = f.ray(2, w);
      for (const auto& r : kTriangleRule) {
        const double g = inversePerp({r[0] * t0.x + r[1] * t1.x + r[2] * t2.x, r[0] * t0.y + r[1] * t1.y + r[2] * t2.y});
        quadrature += tBary.valid ? r[3] * g * (r[0] * tRel_[0] + r[1] * tRel_[1] + r[2] * tRel_[2]) : r[3] * g;
        lo = std::min(lo, g), hi = std::max(hi, g);  // (the focal-plane test: 1 / A_perp alone)
      }
      if (hi <= kMaxInversePerpSpread * lo || !(weighted > 0.0)) meanInverse = quadrature;
    }
    const double norm = meanInverse > 0.0 && std::isfinite(meanInverse) ? dw / (area * meanInverse) : 0.0;
    for (const Piece* pc = pieces; pc != pieces + nPieces; ++pc) {
      const double share = norm > 0.0 ? norm * pc->weight : dw * pc->covered / area;
      buf_.fraction[pc->index] += share;
      if (kAttenuating) buf_.attenuated[pc->index] += sa.at(pc->centroid) * share;
    }
    return norm;
  }

  // Wavefront model: each ray's flux factor carried to its point on this slice, interpolated
  // barycentrically at the centroid of each pixel's piece (exact for the linear density), and
  // normalized like the triangle-area weights: the slice carries exactly its power, the
  // wavefronts give only its distribution. The integral of the linear density over the whole
  // triangle is its area times the mean of the corner values (a channel without a finite one
  // falls back to the triangle-area weights).
  void wavefrontShares(double w, double dw, double area, double norm, const SliceAttenuation& sa, size_t nPieces) {
    const SliceFrame& f = s_.f;
    Piece* const pieces = buf_.pieces.data();
    std::array<Rgb, 3> g;
    for (int r = 0; r < 3; ++r) {
      const double t = (w - f.startW[r]) * f.sign * f.lengthPerW[r];  // distance from A_r
      const double spread = 1.0 + t * sec_.curvatureTrace[r] + t * t * sec_.curvatureDet[r];
      const double ff = std::abs(sec_.fluxFactor[r] / spread);
      g[r] = sec_.intensity * sec_.throughput[r] * ff;
    }
    const Point2 x0 = f.ray(0, w), x1 = f.ray(1, w), x2 = f.ray(2, w);
    const double a2 = (x1.x - x0.x) * (x2.y - x0.y) - (x2.x - x0.x) * (x1.y - x0.y);
    for (size_t q2 = 0; q2 < nPieces; ++q2) {
      Piece& pc = pieces[q2];
      const Point2& c = pc.centroid;
      const double b1 = ((c.x - x0.x) * (x2.y - x0.y) - (x2.x - x0.x) * (c.y - x0.y)) / a2;
      const double b2 = ((x1.x - x0.x) * (c.y - x0.y) - (c.x - x0.x) * (x1.y - x0.y)) / a2;
      const Rgb e = (g[0] * (1.0 - b1 - b2) + g[1] * b1 + g[2] * b2) * pc.covered;
      pc.wave = isFinite(e) ? e : Rgb(0.0);
    }
    const Rgb waveMean = (g[0] + g[1] + g[2]) / 3.0;
    for (size_t q2 = 0; q2 < nPieces; ++q2) {
      const Piece& pc = pieces[q2];
      const Rgb pieceAtt = kAttenuating ? sa.at(pc.centroid) : Rgb(1.0);
      for (int ch = 0; ch < 3; ++ch)
        buf_.wave[pc.index][ch] += pieceAtt[ch] * (waveMean[ch] > 0.0 && std::isfinite(waveMean[ch])
                                                       ? dw / area * pc.wave[ch] / waveMean[ch]
                                                       : (norm > 0.0 ? norm * pc.weight : dw * pc.covered / area));
    }
  }

  // Deposit: (1/h^3) Phi |u| int dw (each pixel's normalized share of the slices), per model.
  void depositLayer(const LayerFootprint& L) {
    const SliceFrame& f = s_.f;
    const double areaScale = s_.lengthPerW / (h_ * h_ * h_);
    if (grid_.voxelBand && !voxelBand_) voxelBand_.emplace(grid_.voxelBand->getConstAccessor());
    openvdb::Coord ijk;
    ijk[f.axis] = L.k;
    for (int j = L.j0; j <= L.j1; ++j)
      for (int i = L.i0; i <= L.i1; ++i) {
        const size_t idx = L.index(i, j);
        const double fr = buf_.fraction[idx];
        if (!(fr > 0.0)) continue;
        ijk[f.uAxis] = i;
        ijk[f.vAxis] = j;
        if (voxelBand_ && !voxelBand_->isValueOn(ijk)) continue;
        Rgb e = sectionPower_ * (areaScale * fr);
        if (kAttenuating) {
          const Rgb& at = buf_.attenuated[idx];
          e = sectionPower_ * areaScale * at;
        }
        if (needWave_) {
          const Rgb& wf = buf_.wave[idx];
          const Rgb eWave = sectionPower_ * areaScale * wf;
          if (grid_.modelErrorGrid) out_.addModelError(ijk, std::abs(meanComponent(eWave) - meanComponent(e)));
          if (useWave_) e = eWave;
        }
        if (!isFinite(e)) {
          ++counters_.nonFiniteSamples;
          continue;
        }
        out_.add(ijk, e, s_.d);
        ++counters_.voxelSamples;
      }
  }

  const SectionGeometry& sec_;
  const Rgb& iOmega_;
  const RasterGrid& grid_;
  GridAccumulator& out_;
  RasterCounters& counters_;
  const double h_;
  const SectionAttenuation att_;
  SectionSlicing s_;
  Rgb sectionPower_{0.0};
  std::array<double, 3> tRel_{1.0, 1.0, 1.0};  // the rays' band-mean throughputs / their mean (clear sections)
  bool tWeighted_ = false;                     // they differ: the triangle-area shares follow them
  bool useWave_ = false, needWave_ = false;
  double perVoxel_ = 0.0;
  openvdb::Coord vMin_, vMax_;  // the storable voxels' box
  LayerBuffers& buf_ = tlsBuffers;
  Polygon2 poly_, scratch_;
  std::optional<openvdb::MaskGrid::ConstAccessor> voxelBand_;  // grid.voxelBand's, made at the first deposit
};

// The beamlet of a section at barycentrics (b0, b1, b2): the barycentric combination of its rays'
// starts, ends and throughputs (the beamlets of section_raster.h).
struct Beamlet {
  Vec3 start, end;
  Rgb throughput;
};
Beamlet beamletAt(const SectionGeometry& sec, double b0, double b1, double b2) {
  const double b[3] = {b0, b1, b2};
  Beamlet o{Vec3(0.0), Vec3(0.0), Rgb(0.0)};
  for (int i = 0; i < 3; ++i) {
    o.start += sec.start[i] * b[i];
    o.end += sec.end[i] * b[i];
    o.throughput += sec.throughput[i] * b[i];
  }
  return o;
}

// A section whose rays spread more than 30 degrees from their mean direction is a fan, not a beam:
// a coarse light-image triangle whose corners left a faceted mesh through differently turned
// faces, a box through opposite faces, or a sphere near its silhouette. It is deposited as its
// beamlets, the barycentric combinations of its rays' starts and ends, kFanSubdivision^2 of them
// (the centroids of the triangle's regular subdivision, each with its sub-triangle's share of the
// solid angle, so the power I dOmega mean(T) is kept exactly for throughputs linear in the
// barycentrics), each by exact track length (track_length.h), attenuated in homogeneous media.
// That is the model the track-length tally (track_length_sink.cpp) integrates. Before, a fan wider
// than 87 degrees went wholly along its centroid beamlet, which put its power where its middle ray
// went (tools/soak: the voxels' integral at 1.9x, 3.1x and 5.3x the tally,
// tests/data/soak_regressions/*-[13]*00000*.txt, or at 0 with a box left through opposite faces,
// grazing-9900000196), and fans sliced whole or split into sub-sections sliced on their own
// (tried: up to 3.6x) part from the beamlets the more they spread, since the slicer interpolates
// between the rays' points on each slice plane. Measurements: docs/design-measurements.md, "Wide
// fans". A fan in a heterogeneous region (optical-depth tables per ray) still goes along its
// centroid beamlet (depositFallback).
constexpr double kFanCosToMean = 0.8660254037844386;  // cos 30 degrees
constexpr int kFanSubdivision = 24;                   // 576 beamlets

}  // namespace

bool sectionIsFan(const SectionGeometry& sec) {
  if (sec.depth) return false;
  Vec3 mean(0.0);
  std::array<Vec3, 3> dir;
  for (int i = 0; i < 3; ++i) {
    const Vec3 edge = sec.end[i] - sec.start[i];
    if (!isFinite(edge) || !isFinite(sec.start[i])) return false;  // degenerate: the slicer counts it
    dir[i] = normalized(edge);
    mean += dir[i];
  }
  mean = normalized(mean);
  for (int i = 0; i < 3; ++i)
    if (!(dir[i].dot(mean) >= kFanCosToMean)) return true;
  return false;
}

namespace {

void depositFanBeamlets(const SectionGeometry& sec, const Rgb& iOmega, const RasterGrid& grid, GridAccumulator& out,
                        RasterCounters& counters) {
  const double share = 1.0 / (double(kFanSubdivision) * kFanSubdivision);
  forEachSubdivisionCentroid(kFanSubdivision, [&](double b0, double b1, double b2) {
    const Beamlet m = beamletAt(sec, b0, b1, b2);
    const Rgb power = iOmega * m.throughput * share;
    if (isFinite(m.start) && isFinite(m.end) && isFinite(power) && power != Rgb(0.0))
      depositTrackLength(m.start, m.end, power, grid, out, counters, sec.extinction, nullptr);
  });
}

}  // namespace

SlicedBeamlets::SlicedBeamlets(const SectionGeometry& sec) {
  if (sectionIsFan(sec)) return;
  // The frame of sliceFrame (below): the dominant axis of the rays' mean direction.
  std::array<Vec3, 3> edge, dir;
  Vec3 meanDir(0.0);
  for (int i = 0; i < 3; ++i) {
    edge[i] = sec.end[i] - sec.start[i];
    if (!isFinite(edge[i]) || !isFinite(sec.start[i])) return;
    dir[i] = normalized(edge[i]);
    meanDir += dir[i];
  }
  const Vec3 n = normalized(meanDir);
  axis_ = 0;
  for (int a = 1; a < 3; ++a)
    if (std::abs(n[a]) > std::abs(n[axis_])) axis_ = a;
  sign_ = n[axis_] >= 0.0 ? 1.0 : -1.0;
  for (int i = 0; i < 3; ++i) {
    if (!(dir[i].dot(n) >= kMinCosToMean && sign_ * dir[i][axis_] >= kMinAxisCosine)) return;
    q_[i] = edge[i] / edge[i][axis_];
    p0_[i] = sec.start[i] - q_[i] * sec.start[i][axis_];
  }
  // The caps of capLine (below), in world coordinates.
  const auto cap = [&](const std::array<Vec3, 3>& p) {
    Cap c;
    const CapPlane plane = capPlane(p, dir);
    const Vec3& m = plane.m;
    c.planar = plane.planar;
    if (c.planar) c.normal = m, c.offset = (p[0].dot(m) + p[1].dot(m) + p[2].dot(m)) / 3.0;
    else c.offset = (p[0][axis_] + p[1][axis_] + p[2][axis_]) / 3.0;
    return c;
  };
  start_ = cap(sec.start);
  end_ = cap(sec.end);
  sliced_ = true;
}

double SlicedBeamlets::capW(const Cap& cap, const Vec3& p0, const Vec3& q) const {
  if (!cap.planar) return cap.offset;
  return (cap.offset - cap.normal.dot(p0)) / cap.normal.dot(q);  // every ray crosses it forwards: n.q != 0
}

void SlicedBeamlets::segment(const Vec3& bary, Vec3& from, Vec3& to) const {
  Vec3 p0(0.0), q(0.0);
  for (int i = 0; i < 3; ++i) p0 += p0_[i] * bary[i], q += q_[i] * bary[i];
  const double w0 = capW(start_, p0, q), w1 = capW(end_, p0, q);
  from = p0 + q * w0;
  to = sign_ * (w1 - w0) > 0.0 ? p0 + q * w1 : from;
}

void rasterizeSection(const SectionGeometry& sec, const Rgb& intensityTimesSolidAngle,
                      const RasterGrid& grid, GridAccumulator& out, RasterCounters& counters) {
  if (missesStorableVoxels(sec, grid)) return;  // before any set-up, the attenuation's included
  if (sectionIsFan(sec)) depositFanBeamlets(sec, intensityTimesSolidAngle, grid, out, counters);
  else if (sec.extinction != Rgb(0.0)) SectionRasterizer<true>(sec, intensityTimesSolidAngle, grid, out, counters).run();
  else SectionRasterizer<false>(sec, intensityTimesSolidAngle, grid, out, counters).run();
}

}  // namespace caustic::bake
