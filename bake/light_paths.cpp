// Tracing one supporting ray into its tree of specular paths (paper section 2).
#include "light_paths.h"

#include "wavefront.h"

#include "scene/optics.h"

namespace caustic::bake {
namespace {

uint64_t hashObjectPath(const std::vector<uint32_t>& codes) {
  uint64_t h = 1469598103934665603ull;  // FNV-1a
  for (uint32_t c : codes) {
    for (int byte = 0; byte < 4; ++byte) {
      h ^= (c >> (8 * byte)) & 0xffu;
      h *= 1099511628211ull;
    }
  }
  return h;
}

uint32_t code(int shape, PathEvent event, int wavelength = -1) { return objectCode(shape, event, wavelength); }

PathNode makeNode(const Vec3& position, const Vec3& direction, const Rgb& throughput, const Wavefront& w) {
  return {position, direction, throughput, w.fluxFactor, w.q11 + w.q22, w.q11 * w.q22 - w.q12 * w.q12};
}

NodeMedium makeNodeMedium(const Rgb& mediaTransmittance, int32_t region = NodeMedium::kClearRegion) {
  NodeMedium m;
  m.region = region;
  m.mediaTransmittance = {float(mediaTransmittance.r()), float(mediaTransmittance.g()), float(mediaTransmittance.b())};
  return m;
}

// Index-matched boundaries a direct ray may cross before it is dropped (nested fog volumes need a
// handful; the bound only stops a degenerate scene from recursing without end).
constexpr int kMaxDirectCrossings = 64;

struct Tracer {
  const RayTracer& rt;
  const PathTraceSettings& settings;
  std::vector<LightPath>& out;
  double minThroughput;  // settings.minThroughput times the emitted ray's weight
  bool planeWaveSource;  // a directional light: its rays start as a plane wave
  bool attenuating = sceneHasAttenuatingRegions(rt.scene());  // else no region bookkeeping at all
  const std::vector<Rgb>* shares = nullptr;  // the light's wavelength shares (EmittedRay)

  // A node, and in scenes that attenuate its NodeMedium; popNode undoes it.
  void pushNode(LightPath& path, const PathNode& node, const Rgb& mediaT, int32_t region = NodeMedium::kClearRegion) {
    path.nodes.push_back(node);
    if (attenuating) path.media.push_back(makeNodeMedium(mediaT, region));
  }
  void popNode(LightPath& path) {
    path.nodes.pop_back();
    if (attenuating) path.media.pop_back();
  }

  void emit(LightPath& path) {
    path.objectPathHash = hashObjectPath(path.objectPath);
    out.push_back(path);
  }

