// Embree 3 scene built from the scene model. Triangle meshes use Embree's triangle geometry;
// spheres and disks are user geometry intersected exactly (in object space, so any affine
// transform is allowed). Every hit Embree reports is refined in double precision against the
// primitive it found, so the beam geometry built on it keeps double accuracy.
#include "ray_tracer.h"

#include "errors.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <limits>
#include <mutex>
#include <string>

namespace caustic {
namespace {

// Ray-sphere roots in object space for the unit-less parameter t of world ray o + t d
// (t is preserved by the affine map). Returns the smallest root in (tMin, tMax) or -1.
double intersectSphereObject(const Shape& s, const Vec3& oWorld, const Vec3& dWorld, double tMin,
                             double tMax) {
  const Vec3 o = s.worldToObject.transform(oWorld) - s.center;
  const Vec3 d = s.worldToObject.transform3x3(dWorld);
  const double a = d.dot(d);
  const double halfB = o.dot(d);
  const double c = o.dot(o) - s.radius * s.radius;
  const double disc = halfB * halfB - a * c;
  if (disc < 0.0) return -1.0;
  const double sq = std::sqrt(disc);
  // Numerically stable roots (no cancellation between -halfB and sq).
  const double q = halfB >= 0.0 ? -(halfB + sq) : -(halfB - sq);
  double t0 = q / a;
  double t1 = q != 0.0 ? c / q : t0;
  if (t0 > t1) std::swap(t0, t1);
  if (t0 > tMin && t0 < tMax) return t0;
  if (t1 > tMin && t1 < tMax) return t1;
  return -1.0;
}

double intersectDiskObject(const Shape& s, const Vec3& oWorld, const Vec3& dWorld, double tMin,
                           double tMax) {
  const Vec3 o = s.worldToObject.transform(oWorld);
  const Vec3 d = s.worldToObject.transform3x3(dWorld);
  const double denom = d.dot(s.normal);
  if (denom == 0.0) return -1.0;
  const double t = (s.center - o).dot(s.normal) / denom;
  if (!(t > tMin && t < tMax)) return -1.0;
  const Vec3 p = o + d * t - s.center;
  return p.lengthSqr() <= s.radius * s.radius ? t : -1.0;
}

double intersectAnalytic(const Shape& s, const Vec3& o, const Vec3& d, double tMin, double tMax) {
  return s.kind == ShapeKind::Sphere ? intersectSphereObject(s, o, d, tMin, tMax)
                                     : intersectDiskObject(s, o, d, tMin, tMax);
}

Vec3 analyticNormal(const Shape& s, const Vec3& pWorld) {
  const Vec3 nObject = s.kind == ShapeKind::Sphere ? s.worldToObject.transform(pWorld) - s.center
                                                   : s.normal;
  // Normals transform with the inverse transpose of objectToWorld. OpenVDB matrices act on row
  // vectors (p' = p M), so n' = n (M^-1)^T = worldToObject applied on the other side.
  const Mat4& w2o = s.worldToObject;
  const Vec3 nWorld(w2o(0, 0) * nObject.x() + w2o(0, 1) * nObject.y() + w2o(0, 2) * nObject.z(),
                    w2o(1, 0) * nObject.x() + w2o(1, 1) * nObject.y() + w2o(1, 2) * nObject.z(),
                    w2o(2, 0) * nObject.x() + w2o(2, 1) * nObject.y() + w2o(2, 2) * nObject.z());
  return normalized(nWorld);
}

struct UserGeometry {
  const Shape* shape;
};

void boundsFunction(const RTCBoundsFunctionArguments* args) {
  const Shape& s = *static_cast<const UserGeometry*>(args->geometryUserPtr)->shape;
  const double r = s.radius;
  Vec3 lo(1e300), hi(-1e300);
  for (int corner = 0; corner < 8; ++corner) {
    const Vec3 pObject = s.center + Vec3(corner & 1 ? r : -r, corner & 2 ? r : -r, corner & 4 ? r : -r);
    const Vec3 p = s.objectToWorld.transform(pObject);
    lo = minComponent(lo, p);
    hi = maxComponent(hi, p);
  }
  // Pad by a relative float ulp margin so Embree's float traversal never culls a true hit.
  const Vec3 pad = (hi - lo) * 1e-5 + Vec3(1e-30);
  args->bounds_o->lower_x = float(lo.x() - pad.x());
  args->bounds_o->lower_y = float(lo.y() - pad.y());
  args->bounds_o->lower_z = float(lo.z() - pad.z());
  args->bounds_o->upper_x = float(hi.x() + pad.x());
  args->bounds_o->upper_y = float(hi.y() + pad.y());
  args->bounds_o->upper_z = float(hi.z() + pad.z());
}

void intersectFunction(const RTCIntersectFunctionNArguments* args) {
  if (!args->valid[0]) return;
  const Shape& s = *static_cast<const UserGeometry*>(args->geometryUserPtr)->shape;
  RTCRayHit* rh = reinterpret_cast<RTCRayHit*>(args->rayhit);
  const Vec3 o(rh->ray.org_x, rh->ray.org_y, rh->ray.org_z);
  const Vec3 d(rh->ray.dir_x, rh->ray.dir_y, rh->ray.dir_z);
  const double t = intersectAnalytic(s, o, d, rh->ray.tnear, rh->ray.tfar);
  if (t < 0.0) return;
  rh->ray.tfar = float(t);
  rh->hit.u = rh->hit.v = 0.0f;
  rh->hit.Ng_x = rh->hit.Ng_y = 0.0f;
  rh->hit.Ng_z = 1.0f;
  rh->hit.primID = args->primID;
  rh->hit.geomID = args->geomID;
  rh->hit.instID[0] = args->context->instID[0];
}

void occludedFunction(const RTCOccludedFunctionNArguments* args) {
  if (!args->valid[0]) return;
  const Shape& s = *static_cast<const UserGeometry*>(args->geometryUserPtr)->shape;
  RTCRay* ray = reinterpret_cast<RTCRay*>(args->ray);
  const Vec3 o(ray->org_x, ray->org_y, ray->org_z);
  const Vec3 d(ray->dir_x, ray->dir_y, ray->dir_z);
  if (intersectAnalytic(s, o, d, ray->tnear, ray->tfar) >= 0.0)
    ray->tfar = -std::numeric_limits<float>::infinity();
}

// Double-precision Moller-Trumbore; returns t (or -1) and barycentrics (u, v) of p1, p2.
double intersectTriangle(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& o,
                         const Vec3& d, double& u, double& v) {
  const Vec3 e1 = p1 - p0, e2 = p2 - p0;
  const Vec3 pv = d.cross(e2);
  const double det = e1.dot(pv);
  if (det == 0.0) return -1.0;
  const double inv = 1.0 / det;
  const Vec3 tv = o - p0;
  u = tv.dot(pv) * inv;
  const Vec3 qv = tv.cross(e1);
  v = d.dot(qv) * inv;
  return e2.dot(qv) * inv;
}

}  // namespace

// Contact: the smallest cosine between a ray and a dielectric's face by which the contact
// distance is divided to give the window along the ray (a ray at 89.9 degrees to the normal looks
// 1000 contact distances along itself).
constexpr double kMinContactCosine = 1e-3;

// The errors Embree reported on an EmbreeDevice: the first one is kept.
struct EmbreeDevice::Errors {
  std::mutex mutex;
  RTCError code = RTC_ERROR_NONE;
  std::string message;
};

namespace {

const char* embreeErrorName(RTCError code) {
  switch (code) {
    case RTC_ERROR_NONE: return "RTC_ERROR_NONE";
    case RTC_ERROR_UNKNOWN: return "RTC_ERROR_UNKNOWN";
    case RTC_ERROR_INVALID_ARGUMENT: return "RTC_ERROR_INVALID_ARGUMENT";
    case RTC_ERROR_INVALID_OPERATION: return "RTC_ERROR_INVALID_OPERATION";
    case RTC_ERROR_OUT_OF_MEMORY: return "RTC_ERROR_OUT_OF_MEMORY";
    case RTC_ERROR_UNSUPPORTED_CPU: return "RTC_ERROR_UNSUPPORTED_CPU";
    case RTC_ERROR_CANCELLED: return "RTC_ERROR_CANCELLED";
  }
  return "an unknown Embree error";
}

extern "C" void recordEmbreeError(void* user, RTCError code, const char* message) {
  auto* errors = static_cast<EmbreeDevice::Errors*>(user);
  std::lock_guard<std::mutex> lock(errors->mutex);
  if (errors->code != RTC_ERROR_NONE) return;  // the first one says what went wrong
  errors->code = code;
  errors->message = message ? message : "";
}

}  // namespace

EmbreeDevice::EmbreeDevice() : errors_(std::make_unique<Errors>()) {
  device_ = rtcNewDevice(nullptr);
  if (!device_)
    throw ResourceError(std::string("cannot create the Embree device: ") + embreeErrorName(rtcGetDeviceError(nullptr)));
  rtcSetDeviceErrorFunction(device_, recordEmbreeError, errors_.get());
}

EmbreeDevice::~EmbreeDevice() {
  if (device_) rtcReleaseDevice(device_);
}

void EmbreeDevice::throwIfFailed(const std::string& during) const {
  std::lock_guard<std::mutex> lock(errors_->mutex);
  if (errors_->code == RTC_ERROR_NONE) return;
  throw ResourceError("Embree failed while " + during + ": " + embreeErrorName(errors_->code) +
                      (errors_->message.empty() ? std::string() : ": " + errors_->message));
}

struct RayTracer::Impl {
  ~Impl() {
    if (contactScene) rtcReleaseScene(contactScene);
    if (scene) rtcReleaseScene(scene);
  }  // then the device
  EmbreeDevice device;
  RTCScene scene = nullptr;
  // Contact (ray_tracer.h): the opaque shapes that touch a dielectric, in a scene of their own,
  // and per shape whether it is a dielectric touching one of them.
  RTCScene contactScene = nullptr;
  std::vector<char> touchesOpaque;
  std::vector<UserGeometry> userGeometries;
  double sceneScale = 1.0;
};

RayTracer::RayTracer(const Scene& scene) : scene_(scene) {
  const std::shared_ptr<Impl> impl = std::make_shared<Impl>();
  impl_ = impl;
  impl->scene = rtcNewScene(impl->device.get());
  rtcSetSceneBuildQuality(impl->scene, RTC_BUILD_QUALITY_HIGH);
  impl->userGeometries.reserve(2 * scene.shapes.size());  // stable addresses: Embree keeps pointers
  auto attach = [&](RTCScene target, size_t i) {
    const Shape& shape = scene.shapes[i];
    RTCGeometry geom = nullptr;
    if (shape.kind == ShapeKind::TriangleMesh) {
      const TriangleMesh& mesh = shape.mesh;
      geom = rtcNewGeometry(impl->device.get(), RTC_GEOMETRY_TYPE_TRIANGLE);
      auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(
          geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), mesh.positions.size()));
      auto* indices = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
          geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), mesh.triangles.size()));
      if (!geom || !vertices || !indices) {
        if (geom) rtcReleaseGeometry(geom);
        impl->device.throwIfFailed("allocating the mesh of shape '" + shape.name + "'");
        throw ResourceError("Embree could not allocate the mesh of shape '" + shape.name + "'");
      }
      for (size_t v = 0; v < mesh.positions.size(); ++v)
        for (int c = 0; c < 3; ++c) vertices[3 * v + c] = float(mesh.positions[v][c]);
      for (size_t t = 0; t < mesh.triangles.size(); ++t)
        for (int c = 0; c < 3; ++c) indices[3 * t + c] = mesh.triangles[t][c];
    } else {
      impl->userGeometries.push_back({&shape});
      geom = rtcNewGeometry(impl->device.get(), RTC_GEOMETRY_TYPE_USER);
      rtcSetGeometryUserPrimitiveCount(geom, 1);
      rtcSetGeometryUserData(geom, &impl->userGeometries.back());
      rtcSetGeometryBoundsFunction(geom, boundsFunction, nullptr);
      rtcSetGeometryIntersectFunction(geom, intersectFunction);
      rtcSetGeometryOccludedFunction(geom, occludedFunction);
    }
    rtcCommitGeometry(geom);
    rtcAttachGeometryByID(target, geom, unsigned(i));
    rtcReleaseGeometry(geom);
  };
  for (size_t i = 0; i < scene.shapes.size(); ++i) attach(impl->scene, i);
  rtcCommitScene(impl->scene);
  impl->device.throwIfFailed("building the scene's bounding volume hierarchy");
  const Bounds b = scene.geometryBounds();
  if (!b.empty()) impl->sceneScale = std::max(1e-300, maxComponent(b.max - b.min));

  // Contact candidates: a dielectric and an opaque shape (diffuse or mirror) whose bounding boxes
  // meet, within the contact distance at the scene's scale.
  const size_t n = scene.shapes.size();
  auto dielectric = [&](size_t i) { return scene.materials[size_t(scene.shapes[i].material)].kind == MaterialKind::Dielectric; };
  std::vector<Bounds> bounds(n);
  for (size_t i = 0; i < n; ++i) bounds[i] = worldBounds(scene.shapes[i]);
  const double slack = 1e-4 * impl->sceneScale;
  auto meet = [&](const Bounds& a, const Bounds& c) {
    for (int k = 0; k < 3; ++k)
      if (a.min[k] > c.max[k] + slack || c.min[k] > a.max[k] + slack) return false;
    return true;
  };
  impl->touchesOpaque.assign(n, 0);
  std::vector<char> opaqueInContact(n, 0);
  for (size_t d = 0; d < n; ++d) {
    if (!dielectric(d)) continue;
    for (size_t o = 0; o < n; ++o)
      if (!dielectric(o) && meet(bounds[d], bounds[o])) impl->touchesOpaque[d] = 1, opaqueInContact[o] = 1;
  }
  if (std::find(opaqueInContact.begin(), opaqueInContact.end(), 1) != opaqueInContact.end()) {
    impl->contactScene = rtcNewScene(impl->device.get());
    rtcSetSceneBuildQuality(impl->contactScene, RTC_BUILD_QUALITY_HIGH);
    for (size_t i = 0; i < n; ++i)
      if (opaqueInContact[i]) attach(impl->contactScene, i);
    rtcCommitScene(impl->contactScene);
    impl->device.throwIfFailed("building the contact shapes' bounding volume hierarchy");
  }
}

