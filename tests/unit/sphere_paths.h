// Closed-form paths of a point light through a glass sphere, for tests: an independent quadrature
// over the sphere's solid angle with exact sphere hits, Snell's law and Fresnel, written apart
// from the baker's tracer and optics so that the tests compare two separate implementations.
#pragma once
#include "scene/vec.h"

#include <cmath>
#include <optional>

namespace caustic::closed_form {

inline double fresnelReflectance(double cosI, double n1, double n2) {
  const double sinT = n1 / n2 * std::sqrt(std::max(0.0, 1 - cosI * cosI));
  if (sinT >= 1) return 1.0;
  const double cosT = std::sqrt(1 - sinT * sinT);
  const double rs = (n1 * cosI - n2 * cosT) / (n1 * cosI + n2 * cosT);
  const double rp = (n2 * cosI - n1 * cosT) / (n2 * cosI + n1 * cosT);
  return 0.5 * (rs * rs + rp * rp);
}

// One quadrature direction from the light and the paths it starts.
struct SpherePathSample {
  double domega;            // solid angle of the quadrature cell
  Vec3 entry;               // first hit on the sphere
  double r1;                // Fresnel reflectance there
  Vec3 reflected;           // outer reflection direction
  Vec3 inside;              // refracted direction inside
  double chord;             // length of the chord inside
  Vec3 exit;                // second hit
  double r2;                // Fresnel reflectance at the exit (1 on total internal reflection)
  std::optional<Vec3> out;  // direction leaving the sphere (none on total internal reflection)
  Vec3 reflectedInside;     // internal reflection direction at the exit
  double chord2;            // its chord to the next hit
};

// Calls visit(sample) for nCos x nPhi directions uniform in (cos theta, phi) over the cone of
// the sphere (centre c, radius r, index n) seen from `light`.
template <typename Visit>
void forEachSpherePath(const Vec3& light, const Vec3& c, double r, double n, int nCos, int nPhi, Visit visit) {
  const Vec3 axis = normalized(c - light);
  Vec3 t1, t2;
  orthonormalBasis(axis, t1, t2);
  const double cosAlpha = std::sqrt(1 - r * r / (c - light).lengthSqr());
  for (int i = 0; i < nCos; ++i) {
    const double cosT = 1 - (1 - cosAlpha) * (i + 0.5) / nCos;
    const double sinT = std::sqrt(1 - cosT * cosT);
    for (int j = 0; j < nPhi; ++j) {
      const double phi = 2 * M_PI * (j + 0.5) / nPhi;
      const Vec3 d = axis * cosT + (t1 * std::cos(phi) + t2 * std::sin(phi)) * sinT;
      const Vec3 oc = light - c;
      const double b = oc.dot(d), disc = b * b - (oc.lengthSqr() - r * r);
      if (disc <= 0) continue;
      SpherePathSample s;
      s.domega = (1 - cosAlpha) / nCos * 2 * M_PI / nPhi;
      s.entry = light + d * (-b - std::sqrt(disc));
      const Vec3 nrm = (s.entry - c) / r;
      const double cosI = -d.dot(nrm);
      s.r1 = fresnelReflectance(cosI, 1.0, n);
      s.reflected = d + nrm * (2 * cosI);
      const double eta = 1 / n, k = 1 - eta * eta * (1 - cosI * cosI);
      s.inside = normalized(d * eta + nrm * (eta * cosI - std::sqrt(k)));
      s.chord = -2 * (s.entry - c).dot(s.inside);
      s.exit = s.entry + s.inside * s.chord;
      const Vec3 nq = (s.exit - c) / r;
      const double cosI2 = s.inside.dot(nq);
      s.r2 = fresnelReflectance(cosI2, n, 1.0);
      const double k2 = 1 - n * n * (1 - cosI2 * cosI2);
      if (k2 > 0) s.out = normalized(s.inside * n - nq * (n * cosI2 - std::sqrt(k2)));
      s.reflectedInside = s.inside - nq * (2 * cosI2);
      s.chord2 = -2 * (s.exit - c).dot(s.reflectedInside);
      visit(s);
    }
  }
}

}  // namespace caustic::closed_form
