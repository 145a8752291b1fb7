// Section rasterization, paper section 3 (Fig. 5): plane through P along the mean direction,
// triangle-area flux density E = I dOmega T / dA, box-filtered per voxel.
//
// Voxel values are box averages (1/V) int_voxel E dV (DESIGN.md track-length identity). Two
// schemes compute them, chosen per slab of the section (slabs are cut along the mean direction):
//  * smooth slabs: the paper's construction evaluated at the voxel centre. The centre value is
//    the box average up to (h^2/24) E''/E. Near a focus at distance D, E ~ 1/A with A ~ D^2, so
//    with rho = relative area change per voxel (~ 2h/D) that error is ~ rho^2/16: rho <=
//    kMaxAreaChangePerVoxel = 0.25 keeps it under 0.4%. Beams tile the light image, so each
//    voxel centre lies in exactly one beam of a tiling however thin the beams are; only the
//    outline of a coherent region is decided by voxel centres (error +-h/2 there).
//  * focusing, inverting or very thin (< kMinAltitudeVoxels) slabs: the beam is split into
//    beamlets (sub-triangles of its light-image triangle in barycentric coordinates, so their
//    density reproduces E = Phi / dA), and each deposits Phi_b * (length inside the voxel) / V by
//    exact ray-voxel traversal (Amanatides-Woo). This is exact track length: beams thinner than a
//    voxel keep their power, and a focus gives a large but finite value. The sub-triangles come
//    from longest-edge bisection until no edge is longer than kBeamletSpacingVoxels in either
//    slice bounding the slab: a needle-shaped beam L voxels long needs about 4L beamlets, where a
//    uniform k x k split (k = 4L) needed 16 L^2 (96% of all beamlets on the glass sphere).
#include "section_raster.h"

#include "receiver_band.h"
#include "track_length.h"

#include <array>
#include <cmath>

