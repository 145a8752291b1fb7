// The flux density cutoff (paper section 5.2); see flux_cutoff.h.
#include "flux_cutoff.h"

#include "light_image.h"

#include <algorithm>

namespace caustic::bake {

double peakNodeFluxDensity(const std::array<BeamCorner, 3>& v, const LightEmitter& emitter) {
  const double iOmegaMean =
      meanComponent(emitter.emission()) * emitter.measure(v[0].coordinate, v[1].coordinate, v[2].coordinate);
  double peak = 0.0;
  for (const LightPath& a : *v[0].paths) {
    const LightPath* b = findSamePath(*v[1].paths, a);
    const LightPath* c = b ? findSamePath(*v[2].paths, a) : nullptr;
    if (!c) continue;
    const size_t nodeCount = a.nodes.size() - (a.terminal() == PathEvent::Escape ? 1 : 0);
    for (size_t k = 0; k < nodeCount; ++k) {
      const double area = signedAreaPerpendicular(a.nodes[k].position, b->nodes[k].position, c->nodes[k].position,
                                                  a.nodes[k].direction);
      const double t = (meanComponent(a.nodes[k].throughput) + meanComponent(b->nodes[k].throughput) +
                        meanComponent(c->nodes[k].throughput)) / 3.0;
      // A degenerate node triangle (a focus exactly on a node) says nothing about the peak.
      const double e = nodeFluxDensity(iOmegaMean * t, area);
      if (e < kFocusFluxDensity) peak = std::max(peak, e);
    }
  }
  return peak;
}

size_t lastSectionAboveCutoff(const std::array<const LightPath*, 3>& rays, double iOmegaMean, double cutoff,
                              bool escapes) {
  const size_t nodeCount = rays[0]->nodes.size();
  if (nodeCount < 2) return size_t(-1);
  if (cutoff <= 0.0) return nodeCount - 2;
  auto signedArea = [&](size_t node, const Vec3& n) {
    return signedAreaPerpendicular(rays[0]->nodes[node].position, rays[1]->nodes[node].position,
                                   rays[2]->nodes[node].position, n);
  };
  auto density = [&](size_t node, double area) {
    if (escapes && node + 1 == nodeCount) return 0.0;  // placed far outside the grid
    const double t = (meanComponent(rays[0]->nodes[node].throughput) + meanComponent(rays[1]->nodes[node].throughput) +
                      meanComponent(rays[2]->nodes[node].throughput)) / 3.0;
    return nodeFluxDensity(iOmegaMean * t, area);
  };
  size_t last = 0;
  bool any = false;
  for (size_t k = 0; k + 1 < nodeCount; ++k) {
    const Vec3 n = normalized(rays[0]->nodes[k].direction + rays[1]->nodes[k].direction + rays[2]->nodes[k].direction);
    const double a0 = signedArea(k, n), a1 = signedArea(k + 1, n);
    const bool focus = a0 * a1 < 0.0;
    if (focus || density(k, a0) >= cutoff || density(k + 1, a1) >= cutoff) {
      last = k;
      any = true;
    }
  }
  return any ? last : size_t(-1);  // -1: no section reaches the cutoff
}

}  // namespace caustic::bake
