// Section rasterization, paper section 3 (Fig. 5): plane through P along the mean direction,
// triangle-area flux density E = I dOmega T / dA.
#include "section_raster.h"

#include <cmath>

namespace caustic::bake {
namespace {

// Rays within this cosine of the mean direction only (about 87 degrees); wider beams have no
// meaningful perpendicular plane and are skipped (counted as degenerate).
constexpr double kMinCosToMean = 0.05;
// Sections are scanned in slabs along the mean direction so that the scanned boxes follow
// slanted, thin beams instead of covering their whole bounding box.
constexpr double kChunkLengthVoxels = 4.0;
constexpr int kMaxChunks = 1 << 14;

}  // namespace

void rasterizeSection(const SectionGeometry& sec, const Rgb& intensityTimesSolidAngle,
                      const RasterGrid& grid, GridAccumulator& out, RasterCounters& counters) {
  const double h = grid.voxelSize;
  std::array<Vec3, 3> edge, dir;
  Vec3 meanDir(0.0);
  for (int i = 0; i < 3; ++i) {
    edge[i] = sec.end[i] - sec.start[i];
    dir[i] = normalized(edge[i]);
    meanDir += dir[i];
  }
  const Vec3 n = normalized(meanDir);
  std::array<double, 3> edgeDotN;  // E_i . n: ray parameter s_i = (P - A_i).n / (E_i . n)
  for (int i = 0; i < 3; ++i) {
    if (dir[i].dot(n) < kMinCosToMean || !isFinite(edge[i])) {
      ++counters.degenerateSections;
      return;
    }
    edgeDotN[i] = edge[i].dot(n);
  }
  std::array<double, 3> startDotN;
  for (int i = 0; i < 3; ++i) startDotN[i] = sec.start[i].dot(n);

  // Everything the construction needs at P depends on P only through tau = P.n: the plane through
  // P crosses ray i at s_i(tau) = (tau - A_i.n) / (E_i.n). So the section is scanned in slabs of
  // tau; within a slab the beam lies in the hull of the two perpendicular slice triangles X(tau0),
  // X(tau1), which gives a tight box even when the node triangles are oblique (grazing hits).
  // A point can be inside only if some s_i(tau) reaches [0, 1]:
  double tauMin = 1e300, tauMax = -1e300;
  for (int i = 0; i < 3; ++i) {
    tauMin = std::min(tauMin, startDotN[i]);
    tauMax = std::max(tauMax, sec.end[i].dot(n));
  }
  // Clip the slab range to the grid (escaping sections end far outside it).
  {
    const openvdb::Coord& a = grid.indexBounds.min();
    const openvdb::Coord& b = grid.indexBounds.max();
    double gridLo = 1e300, gridHi = -1e300;
    for (int c = 0; c < 8; ++c) {
      const Vec3 corner((c & 1 ? b.x() : a.x()) * h, (c & 2 ? b.y() : a.y()) * h, (c & 4 ? b.z() : a.z()) * h);
      gridLo = std::min(gridLo, corner.dot(n));
      gridHi = std::max(gridHi, corner.dot(n));
    }
    tauMin = std::max(tauMin, gridLo - h);
    tauMax = std::min(tauMax, gridHi + h);
  }
  if (!(tauMin < tauMax)) return;
  const int chunks = std::clamp(int(std::ceil((tauMax - tauMin) / (kChunkLengthVoxels * h))), 1, kMaxChunks);
  const double chunkLength = (tauMax - tauMin) / chunks;
  auto rayPoint = [&](int i, double tau) { return sec.start[i] + edge[i] * ((tau - startDotN[i]) / edgeDotN[i]); };

  const Rgb& iOmega = intensityTimesSolidAngle;
  for (int chunk = 0; chunk < chunks; ++chunk) {
    const double tau0 = tauMin + chunk * chunkLength;
    const double tau1 = chunk + 1 == chunks ? tauMax : tau0 + chunkLength;
    Vec3 lo(1e300), hi(-1e300);
    for (int i = 0; i < 3; ++i) {
      for (double tau : {tau0, tau1}) {
        const Vec3 p = rayPoint(i, tau);
        lo = minComponent(lo, p);
        hi = maxComponent(hi, p);
      }
    }
    openvdb::CoordBBox box(openvdb::Coord(int(std::ceil(lo.x() / h)), int(std::ceil(lo.y() / h)),
                                          int(std::ceil(lo.z() / h))),
                           openvdb::Coord(int(std::floor(hi.x() / h)), int(std::floor(hi.y() / h)),
                                          int(std::floor(hi.z() / h))));
    box.intersect(grid.indexBounds);
    if (box.empty()) continue;
    for (int x = box.min().x(); x <= box.max().x(); ++x) {
      for (int y = box.min().y(); y <= box.max().y(); ++y) {
        for (int z = box.min().z(); z <= box.max().z(); ++z) {
          const Vec3 p(x * h, y * h, z * h);
          const double pn = p.dot(n);
          if (pn < tau0 || pn >= tau1) continue;
          std::array<Vec3, 3> xi;
          std::array<double, 3> si;
          for (int i = 0; i < 3; ++i) {
            si[i] = (pn - startDotN[i]) / edgeDotN[i];
            xi[i] = sec.start[i] + edge[i] * si[i];
          }
          // Barycentric coordinates of p in X0 X1 X2 within the plane (signed areas along n).
          const double area2 = (xi[1] - xi[0]).cross(xi[2] - xi[0]).dot(n);
          if (area2 == 0.0) continue;
          const double b0 = (xi[1] - p).cross(xi[2] - p).dot(n) / area2;
          const double b1 = (xi[2] - p).cross(xi[0] - p).dot(n) / area2;
          const double b2 = 1.0 - b0 - b1;
          if (b0 < 0.0 || b1 < 0.0 || b2 < 0.0) continue;
          const double s = b0 * si[0] + b1 * si[1] + b2 * si[2];
          if (s < 0.0 || s >= 1.0) continue;
          const double area = 0.5 * std::abs(area2);
          const Rgb t = sec.throughput[0] * b0 + sec.throughput[1] * b1 + sec.throughput[2] * b2;
          const Rgb e(iOmega.x() * t.x() / area, iOmega.y() * t.y() / area, iOmega.z() * t.z() / area);
          const Vec3 d = normalized(dir[0] * b0 + dir[1] * b1 + dir[2] * b2);
          if (!isFinite(e) || !isFinite(d)) {
            ++counters.nonFiniteSamples;
            continue;
          }
          out.add(openvdb::Coord(x, y, z), e, d);
          ++counters.voxelSamples;
        }
      }
    }
  }
}

}  // namespace caustic::bake
