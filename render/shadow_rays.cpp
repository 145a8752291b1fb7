// Shadow rays through index-matched boundaries (render/shadow_rays.h; issue 32).
#include "render/shadow_rays.h"

#include "render/volume_scattering.h"

namespace caustic::render {

bool sceneHasIndexMatchedShapes(const Scene& scene) {
  for (size_t s = 0; s < scene.shapes.size(); ++s)
    if (scene.materialOf(int(s)).indexMatched()) return true;
  return false;
}

ShadowTracer::ShadowTracer(const Scene& scene, const RayTracer& tracer, bool media, bool throughInterfaces)
    : scene_(scene),
      tracer_(tracer),
      media_(media),
      active_(throughInterfaces && sceneHasIndexMatchedShapes(scene)),
      sceneBounds_(scene.geometryBounds()) {}

MediumProperties ShadowTracer::region(int shape) const {
  if (!media_ && (shape < 0 ? scene_.sceneMedium >= 0 : scene_.shapes[size_t(shape)].medium >= 0)) return {};
  return regionMedium(scene_, shape);
}

ShadowRay ShadowTracer::trace(const Vec3& p, const Vec3& l, double length, MediumStack media, bool throughOpaque) const {
  ShadowRay out;
  const bool toInfinity = length >= RayTracer::kInfinity;
  Vec3 origin = p;
  double travelled = 0.0;
  for (int leg = 0;; ++leg) {
    const double remaining = toInfinity ? RayTracer::kInfinity : length - travelled;
    if (!(remaining > 0.0)) break;
    // The first leg from where the caller put it (already off its surface), the others from just
    // past the boundary they cross.
    const std::optional<Hit> hit = tracer_.intersect(origin, l, leg == 0 ? 0.0 : tracer_.epsilonAt(origin), remaining);
    const bool last = !hit || !(hit->t < remaining);
    const int regionShape = media.region();
    const MediumProperties m = region(regionShape);
    if (m.attenuates()) {
      const double legLength = last ? remaining : hit->t;
      if (last && toInfinity && regionShape < 0 && !m.density)
        out.transmittance = out.transmittance * beerLambert(m.extinction(), rayLengthInside(sceneBounds_, origin, l));
      else
        out.transmittance = out.transmittance * m.transmittance(origin, l, legLength);
    }
    if (last) break;
    const Material& material = scene_.materialOf(hit->shape);
    if (!material.indexMatched() && !throughOpaque) {
      out.blocked = true;
      out.transmittance = Rgb(0.0);
      return out;
    }
    if (leg + 1 >= kMaxLegs) {  // degenerate geometry: counted as dark, never as light
      out.blocked = !throughOpaque;
      out.transmittance = Rgb(0.0);
      return out;
    }
    if (material.kind == MaterialKind::Dielectric) media.cross(hit->shape, l.dot(hit->geometricNormal) < 0.0);
    travelled += hit->t;
    origin = hit->position;
  }
  if (!isFinite(out.transmittance)) out.transmittance = Rgb(0.0);
  return out;
}

}  // namespace caustic::render
