// Radiance along an eye ray: Lambertian shading of diffuse surfaces with direct light from the
// point lights and caustic light from the baked grids, following perfect mirrors and dielectrics
// (Fresnel-weighted reflection and refraction) up to RenderSettings::maxEyeDepth bounces.
//
// At a diffuse point P with albedo rho:  L = rho / pi * (E_direct + E_caustic), where
//   E_direct  = sum over lights of I_rgb * max(0, n.l) / d^2, if the segment P -> light is free.
//             Every surface occludes, mirrors and glass included: light that reaches P through
//             them is the caustic's part, so nothing is counted twice. Index-matched boundaries
//             ("interface") do not (issue 32, render/shadow_rays.h): the light that crosses them
//             is direct light, attenuated by the media it crosses, unless the grids carry it
//             (ShadeOptions::shadowsThroughInterfaces off).
//   E_caustic = CausticLookup irradiance at P with the shading normal turned to the eye side.
// A ray that leaves the scene returns RenderSettings::background.
//
// Participating media (issue 13, render/volume_scattering.h): each eye-ray segment runs through
// one region (scene/medium.h: the air, or the inside of the innermost dielectric around it,
// tracked by a MediumStack from the camera's, found once by mediumStackAt). A region that
// attenuates (fog, absorbing glass) multiplies what lies behind the segment (the surface's
// radiance, the background) by T = exp(-sigma_t length); one that scatters adds the single
// scattering along the segment (VolumeScattering). Direct light on a diffuse point in such a
// region arrives attenuated along its shadow ray: exp(-sigma_t d) for point and spot lights (an
// unoccluded shadow ray crosses no surface, so it stays in the point's region), exp(-sigma_t s)
// for a directional light, s its length inside the scene's geometry bounds. The baked caustics
// are already attenuated by the baker. With ShadeOptions::media off the media are left out as if
// the scene had none (no scattering, no attenuation); absorbing glass still absorbs.
#pragma once
#include "render/camera_rays.h"
#include "render/caustic_lookup.h"
#include "render/shadow_rays.h"
#include "render/volume_scattering.h"
#include "scene/medium.h"
#include "scene/ray_tracer.h"
#include "scene/scene.h"

#include <cstdint>

namespace caustic::render {

struct ShadeOptions {
  bool direct = true;    // point lights, with shadow rays
  bool caustics = true;  // baked specular light (needs a sampler)
  bool media = true;     // participating media: attenuation and single scattering
  // Issue 32 (render/shadow_rays.h): shadow rays pass through index-matched boundaries with the
  // transmittance of the regions they cross. False when the grids carry that light
  // (caustic_direct_light_stored): every surface occludes, as before.
  bool shadowsThroughInterfaces = true;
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

  // `volume` adds the single scattering in media (null: attenuation only); it must outlive the
  // shader. Finds the camera's region (scene.camera.eye) once.
  SurfaceShader(const Scene& scene, const RayTracer& tracer, const ShadeOptions& options,
                const VolumeScattering* volume = nullptr);

  // Radiance arriving at the camera (ray.origin is scene.camera.eye) from along ray.direction
  // (unit). `caustics` may be null (then the caustic part is 0); it is this thread's sampler.
  // `volume` is this thread's VolumeScattering state, started for this eye sample (null: no
  // single scattering). Never returns NaN/Inf.
  Rgb radiance(const Ray& ray, CausticLookup::Sampler* caustics, ShadeCounters& counters,
               VolumeScattering::Thread* volume = nullptr) const;

  // Direct irradiance at diffuse point p with unit shading normal n and geometric normal ng, both
  // on the side the light must come from, in a region holding `medium` (its attenuation along
  // the shadow rays). `media`: the dielectric shapes p's side lies inside, from which shadow rays
  // through interfaces start (ShadeOptions::shadowsThroughInterfaces); null: every surface
  // occludes and the attenuation is `medium`'s over the whole shadow ray.
  Rgb directIrradiance(const Vec3& p, const Vec3& n, const Vec3& ng,
                       const MediumProperties& medium = {}, const MediumStack* media = nullptr) const;

  // What region `shape` (-1: the air) holds as the shader sees it: regionMedium, less the media
  // when ShadeOptions::media is off (absorbing glass stays).
  MediumProperties region(int shape) const;

 private:
  struct PathState {
    CausticLookup::Sampler* caustics;
    VolumeScattering::Thread* volume;
    ShadeCounters& counters;
  };
  // Radiance along a ray that travels inside the dielectric shapes `media` (innermost last).
  Rgb trace(const Vec3& origin, const Vec3& direction, int specularDepth, double weight,
            PathState& state, const MediumStack& media) const;
  // The radiance leaving the hit towards the ray's origin.
  Rgb shadeHit(const Hit& hit, const Vec3& direction, int specularDepth, double weight,
               PathState& state, const MediumStack& media, const MediumProperties& medium) const;

  const Scene& scene_;
  const RayTracer& tracer_;
  ShadeOptions options_;
  const VolumeScattering* volume_;
  MediumStack cameraMedia_;  // the dielectric shapes around the camera's eye
  Bounds sceneBounds_;       // where sunlight enters a fog filling the air
  ShadowTracer shadows_;     // shadow rays through interfaces (issue 32)
};

}  // namespace caustic::render
