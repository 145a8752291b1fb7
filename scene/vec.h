// Small vector aliases shared by the baker and renderer.
// Geometry is double precision (DESIGN.md: cross-section areas near a focus cancel badly in float);
// grids store floats.
#pragma once
#include <openvdb/math/Mat4.h>
#include <openvdb/math/Vec3.h>

#include "rgb.h"  // colours: a type of their own (issue 27)

#include <algorithm>
#include <cmath>

namespace caustic {

using Vec3 = openvdb::math::Vec3d;  // points and directions, world space unless named otherwise
using Mat4 = openvdb::math::Mat4d;  // row-vector convention of OpenVDB: p' = p * M

inline Vec3 normalized(const Vec3& v) {
  const double len = v.length();
  return len > 0.0 ? v / len : Vec3(0.0);
}

inline bool isFinite(const Vec3& v) {
  return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

inline double maxComponent(const Vec3& v) { return std::max({v.x(), v.y(), v.z()}); }

// An orthonormal basis (t, b, n) around unit vector n (Duff et al. 2017, branchless).
inline void orthonormalBasis(const Vec3& n, Vec3& t, Vec3& b) {
  const double s = std::copysign(1.0, n.z());
  const double a = -1.0 / (s + n.z());
  const double c = n.x() * n.y() * a;
  t = Vec3(1.0 + s * n.x() * n.x() * a, s * c, -s * n.x());
  b = Vec3(c, s + n.y() * n.y() * a, -n.y());
}

}  // namespace caustic
