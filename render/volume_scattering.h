// Single scattering in homogeneous participating media along eye rays (issue 13; Briere and
// Poulin section 3.2 "Shading": "The 3D nature of the light beams can take into account
// participating media attenuation and shading under the assumption of single scattering", and
// Fig. 9, which contrasts a noisy rendering with 100 samples along each eye ray with the smooth
// analytical one that uniform density media allow).
//
// Along one eye-ray segment x(t) = o + t d, t in [0, length], inside a region of homogeneous
// extinction sigma_t = sigma_a + sigma_s and scattering sigma_s (per band, scene/medium.h), the
// radiance arriving at o is
//
//   L(o) = T(length) L_surface + integral_0^length T(t) sigma_s L_s(x(t), w_o) dt,
//   T(t) = exp(-sigma_t t)  (Beer-Lambert, closed form),  w_o = -d (towards the camera),
//
// where L_s is the light scattered towards w_o per unit of sigma_s and length, made of two terms:
//
// * Direct light from the lights (not in the grids: the renderer computes it). For a point or
//   spot light at distance r, I spotFactor / r^2 exp(-sigma_t r) p_HG(w_light . w_o) V, with V the
//   shadow ray's visibility: every surface occludes it, dielectrics and mirrors included (their
//   light is the grids' part, as on surfaces: shade.h), so an unoccluded shadow ray stays in the
//   segment's own region and its transmittance is exp(-sigma_t r) in closed form. The integral
//   is parametrized by equiangular sampling (Kulla and Fajardo 2012, "Importance Sampling
//   Techniques for Path Tracing in Participating Media"): t = Delta + D tan(theta), theta between
//   the angles of the segment's ends seen from the light, which cancels the 1/r^2 exactly and
//   leaves a smooth integrand. A directional light of irradiance E: E exp(-sigma_t s) p_HG V, s
//   the length of the shadow ray inside the scene's geometry bounds (Scene::geometryBounds(): the
//   sun's light enters the fog where it enters the scene's box; through an unbounded fog no
//   sunlight would arrive), parametrized by the cumulative of exp(-sigma_t t).
//   Smooth, as the paper's Fig. 9 (right) asks: a ratio estimator. The unoccluded integral U is
//   integrated deterministically (2-point Gauss-Legendre in each of kUnoccludedStrata strata of
//   the parameter: no rays, exact for cubics), and multiplied by the visible fraction, estimated
//   with one jittered point and shadow ray per stratum (kLightSamples strata), sum v_j V_j /
//   sum v_j. Unshadowed fog is therefore noise-free, fully shadowed fog exactly dark, and only
//   segments partly in shadow carry the jitter's noise, at shadow edges. Checked against a fine
//   quadrature (test_render_media); the largest error is on an infinite ray in thin fog behind the
//   light (g < 0), where t = Delta + D tan(theta) packs the exponential tail into the last stratum
//   (a smooth, deterministic error, not noise) (measurements: docs/design-measurements.md,
//   "Direct light in media against a fine quadrature").
//
// * Specular light from the baked grids (paper 3.2: the light beams' fluence; the baker stores
//   the attenuated fluence of specular paths inside scattering media). With the first-order
//   expansion of Henyey-Greenstein, p(cos) ~ (1 + 3 g cos) / (4 pi), integrated over the incident
//   radiance (DESIGN.md, "Useful identities"):
//
//     L_s,c = phi_rgb,c * max(0, phi + 3 g F . w_o) / phi / (4 pi)
//
//   phi the band-average fluence rate (the band mean of fluence_rgb, which is how the fluence grid
//   is defined), phi_rgb,c the band's fluence rate, F the flux vector (grid-format.md): the scalar
//   term of the expansion is split over the bands in proportion to each band's fluence, as
//   CausticLookup does for surface irradiance. This is an approximation of HG (exact for g = 0,
//   and for any g when the light at a point is isotropic or the phase function's higher moments
//   do not matter); it is clamped at 0 because for |g| > 1/3 the truncated series can go
//   negative. The grids are sampled trilinearly (CausticLookup::Sampler, OpenVDB BoxSampler) every
//   voxel size h along the segment at t = (k + u) h, u the eye sample's stratified offset (the
//   offsets of a pixel's samples are a shifted stratification of [0, 1): more samples per pixel
//   integrate the voxel structure more finely), only where the grid holds data: spans of active
//   leaf nodes found by openvdb::tools::VolumeRayIntersector on a copy of the topology dilated by
//   3 voxels (the trilinear stencil reaches one voxel along each axis, a corner neighbour is 3
//   face steps away).
//
// Segments are cut where the transmittance of every scattering band falls below
// kMinTransmittance, so rays that leave the scene (length RayTracer::kInfinity) integrate a finite
// range. Results are finite and >= 0 (non-finite values become 0 and are counted).
#pragma once
#include "render/caustic_lookup.h"
#include "render/shadow_rays.h"
#include "scene/medium.h"
#include "scene/ray_tracer.h"
#include "scene/scene.h"

