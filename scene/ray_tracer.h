// Ray queries against the scene through Embree 3. Embree finds the primitive in float; the hit is
// then refined in double precision (exact sphere/disk roots, double Moller-Trumbore for triangles)
// so beam geometry downstream keeps double accuracy.
#pragma once
#include "ray_footprint.h"
#include "scene.h"

#include <memory>
#include <optional>

struct RTCDeviceTy;  // Embree 3's device (embree3/rtcore_device.h: typedef struct RTCDeviceTy* RTCDevice)

namespace caustic {

// An Embree device with its error function installed: Embree reports an error only through that
// function (and a null result, or nothing done). The first error is kept, and throwIfFailed turns
// it into a ResourceError "Embree failed while DURING: RTC_ERROR_...: MESSAGE" (out of memory is
// the one input can cause). RayTracer builds its scenes on one and checks after each step.
class EmbreeDevice {
 public:
  EmbreeDevice();  // throws ResourceError when Embree cannot create a device
  ~EmbreeDevice();
  EmbreeDevice(const EmbreeDevice&) = delete;
  EmbreeDevice& operator=(const EmbreeDevice&) = delete;

  RTCDeviceTy* get() const { return device_; }
  // Throws the first error Embree reported on this device since it was made, if any; `during`
  // names the step ("building the scene's bounding volume hierarchy").
  void throwIfFailed(const std::string& during) const;

  struct Errors;  // what the error function records (ray_tracer.cpp)

 private:
  std::unique_ptr<Errors> errors_;
  RTCDeviceTy* device_ = nullptr;
};

struct Hit {
  double t = 0.0;       // distance along the (unit) ray direction
  Vec3 position{0.0};   // world space
  Vec3 geometricNormal{0.0};  // unit, outward (sphere) / by winding (triangles) / disk normal
  Vec3 shadingNormal{0.0};    // unit; interpolated vertex normal for smooth meshes, same side as geometricNormal
  int shape = -1;       // index into Scene::shapes
  int primitive = -1;   // triangle index for meshes, 0 otherwise
};

// Contact. An object resting on a receiver has a face coplanar with it: a ray inside the glass
// reaches the glass's base and the floor at the same distance, and Embree's traversal breaks the
// tie differently from ray to ray. intersect() resolves it: where the closest hit is on a
// dielectric and an opaque shape (diffuse or mirror) lies within the contact distance
// (epsilonAt, measured along the face's normal), the opaque shape is the hit. The light through
// the base then lands on the floor the glass stands on (or reflects off the mirror it stands
// on), for every ray alike, so neighbouring supporting rays agree on their paths. Only
// dielectrics whose bounding box meets an opaque shape's pay for the second, short query.
class RayTracer {
 public:
  explicit RayTracer(const Scene& scene);
  // A view of `base` (the same scene and structures, shared) that marks every query's segment in
  // `footprint` (scene/ray_footprint.h: where one piece of work's rays went, issue 29 item 2);
  // its results are exactly base's. Lives no longer than base's scene.
  RayTracer(const RayTracer& base, RayFootprint& footprint);
  ~RayTracer();
  RayTracer(const RayTracer&) = delete;
  RayTracer& operator=(const RayTracer&) = delete;

  // Closest hit along origin + t*direction for t in (tMin, tMax); direction must be unit length.
  // Embree's float hit is refined in double from the double ray; a float hit the double ray does
  // not confirm (no root of an analytic shape near it, or a triangle whose plane it meets at or
  // before tMin: the float origin rounded across the surface the ray leaves, at grazing angles)
  // is passed over, and the search goes on beyond it.
  std::optional<Hit> intersect(const Vec3& origin, const Vec3& direction, double tMin,
                               double tMax = kInfinity) const;
  // True if anything lies on the open segment (tMin, tMax).
  bool occluded(const Vec3& origin, const Vec3& direction, double tMin, double tMax) const;

  // Offset distance to leave a surface at p without re-hitting it (relative to coordinates and
  // scene size; Embree works in float).
  double epsilonAt(const Vec3& p) const;
  const Scene& scene() const { return scene_; }
  // The largest extent of the scene's geometry, which epsilonAt and the hit refinement scale with.
  double sceneScale() const;

  static constexpr double kInfinity = 1e30;

 private:
  struct Impl;
  std::optional<Hit> closestHitRefined(const Vec3& origin, const Vec3& direction, double tMin, double tMax) const;
  const Scene& scene_;
  std::shared_ptr<const Impl> impl_;
  RayFootprint* footprint_ = nullptr;
};

}  // namespace caustic
