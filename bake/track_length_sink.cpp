// The track-length tally; see track_length_sink.h.
#include "track_length_sink.h"

#include "track_length.h"

#include <algorithm>

namespace caustic::bake {
namespace {

BoxClip clipToBox(const Vec3& a, const Vec3& b, const Bounds& box) {
  const Vec3 d = b - a;
  BoxClip c;
  for (int axis = 0; axis < 3; ++axis) {
    if (d[axis] == 0.0) {
      if (a[axis] < box.min[axis] || a[axis] > box.max[axis]) c.t1 = c.t0 = 0.0, c.face0 = c.face1 = 2 * axis;
      continue;
    }
    double ta = (box.min[axis] - a[axis]) / d[axis], tb = (box.max[axis] - a[axis]) / d[axis];
    int fa = 2 * axis, fb = 2 * axis + 1;
    if (ta > tb) std::swap(ta, tb), std::swap(fa, fb);
    if (ta > c.t0) c.t0 = ta, c.face0 = fa;
    if (tb < c.t1) c.t1 = tb, c.face1 = fb;
  }
  return c;
}

std::array<double, 2> segmentInBox(const Vec3& a, const Vec3& b, const Bounds& box) {
  const BoxClip c = clipToBox(a, b, box);
  return {c.t0, c.t1};
}

// Power times the length of the part [t0, t1] of segment a -> b (W m, band average), the power
// falling as exp(-sigma_t s) along it where the segment is in a medium.
double attenuatedTrackLengthPower(const Rgb& power, const Vec3& a, const Vec3& b, const Rgb& extinction, double t0, double t1,
                                  const OpticalDepthTable* depth) {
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

// The length of the part [t0, t1] of segment a -> b, per band each metre weighted by exp(-sigma_t
// s) where the segment is in a homogeneous medium (m).
Rgb attenuatedSegmentLength(const Vec3& a, const Vec3& b, const Rgb& extinction, double t0, double t1) {
  if (!(t1 > t0)) return Rgb(0.0);
  const double length = (b - a).length();
  if (extinction == Rgb(0.0)) return Rgb((t1 - t0) * length);
  return attenuatedLength(extinction, t0 * length, t1 * length);
}

// The mean over a triangle of the product of two functions linear in the barycentrics with corner
// values p_i and l_i (per band, then the band mean): (sum_i p_i l_i + sum_i p_i sum_j l_j) / 12.
// The corners' mean of the products is off by the covariance of p and l over the triangle
// (TrackLengthSink::clippedBeamlets says where that was the whole answer).
double meanOfLinearProduct(const std::array<Rgb, 3>& p, const std::array<Rgb, 3>& l) {
  const Rgb products = p[0] * l[0] + p[1] * l[1] + p[2] * l[2];
  const Rgb cross = (p[0] + p[1] + p[2]) * (l[0] + l[1] + l[2]);
  return meanComponent(products + cross) / 12.0;
}

// The same for the part inside the box.
double attenuatedTrackLengthPower(const Rgb& power, const Vec3& a, const Vec3& b, const Rgb& extinction, const Bounds& box,
                                  const OpticalDepthTable* depth) {
  const auto [t0, t1] = segmentInBox(a, b, box);
  return attenuatedTrackLengthPower(power, a, b, extinction, t0, t1, depth);
}

}  // namespace

// One beamlet of a section at barycentrics `bary`: how it meets the box, and its power times its
// length inside.
const Bounds& TrackLengthSink::boxFor(double branchThroughput, const MediumProperties& region) const {
  return weakMedia_ && weakMedia_->takes(branchThroughput, region) ? weakMedia_->grid.worldBox : fineBox_;
}

TrackLengthSink::Beamlet TrackLengthSink::beamlet(const SectionGeometry& g, const SlicedBeamlets& sliced, const Rgb& iOmega,
                                                  const Vec3& bary, const Bounds& box) const {
  Vec3 a(0.0), e(0.0);
  Rgb t(0.0);
  for (int r = 0; r < 3; ++r) a += g.start[r] * bary[r], e += g.end[r] * bary[r], t += g.throughput[r] * bary[r];
  if (sliced.sliced()) sliced.segment(bary, a, e);  // the rasterizer's beamlet (section_raster.h)
  Beamlet out{bary, clipToBox(a, e, box), 0.0, iOmega / 3.0 * t};
  out.powerLength = attenuatedTrackLengthPower(out.power, a, e, g.extinction, out.clip.t0, out.clip.t1, nullptr);
  return out;
}

// Power times the clipped length of the section's beamlets over the barycentric sub-triangle of
// corners `c` (`share`: its fraction of the section): the corners' mean where they meet the box
// through the same faces (the clipped length is then linear in the barycentrics to first order in
// the beam's spread), else split in four, down to kMaxClipDepth, where a box face or edge cuts the
// beamlets between the corners (a wide section across the grid's edge: its rays may all miss the
// box while the beamlets between them cross it, which tools/soak found putting the voxels'
// integral at 1.6-1.8x the rays' mean).
double TrackLengthSink::clippedBeamlets(const SectionGeometry& g, const SlicedBeamlets& sliced, const Rgb& iOmega,
                                        const std::array<Beamlet, 3>& c, double share, int depth, const Bounds& box) const {
  const bool same = c[0].clip.sameAs(c[1].clip) && c[0].clip.sameAs(c[2].clip);
  const bool equalPower = c[0].power == c[1].power && c[0].power == c[2].power;
  if ((same && equalPower) || depth == kMaxClipDepth) return share * (c[0].powerLength + c[1].powerLength + c[2].powerLength);
  const Beamlet m01 = beamlet(g, sliced, iOmega, (c[0].bary + c[1].bary) * 0.5, box),
                m12 = beamlet(g, sliced, iOmega, (c[1].bary + c[2].bary) * 0.5, box),
                m20 = beamlet(g, sliced, iOmega, (c[2].bary + c[0].bary) * 0.5, box);
  // The powers differ across the triangle and its beamlets meet the box through the same faces:
  // power and clipped length are then both about linear in the barycentrics and their product
  // quadratic, which the edge-midpoint rule integrates exactly (the corners' mean of the products
  // misses their covariance, the whole answer where they are anti-correlated: a beam whose bright
  // ray leaves the box at once while its dark rays run on inside, tools/soak's
  // light_on_surface-8600000477, the tally at 1/13 of the voxels' integral on one section). Where
  // a midpoint meets the box otherwise, the triangle is split.
  if (same && c[0].clip.sameAs(m01.clip) && c[0].clip.sameAs(m12.clip) && c[0].clip.sameAs(m20.clip))
    return share * (m01.powerLength + m12.powerLength + m20.powerLength);
  const double quarter = share * 0.25;
  return clippedBeamlets(g, sliced, iOmega, {c[0], m01, m20}, quarter, depth + 1, box) +
         clippedBeamlets(g, sliced, iOmega, {m01, c[1], m12}, quarter, depth + 1, box) +
         clippedBeamlets(g, sliced, iOmega, {m20, m12, c[2]}, quarter, depth + 1, box) +
         clippedBeamlets(g, sliced, iOmega, {m01, m12, m20}, quarter, depth + 1, box);
}

void TrackLengthSink::add(const Section& s) {
  const SectionGeometry& g = s.geometry;
  const Bounds& box = boxFor(s.branchThroughput, s.region);
  // The section's beamlets (the barycentric combinations of its three rays, section_raster.cpp)
  // clipped to the box (clippedBeamlets); in a heterogeneous medium (optical-depth tables per ray)
  // the three rays' mean.
  // The beamlets lie in the convex hull of the six end points: where it misses the box, none of
  // them meets it; where it lies inside, each counts its whole length.
  Bounds hull = Bounds::none();
  for (int r = 0; r < 3; ++r) hull.grow(g.start[r]), hull.grow(g.end[r]);
  bool misses = false, inside = true;
  for (int axis = 0; axis < 3; ++axis) {
    misses = misses || hull.max[axis] < box.min[axis] || hull.min[axis] > box.max[axis];
    inside = inside && hull.min[axis] >= box.min[axis] && hull.max[axis] <= box.max[axis];
  }
  if (sectionIsFan(g)) {
    if (misses) return;
    if (inside) {  // the midpoint rule over the deposit's own beamlets (section_raster.cpp), unclipped
      const int n = kFanInsideSubdivision;
      double sum = 0.0;
      forEachSubdivisionCentroid(n, [&](double b0, double b1, double b2) {
        Vec3 a(0.0), e(0.0);
        Rgb t(0.0);
        const double b[3] = {b0, b1, b2};
        for (int r = 0; r < 3; ++r) a += g.start[r] * b[r], e += g.end[r] * b[r], t += g.throughput[r] * b[r];
        sum += attenuatedTrackLengthPower(s.iOmega * t, a, e, g.extinction, 0.0, 1.0, nullptr);
      });
      sum_ += sum / (double(n) * n);
      return;
    }
    // A fan (deposited as its beamlets, section_raster.cpp): the midpoint rule over a barycentric
    // subdivision finer than the deposit's, kFanTallySubdivision^2 beamlets (the corners' means
    // below err by up to 6x where only a sliver of the fan crosses the box, tools/soak's
    // grazing-9900000196).
    const int n = kFanTallySubdivision;
    double sum = 0.0;
    const SlicedBeamlets segments(g);  // (a fan: not sliced, the interpolated ends)
    forEachSubdivisionCentroid(n, [&](double b0, double b1, double b2) {
      sum += beamlet(g, segments, s.iOmega, Vec3(b0, b1, b2), box).powerLength;
    });
    // beamlet() gives a third of the section's power at those barycentrics: times 3 / n^2 each.
    sum_ += sum * 3.0 / (double(n) * n);
    return;
  }
  if (!g.depth) {
    if (misses) return;
    // Wholly inside the box (most sections): the corners' mean is that of the rays A_i -> B_i,
    // the sliced corner beamlets of a planar-capped section (a cap a ray grazes, whose corners'
    // sliced beamlets differ, is rare; the mean of the rays stands for it there).
    if (inside) {
      if (g.throughput[0] == g.throughput[1] && g.throughput[0] == g.throughput[2]) {
        double corners = 0.0;
        for (int r = 0; r < 3; ++r)
          corners += attenuatedTrackLengthPower(s.iOmega / 3.0 * g.throughput[r], g.start[r], g.end[r], g.extinction, 0.0, 1.0, nullptr);
        sum_ += corners;
        return;
      }
      // The rays' powers differ (a spot's falloff, Fresnel across the beam): the mean of the
      // product of power and length, both linear across the beam (meanOfLinearProduct).
      std::array<Rgb, 3> power, length;
      for (int r = 0; r < 3; ++r) {
        power[size_t(r)] = s.iOmega / 3.0 * g.throughput[r];
        length[size_t(r)] = attenuatedSegmentLength(g.start[r], g.end[r], g.extinction, 0.0, 1.0);
      }
      sum_ += 3.0 * meanOfLinearProduct(power, length);
      return;
    }
    const SlicedBeamlets sliced(g);
    sum_ += clippedBeamlets(g, sliced, s.iOmega,
                            {beamlet(g, sliced, s.iOmega, Vec3(1, 0, 0), box), beamlet(g, sliced, s.iOmega, Vec3(0, 1, 0), box),
                             beamlet(g, sliced, s.iOmega, Vec3(0, 0, 1), box)},
                            1.0, 0, box);
    return;
  }
  for (int r = 0; r < 3; ++r)
    sum_ += attenuatedTrackLengthPower(s.iOmega / 3.0 * g.throughput[r], g.start[r], g.end[r], g.extinction, box,
                                       &(*g.depth)[size_t(r)]);
}

void TrackLengthSink::add(const RaySegment& r) {
  sum_ += attenuatedTrackLengthPower(r.power, r.from, r.to, r.region.extinction(), boxFor(r.branchThroughput, r.region),
                                     r.depth);
}

void TrackLengthSink::merge(SectionSink& task) {
  auto& o = static_cast<TrackLengthSink&>(task);
  sum_ += o.sum_;
  o.sum_ = 0.0;
}

}  // namespace caustic::bake