  // `path` holds the nodes so far; the ray leaves `origin` along `dir` carrying `leavingThroughput`
  // and the wavefront `leaving` (unused for the segment from the light, a spherical wave), inside
  // the dielectric shapes `media` (scene/medium.h: the region is the innermost one's).
  // `leavingMedia`: the Beer-Lambert factors of scattering media so far (PathNode::mediaTransmittance).
  // `wavelength`: the sample the ray carries since its first dispersive refraction (-1: none).
  // `directDistance`: before the first node, how far the straight ray from the light has come
  // through index-matched boundaries (the distance of the spherical wave at its next hit).
  void follow(LightPath& path, const Vec3& origin, const Vec3& dir, const Rgb& leavingThroughput, const Wavefront& leaving,
              int events, const MediumStack& media, const Rgb& leavingMedia, int wavelength, double directDistance = 0.0,
              int crossings = 0) {
    const double eps = rt.epsilonAt(origin);
    const auto hit = rt.intersect(origin, dir, eps);
    // Beer-Lambert over the segment (absorbing glass, participating media): what arrives at the
    // next node, or at the escape node.
    const MediumProperties region = attenuating ? regionMedium(rt.scene(), media.region()) : MediumProperties{};
    const Rgb segment = region.attenuates() ? region.transmittance(origin, dir, hit ? hit->t : settings.escapeDistance) : Rgb(1.0);
    const Rgb throughput = region.attenuates() ? leavingThroughput * segment : leavingThroughput;
    const Rgb mediaT = region.scatters() ? leavingMedia * segment : leavingMedia;
    if (!hit) {
      if (path.nodes.empty()) return;
      pushNode(path, makeNode(origin + dir * settings.escapeDistance, dir, throughput, propagate(leaving, settings.escapeDistance)),
               mediaT);
      path.objectPath.push_back(code(-1, PathEvent::Escape));
      emit(path);
      popNode(path);
      path.objectPath.pop_back();
      return;
    }
    const Material& material = rt.scene().materialOf(hit->shape);
    // Issue 32: a path becomes a beam at its first real specular event. Before it, crossing an
    // index-matched boundary (an interface bounding a fog) changes the region, and so the
    // attenuation the ray carries, but adds no node: light that has only crossed such boundaries
    // is direct light, the renderer's (docs/rendering.md), and a path that ends so is not emitted.
    // BakeSettings::storeDirectLightInMedia keeps the earlier behaviour (the crossing is a node).
    if (path.nodes.empty() && material.indexMatched() && !rt.scene().bake.storeDirectLightInMedia) {
      if (crossings >= kMaxDirectCrossings) return;  // a pathological stack of boundaries: dropped
      MediumStack crossed = media;
      crossed.cross(hit->shape, dir.dot(hit->geometricNormal) < 0.0);
      follow(path, hit->position, dir, throughput, leaving, events, crossed, mediaT, wavelength, directDistance + hit->t,
             crossings + 1);
      return;
    }
    const Wavefront arriving = !path.nodes.empty() ? propagate(leaving, hit->t)
                               : planeWaveSource ? planeWave(dir) : wavefrontFromPointLight(dir, directDistance + hit->t);
    auto terminate = [&](PathEvent event) {
      if (path.nodes.empty()) return;
      pushNode(path, makeNode(hit->position, dir, throughput, arriving), mediaT);
      path.objectPath.push_back(code(hit->shape, event));
      path.receiverCosine = event == PathEvent::DiffuseReceiver ? std::abs(dir.dot(hit->geometricNormal)) : 1.0;
      path.receiverPrimitive = event == PathEvent::DiffuseReceiver ? int32_t(hit->primitive) : -1;
      emit(path);
      path.receiverCosine = 1.0;
      path.receiverPrimitive = -1;
      popNode(path);
      path.objectPath.pop_back();
    };
    if (material.kind == MaterialKind::Diffuse) return terminate(PathEvent::DiffuseReceiver);
    if (events >= settings.maxSpecularEvents) return terminate(PathEvent::Absorbed);

    const SurfaceCurvature surface = surfaceCurvatureAt(rt.scene(), *hit);
    // `splitTo`: the wavelength sample this branch starts (the refraction where a ray splits).
    auto branch = [&](PathEvent event, const Vec3& newDir, const Rgb& newThroughput, const Wavefront& w,
                      const MediumStack& newMedia, int splitTo = -1) {
      if (maxComponent(newThroughput) < minThroughput) return;
      const int32_t leavingRegion = attenuating && regionMedium(rt.scene(), newMedia.region()).attenuates()
                                        ? int32_t(newMedia.region())
                                        : NodeMedium::kClearRegion;
      pushNode(path, makeNode(hit->position, newDir, newThroughput, w), mediaT, leavingRegion);
      path.objectPath.push_back(code(hit->shape, event, splitTo));
      follow(path, hit->position, newDir, newThroughput, w, events + 1, newMedia, mediaT, splitTo >= 0 ? splitTo : wavelength);
      popNode(path);
      path.objectPath.pop_back();
    };
    const Vec3& n = hit->shadingNormal;
    if (material.kind == MaterialKind::Mirror) {
      const Vec3 r = reflectShaded(dir, n, hit->geometricNormal);
      branch(PathEvent::MirrorReflect, r, throughput * material.reflectance, reflectWavefront(arriving, surface, r), media);
      return;
    }
    if (material.dispersive() && wavelength < 0 && !settings.wavelengthsNm.empty()) {
      // A ray's first dispersive refraction (paper 4.3: "we construct new sections for a number
      // of sampled wavelengths"): one refracted branch per wavelength sample, with its index and
      // Fresnel transmittance, and one reflected branch shared by all (reflection does not bend
      // by wavelength), whose reflectance per channel is the samples' Fresnel reflectances
      // weighted by their shares of that channel (PathTraceSettings::wavelengthShares). A sample
      // that is totally reflected has reflectance 1 and no refracted branch.
      const auto& lambdas = settings.wavelengthsNm;
      std::vector<DielectricSplit> splits;
      splits.reserve(lambdas.size());
      Rgb reflectance(0.0);
      for (size_t w = 0; w < lambdas.size(); ++w) {
        splits.push_back(splitAtDielectric(dir, hit->geometricNormal, n, material.iorAt(lambdas[w])));
        reflectance += (shares ? (*shares)[w] : settings.wavelengthShares[w]) * splits.back().reflectance;
      }
      branch(PathEvent::DielectricReflect, splits[0].reflected, throughput * reflectance,
             reflectWavefront(arriving, surface, splits[0].reflected), media);
      for (size_t w = 0; w < lambdas.size(); ++w) {
        const DielectricSplit& split = splits[w];
        if (!split.refracted) continue;
        const double ior = material.iorAt(lambdas[w]);
        const double etaI = split.entering ? 1.0 : ior, etaT = split.entering ? ior : 1.0;
        MediumStack crossed = media;
        crossed.cross(hit->shape, split.entering);
        branch(PathEvent::DielectricRefract, *split.refracted, throughput * (1.0 - split.reflectance),
               refractWavefront(arriving, surface, *split.refracted, etaI, etaT), crossed, int(w));
      }
      return;
    }
    // After the split a ray keeps its sample's index in every dispersive dielectric.
    const double ior = wavelength >= 0 ? material.iorAt(settings.wavelengthsNm[size_t(wavelength)]) : material.ior;
    const DielectricSplit split = splitAtDielectric(dir, hit->geometricNormal, n, ior);
    branch(PathEvent::DielectricReflect, split.reflected, throughput * split.reflectance,
           reflectWavefront(arriving, surface, split.reflected), media);
    if (split.refracted) {
      // The scene's indices are relative to the surrounding air (scene.h), as in splitAtDielectric.
      const double etaI = split.entering ? 1.0 : ior, etaT = split.entering ? ior : 1.0;
      // Entering: the segment runs inside this dielectric; leaving: in the region around it.
      MediumStack crossed = media;
      crossed.cross(hit->shape, split.entering);
      branch(PathEvent::DielectricRefract, *split.refracted, throughput * (1.0 - split.reflectance),
             refractWavefront(arriving, surface, *split.refracted, etaI, etaT), crossed);
    }
  }
};

}  // namespace

void traceEmittedRay(const RayTracer& tracer, const EmittedRay& ray, const PathTraceSettings& settings,
                     std::vector<LightPath>& paths) {
  LightPath path;
  Tracer t{tracer, settings, paths, settings.minThroughput * maxComponent(ray.weight), ray.planeWave};
  t.shares = ray.wavelengthShares;
  t.follow(path, ray.origin, ray.direction, ray.weight, Wavefront{}, 0, ray.media, Rgb(1.0), -1);
}

void traceSupportingRay(const RayTracer& tracer, const Vec3& lightPosition, const Vec3& direction,
                        const PathTraceSettings& settings, std::vector<LightPath>& paths) {
  traceEmittedRay(tracer, {lightPosition, direction, Rgb(1.0), false, mediumStackAt(tracer, lightPosition)}, settings, paths);
}

}  // namespace caustic::bake
