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
#include <array>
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
};

// What a node adds in scenes whose regions attenuate light (media, absorbing glass; PathNode stays
// as small as it was for the others: paths are copied and searched in every criterion).
struct NodeMedium {
  // The region the segment leaving the node runs through (scene/medium.h: a dielectric shape's
  // index, -1 the air) where that region attenuates light, kClearRegion elsewhere: inside the
  // section the throughput falls as exp(-sigma_t s) at distance s from the node (paper 3.2: the
  // rays carry the attenuation accumulated up to each node, the section adds its own).
  static constexpr int32_t kClearRegion = INT32_MIN;
  int32_t region = kClearRegion;
  // The Beer-Lambert factors of scattering media accumulated up to the node (1 outside them).
  std::array<float, 3> mediaTransmittance{1.0f, 1.0f, 1.0f};
};

// An object-path code (LightPath::objectPath): bits 0-2 the event, bits 3-23 the shape + 1
// (-1: none, an escape), bits 24-31 the wavelength sample + 1 at the node where a beam splits
// into wavelengths (its first dispersive refraction, issue 14; 0 elsewhere).
inline constexpr int kMaxObjectCodeShapes = (1 << 21) - 2;
inline uint32_t objectCode(int shape, PathEvent event, int wavelength = -1) {
  return (uint32_t(wavelength + 1) << 24) | (uint32_t(shape + 1) << 3) | uint32_t(event);
}
inline int codeShape(uint32_t code) { return int((code >> 3) & 0x1fffffu) - 1; }
inline int codeWavelength(uint32_t code) { return int(code >> 24) - 1; }
// The wavelength sample a path or section prefix carries (-1: none, before any dispersive
// refraction), and the same prefix for another sample.
inline int prefixWavelength(const std::vector<uint32_t>& prefix) {
  for (uint32_t c : prefix)
    if (c >> 24) return codeWavelength(c);
  return -1;
}
inline std::vector<uint32_t> withWavelength(std::vector<uint32_t> prefix, int wavelength) {
  for (uint32_t& c : prefix)
    if (c >> 24) c = (c & 0xffffffu) | (uint32_t(wavelength + 1) << 24);
  return prefix;
}

struct LightPath {
  std::vector<uint32_t> objectPath;  // objectCode per node, terminal included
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
  // One per node in scenes whose regions attenuate (NodeMedium), empty otherwise.
  std::vector<NodeMedium> media;
  PathEvent terminal() const { return PathEvent(objectPath.back() & 7u); }
  bool sameObjectPath(const LightPath& o) const {
    return objectPathHash == o.objectPathHash && objectPath == o.objectPath;
  }
};

// What the segment leaving node k of `path` runs through (clear: no attenuation).
inline MediumProperties nodeRegion(const Scene& scene, const LightPath& path, size_t k) {
  if (path.media.empty() || path.media[k].region == NodeMedium::kClearRegion) return MediumProperties{};
  return regionMedium(scene, path.media[k].region);
}

// Node k's throughput without the attenuation of scattering media: what the light image's
// criteria (refinement, edge refinement, weak branches) weigh a path by. In fog a beam matters for
// the power it carries into its volume sections, not for what survives to its far end; in clear
// scenes this is the throughput itself, exactly.
inline Rgb criterionThroughput(const LightPath& path, size_t k) {
  const Rgb& t = path.nodes[k].throughput;
  if (path.media.empty()) return t;
  const auto& m = path.media[k].mediaTransmittance;
  if (m[0] == 1.0f && m[1] == 1.0f && m[2] == 1.0f) return t;
  return Rgb(t.r() / std::max(1e-30, double(m[0])), t.g() / std::max(1e-30, double(m[1])), t.b() / std::max(1e-30, double(m[2])));
}
inline Rgb criterionThroughputAtEnd(const LightPath& path) { return criterionThroughput(path, path.nodes.size() - 1); }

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
  // Dispersion (issue 14, paper 4.3): the wavelength samples (nm) a ray splits into at its first
  // dispersive refraction, and each sample's share of every colour channel (spectral_response.h:
  // what the reflection there, shared by all wavelengths, weighs each sample's Fresnel
  // reflectance by). Empty: no splitting (scenes without dispersive dielectrics).
  std::vector<double> wavelengthsNm;
  std::vector<Rgb> wavelengthShares;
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
  // Dispersion: the light's own wavelength shares (spectral_response.h), which replace
  // PathTraceSettings::wavelengthShares for its rays; null: those.
  const std::vector<Rgb>* wavelengthShares = nullptr;
};

// Whether a hit on `shape` can start a beam (a real specular event, issue 32): a mirror or a
// dielectric, except an index-matched boundary (Material::indexMatched) unless the bake stores the
// direct light in media (BakeSettings::storeDirectLightInMedia). What the light images aim at and
// an empty bake's warning count.
inline bool startsBeams(const Scene& scene, int shape) {
  const Material& m = scene.materialOf(shape);
  return m.isSpecular() && (!m.indexMatched() || scene.bake.storeDirectLightInMedia);
}

// Traces an emitted ray and appends every path that meets at least one specular surface to
// `paths` (crossing index-matched boundaries before the first such surface is no event: startsBeams).
// Branches are dropped below settings.minThroughput times the ray's weight (a weight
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