RayTracer::RayTracer(const RayTracer& base, RayFootprint& footprint)
    : scene_(base.scene_), impl_(base.impl_), footprint_(&footprint) {}

RayTracer::~RayTracer() = default;  // the last of a tracer and its views releases the scenes and the device

double RayTracer::sceneScale() const { return impl_->sceneScale; }

double RayTracer::epsilonAt(const Vec3& p) const {
  // Embree traverses in float (relative precision ~6e-8); 1e-5 relative leaves a wide margin
  // while staying far below any feature size a scene at that scale can resolve.
  const double magnitude = std::max({std::abs(p.x()), std::abs(p.y()), std::abs(p.z())});
  return 1e-5 * std::max(magnitude, 1e-2 * impl_->sceneScale);
}

namespace {

constexpr int kMaxUnconfirmedHits = 4;

// Embree's closest hit on (tMin, tMax) in `scene`; false when there is none.
bool closestHit(RTCScene scene, const Vec3& origin, const Vec3& direction, double tMin, double tMax, RTCRayHit& rh) {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  rh.ray.org_x = float(origin.x());
  rh.ray.org_y = float(origin.y());
  rh.ray.org_z = float(origin.z());
  rh.ray.dir_x = float(direction.x());
  rh.ray.dir_y = float(direction.y());
  rh.ray.dir_z = float(direction.z());
  rh.ray.tnear = float(tMin);
  rh.ray.tfar = float(std::min(tMax, 3.0e38));
  rh.ray.time = 0.0f;
  rh.ray.mask = ~0u;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(scene, &context, &rh);
  return rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
}

// The hit Embree found, refined in double precision (ray_tracer.h); none where the double ray
// has no root of an analytic shape near it. `slackFloor`: the distance that sets the refinement
// window where the hit is near (1e-4 of it; the origin's magnitude or a hundredth of the scene's
// size, so that the window is the same in the scene's own units at any scale: a floor of 1 world
// unit made the bakes depend on the units).
std::optional<Hit> refineHit(const Scene& scene, const RTCRayHit& rh, const Vec3& origin, const Vec3& direction,
                             double tMin, double slackFloor) {
  Hit hit;
  hit.shape = int(rh.hit.geomID);
  hit.primitive = int(rh.hit.primID);
  const Shape& shape = scene.shapes[hit.shape];
  double t = rh.ray.tfar;
  if (shape.kind == ShapeKind::TriangleMesh) {
    const auto& tri = shape.mesh.triangles[hit.primitive];
    const Vec3& p0 = shape.mesh.positions[tri[0]];
    const Vec3& p1 = shape.mesh.positions[tri[1]];
    const Vec3& p2 = shape.mesh.positions[tri[2]];
    double u = rh.hit.u, v = rh.hit.v;
    double uRefined = 0.0, vRefined = 0.0;
    const double tRefined = intersectTriangle(p0, p1, p2, origin, direction, uRefined, vRefined);
    // The double ray meets the triangle's plane at tRefined. At or before tMin, the float hit is
    // the float origin's rounding across the plane of the triangle the ray leaves (a grazing exit
    // from a mesh, as from a sphere below), not a hit.
    if (!(tRefined > tMin)) return std::nullopt;
    // Keep the double solution unless the float hit was an edge case the double test disagrees on.
    if (tRefined > 0.0 && std::abs(tRefined - t) <= 1e-4 * std::max(slackFloor, t)) {
      t = tRefined;
      u = std::clamp(uRefined, 0.0, 1.0);
      v = std::clamp(vRefined, 0.0, 1.0 - u);
    }
    hit.geometricNormal = normalized((p1 - p0).cross(p2 - p0));
    hit.shadingNormal = hit.geometricNormal;
    if (!shape.mesh.normals.empty()) {
      const Vec3 n = shape.mesh.normals[tri[0]] * (1.0 - u - v) + shape.mesh.normals[tri[1]] * u +
                     shape.mesh.normals[tri[2]] * v;
      Vec3 ns = normalized(n);
      if (ns.lengthSqr() > 0.0) {
        if (ns.dot(hit.geometricNormal) < 0.0) ns = -ns;
        hit.shadingNormal = ns;
      }
    }
  } else {
    // Re-solve in double from the double ray, taking the root nearest Embree's float one.
    const double slack = 1e-4 * std::max(slackFloor, t);
    double tRefined = intersectAnalytic(shape, origin, direction, std::max(tMin, t - slack), t + slack);
    if (!(tRefined > 0.0)) tRefined = intersectAnalytic(shape, origin, direction, tMin, t + slack);
    // No root of the double ray up to the float hit: the float ray's origin, rounded to float, was
    // on the other side of the surface it leaves (a grazing exit from a sphere: 6e-8 of the
    // origin's magnitude inside puts a root at that over the exit's cosine), and the hit is not
    // one. Taking it made a ray leaving a sphere at a grazing angle hit the sphere again, and
    // which rays did so changed with the last bits of the scene's coordinates (1e-9 of the
    // light's position moved 2% of the edge rays, and a scaled scene baked differently).
    if (!(tRefined > 0.0)) return std::nullopt;
    t = tRefined;
    hit.position = origin + direction * t;
    hit.geometricNormal = analyticNormal(shape, hit.position);
    hit.shadingNormal = hit.geometricNormal;
  }
  hit.t = t;
  hit.position = origin + direction * t;
  return hit;
}

}  // namespace

