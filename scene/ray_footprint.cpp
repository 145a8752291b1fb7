#include "ray_footprint.h"

#include <algorithm>
#include <cmath>

namespace caustic {

bool clipToBox(const Vec3& origin, const Vec3& direction, const Bounds& box, double& t0, double& t1) {
  for (int a = 0; a < 3; ++a) {
    const double d = direction[a];
    if (d == 0.0) {
      if (origin[a] < box.min[a] || origin[a] > box.max[a]) return false;
      continue;
    }
    double ta = (box.min[a] - origin[a]) / d, tb = (box.max[a] - origin[a]) / d;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  return t0 <= t1;
}

void RayFootprint::mark(const Vec3& origin, const Vec3& direction, double t0, double t1) {
  if (!clipToBox(origin, direction, box_, t0, t1)) return;
  const Vec3 a = origin + direction * t0, b = origin + direction * t1;
  segments_.push_back({{float(a.x()), float(a.y()), float(a.z())}, {float(b.x()), float(b.y()), float(b.z())}});
}

bool segmentsMeet(const std::vector<FootprintSegment>& segments, const std::vector<Bounds>& boxes, double margin) {
  for (const Bounds& b : boxes) {
    const Bounds grown{b.min - Vec3(margin), b.max + Vec3(margin)};
    for (const FootprintSegment& s : segments) {
      const Vec3 from(s.from[0], s.from[1], s.from[2]), to(s.to[0], s.to[1], s.to[2]);
      const Vec3 d = to - from;
      double t0 = 0.0, t1 = 1.0;
      if (clipToBox(from, d, grown, t0, t1)) return true;
    }
  }
  return false;
}

}  // namespace caustic
