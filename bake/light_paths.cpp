// Tracing one supporting ray into its tree of specular paths (paper section 2).
#include "light_paths.h"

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

uint32_t code(int shape, PathEvent event) { return (uint32_t(shape + 1) << 3) | uint32_t(event); }

struct Tracer {
  const RayTracer& rt;
  const PathTraceSettings& settings;
  std::vector<LightPath>& out;

  void emit(LightPath& path) {
    path.objectPathHash = hashObjectPath(path.objectPath);
    out.push_back(path);
  }

  // `path` holds the nodes so far; the ray leaves `origin` along `dir` carrying `throughput`.
  void follow(LightPath& path, const Vec3& origin, const Vec3& dir, const Rgb& throughput, int events) {
    const double eps = rt.epsilonAt(origin);
    const auto hit = rt.intersect(origin, dir, eps);
    if (!hit) {
      if (path.nodes.empty()) return;
      path.nodes.push_back({origin + dir * settings.escapeDistance, dir, throughput});
      path.objectPath.push_back(code(-1, PathEvent::Escape));
      emit(path);
      path.nodes.pop_back();
      path.objectPath.pop_back();
      return;
    }
    const Material& material = rt.scene().materialOf(hit->shape);
    auto terminate = [&](PathEvent event) {
      if (path.nodes.empty()) return;
      path.nodes.push_back({hit->position, dir, throughput});
      path.objectPath.push_back(code(hit->shape, event));
      emit(path);
      path.nodes.pop_back();
      path.objectPath.pop_back();
    };
    if (material.kind == MaterialKind::Diffuse) return terminate(PathEvent::DiffuseReceiver);
    if (events >= settings.maxSpecularEvents) return terminate(PathEvent::Absorbed);

    auto branch = [&](PathEvent event, const Vec3& newDir, const Rgb& newThroughput) {
      if (maxComponent(newThroughput) < settings.minThroughput) return;
      path.nodes.push_back({hit->position, newDir, newThroughput});
      path.objectPath.push_back(code(hit->shape, event));
      follow(path, hit->position, newDir, newThroughput, events + 1);
      path.nodes.pop_back();
      path.objectPath.pop_back();
    };
    const Vec3& n = hit->shadingNormal;
    if (material.kind == MaterialKind::Mirror) {
      branch(PathEvent::MirrorReflect, reflectShaded(dir, n, hit->geometricNormal), throughput * material.reflectance);
      return;
    }
    const DielectricSplit split = splitAtDielectric(dir, hit->geometricNormal, n, material.ior);
    branch(PathEvent::DielectricReflect, split.reflected, throughput * split.reflectance);
    if (split.refracted)
      branch(PathEvent::DielectricRefract, *split.refracted, throughput * (1.0 - split.reflectance));
  }
};

}  // namespace

void traceSupportingRay(const RayTracer& tracer, const Vec3& lightPosition, const Vec3& direction,
                        const PathTraceSettings& settings, std::vector<LightPath>& paths) {
  LightPath path;
  Tracer t{tracer, settings, paths};
  t.follow(path, lightPosition, direction, Rgb(1.0), 0);
}

}  // namespace caustic::bake