std::optional<Hit> RayTracer::intersect(const Vec3& origin, const Vec3& direction, double tMin,
                                        double tMax) const {
  std::optional<Hit> hit = closestHitRefined(origin, direction, tMin, tMax);
  if (footprint_) footprint_->mark(origin, direction, tMin, hit ? hit->t : tMax);
  return hit;
}

std::optional<Hit> RayTracer::closestHitRefined(const Vec3& origin, const Vec3& direction, double tMin,
                                                double tMax) const {
  const double slackFloor =
      std::max({std::abs(origin.x()), std::abs(origin.y()), std::abs(origin.z()), 1e-2 * impl_->sceneScale});
  RTCRayHit rh;
  std::optional<Hit> refined;
  // A float hit that the double ray does not confirm (refineHit) is passed over: the search goes
  // on beyond it, a few times at most.
  for (int attempt = 0; attempt < kMaxUnconfirmedHits && !refined; ++attempt) {
    if (!closestHit(impl_->scene, origin, direction, tMin, tMax, rh)) return std::nullopt;
    refined = refineHit(scene_, rh, origin, direction, tMin, slackFloor);
    if (!refined) tMin = double(rh.ray.tfar) + 1e-4 * std::max(slackFloor, double(rh.ray.tfar));
  }
  if (!refined) return std::nullopt;
  Hit hit = *refined;
  // Contact: an opaque surface within the contact distance of a dielectric's face, measured
  // along the face's normal (a grazing ray meets two nearly coplanar planes far apart along it),
  // is the hit.
  if (impl_->contactScene && impl_->touchesOpaque[size_t(hit.shape)]) {
    const double delta = epsilonAt(hit.position);
    const double window = delta / std::max(std::abs(direction.dot(hit.geometricNormal)), kMinContactCosine);
    RTCRayHit contact;
    if (closestHit(impl_->contactScene, origin, direction, std::max(tMin, hit.t - window),
                   std::min(tMax, hit.t + window), contact)) {
      const std::optional<Hit> opaque = refineHit(scene_, contact, origin, direction, tMin, slackFloor);
      if (opaque && std::abs(opaque->t - hit.t) <= window) return opaque;
    }
  }
  return hit;
}



bool RayTracer::occluded(const Vec3& origin, const Vec3& direction, double tMin, double tMax) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay ray;
  ray.org_x = float(origin.x());
  ray.org_y = float(origin.y());
  ray.org_z = float(origin.z());
  ray.dir_x = float(direction.x());
  ray.dir_y = float(direction.y());
  ray.dir_z = float(direction.z());
  ray.tnear = float(tMin);
  ray.tfar = float(std::min(tMax, 3.0e38));
  ray.time = 0.0f;
  ray.mask = ~0u;
  ray.id = 0;
  ray.flags = 0;
  rtcOccluded1(impl_->scene, &context, &ray);
  if (footprint_) footprint_->mark(origin, direction, tMin, tMax);
  return ray.tfar < 0.0f;
}

}  // namespace caustic
