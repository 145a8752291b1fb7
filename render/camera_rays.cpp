// Pinhole look-at camera: pixel -> world ray and world point -> pixel (see camera_rays.h).
#include "render/camera_rays.h"

#include "scene/errors.h"

#include <cmath>
#include <string>

namespace caustic::render {
namespace {
constexpr double kPi = 3.14159265358979323846;
// |forward x up| below this (sine of the angle between them) counts as parallel.
constexpr double kMinUpSine = 1e-9;
}  // namespace

PinholeCamera::PinholeCamera(const Camera& camera)
    : eye_(camera.eye), width_(camera.width), height_(camera.height) {
  if (width_ <= 0 || height_ <= 0) {
    throw InputError("camera: image size must be positive, got " + std::to_string(width_) + "x" +
                     std::to_string(height_));
  }
  if (!(camera.fovYDegrees > 0.0 && camera.fovYDegrees < 180.0)) {
    throw InputError("camera: fov_y must be in (0, 180) degrees, got " +
                     std::to_string(camera.fovYDegrees));
  }
  const Vec3 view = camera.lookAt - camera.eye;
  if (!(view.length() > 0.0) || !isFinite(view)) {
    throw InputError("camera: eye and look_at must be distinct finite points");
  }
  forward_ = normalized(view);
  const Vec3 side = forward_.cross(normalized(camera.up));
  if (!(side.length() > kMinUpSine)) {
    throw InputError("camera: up must not be parallel to the viewing direction");
  }
  right_ = normalized(side);
  up_ = right_.cross(forward_);
  tanHalfY_ = std::tan(0.5 * camera.fovYDegrees * kPi / 180.0);
  tanHalfX_ = tanHalfY_ * double(width_) / double(height_);
}

Ray PinholeCamera::rayThrough(double px, double py) const {
  const double sx = (2.0 * px / width_ - 1.0) * tanHalfX_;
  const double sy = (1.0 - 2.0 * py / height_) * tanHalfY_;
  return Ray{eye_, normalized(forward_ + right_ * sx + up_ * sy)};
}

std::optional<PixelPoint> PinholeCamera::project(const Vec3& pWorld) const {
  const Vec3 d = pWorld - eye_;
  const double depth = d.dot(forward_);
  if (!(depth > 0.0)) return std::nullopt;
  const double sx = d.dot(right_) / depth;
  const double sy = d.dot(up_) / depth;
  PixelPoint p;
  p.x = (sx / tanHalfX_ + 1.0) * 0.5 * width_;
  p.y = (1.0 - sy / tanHalfY_) * 0.5 * height_;
  p.depth = depth;
  return p;
}

}  // namespace caustic::render