#include <array>
#include <cstdint>
#include <memory>
#include <utility>

namespace caustic::render {

// The length of the ray p + s l, s >= 0 (l unit), inside box b: 0 when it misses or b holds no
// points. The sun's path through a fog filling the scene (above).
double rayLengthInside(const Bounds& b, const Vec3& p, const Vec3& l);

// The parts of the segment p + t d, t in [t0, t1] (d unit), that `light` reaches, where its
// spotFactor > 0: inside a spot's outer cone (the whole segment for point and directional
// lights). The cone's surface ((x - apex) . axis)^2 = cos^2(outer) |x - apex|^2 cuts the line at
// the roots of a quadratic in t; each piece between them is inside or outside as its midpoint is
// (the quadratic's second nappe is outside). Writes at most 2 intervals (1 for the convex cones
// of outer angles up to 90 degrees, all a scene file allows) in increasing order; returns how
// many.
using TimeInterval = std::pair<double, double>;
int spotConeIntervals(const Light& light, const Vec3& p, const Vec3& d, double t0, double t1,
                      std::array<TimeInterval, 2>& out);

struct VolumeOptions {
  bool direct = true;    // single scattering of the lights' direct light
  bool caustics = true;  // single scattering of the baked specular light (needs the grids)
  // Where fluence_rgb's leaves fill at least this fraction of their bounding box (leaf count over
  // the box's leaf positions), the march covers each ray's whole crossing of the box instead of
  // the intersector's spans of leaves: the spans would be nearly the whole crossing, and finding
  // them was a noticeable part of a fog render, whose leaves fill nearly all of their box
  // (measurements: docs/design-measurements.md, "Dense leaf march"). Both visit the same march
  // points wherever a stencil can hold a stored value, so they give the same sums
  // (tests/unit/test_render_media.cpp). 0: always the whole crossing; above 1: always the spans.
  double denseLeafFraction = 0.8;
  // Issue 32 (render/shadow_rays.h): the direct term's shadow rays pass through index-matched
  // boundaries with the transmittance of the regions they cross, so a fog bounded by an
  // interface is lit by the lights outside it (and a fog filling the air by the lights inside
  // such a volume). False when the grids carry that light (caustic_direct_light_stored): the
  // shadow rays stop at every surface, interfaces included, as before.
  bool shadowsThroughInterfaces = true;
};

class VolumeScattering {
 public:
  // Strata of the visible fraction per light and segment (equiangular for point and spot lights,
  // exponential for directional lights): one jittered point and shadow ray each (above).
  static constexpr int kLightSamples = 16;
  // Strata of the unoccluded integral's Gauss-Legendre rule (2 evaluations each, no rays).
  static constexpr int kUnoccludedStrata = 8;
  // A pixel's n samples share the work: each marches the grids every
  // min(n kPixelMarchSpacing, kMaxMarchStride) voxels, from offsets spread over that stride
  // (together at most kPixelMarchSpacing voxels apart; one sample alone every 2), and estimates
  // the visible fraction with max(kMinVisibilityStrata, kLightSamples / n) shadow rays per light
  // (the unoccluded integral keeps its strata in every sample). Every offset is uniform over its
  // stride, so the march is unbiased for any spacing; 2 voxels per pixel rather than 1 halves the
  // lookups for more noise where the baked light varies on the voxel scale (a focus seen along
  // the ray): glass_sphere_fog.json, baked term alone, 4 spp, RMS error against 32 spp 0.0012
  // instead of 0.00053 (image mean 0.0095).
  static constexpr int kPixelMarchSpacing = 2;
  static constexpr int kMaxMarchStride = 8;
  static constexpr int kMinVisibilityStrata = 4;
  // Segments are integrated up to where exp(-sigma_t t) of every scattering band is below this:
  // what lies beyond contributes at most this fraction of the segment's unattenuated scattering.
  static constexpr double kMinTransmittance = 1e-6;

  // `lookup` may be null (no baked term). The scene, tracer and lookup must outlive this object.
  VolumeScattering(const Scene& scene, const RayTracer& tracer, const CausticLookup* lookup,
                   const VolumeOptions& options);
  ~VolumeScattering();
  VolumeScattering(const VolumeScattering&) = delete;
  VolumeScattering& operator=(const VolumeScattering&) = delete;

