// Track-length deposition (Amanatides and Woo 1987 voxel traversal), see track_length.h.
#include "track_length.h"

#include "index_space.h"

#include <array>
#include <cmath>
#include <optional>

namespace caustic::bake {

Rgb attenuatedLength(const Rgb& extinction, double s0, double s1, const OpticalDepthTable* depth) {
  const double d0 = depth ? depth->at(s0) : s0, d1 = depth ? depth->at(s1) : s1;
  Rgb r;
  for (int ch = 0; ch < 3; ++ch) {
    const double x = extinction[ch] * (d1 - d0);
    r[ch] = std::exp(-extinction[ch] * d0) * (x != 0.0 ? -std::expm1(-x) / x : 1.0) * (s1 - s0);
  }
  return r;
}

void depositTrackLength(const Vec3& p0, const Vec3& p1, const Rgb& power, const RasterGrid& grid,
                        GridAccumulator& out, RasterCounters& counters, const Rgb& extinction,
                        const OpticalDepthTable* depth) {
  const bool attenuating = extinction != Rgb(0.0);
  const double h = grid.voxelSize;
  const IndexSpace index(h);
  const Vec3 a = index.toIndex(p0) + Vec3(0.5), b = index.toIndex(p1) + Vec3(0.5);  // index space, voxel i = [i, i+1)
  const Vec3 d = b - a;
  const double lengthWorld = (p1 - p0).length();
  if (!(lengthWorld > 0.0)) return;
  // Clip to the grid's index box.
  double t0 = 0.0, t1 = 1.0;
  openvdb::Coord bmin = grid.indexBounds.min(), bmax = grid.indexBounds.max();
  if (grid.band) {  // only the band's bounding box can be stored
    if (grid.bandBounds.empty()) return;
    bmin = openvdb::Coord::maxComponent(bmin, grid.bandBounds.min());
    bmax = openvdb::Coord::minComponent(bmax, grid.bandBounds.max());
  }
  for (int axis = 0; axis < 3; ++axis) {
    const double lo = bmin[axis], hi = bmax[axis] + 1.0;
    if (d[axis] == 0.0) {
      if (a[axis] < lo || a[axis] >= hi) return;
      continue;
    }
    double ta = (lo - a[axis]) / d[axis], tb = (hi - a[axis]) / d[axis];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (!(t0 < t1)) return;
  const Vec3 dirWorld = (p1 - p0) / lengthWorld;
  const Rgb perLength = power / (h * h * h);  // W/m^2 per metre of track
  const Vec3 start = a + d * t0;
  openvdb::Coord ijk(int(std::floor(start.x())), int(std::floor(start.y())), int(std::floor(start.z())));
  std::array<int, 3> step;
  std::array<double, 3> tNext, tDelta;
  for (int axis = 0; axis < 3; ++axis) {
    if (d[axis] > 0.0) {
      step[axis] = 1;
      tNext[axis] = (ijk[axis] + 1.0 - a[axis]) / d[axis];
      tDelta[axis] = 1.0 / d[axis];
    } else if (d[axis] < 0.0) {
      step[axis] = -1;
      tNext[axis] = (ijk[axis] - a[axis]) / d[axis];
      tDelta[axis] = -1.0 / d[axis];
    } else {
      step[axis] = 0;
      tNext[axis] = tDelta[axis] = 1e300;
    }
  }
  std::optional<openvdb::MaskGrid::ConstAccessor> voxelBand;  // RasterGrid::voxelBand
  if (grid.voxelBand) voxelBand.emplace(grid.voxelBand->getConstAccessor());
  double t = t0;
  for (int guard = 0; guard < 1 << 20 && t < t1; ++guard) {
    const int axis = tNext[0] < tNext[1] ? (tNext[0] < tNext[2] ? 0 : 2) : (tNext[1] < tNext[2] ? 1 : 2);
    const double tExit = std::min(tNext[axis], t1);
    const double length = (tExit - t) * lengthWorld;
    if (length > 0.0 && grid.indexBounds.isInside(ijk) && (!voxelBand || voxelBand->isValueOn(ijk))) {
      if (attenuating) {
        const Rgb l = attenuatedLength(extinction, t * lengthWorld, tExit * lengthWorld, depth);
        out.add(ijk, perLength * l, dirWorld);
      } else {
        out.add(ijk, perLength * length, dirWorld);
      }
      ++counters.voxelSamples;
    }
    t = tExit;
    ijk[axis] += step[axis];
    tNext[axis] += tDelta[axis];
  }
}

}  // namespace caustic::bake
