// Radiance along an eye ray: Lambertian shading of diffuse surfaces with direct light from the
// point lights and caustic light from the baked grids, following perfect mirrors and dielectrics
// (Fresnel-weighted reflection and refraction) up to RenderSettings::maxEyeDepth bounces.
//
// At a diffuse point P with albedo rho:  L = rho / pi * (E_direct + E_caustic), where
//   E_direct  = sum over lights of I_rgb * max(0, n.l) / d^2, if the segment P -> light is free.
//             Every surface occludes, mirrors and glass included: light that reaches P through
//             them is the caustic's part, so nothing is counted twice.
//   E_caustic = CausticLookup irradiance at P with the shading normal turned to the eye side.
// A ray that leaves the scene returns RenderSettings::background.
#pragma once
#include "render/camera_rays.h"
#include "render/caustic_lookup.h"
#include "scene/ray_tracer.h"
#include "scene/scene.h"

#include <cstdint>

namespace caustic::render {

struct ShadeOptions {
  bool direct = true;    // point lights, with shadow rays
  bool caustics = true;  // baked specular light (needs a sampler)
};

// Per-thread tallies of what the shader had to guard against.
struct ShadeCounters {
  uint64_t nonFinite = 0;     // radiance values that were NaN/Inf and were replaced by 0
  uint64_t depthLimited = 0;  // specular branches cut at maxEyeDepth (they return 0)
  void add(const ShadeCounters& o) {
    nonFinite += o.nonFinite;
    depthLimited += o.depthLimited;
  }
};

class SurfaceShader {
 public:
  // A specular branch whose accumulated weight (max over bands) falls below this is dropped;
  // its contribution is at most this fraction of what the surface behind it sends.
  static constexpr double kMinBranchWeight = 1e-6;

  SurfaceShader(const Scene& scene, const RayTracer& tracer, const ShadeOptions& options);

  // Radiance arriving at ray.origin from along ray.direction (unit). `caustics` may be null
  // (then the caustic part is 0); it is this thread's sampler. Never returns NaN/Inf.
  Rgb radiance(const Ray& ray, CausticLookup::Sampler* caustics, ShadeCounters& counters) const;

  // Direct irradiance at diffuse point p with unit shading normal n and geometric normal ng, both
  // on the side the light must come from.
  Rgb directIrradiance(const Vec3& p, const Vec3& n, const Vec3& ng) const;

 private:
  // Radiance along a ray that travels inside the dielectric material `medium` (-1: air).
  Rgb trace(const Vec3& origin, const Vec3& direction, int specularDepth, double weight,
            CausticLookup::Sampler* caustics, ShadeCounters& counters, int medium) const;
  // The radiance leaving the hit towards the ray's origin.
  Rgb shadeHit(const Hit& hit, const Vec3& direction, int specularDepth, double weight,
               CausticLookup::Sampler* caustics, ShadeCounters& counters, int medium) const;

  const Scene& scene_;
  const RayTracer& tracer_;
  ShadeOptions options_;
};

}  // namespace caustic::render