  // One thread's state: its VolumeRayIntersector (a shallow copy sharing the topology), the
  // thread's caustic sampler and the random numbers of the current eye sample. Not shareable.
  class Thread {
   public:
    // `caustics` may be null (then the baked term is 0); it must outlive this object.
    Thread(const VolumeScattering& volume, CausticLookup::Sampler* caustics);
    Thread(Thread&&) noexcept;
    Thread& operator=(Thread&&) noexcept;
    ~Thread();
    // Starts eye sample `index` of `count` of pixel (x, y): seeds its random numbers (a fixed
    // seed and the pixel and sample: images do not depend on threads or scheduling) and picks its
    // march offset u = frac(u_pixel + index / count).
    void startSample(int x, int y, int index, int count);
    // Values that were NaN/Inf and were replaced by 0.
    uint64_t nonFiniteCount() const { return nonFinite_; }

   private:
    friend class VolumeScattering;
    struct Impl;
    std::unique_ptr<Impl> impl_;
    uint64_t nonFinite_ = 0;
  };

  Thread thread(CausticLookup::Sampler* caustics) const { return Thread(*this, caustics); }

  // Radiance scattered towards `origin` along origin + t * direction (unit), t in [0, length]
  // (RayTracer::kInfinity: a ray that leaves the scene), by the homogeneous `medium`, already
  // multiplied by the transmittance to `origin`: the integral term of L(o) above. Both terms
  // (direct and baked), as the options ask.
  // `media`: the dielectric shapes the segment runs inside (its region is the innermost's), where
  // the direct term's shadow rays start (VolumeOptions::shadowsThroughInterfaces); null: shadow
  // rays that every surface stops, their transmittance the segment's medium's over their length.
  Rgb inScattered(const Vec3& origin, const Vec3& direction, double length,
                  const MediumProperties& medium, Thread& thread, const MediumStack* media = nullptr) const;
  // The two terms alone. With shadow rays through interfaces the unoccluded integral's
  // Gauss-Legendre nodes each trace the shadow ray through every surface (ShadowTracer::trace
  // throughOpaque) for its transmittance, instead of the closed form exp(-sigma_t (t + r)) that a
  // shadow ray staying in the segment's region has; the visible fraction is as before.
  Rgb directInScattered(const Vec3& origin, const Vec3& direction, double length,
                        const MediumProperties& medium, Thread& thread, const MediumStack* media = nullptr) const;
  Rgb bakedInScattered(const Vec3& origin, const Vec3& direction, double length,
                       const MediumProperties& medium, Thread& thread) const;
  // A heterogeneous medium (a density grid, scene/density_field.h): both terms by stepping along
  // the segment through the density's bounds at the medium's quadrature step, the transmittance
  // to the camera from the tabulated density integral, sigma_s scaled by the density at each
  // step; the baked term at every step, the direct term (shadow ray with the density integral
  // along it) at kHeterogeneousLightSamples jittered steps per segment. Not the closed forms of
  // the homogeneous case: noisier, and its cost grows with the density's extent.
  static constexpr int kHeterogeneousLightSamples = 8;
  Rgb heterogeneousInScattered(const Vec3& origin, const Vec3& direction, double length,
                               const MediumProperties& medium, Thread& thread, const MediumStack* media = nullptr) const;

  // Transmittance of a shadow ray from p along unit l to a directional light, in `medium`: the
  // fog is taken to fill the scene's geometry bounds as far as sunlight is concerned (above).
  Rgb sunTransmittance(const Vec3& p, const Vec3& l, const MediumProperties& medium) const;

  // Where integration along a segment of `length` stops (the kMinTransmittance cut); 0 when the
  // medium scatters in no band.
  static double integrationLength(const MediumProperties& medium, double length);

 private:
  struct DirectSegment;  // one directInScattered segment and its medium
  Rgb sunInScattered(const Light& light, const DirectSegment& segment) const;
  Rgb localLightInScattered(const Light& light, const DirectSegment& segment) const;

  struct Grid;  // the master VolumeRayIntersector (null without data)
  const Scene& scene_;
  const RayTracer& tracer_;
  const CausticLookup* lookup_;
  VolumeOptions options_;
  Bounds sceneBounds_;
  ShadowTracer shadows_;  // shadow rays through interfaces (VolumeOptions::shadowsThroughInterfaces)
  std::unique_ptr<Grid> grid_;
};

}  // namespace caustic::render