namespace caustic::bake {
namespace {

// Rays within this cosine of the mean direction only (about 87 degrees); wider beams have no
// meaningful perpendicular plane and are skipped (counted as degenerate).
constexpr double kMinCosToMean = 0.05;
// Slab thickness along the mean direction, in voxels.
constexpr double kSlabVoxels = 4.0;
constexpr int kMaxSlabs = 1 << 14;
// Point sampling is used where the slice area changes by at most this fraction per voxel of
// depth and the slice triangle's smallest altitude is at least kMinAltitudeVoxels.
constexpr double kMaxAreaChangePerVoxel = 0.25;
constexpr double kMinAltitudeVoxels = 0.5;
// Beamlet spacing in voxels, and the cap on bisection depth (2^kMaxBeamletDepth beamlets at most,
// about the 48 x 48 of the former uniform split's cap).
constexpr double kBeamletSpacingVoxels = 0.25;
constexpr int kMaxBeamletDepth = 11;
// Fixed direction deciding which of two triangles owns a voxel centre on their shared edge.
const Vec3 kEdgeOwner = normalized(Vec3(0.5773502691896258, 0.5780, 0.5766));
constexpr double kEdgeTolerance = 1e-12;
// End caps closer than this cosine to parallel with the mean direction are not used.
constexpr double kMinCapCosine = 0.2;

struct SectionFrame {
  const SectionGeometry& sec;
  std::array<Vec3, 3> edge, dir;
  std::array<double, 3> edgeLength;
  Vec3 n;
  std::array<double, 3> startDotN, edgeDotN;
  // The plane through P perpendicular to n meets ray i at parameter s_i(tau), tau = P.n.
  // The section's end caps: the planes through its start points A_i and its end points B_i,
  // normals along the beam. Used when both are well defined (see rasterizeSection).
  bool planarCaps = false;
  Vec3 startNormal, endNormal;
  double startOffset = 0.0, endOffset = 0.0;
  double rayParameter(int i, double tau) const { return (tau - startDotN[i]) / edgeDotN[i]; }
  // P lies between the caps: on or after the start plane, before the end plane (half-open, so
  // consecutive sections sharing a cap never both take a point).
  bool betweenCaps(const Vec3& p) const {
    return p.dot(startNormal) >= startOffset && p.dot(endNormal) < endOffset;
  }
  Vec3 rayPoint(int i, double tau) const { return sec.start[i] + edge[i] * rayParameter(i, tau); }
};

// Signed area (along n) and smallest altitude of the slice triangle at tau.
void sliceShape(const SectionFrame& f, double tau, double& signedArea, double& minAltitude) {
  const Vec3 x0 = f.rayPoint(0, tau), x1 = f.rayPoint(1, tau), x2 = f.rayPoint(2, tau);
  signedArea = 0.5 * (x1 - x0).cross(x2 - x0).dot(f.n);
  const double maxEdge = std::max({(x1 - x0).length(), (x2 - x1).length(), (x0 - x2).length()});
  minAltitude = maxEdge > 0.0 ? 2.0 * std::abs(signedArea) / maxEdge : 0.0;
}

// True if a voxel centre on the edge opposite vertex k (b_k == 0) belongs to this triangle:
// exactly one of two triangles sharing the edge has its outward edge normal along kEdgeOwner.
bool ownsEdge(const std::array<Vec3, 3>& x, int k, const Vec3& n) {
  const Vec3& a = x[(k + 1) % 3];
  const Vec3& b = x[(k + 2) % 3];
  Vec3 outward = n.cross(b - a);
  if (outward.dot(x[k] - a) > 0.0) outward = -outward;
  return outward.dot(kEdgeOwner) > 0.0;
}

// Voxel centres inside the bounding box of the slice triangles at tau0 and tau1, which bound the
// slab's part of the beam; not clipped to the grid.
openvdb::CoordBBox slabVoxels(const SectionFrame& f, double tau0, double tau1, const RasterGrid& grid) {
  const double h = grid.voxelSize;
  Vec3 lo(1e300), hi(-1e300);
  for (int i = 0; i < 3; ++i)
    for (double tau : {tau0, tau1}) {
      const Vec3 p = f.rayPoint(i, tau);
      lo = minComponent(lo, p);
      hi = maxComponent(hi, p);
    }
  openvdb::CoordBBox box(
      openvdb::Coord(int(std::ceil(lo.x() / h)), int(std::ceil(lo.y() / h)), int(std::ceil(lo.z() / h))),
      openvdb::Coord(int(std::floor(hi.x() / h)), int(std::floor(hi.y() / h)), int(std::floor(hi.z() / h))));
  return box;  // may be empty (min > max) for a beam thinner than a voxel
}

void pointSampleSlab(const SectionFrame& f, double tau0, double tau1, const openvdb::CoordBBox& box,
                     const Rgb& iOmega, const RasterGrid& grid, GridAccumulator& out, RasterCounters& counters) {
  const double h = grid.voxelSize;
  const Vec3& n = f.n;
  for (int x = box.min().x(); x <= box.max().x(); ++x)
    for (int y = box.min().y(); y <= box.max().y(); ++y)
      for (int z = box.min().z(); z <= box.max().z(); ++z) {
        const Vec3 p(x * h, y * h, z * h);
        const double tau = p.dot(n);
        if (tau < tau0 || tau >= tau1) continue;
        std::array<Vec3, 3> xi;
        std::array<double, 3> si;
        for (int i = 0; i < 3; ++i) {
          si[i] = f.rayParameter(i, tau);
          xi[i] = f.sec.start[i] + f.edge[i] * si[i];
        }
        // Barycentric coordinates of p in X0 X1 X2 within the plane (signed areas along n).
        const double area2 = (xi[1] - xi[0]).cross(xi[2] - xi[0]).dot(n);
        if (area2 == 0.0) continue;
        std::array<double, 3> b;
        b[0] = (xi[1] - p).cross(xi[2] - p).dot(n) / area2;
        b[1] = (xi[2] - p).cross(xi[0] - p).dot(n) / area2;
        b[2] = 1.0 - b[0] - b[1];
        bool inside = true;
        for (int k = 0; k < 3 && inside; ++k) {
          if (b[k] < -kEdgeTolerance) inside = false;
          else if (b[k] <= kEdgeTolerance) inside = ownsEdge(xi, k, n);
        }
        if (!inside) continue;
        if (f.planarCaps) {
          if (!f.betweenCaps(p)) continue;
        } else {
          const double s = b[0] * si[0] + b[1] * si[1] + b[2] * si[2];
          if (s < 0.0 || s >= 1.0) continue;
        }
        const double area = 0.5 * std::abs(area2);
        const Rgb t = f.sec.throughput[0] * b[0] + f.sec.throughput[1] * b[1] + f.sec.throughput[2] * b[2];
        Rgb e(iOmega.x() * t.x() / area, iOmega.y() * t.y() / area, iOmega.z() * t.z() / area);
        if (grid.model == FluxModel::Wavefront || grid.modelErrorGrid) {
          // Each ray's wavefront carried to the plane through P (distance t_i = s_i |B_i - A_i|).
          Rgb tf(0.0);
          for (int i = 0; i < 3; ++i) {
            const double ti = si[i] * f.edgeLength[i];
            const double spread = 1.0 + ti * f.sec.curvatureTrace[i] + ti * ti * f.sec.curvatureDet[i];
            const double ff = std::abs(f.sec.fluxFactor[i] / spread);
            tf += f.sec.throughput[i] * (b[i] * ff);
          }
          const Rgb eWave(f.sec.intensity.x() * tf.x(), f.sec.intensity.y() * tf.y(), f.sec.intensity.z() * tf.z());
          if (isFinite(eWave)) {
            if (grid.modelErrorGrid) out.addModelError(openvdb::Coord(x, y, z), std::abs(meanComponent(eWave) - meanComponent(e)));
            if (grid.model == FluxModel::Wavefront) e = eWave;
          }
        }
        const Vec3 d = normalized(f.dir[0] * b[0] + f.dir[1] * b[1] + f.dir[2] * b[2]);
        if (!isFinite(e) || !isFinite(d)) {
          ++counters.nonFiniteSamples;
          continue;
        }
        out.add(openvdb::Coord(x, y, z), e, d);
        ++counters.voxelSamples;
      }
}

// One beamlet: the line through barycentric point b of the section, power weight w (its share of
// the light-image triangle), restricted to the slab tau in [tau0, tau1).
void depositBeamlet(const SectionFrame& f, double tau0, double tau1, const std::array<double, 3>& b, double w,
                    const Rgb& iOmega, const RasterGrid& grid, GridAccumulator& out, RasterCounters& counters) {
  const Vec3 a = f.sec.start[0] * b[0] + f.sec.start[1] * b[1] + f.sec.start[2] * b[2];
  const Vec3 e = f.edge[0] * b[0] + f.edge[1] * b[1] + f.edge[2] * b[2];
  // Beamlet points a + sigma e, sigma in [0, 1), restricted to the slab.
  const double an = a.dot(f.n), en = e.dot(f.n);
  if (!(en > 0.0)) return;
  const double sigma0 = std::max(0.0, (tau0 - an) / en), sigma1 = std::min(1.0, (tau1 - an) / en);
  if (!(sigma0 < sigma1)) return;
  const Rgb t = f.sec.throughput[0] * b[0] + f.sec.throughput[1] * b[1] + f.sec.throughput[2] * b[2];
  const Rgb phi(iOmega.x() * t.x() * w, iOmega.y() * t.y() * w, iOmega.z() * t.z() * w);
  depositTrackLength(a + e * sigma0, a + e * sigma1, phi, grid, out, counters);
}

void beamletSlab(const SectionFrame& f, double tau0, double tau1, double spacing, const Rgb& iOmega,
                 const RasterGrid& grid, GridAccumulator& out, RasterCounters& counters) {
  // A sub-triangle: its corners in barycentric coordinates and where they lie in the slices at
  // tau0 and tau1 (the slices are planes, so a midpoint there is the midpoint of the corners).
  using Bary = std::array<double, 3>;
  struct Corner {
    Bary b;
    Vec3 at0, at1;
  };
  struct Piece {
    std::array<Corner, 3> c;
    int depth;
  };
  auto midpoint = [](const Corner& u, const Corner& v) {
    return Corner{{(u.b[0] + v.b[0]) / 2.0, (u.b[1] + v.b[1]) / 2.0, (u.b[2] + v.b[2]) / 2.0},
                  (u.at0 + v.at0) * 0.5, (u.at1 + v.at1) * 0.5};
  };
  // Depth-first longest-edge bisection, in a fixed order (deterministic). Each split replaces the
  // top piece by its two halves, so the stack never holds more than kMaxBeamletDepth + 1 pieces.
  std::array<Piece, kMaxBeamletDepth + 2> stack;
  size_t top = 0;
  Piece& whole = stack[top++];
  whole.depth = 0;
  for (int i = 0; i < 3; ++i) {
    whole.c[i].b = {0.0, 0.0, 0.0};
    whole.c[i].b[i] = 1.0;
    whole.c[i].at0 = f.rayPoint(i, tau0);
    whole.c[i].at1 = f.rayPoint(i, tau1);
  }
  const double spacing2 = spacing * spacing;
  while (top > 0) {
    const Piece p = stack[--top];
    int longest = 0;
    double longest2 = -1.0;
    for (int k = 0; k < 3; ++k) {  // edge k joins corners k and k + 1
      const Corner& u = p.c[k];
      const Corner& v = p.c[(k + 1) % 3];
      const double l2 = std::max((u.at0 - v.at0).lengthSqr(), (u.at1 - v.at1).lengthSqr());
      if (l2 > longest2) longest2 = l2, longest = k;
    }
    if (longest2 <= spacing2 || p.depth >= kMaxBeamletDepth) {
      Bary centroid;
      for (int i = 0; i < 3; ++i) centroid[i] = (p.c[0].b[i] + p.c[1].b[i] + p.c[2].b[i]) / 3.0;
      depositBeamlet(f, tau0, tau1, centroid, std::ldexp(1.0, -p.depth), iOmega, grid, out, counters);
      continue;
    }
    const Corner& u = p.c[longest];
    const Corner& v = p.c[(longest + 1) % 3];
    const Corner& w = p.c[(longest + 2) % 3];
    const Corner m = midpoint(u, v);
    stack[top++] = {{u, m, w}, p.depth + 1};
    stack[top++] = {{m, v, w}, p.depth + 1};
  }
}

}  // namespace

void rasterizeSection(const SectionGeometry& sec, const Rgb& intensityTimesSolidAngle,
                      const RasterGrid& grid, GridAccumulator& out, RasterCounters& counters) {
  const double h = grid.voxelSize;
  SectionFrame f{sec, {}, {}, {}, Vec3(0.0), {}, {}, false, Vec3(0.0), Vec3(0.0), 0.0, 0.0};
  Vec3 meanDir(0.0);
  for (int i = 0; i < 3; ++i) {
    f.edge[i] = sec.end[i] - sec.start[i];
    f.edgeLength[i] = f.edge[i].length();
    f.dir[i] = normalized(f.edge[i]);
    meanDir += f.dir[i];
  }
  f.n = normalized(meanDir);
  for (int i = 0; i < 3; ++i) {
    if (f.dir[i].dot(f.n) < kMinCosToMean || !isFinite(f.edge[i])) {
      ++counters.degenerateSections;
      return;
    }
    f.edgeDotN[i] = f.edge[i].dot(f.n);
    f.startDotN[i] = sec.start[i].dot(f.n);
  }

  // End caps. The interpolated ray parameter s = sum b_i s_i ends the beam on a curved surface
  // that, where the rays' lengths differ, falls short of the plane through the B_i (a harmonic
  // instead of an arithmetic mean of the lengths): wide beams from a tilted mirror to a floor lost
  // power. The planes through the A_i and through the B_i are exact for flat surfaces (and for
  // the receiver extension, B_i lie at the same depth behind a flat receiver) and second order in
  // the beam width on curved ones; a beamlet from sum b_i A_i to sum b_i B_i runs exactly between
  // them. Caps nearly parallel to the beam (grazing, or collinear points) fall back to s.
  {
    auto cap = [&](const std::array<Vec3, 3>& q, Vec3& normal, double& offset) {
      Vec3 m = (q[1] - q[0]).cross(q[2] - q[0]);
      const double len = m.length();
      if (!(len > 0.0) || !std::isfinite(len)) return false;
      m /= len;
      if (m.dot(f.n) < 0.0) m = -m;
      if (m.dot(f.n) < kMinCapCosine) return false;
      normal = m;
      offset = (q[0].dot(m) + q[1].dot(m) + q[2].dot(m)) / 3.0;
      return true;
    };
    f.planarCaps = cap(sec.start, f.startNormal, f.startOffset) && cap(sec.end, f.endNormal, f.endOffset);
  }

  // The plane through P meets the rays at parameters depending on tau = P.n only, so the section
  // is scanned in slabs of tau; a point can be inside only if some s_i(tau) reaches [0, 1].
  double tauMin = 1e300, tauMax = -1e300;
  for (int i = 0; i < 3; ++i) {
    tauMin = std::min(tauMin, f.startDotN[i]);
    tauMax = std::max(tauMax, sec.end[i].dot(f.n));
  }
  {  // clip to the grid (escaping sections end far outside it)
    const openvdb::Coord& a = grid.indexBounds.min();
    const openvdb::Coord& b = grid.indexBounds.max();
    double gridLo = 1e300, gridHi = -1e300;
    for (int c = 0; c < 8; ++c) {
      const Vec3 corner((c & 1 ? b.x() : a.x()) * h, (c & 2 ? b.y() : a.y()) * h, (c & 4 ? b.z() : a.z()) * h);
      gridLo = std::min(gridLo, corner.dot(f.n));
      gridHi = std::max(gridHi, corner.dot(f.n));
    }
    tauMin = std::max(tauMin, gridLo - h);
    tauMax = std::min(tauMax, gridHi + h);
  }
  if (!(tauMin < tauMax)) return;
  const int slabs = std::clamp(int(std::ceil((tauMax - tauMin) / (kSlabVoxels * h))), 1, kMaxSlabs);
  const double slabLength = (tauMax - tauMin) / slabs;
  const Rgb& iOmega = intensityTimesSolidAngle;
  for (int slab = 0; slab < slabs; ++slab) {
    const double tau0 = tauMin + slab * slabLength;
    const double tau1 = slab + 1 == slabs ? tauMax : tau0 + slabLength;
    // Voxels whose centre lies in the slab's bounds (point sampling), and those whose cube can
    // meet it (one voxel more: beamlet traversal, and the narrow-band test).
    const openvdb::CoordBBox centres = slabVoxels(f, tau0, tau1, grid);
    openvdb::CoordBBox touched(centres.min() - openvdb::Coord(1), centres.max() + openvdb::Coord(1));
    touched.intersect(grid.indexBounds);
    if (touched.empty()) continue;
    if (grid.band && !bandTouches(*grid.band, touched)) continue;
    openvdb::CoordBBox box = centres;
    box.intersect(grid.indexBounds);
    double area0, alt0, area1, alt1;
    sliceShape(f, tau0, area0, alt0);
    sliceShape(f, tau1, area1, alt1);
    const double areaLo = std::min(std::abs(area0), std::abs(area1));
    const double areaHi = std::max(std::abs(area0), std::abs(area1));
    const bool smooth = area0 * area1 > 0.0 &&
                        areaHi - areaLo <= kMaxAreaChangePerVoxel * areaLo * (tau1 - tau0) / h &&
                        std::min(alt0, alt1) >= kMinAltitudeVoxels * h;
    if (smooth) {
      if (!box.empty()) pointSampleSlab(f, tau0, tau1, box, iOmega, grid, out, counters);
    } else {
      beamletSlab(f, tau0, tau1, kBeamletSpacingVoxels * h, iOmega, grid, out, counters);
    }
  }
}

}  // namespace caustic::bake
