// Shadow rays through index-matched boundaries (issue 32). An "interface" shape bounds a fog or
// smoke volume without a visible surface (scene/medium.h); crossing it is no specular event, so
// the light that reaches a point only through such boundaries is direct light, which the baker
// does not store and the renderer adds (docs/rendering.md). A shadow ray therefore passes through
// interfaces, and what arrives is attenuated by the regions it crosses: Beer-Lambert in closed
// form in homogeneous media, the density integral (stepped, scene/density_field.h) in
// heterogeneous ones (Briere and Poulin section 3.2: attenuation along the light's paths). Every
// other surface (diffuse, mirror, glass) still occludes: its light is the grids' part.
//
// A leg in the air that runs to a directional light (length RayTracer::kInfinity) is attenuated
// over its length inside the scene's geometry bounds, as the renderer treats a fog filling the
// air (volume_scattering.h): sunlight enters the fog where it enters the scene's box.
#pragma once
#include "scene/medium.h"
#include "scene/ray_tracer.h"
#include "scene/scene.h"

namespace caustic::render {

struct ShadowRay {
  bool blocked = false;    // a surface other than an index-matched boundary lies on the way
  Rgb transmittance{1.0};  // the product of the regions' Beer-Lambert factors (0 when blocked)
};

// True when some shape of the scene is an index-matched boundary (Material::indexMatched).
bool sceneHasIndexMatchedShapes(const Scene& scene);

class ShadowTracer {
 public:
  // Legs followed before a shadow ray counts as blocked (nested boundaries need a few).
  static constexpr int kMaxLegs = 64;
  // `media` false: the regions' media are left out (ShadeOptions::media off), absorbing glass
  // stays. `throughInterfaces` false, or a scene without index-matched shapes: active() is false
  // and callers keep the shadow rays that every surface stops.
  ShadowTracer(const Scene& scene, const RayTracer& tracer, bool media, bool throughInterfaces);
  bool active() const { return active_; }

  // The shadow ray from p along unit l up to `length` (RayTracer::kInfinity: a directional light),
  // starting inside the dielectric shapes `media` (innermost last). `throughOpaque`: the
  // unoccluded version, which passes every surface (dielectrics are crossed as regions, others
  // ignored) and never reports blocked: the smooth part of VolumeScattering's ratio estimator.
  ShadowRay trace(const Vec3& p, const Vec3& l, double length, MediumStack media, bool throughOpaque = false) const;

  // What region `shape` (-1: the air) holds for these rays (regionMedium, less the media when off).
  MediumProperties region(int shape) const;

 private:
  const Scene& scene_;
  const RayTracer& tracer_;
  bool media_;
  bool active_;
  Bounds sceneBounds_;
};

}  // namespace caustic::render
