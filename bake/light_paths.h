// Supporting light rays (paper section 2): a ray from the point light is followed through perfect
// reflections and refractions until it reaches a non-specular surface. At a dielectric it splits
// into a reflected and a refracted child with Fresnel weights, so one light-image vertex yields a
// small tree of paths. Each root-to-leaf path is stored with its object path (the ordered list of
// shapes and events, including the branch taken at each dielectric) so that beams can join the
// three rays of a light-image triangle that share it (paper section 2.1, 5.2).
#pragma once
#include "scene/medium.h"
#include "scene/ray_tracer.h"

#include <algorithm>
#include <cmath>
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
  // The wavefront of the segment leaving the node, at the node (terminal: arriving), for the
  // paper's second flux model (section 3, wavefront.h): the signed flux factor E / I (1/m^2,
  // Fresnel excluded) and the trace and determinant of the curvature matrix Q, which carry it
  // along the segment: fluxFactor(t) = fluxFactor / (1 + t tr Q + t^2 det Q).
  // For a directional light the flux factor is E / E_sun (dimensionless, planeWave).
  double fluxFactor = 0.0, curvatureTrace = 0.0, curvatureDet = 0.0;
  // The extinction sigma_t (1/scene unit, per band) of the region the segment leaving the node
  // runs through (scene/medium.h; 0 in clear air and glass): the attenuation inside the section,
  // exp(-sigma_t s) at distance s from the node (paper 3.2: the rays carry the attenuation
  // accumulated up to each node, the section adds its own). `scatters`: that region scatters
  // light, so the section is stored over its whole volume, not only near receivers.
  Rgb extinction{0.0};
  bool scatters = false;
  // A heterogeneous region: extinction is per unit density, and the attenuation inside the
  // section integrates this density along each ray with steps of densityStep.
  const DensityField* density = nullptr;
  double densityStep = 0.0;
  // The Beer-Lambert factors of scattering media accumulated up to the node (1 outside them).
  Rgb mediaTransmittance{1.0};
};

// The node's throughput without the attenuation of scattering media: what the light image's
// criteria (refinement, edge refinement, weak branches) weigh a path by. In fog a beam matters
// for the power it carries into its volume sections, not for what survives to its far end; in
// clear scenes this is the throughput itself, exactly.
inline Rgb criterionThroughput(const PathNode& n) {
  if (n.mediaTransmittance == Rgb(1.0)) return n.throughput;
  return Rgb(n.throughput.x() / std::max(1e-300, n.mediaTransmittance.x()), n.throughput.y() / std::max(1e-300, n.mediaTransmittance.y()),
             n.throughput.z() / std::max(1e-300, n.mediaTransmittance.z()));
}

struct LightPath {
  std::vector<uint32_t> objectPath;  // (shape << 3 | event) per node, terminal included
  uint64_t objectPathHash = 0;
  // |cos| of the angle between the arriving direction and the receiver's geometric normal at a
  // DiffuseReceiver terminal node (1 otherwise): how steeply the beam enters the receiver.
  double receiverCosine = 1.0;
  // The receiver's triangle at a DiffuseReceiver terminal node (Hit::primitive; 0 for analytic
  // shapes), -1 otherwise: where lightmaps look up its texture coordinates (lightmap.h).
  int32_t receiverPrimitive = -1;
  // nodes[0] is the first specular interaction; nodes.back() the terminal node. The segment from
  // the light to nodes[0] is direct light and not part of the beam.
  std::vector<PathNode> nodes;
  PathEvent terminal() const { return PathEvent(objectPath.back() & 7u); }
  bool sameObjectPath(const LightPath& o) const {
    return objectPathHash == o.objectPathHash && objectPath == o.objectPath;
  }
};

// The path of `paths` (one ray's tree) with p's object path, or null: the same-path search of
// every criterion and beam (the three rays of a beam share an object path, paper 2.1).
inline const LightPath* findSamePath(const std::vector<LightPath>& paths, const LightPath& p) {
  for (const LightPath& q : paths)
    if (q.sameObjectPath(p)) return &q;
  return nullptr;
}

// Length along the ray of the terminal extension past a receiver (paper Fig. 8) that reaches
// `depth` (world units) behind the surface measured along its normal: depth / |cos|, the cosine
// clamped at kMinExtensionCosine (about 78 degrees) so grazing beams extend at most 5x.
inline constexpr double kMinExtensionCosine = 0.2;
inline double extensionAlongRay(double depth, double receiverCosine) {
  return depth / std::max(kMinExtensionCosine, std::abs(receiverCosine));
}

struct PathTraceSettings {
  int maxSpecularEvents = 8;
  double escapeDistance = 1e3;     // where an escaping ray's terminal node is placed
  double minThroughput = 1e-6;     // branches weaker than this are dropped (negligible power)
};

// One supporting ray as a light emits it (light_emitter.h): from `origin` along unit `direction`,
// carrying `weight` (a spot's falloff; 1 otherwise) from the start. A point or spot light's rays
// start as spherical waves from the origin, a directional light's as a plane wave (wavefront.h).
struct EmittedRay {
  Vec3 origin;
  Vec3 direction;
  Rgb weight{1.0};
  bool planeWave = false;
  MediumStack media;  // the dielectric shapes the ray starts inside (scene/medium.h)
};

// Traces an emitted ray and appends every path that meets at least one specular surface to
// `paths`. Branches are dropped below settings.minThroughput times the ray's weight (a weight
// of 0 keeps its paths, carrying no power: a spot's rays just outside its cone still tell the
// light image where the objects are).
void traceEmittedRay(const RayTracer& tracer, const EmittedRay& ray, const PathTraceSettings& settings,
                     std::vector<LightPath>& paths);

// Traces the supporting ray from `lightPosition` along unit `direction` and appends every path
// that meets at least one specular surface to `paths` (paths whose first hit is diffuse, or that
// hit nothing, carry direct light only and are not returned).
void traceSupportingRay(const RayTracer& tracer, const Vec3& lightPosition, const Vec3& direction,
                        const PathTraceSettings& settings, std::vector<LightPath>& paths);

}  // namespace caustic::bake
