// Eye rays of a pinhole look-at camera (scene::Camera) and the inverse projection, world point to
// pixel coordinates.
//
// Image coordinates are continuous: pixel (x, y) covers [x, x+1) x [y, y+1), x to the right, y
// downwards (row 0 is the top row, as stored in the image files); the image centre is
// (width/2, height/2) and the ray through it points at Camera::lookAt. fovYDegrees is the full
// vertical field of view; the horizontal one follows from the aspect ratio width/height.
#pragma once
#include "scene/scene.h"

#include <optional>

namespace caustic::render {

struct Ray {
  Vec3 origin{0.0};
  Vec3 direction{0.0, 0.0, 1.0};  // unit
};

struct PixelPoint {
  double x = 0.0;  // continuous image coordinates, see above
  double y = 0.0;
  double depth = 0.0;  // distance along the viewing axis (not along the ray)
};

class PinholeCamera {
 public:
  // Throws InputError for a degenerate camera (eye == lookAt, up parallel to the view direction,
  // field of view outside (0, 180) degrees, or an empty image).
  explicit PinholeCamera(const Camera& camera);

  // The world-space ray through image point (px, py); e.g. (x + jx, y + jy) for pixel (x, y) and
  // jitter (jx, jy) in [0, 1).
  Ray rayThrough(double px, double py) const;

  // The image point where world point pWorld lands; nothing when it is not in front of the eye.
  // The point may lie outside [0, width) x [0, height).
  std::optional<PixelPoint> project(const Vec3& pWorld) const;

  int width() const { return width_; }
  int height() const { return height_; }
  const Vec3& eye() const { return eye_; }
  const Vec3& forward() const { return forward_; }

 private:
  Vec3 eye_{0.0};
  Vec3 forward_{0.0};  // unit, towards lookAt
  Vec3 right_{0.0};    // unit
  Vec3 up_{0.0};       // unit, image up
  double tanHalfY_ = 0.0;
  double tanHalfX_ = 0.0;
  int width_ = 0;
  int height_ = 0;
};

}  // namespace caustic::render
