// Rgb: a per-band radiometric quantity or weight (linear sRGB bands: power, fluence, throughput,
// albedo, extinction coefficients), a type of its own rather than an alias of the geometric Vec3
// (issue 27). Colours never mix with positions or directions: a colour added to a point, or a
// direction scaled per band, does not compile. Where a colour meets OpenVDB storage (the
// fluence_rgb Vec3f grids, Vec3d metadata) the conversion is spelled out with the helpers at the
// end of this header, the only place the two types meet.
//
// The arithmetic is componentwise and in double, in exactly the order OpenVDB's Vec3d used
// (a * b is (a.r * b.r, a.g * b.g, a.b * b.b), s * c is (c.r * s, ...), c / s divides each band
// by s), so replacing the alias changed no grid's bytes.
#pragma once
#include <openvdb/math/Vec3.h>

#include <algorithm>
#include <cmath>

namespace caustic {

struct Rgb {
  // Like Vec3d, Rgb() leaves the bands unset (the rasterizer's hot loops rely on it); Rgb{} and
  // Rgb(0.0) are black.
  Rgb() = default;
  explicit Rgb(double v) : c_{v, v, v} {}
  Rgb(double r, double g, double b) : c_{r, g, b} {}

  double& r() { return c_[0]; }
  double& g() { return c_[1]; }
  double& b() { return c_[2]; }
  double r() const { return c_[0]; }
  double g() const { return c_[1]; }
  double b() const { return c_[2]; }
  double& operator[](int i) { return c_[i]; }
  double operator[](int i) const { return c_[i]; }

  Rgb& operator+=(const Rgb& o) {
    c_[0] += o.c_[0];
    c_[1] += o.c_[1];
    c_[2] += o.c_[2];
    return *this;
  }
  Rgb& operator-=(const Rgb& o) {
    c_[0] -= o.c_[0];
    c_[1] -= o.c_[1];
    c_[2] -= o.c_[2];
    return *this;
  }
  Rgb& operator*=(const Rgb& o) {
    c_[0] *= o.c_[0];
    c_[1] *= o.c_[1];
    c_[2] *= o.c_[2];
    return *this;
  }
  Rgb& operator/=(const Rgb& o) {
    c_[0] /= o.c_[0];
    c_[1] /= o.c_[1];
    c_[2] /= o.c_[2];
    return *this;
  }
  Rgb& operator*=(double s) {
    c_[0] *= s;
    c_[1] *= s;
    c_[2] *= s;
    return *this;
  }
  Rgb& operator/=(double s) {
    c_[0] /= s;
    c_[1] /= s;
    c_[2] /= s;
    return *this;
  }

 private:
  double c_[3];
};

inline Rgb operator+(const Rgb& a, const Rgb& b) { return Rgb(a.r() + b.r(), a.g() + b.g(), a.b() + b.b()); }
inline Rgb operator-(const Rgb& a, const Rgb& b) { return Rgb(a.r() - b.r(), a.g() - b.g(), a.b() - b.b()); }
inline Rgb operator*(const Rgb& a, const Rgb& b) { return Rgb(a.r() * b.r(), a.g() * b.g(), a.b() * b.b()); }
inline Rgb operator/(const Rgb& a, const Rgb& b) { return Rgb(a.r() / b.r(), a.g() / b.g(), a.b() / b.b()); }
inline Rgb operator*(const Rgb& c, double s) { return Rgb(c.r() * s, c.g() * s, c.b() * s); }
inline Rgb operator*(double s, const Rgb& c) { return c * s; }
inline Rgb operator/(const Rgb& c, double s) { return Rgb(c.r() / s, c.g() / s, c.b() / s); }
inline Rgb operator-(const Rgb& c) { return Rgb(-c.r(), -c.g(), -c.b()); }
inline bool operator==(const Rgb& a, const Rgb& b) { return a.r() == b.r() && a.g() == b.g() && a.b() == b.b(); }
inline bool operator!=(const Rgb& a, const Rgb& b) { return !(a == b); }

// The sum of the bands' products, (a.r b.r + a.g b.g) + a.b b.b: a colour weighting a basis.
inline double dot(const Rgb& a, const Rgb& b) { return a.r() * b.r() + a.g() * b.g() + a.b() * b.b(); }

inline bool isFinite(const Rgb& c) { return std::isfinite(c.r()) && std::isfinite(c.g()) && std::isfinite(c.b()); }
inline double maxComponent(const Rgb& c) { return std::max({c.r(), c.g(), c.b()}); }
inline double minComponent(const Rgb& c) { return std::min({c.r(), c.g(), c.b()}); }
inline double meanComponent(const Rgb& c) { return (c.r() + c.g() + c.b()) / 3.0; }
// std::max(lo, band) per band (a NaN band gives lo, as std::max does).
inline Rgb bandwiseMax(double lo, const Rgb& c) { return Rgb(std::max(lo, c.r()), std::max(lo, c.g()), std::max(lo, c.b())); }

// OpenVDB storage: fluence_rgb voxels (Vec3f) and per-band metadata (Vec3d).
inline openvdb::math::Vec3s toVec3f(const Rgb& c) { return openvdb::math::Vec3s(float(c.r()), float(c.g()), float(c.b())); }
inline openvdb::math::Vec3d toVec3d(const Rgb& c) { return openvdb::math::Vec3d(c.r(), c.g(), c.b()); }
inline Rgb rgbFromVec3(const openvdb::math::Vec3s& v) { return Rgb(v.x(), v.y(), v.z()); }
inline Rgb rgbFromVec3(const openvdb::math::Vec3d& v) { return Rgb(v.x(), v.y(), v.z()); }

}  // namespace caustic
