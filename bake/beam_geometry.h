// Beam quantities with one home (issue 11, item 5), used by the light image's criteria
// (adaptive_light_image.cpp), the flux cutoff (flux_cutoff.cpp) and the beams of a triangle
// (triangle_beams.cpp). A beam (paper section 2) is the solid angle of a light-image triangle
// followed through one object path; at node k its three rays cut a node triangle, and the beam's
// flux density there is E = I * dOmega * T / A (paper section 3, the triangle-area model): the
// power through the triangle over its area perpendicular to the beam (a directional light: E_sun *
// A0 * T / A, A0 the triangle's area on its emission plane; light_emitter.h).
#pragma once
#include "light_paths.h"

#include <cmath>
#include <vector>

namespace caustic::bake {

// One corner of a light-image triangle: its light-image coordinate (LightEmitter: a direction
// from the light, or a point on a directional light's plane) and its traced paths.
struct BeamCorner {
  Vec3 coordinate;
  const std::vector<LightPath>* paths;
};

// Area of triangle (a, b, c) projected on the plane perpendicular to unit n, signed: positive
// when (a, b, c) turns counter-clockwise about n.
inline double signedAreaPerpendicular(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& n) {
  return 0.5 * (b - a).cross(c - a).dot(n);
}

// The one rule for a node triangle of zero area (a focus exactly on a node): its flux density is
// kFocusFluxDensity, above every finite one (it refines, is kept by the cutoff, and says nothing
// about the scene's peak).
inline constexpr double kFocusFluxDensity = 1e300;

// E = power / |area| (power: I dOmega T, or per unit intensity dOmega T), kFocusFluxDensity at
// zero area.
inline double nodeFluxDensity(double power, double area) {
  return area != 0.0 ? power / std::abs(area) : kFocusFluxDensity;
}

}  // namespace caustic::bake
