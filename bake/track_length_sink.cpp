// The track-length tally; see track_length_sink.h.
#include "track_length_sink.h"

#include "track_length.h"

#include <algorithm>

namespace caustic::bake {
namespace {

// The parameters [t0, t1] of segment a -> b (t in [0, 1]) inside the box (slab clipping); t1 <= t0
// when it misses.
std::array<double, 2> segmentInBox(const Vec3& a, const Vec3& b, const Bounds& box) {
  const Vec3 d = b - a;
  double t0 = 0.0, t1 = 1.0;
  for (int axis = 0; axis < 3; ++axis) {
    if (d[axis] == 0.0) {
      if (a[axis] < box.min[axis] || a[axis] > box.max[axis]) return {0.0, 0.0};
      continue;
    }
    double ta = (box.min[axis] - a[axis]) / d[axis], tb = (box.max[axis] - a[axis]) / d[axis];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  return {t0, t1};
}

// Power times the length of segment a -> b inside the box (W m, band average), the power falling
// as exp(-sigma_t s) along it where the segment is in a medium.
double attenuatedTrackLengthPower(const Rgb& power, const Vec3& a, const Vec3& b, const Rgb& extinction, const Bounds& box,
                                  const OpticalDepthTable* depth) {
  const auto [t0, t1] = segmentInBox(a, b, box);
  if (!(t1 > t0)) return 0.0;
  const double length = (b - a).length();
  if (extinction == Rgb(0.0)) return meanComponent(power) * ((t1 - t0) * length);
  Rgb l(0.0);
  if (depth) {  // D linear over 64 pieces
    for (int k = 0; k < 64; ++k)
      l += attenuatedLength(extinction, (t0 + (t1 - t0) * k / 64.0) * length, (t0 + (t1 - t0) * (k + 1) / 64.0) * length, depth);
  } else {
    l = attenuatedLength(extinction, t0 * length, t1 * length);
  }
  return meanComponent(power * l);
}

}  // namespace

void TrackLengthSink::add(const Section& s) {
  const SectionGeometry& g = s.geometry;
  for (int r = 0; r < 3; ++r)
    sum_ += attenuatedTrackLengthPower(s.iOmega / 3.0 * g.throughput[r], g.start[r], g.end[r], g.extinction, worldBox_,
                                       g.depth ? &(*g.depth)[size_t(r)] : nullptr);
}

void TrackLengthSink::add(const RaySegment& r) {
  sum_ += attenuatedTrackLengthPower(r.power, r.from, r.to, r.region.extinction(), worldBox_, r.depth);
}

void TrackLengthSink::merge(SectionSink& task) {
  auto& o = static_cast<TrackLengthSink&>(task);
  sum_ += o.sum_;
  o.sum_ = 0.0;
}

}  // namespace caustic::bake
