// Test helpers shared by the media tests (test_media_bake.cpp, test_media_energy.cpp): JSON
// vectors, random RGB coefficients, and tilted square mirrors as quads.
#pragma once
#include "scene/vec.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <random>
#include <string>

namespace caustic::test {

using Json = nlohmann::json;

inline Json vec(const Vec3& v) { return Json::array({v.x(), v.y(), v.z()}); }
inline Json rgb(const Rgb& c) { return Json::array({c.r(), c.g(), c.b()}); }

inline Rgb randomRgb(std::mt19937_64& rng, double lo, double hi) {
  std::uniform_real_distribution<double> u(lo, hi);
  const double r = u(rng), g = u(rng), b = u(rng);
  return Rgb(r, g, b);
}

// A square mirror of side 2a centred at c, with unit normal n: its corner and edges.
struct Square {
  Vec3 c, n, e1, e2;  // e1, e2: half-edges
};
inline Square tiltedSquare(const Vec3& c, double halfSide, double tiltRadians, double azimuth) {
  const Vec3 n(std::sin(tiltRadians) * std::cos(azimuth), std::sin(tiltRadians) * std::sin(azimuth), std::cos(tiltRadians));
  Vec3 t, b;
  orthonormalBasis(n, t, b);
  return {c, n, t * halfSide, b * halfSide};
}
inline Json quadOf(const Square& s, const std::string& material) {
  // Winding: edge1 x edge2 along n.
  return {{"type", "quad"}, {"corner", vec(s.c - s.e1 - s.e2)}, {"edge1", vec(s.e1 * 2.0)}, {"edge2", vec(s.e2 * 2.0)},
          {"material", material}};
}

}  // namespace caustic::test
