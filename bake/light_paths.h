// Supporting light rays (paper section 2): a ray from the point light is followed through perfect
// reflections and refractions until it reaches a non-specular surface. At a dielectric it splits
// into a reflected and a refracted child with Fresnel weights, so one light-image vertex yields a
// small tree of paths. Each root-to-leaf path is stored with its object path (the ordered list of
// shapes and events, including the branch taken at each dielectric) so that beams can join the
// three rays of a light-image triangle that share it (paper section 2.1, 5.2).
#pragma once
#include "scene/ray_tracer.h"

#include <cstdint>
#include <vector>

namespace caustic::bake {

enum class PathEvent : uint8_t {
  MirrorReflect = 1,
  DielectricReflect = 2,  // includes total internal reflection
  DielectricRefract = 3,
  DiffuseReceiver = 4,    // terminal: the beam ends on a diffuse surface
  Escape = 5,             // terminal: leaves the scene
  Absorbed = 6,           // terminal: max specular events reached at a specular surface
};

// One interaction node of a supporting ray.
struct PathNode {
  Vec3 position;    // world
  Vec3 direction;   // unit direction of the segment leaving the node (terminal: arriving)
  Rgb throughput;   // accumulated Fresnel/mirror factors of the segment leaving the node
};

struct LightPath {
  std::vector<uint32_t> objectPath;  // (shape << 3 | event) per node, terminal included
  uint64_t objectPathHash = 0;
  // nodes[0] is the first specular interaction; nodes.back() the terminal node. The segment from
  // the light to nodes[0] is direct light and not part of the beam.
  std::vector<PathNode> nodes;
  PathEvent terminal() const { return PathEvent(objectPath.back() & 7u); }
  bool sameObjectPath(const LightPath& o) const {
    return objectPathHash == o.objectPathHash && objectPath == o.objectPath;
  }
};

struct PathTraceSettings {
  int maxSpecularEvents = 8;
  double escapeDistance = 1e3;     // where an escaping ray's terminal node is placed
  double minThroughput = 1e-6;     // branches weaker than this are dropped (negligible power)
};

// Traces the supporting ray from `lightPosition` along unit `direction` and appends every path
// that meets at least one specular surface to `paths` (paths whose first hit is diffuse, or that
// hit nothing, carry direct light only and are not returned).
void traceSupportingRay(const RayTracer& tracer, const Vec3& lightPosition, const Vec3& direction,
                        const PathTraceSettings& settings, std::vector<LightPath>& paths);

}  // namespace caustic::bake
