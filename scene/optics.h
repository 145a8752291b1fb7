// Perfect specular optics: mirror reflection, Snell refraction, unpolarized Fresnel reflectance
// for dielectrics, and total internal reflection. These are the interaction rules at the nodes of
// a light beam (paper section 2: "a light ray reflects or refracts onto perfectly specular
// surfaces"). All directions are unit vectors pointing along propagation.
#pragma once
#include "vec.h"

#include <optional>

namespace caustic {

// Mirror reflection of propagation direction d about unit normal n (either orientation).
inline Vec3 reflect(const Vec3& d, const Vec3& n) { return d - n * (2.0 * d.dot(n)); }

// Refraction of propagation direction d through a surface with unit normal n facing against d
// (d·n < 0), from index etaI to etaT. Returns nothing on total internal reflection.
// Snell: etaI sin(thetaI) = etaT sin(thetaT).
inline std::optional<Vec3> refract(const Vec3& d, const Vec3& n, double etaI, double etaT) {
  const double eta = etaI / etaT;
  const double cosI = -d.dot(n);
  const double sin2T = eta * eta * std::max(0.0, 1.0 - cosI * cosI);
  if (sin2T >= 1.0) return std::nullopt;
  const double cosT = std::sqrt(1.0 - sin2T);
  return normalized(d * eta + n * (eta * cosI - cosT));
}

// Unpolarized Fresnel reflectance for a ray arriving with |cos(thetaI)| = cosI from etaI into etaT.
// Average of the s and p amplitude reflectances squared; 1 on total internal reflection.
// Transmittance (energy) is 1 - R: a lossless interface neither creates nor destroys power.
inline double fresnelDielectric(double cosI, double etaI, double etaT) {
  cosI = std::min(1.0, std::abs(cosI));
  const double sinT = etaI / etaT * std::sqrt(std::max(0.0, 1.0 - cosI * cosI));
  if (sinT >= 1.0) return 1.0;
  const double cosT = std::sqrt(std::max(0.0, 1.0 - sinT * sinT));
  const double rs = (etaI * cosI - etaT * cosT) / (etaI * cosI + etaT * cosT);
  const double rp = (etaT * cosI - etaI * cosT) / (etaT * cosI + etaI * cosT);
  return 0.5 * (rs * rs + rp * rp);
}

// The outcome of a dielectric interface for direction d at a surface with geometric/shading
// normal n (any orientation) and relative index ior (inside / outside).
struct DielectricSplit {
  Vec3 reflected;
  std::optional<Vec3> refracted;  // absent on total internal reflection
  double reflectance = 1.0;       // Fresnel R; the refracted branch carries 1 - R
  bool entering = true;           // d arrives from the outside (against the outward normal)
};

// Mirror reflection about a smooth-shading normal that stays on the lit side of the geometric
// surface: where the shading normal would send the ray below it, the geometric normal is used.
inline Vec3 reflectShaded(const Vec3& d, const Vec3& shadingNormal, const Vec3& geometricNormal) {
  const Vec3 r = normalized(reflect(d, shadingNormal));
  if (r.dot(geometricNormal) * d.dot(geometricNormal) < 0.0) return r;
  return normalized(reflect(d, geometricNormal));
}

inline DielectricSplit splitAtDielectric(const Vec3& d, const Vec3& outwardNormal, double ior) {
  DielectricSplit s;
  s.entering = d.dot(outwardNormal) < 0.0;
  const Vec3 nFacing = s.entering ? outwardNormal : -outwardNormal;  // faces against d
  const double etaI = s.entering ? 1.0 : ior;
  const double etaT = s.entering ? ior : 1.0;
  s.reflected = normalized(reflect(d, nFacing));
  s.refracted = refract(d, nFacing, etaI, etaT);
  s.reflectance = s.refracted ? fresnelDielectric(-d.dot(nFacing), etaI, etaT) : 1.0;
  return s;
}

// The same at a surface with a smooth-shading normal: whether the ray enters is decided by the
// geometric normal (the true surface), the directions and Fresnel by the shading normal; where
// the shading normal would put a child ray on the wrong side of the geometric surface (coarse
// meshes near silhouettes) the geometric normal is used instead.
inline DielectricSplit splitAtDielectric(const Vec3& d, const Vec3& outwardGeometric,
                                         const Vec3& outwardShading, double ior) {
  const bool entering = d.dot(outwardGeometric) < 0.0;
  const Vec3 shading = outwardShading.dot(outwardGeometric) >= 0.0 ? outwardShading : -outwardShading;
  DielectricSplit s = splitAtDielectric(d, shading, ior);
  const bool sameSide = s.entering == entering;
  const double dg = d.dot(outwardGeometric);
  const bool reflectedOk = s.reflected.dot(outwardGeometric) * dg < 0.0;
  const bool refractedOk = !s.refracted || s.refracted->dot(outwardGeometric) * dg > 0.0;
  if (!sameSide || !reflectedOk || !refractedOk) s = splitAtDielectric(d, outwardGeometric, ior);
  return s;
}

}  // namespace caustic
