// Surface shading along eye rays (Briere and Poulin, section 3.2 "Shading": "The flux density at
// P and its interpolated incident direction are inserted in the local reflection model"). Here
// the local model is Lambertian, the flux density and direction come from the flux-vector grid
// (CausticLookup), and direct light from the point, spot and directional lights is added with shadow rays. Mirrors and
// dielectrics are followed as perfect specular surfaces; a dielectric splits into reflection
// (Fresnel R) and refraction (1 - R), or reflection only on total internal reflection.
// Participating media (section 3.2, "attenuation and shading under the assumption of single
// scattering"): Beer-Lambert transmittance per eye segment and along shadow rays, and the
// segment's single scattering from VolumeScattering (shade.h).
#include "render/shade.h"

#include "scene/optics.h"

#include <cmath>
#include <limits>

namespace caustic::render {
namespace {
constexpr double kInvPi = 0.31830988618379067154;
}  // namespace

SurfaceShader::SurfaceShader(const Scene& scene, const RayTracer& tracer,
                             const ShadeOptions& options, const VolumeScattering* volume)
    : scene_(scene),
      tracer_(tracer),
      options_(options),
      volume_(options.media ? volume : nullptr),
      cameraMedia_(mediumStackAt(tracer, scene.camera.eye)),
      sceneBounds_(scene.geometryBounds()),
      shadows_(scene, tracer, options.media, options.shadowsThroughInterfaces) {}

MediumProperties SurfaceShader::region(int shape) const {
  if (!options_.media && (shape < 0 ? scene_.sceneMedium >= 0 : scene_.shapes[size_t(shape)].medium >= 0))
    return {};  // as if the scene had no media
  return regionMedium(scene_, shape);
}

Rgb SurfaceShader::radiance(const Ray& ray, CausticLookup::Sampler* caustics,
                            ShadeCounters& counters, VolumeScattering::Thread* volume) const {
  PathState state{caustics, volume_ ? volume : nullptr, counters};
  const Rgb l = trace(ray.origin, ray.direction, 0, 1.0, state, cameraMedia_);
  if (!isFinite(l)) {
    ++counters.nonFinite;
    return Rgb(0.0);
  }
  return l;
}

Rgb SurfaceShader::directIrradiance(const Vec3& p, const Vec3& n, const Vec3& ng,
                                    const MediumProperties& medium, const MediumStack* media) const {
  Rgb e(0.0);
  const double eps = tracer_.epsilonAt(p);
  // Issue 32: shadow rays through interfaces carry their own attenuation (ShadowTracer).
  const bool walk = media && shadows_.active();
  const bool attenuates = medium.attenuates() && !walk;
  for (const Light& light : scene_.lights) {
    // Direction to the light, the shadow ray's length and the irradiance on a plane facing it:
    // I * spotFactor / d^2 for point and spot lights, E for a directional light (at infinity).
    const Vec3 origin = p + ng * eps;
    Vec3 dir, shadowDir;
    double shadowLength;
    Rgb arriving;
    if (light.isDirectional()) {
      dir = shadowDir = -light.direction;
      shadowLength = RayTracer::kInfinity;  // to infinity (Embree: a finite tfar)
      arriving = light.intensityRgb();
      // Through a fog filling the air, from where the sunlight enters the scene's bounds.
      if (attenuates)
        arriving = arriving * (medium.density ? medium.transmittance(p, dir, RayTracer::kInfinity)
                                              : beerLambert(medium.extinction(), rayLengthInside(sceneBounds_, p, dir)));
    } else {
      const Vec3 toLight = light.position - p;
      const double dist2 = toLight.lengthSqr();
      if (!(dist2 > eps * eps)) continue;  // the light sits on the surface: no defined direction
      const double dist = std::sqrt(dist2);
      dir = toLight / dist;
      const double spot = light.spotFactor(-dir);
      if (!(spot > 0.0)) continue;  // outside a spot's cone
      arriving = light.intensityRgb() * (spot / dist2);
      // An unoccluded shadow ray stays in p's region (every surface occludes): Beer-Lambert.
      if (attenuates) arriving = arriving * medium.transmittance(p, dir, dist);
      const Vec3 toLightFromOrigin = light.position - origin;
      const double fromOrigin = toLightFromOrigin.length();
      shadowDir = toLightFromOrigin / fromOrigin;
      shadowLength = fromOrigin - eps;
    }
    const double cosTheta = n.dot(dir);
    if (cosTheta <= 0.0 || ng.dot(dir) <= 0.0) continue;  // light behind the surface
    // Shadow ray from just off the surface; any surface on the way blocks (see shade.h), but an
    // index-matched boundary when the shadow rays pass through them.
    if (walk) {
      const ShadowRay shadow = shadows_.trace(origin, shadowDir, shadowLength, *media);
      if (shadow.blocked) continue;
      arriving = arriving * shadow.transmittance;
    } else if (tracer_.occluded(origin, shadowDir, 0.0, shadowLength)) {
      continue;
    }
    e += arriving * cosTheta;
  }
  return e;
}

Rgb SurfaceShader::trace(const Vec3& origin, const Vec3& direction, int specularDepth,
                         double weight, PathState& state, const MediumStack& media) const {
  const std::optional<Hit> hit = tracer_.intersect(origin, direction, 0.0);
  const double length = hit ? hit->t : RayTracer::kInfinity;
  // The segment's region (shade.h): what lies behind it is attenuated by Beer-Lambert (absorbing
  // glass, fog; a ray leaving the scene through a fog filling the air keeps exp(-sigma_t 1e30),
  // i.e. nothing, of the background in the bands that attenuate), and a scattering region adds
  // its single scattering along the segment (volume_scattering.h).
  const MediumProperties medium = region(media.region());
  Rgb transmittance(1.0), scattered(0.0);
  if (medium.attenuates()) {
    transmittance = medium.transmittance(origin, direction, length);
    if (medium.scatters() && state.volume)
      scattered = volume_->inScattered(origin, direction, length, medium, *state.volume, &media);
  }
  if (!hit) return transmittance * scene_.render.background + scattered;
  const double w = weight * maxComponent(transmittance);
  if (w < kMinBranchWeight) return scattered;
  return transmittance * shadeHit(*hit, direction, specularDepth, w, state, media, medium) + scattered;
}

Rgb SurfaceShader::shadeHit(const Hit& hit, const Vec3& direction, int specularDepth, double weight,
                            PathState& state, const MediumStack& media, const MediumProperties& medium) const {

  const Material& material = scene_.materialOf(hit.shape);
  // Normals turned to the side the ray came from.
  const Vec3 ng = hit.geometricNormal.dot(direction) < 0.0 ? hit.geometricNormal
                                                             : -hit.geometricNormal;
  const Vec3 n = hit.shadingNormal.dot(direction) < 0.0 ? hit.shadingNormal
                                                          : -hit.shadingNormal;
  const Vec3& p = hit.position;

  if (material.kind == MaterialKind::Diffuse) {
    Rgb e(0.0);
    if (options_.direct) e += directIrradiance(p, n, ng, medium, &media);
    if (options_.caustics && state.caustics) e += state.caustics->irradiance(p, n);
    return material.albedo * kInvPi * e;
  }

  // Perfect specular surfaces.
  if (specularDepth >= scene_.render.maxEyeDepth) {
    ++state.counters.depthLimited;
    return Rgb(0.0);
  }
  const double eps = tracer_.epsilonAt(p);
  const Vec3 frontOrigin = p + ng * eps;  // the side the ray came from
  const Vec3 backOrigin = p - ng * eps;

  if (material.kind == MaterialKind::Mirror) {
    const double w = weight * maxComponent(material.reflectance);
    if (w < kMinBranchWeight) return Rgb(0.0);
    const Vec3 r = reflectShaded(direction, n, ng);
    return material.reflectance * trace(frontOrigin, r, specularDepth + 1, w, state, media);
  }

  // Dielectric: normals as given are outward (by winding for meshes); the geometric one decides
  // the side.
  const DielectricSplit split = splitAtDielectric(direction, hit.geometricNormal, hit.shadingNormal, material.ior);
  Rgb l(0.0);
  const double wR = weight * split.reflectance;
  if (wR >= kMinBranchWeight) {
    l += split.reflectance * trace(frontOrigin, split.reflected, specularDepth + 1, wR, state, media);
  }
  if (split.refracted) {
    const double t = 1.0 - split.reflectance;
    const double wT = weight * t;
    if (wT >= kMinBranchWeight) {
      // Entering: the next segment runs inside this dielectric; leaving: in the region around it.
      MediumStack crossed = media;
      crossed.cross(hit.shape, split.entering);
      l += t * trace(backOrigin, *split.refracted, specularDepth + 1, wT, state, crossed);
    }
  }
  return l;
}

}  // namespace caustic::render
