// Where a piece of work's rays went (issue 29 item 2, the seed paper's section 5.1: re-trace only
// the part of the light image an animated object touches). A RayFootprint keeps the segment of
// every ray query a piece of work made, from its origin to its hit (or to where it leaves the
// footprint's box), so that a later frame can ask whether anything that moved lies where the
// work's rays went: if no moved shape, before or after its move, meets one of the segments, every
// query of that work answers as it did, and the work's result is the same.
//
// Conservative: the segments are kept in float, rounded outwards by the test (segmentsMeet grows
// every box by `margin`, which the caller makes wider than the rounding and than the tracer's
// contact window beyond a hit, scene/ray_tracer.h).
#pragma once
#include "scene.h"

#include <tbb/concurrent_vector.h>

#include <array>
#include <vector>

namespace caustic {

struct FootprintSegment {
  std::array<float, 3> from, to;
};

// The segments of one piece of work. mark() is thread-safe (the work's rays may be traced in
// parallel); segments() is not, and is called when the work is done.
class RayFootprint {
 public:
  // Segments are clipped to `box` (the scene's extent, padded: rays leave it only to escape).
  explicit RayFootprint(const Bounds& box) : box_(box) {}
  void mark(const Vec3& origin, const Vec3& direction, double t0, double t1);
  std::vector<FootprintSegment> segments() const { return {segments_.begin(), segments_.end()}; }
  const Bounds& box() const { return box_; }

 private:
  Bounds box_;
  tbb::concurrent_vector<FootprintSegment> segments_;
};

// Whether a segment meets one of the boxes, each grown by `margin` on every side.
bool segmentsMeet(const std::vector<FootprintSegment>& segments, const std::vector<Bounds>& boxes, double margin);

// The slab test: the part [t0, t1] of origin + t * direction inside `box`; false if none.
bool clipToBox(const Vec3& origin, const Vec3& direction, const Bounds& box, double& t0, double& t1);

}  // namespace caustic
