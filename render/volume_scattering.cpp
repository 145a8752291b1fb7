// Single scattering along eye-ray segments in homogeneous media (render/volume_scattering.h;
// Briere and Poulin section 3.2 "Shading" and Fig. 9): closed-form transmittance, equiangular
// (point, spot) and exponential (directional) stratified sampling of the lights' direct light,
// and a voxel-step march of the baked grids over the spans of active leaves.
#include "render/volume_scattering.h"

#include <openvdb/math/Ray.h>
#include <openvdb/tools/RayIntersector.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace caustic::render {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kInv4Pi = 1.0 / (4.0 * kPi);
constexpr uint64_t kVolumeSeed = 0xD1B54A32D192ED03ull;  // fixed: images are reproducible
// Voxel dilations of the intersector's topology: the trilinear stencil of a point reaches the
// voxels one step up along each axis, the farthest (a corner) 3 face steps away (header).
constexpr int kStencilDilation = 3;
constexpr double kGaussNode = 0.28867513459481288225;  // 1 / (2 sqrt 3): 2-point Gauss-Legendre about a centre

// SplitMix64, as in renderer.cpp: small and well mixed; seeded per eye sample.
uint64_t splitMix(uint64_t& state) {
  uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
double uniform01(uint64_t& state) { return double(splitMix(state) >> 11) * 0x1.0p-53; }  // [0, 1)

Rgb finiteOrZero(const Rgb& v, uint64_t& nonFinite) {
  if (isFinite(v)) return v;
  ++nonFinite;
  return Rgb(0.0);
}

// Light::spotFactor with the cone's cosines computed once (std::cos twice per call was a
// noticeable part of a fog render; measurements: docs/design-measurements.md, "Spot cone
// cosines"): the same expression, the same values.
struct SpotCone {
  bool spot;
  Vec3 axis;
  double cosOuter, scale;
  explicit SpotCone(const Light& light)
      : spot(light.type == LightType::Spot),
        axis(light.direction),
        cosOuter(std::cos(light.outerConeRadians)),
        scale(light.spotRampScale()) {}
  // `d`: unit, from the light.
  double factor(const Vec3& d) const {
    if (!spot) return 1.0;
    const double t = std::clamp((d.dot(axis) - cosOuter) * scale, 0.0, 1.0);
    return t * t;
  }
};

}  // namespace

int spotConeIntervals(const Light& light, const Vec3& p, const Vec3& d, double t0, double t1,
                      std::array<TimeInterval, 2>& out) {
  if (!(t1 > t0)) return 0;
  if (light.type != LightType::Spot) {
    out[0] = {t0, t1};
    return 1;
  }
  const SpotCone cone(light);
  // ((w + t d) . a)^2 - c^2 |w + t d|^2 = A t^2 + 2 B t + C, w = p - apex.
  const Vec3 w = p - light.position;
  const double da = d.dot(cone.axis), wa = w.dot(cone.axis), c2 = cone.cosOuter * cone.cosOuter;
  const double qa = da * da - c2 * d.dot(d), qb = da * wa - c2 * d.dot(w), qc = wa * wa - c2 * w.dot(w);
  double cuts[4];
  int n = 0;
  cuts[n++] = t0;
  const double disc = qb * qb - qa * qc;
  if (disc >= 0.0) {
    // Stable roots: q = -(B + sign(B) sqrt(disc)), t = q / A and C / q (one root when A = 0).
    const double q = -(qb + std::copysign(std::sqrt(disc), qb));
    for (const double r : {qa != 0.0 ? q / qa : t0, q != 0.0 ? qc / q : t0})
      if (r > t0 && r < t1) cuts[n++] = r;
  }
  if (n == 3 && cuts[2] < cuts[1]) std::swap(cuts[1], cuts[2]);
  cuts[n++] = t1;
  int count = 0;
  for (int i = 0; i + 1 < n; ++i) {
    const double a = cuts[i], b = cuts[i + 1];
    if (!(b > a)) continue;
    const Vec3 mid = w + d * (0.5 * (a + b));
    const double len = mid.length();
    if (!(len > 0.0) || !(cone.factor(mid / len) > 0.0)) continue;
    if (count > 0 && out[size_t(count - 1)].second == a) {
      out[size_t(count - 1)].second = b;  // continues the previous piece
    } else {
      out[size_t(count++)] = {a, b};
    }
  }
  return count;
}

double rayLengthInside(const Bounds& b, const Vec3& p, const Vec3& l) {
  if (!b.hasPoints()) return 0.0;
  double s0 = 0.0, s1 = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (l[a] == 0.0) {
      if (p[a] < b.min[a] || p[a] > b.max[a]) return 0.0;
      continue;
    }
    double near = (b.min[a] - p[a]) / l[a], far = (b.max[a] - p[a]) / l[a];
    if (near > far) std::swap(near, far);
    s0 = std::max(s0, near);
    s1 = std::min(s1, far);
  }
  return s1 > s0 ? s1 - s0 : 0.0;
}

using IndexRay = openvdb::math::Ray<double>;
using Intersector = openvdb::tools::VolumeRayIntersector<openvdb::Vec3fGrid, /*NodeLevel: leaves*/ 0, IndexRay>;

struct VolumeScattering::Grid {
  Intersector master;
  bool dense = false;  // march the clipped ray, not the intersector's spans (VolumeOptions::denseLeafFraction)
  Grid(const openvdb::Vec3fGrid& grid, double denseLeafFraction) : master(grid, kStencilDilation) {
    openvdb::CoordBBox leafBox;  // of the grid's leaf nodes, whole nodes
    if (!grid.tree().evalLeafBoundingBox(leafBox)) return;
    const openvdb::Coord lo = leafBox.min() >> 3, hi = leafBox.max() >> 3;
    const double boxLeaves = double(hi.x() - lo.x() + 1) * double(hi.y() - lo.y() + 1) * double(hi.z() - lo.z() + 1);
    dense = double(grid.tree().leafCount()) >= denseLeafFraction * boxLeaves;
  }
};

struct VolumeScattering::Thread::Impl {
  std::unique_ptr<Intersector> intersector;  // shallow copy of the master: own accessor and ray
  CausticLookup::Sampler* caustics = nullptr;
  uint64_t rng = kVolumeSeed;
  double marchOffset = 0.5;  // voxels, in [0, marchStride)
  int marchStride = 1;       // voxels between this sample's march points
  int visibilityStrata = kLightSamples;
  std::vector<IndexRay::TimeSpan> spans;
  bool dense = false;  // Grid::dense
};

VolumeScattering::VolumeScattering(const Scene& scene, const RayTracer& tracer,
                                   const CausticLookup* lookup, const VolumeOptions& options)
    : scene_(scene), tracer_(tracer), lookup_(lookup), options_(options),
      sceneBounds_(scene.geometryBounds()),
      shadows_(scene, tracer, true, options.shadowsThroughInterfaces) {
  // VolumeRayIntersector refuses an empty grid; without data the baked term is 0.
  if (options_.caustics && lookup_ && !lookup_->fluenceRgb().empty())
    grid_ = std::make_unique<Grid>(lookup_->fluenceRgb(), options_.denseLeafFraction);
}

VolumeScattering::~VolumeScattering() = default;

VolumeScattering::Thread::Thread(const VolumeScattering& volume, CausticLookup::Sampler* caustics)
    : impl_(std::make_unique<Impl>()) {
  impl_->caustics = caustics;
  if (volume.grid_) {
    impl_->intersector = std::make_unique<Intersector>(volume.grid_->master);
    impl_->dense = volume.grid_->dense;
  }
}
VolumeScattering::Thread::Thread(Thread&&) noexcept = default;
VolumeScattering::Thread& VolumeScattering::Thread::operator=(Thread&&) noexcept = default;
VolumeScattering::Thread::~Thread() = default;

void VolumeScattering::Thread::startSample(int x, int y, int index, int count) {
  uint64_t pixel = kVolumeSeed ^ (uint64_t(uint32_t(x)) << 32 | uint64_t(uint32_t(y)));
  splitMix(pixel);
  const double uPixel = uniform01(pixel);
  count = std::max(1, count);
  const double u = uPixel + double(index) / double(count);
  // The pixel's samples share the work (header): each marches every `stride` voxels from its own
  // offset, together a lattice of at most kPixelMarchSpacing voxels' spacing, and each estimates
  // the visible fraction with fewer jittered shadow rays.
  impl_->marchStride = std::min(count * kPixelMarchSpacing, kMaxMarchStride);
  impl_->marchOffset = (u - std::floor(u)) * impl_->marchStride;
  impl_->visibilityStrata = std::max(kMinVisibilityStrata, (kLightSamples + count - 1) / count);
  impl_->rng = pixel ^ (uint64_t(uint32_t(index)) * 0xA24BAED4963EE407ull);
}

double VolumeScattering::integrationLength(const MediumProperties& medium, double length) {
  // The smallest extinction among the bands that scatter (sigma_t >= sigma_s > 0 there).
  double sigma = std::numeric_limits<double>::infinity();
  for (int c = 0; c < 3; ++c)
    if (medium.scattering[c] > 0.0) sigma = std::min(sigma, medium.extinction()[c]);
  if (!std::isfinite(sigma)) return 0.0;
  return std::min(length, -std::log(kMinTransmittance) / sigma);
}

Rgb VolumeScattering::sunTransmittance(const Vec3& p, const Vec3& l, const MediumProperties& medium) const {
  if (medium.density) return medium.transmittance(p, l, RayTracer::kInfinity);  // bounded by the density
  return beerLambert(medium.extinction(), rayLengthInside(sceneBounds_, p, l));
}

Rgb VolumeScattering::inScattered(const Vec3& origin, const Vec3& direction, double length,
                                  const MediumProperties& medium, Thread& thread, const MediumStack* media) const {
  if (!medium.scatters() || !(length > 0.0)) return Rgb(0.0);
  if (medium.density) return heterogeneousInScattered(origin, direction, length, medium, thread, media);
  Rgb l(0.0);
  if (options_.direct) l += directInScattered(origin, direction, length, medium, thread, media);
  if (options_.caustics) l += bakedInScattered(origin, direction, length, medium, thread);
  return l;
}

namespace {

// One point of a light's stratified integral: where it is, the unit direction and distance to the
// light (distance infinite for a directional light), and the integrand divided by the density of
// the stratum variable, per band (0: nothing arrives there, e.g. outside a spot's cone).
struct LightPoint {
  Vec3 x{0.0};
  Vec3 toLight{0.0};
  double distance = 0.0;
  Rgb value{0.0};
};

// The ratio estimator of the header, part 1: the unoccluded integral over s in [0, 1] of
// pointAt(s).value by 2-point Gauss-Legendre in each of `strata` strata (exact for cubics; no rays).
template <typename PointAt>
Rgb gaussLegendre(const PointAt& pointAt, int strata) {
  Rgb sum(0.0);
  for (int j = 0; j < strata; ++j) {
    const double centre = j + 0.5;
    sum += pointAt((centre - kGaussNode) / strata).value + pointAt((centre + kGaussNode) / strata).value;
  }
  return sum * (0.5 / strata);
}

// Part 2: the visible fraction per band, sum_j v_j V_j / sum_j v_j over one jittered point per
// stratum and its shadow ray. Where no jittered point receives light (a thin spot cone between
// them), 0: the plain stratified estimate.
template <typename PointAt, typename Visible>
Rgb visibleFraction(const PointAt& pointAt, const Visible& visible, int strata, uint64_t& rng) {
  Rgb seen(0.0), offered(0.0);
  for (int j = 0; j < strata; ++j) {
    const LightPoint p = pointAt((j + uniform01(rng)) / strata);
    if (p.value == Rgb(0.0)) continue;
    offered += p.value;
    if (visible(p)) seen += p.value;
  }
  Rgb fraction(0.0);
  for (int c = 0; c < 3; ++c)
    if (offered[c] > 0.0) fraction[c] = std::min(1.0, seen[c] / offered[c]);
  return fraction;
}

// exp(-sigma length) per band, one exp when the bands share sigma (a grey medium).
Rgb transmittance(const Rgb& sigma, bool grey, double length) {
  return grey ? Rgb(std::exp(-sigma.r() * length)) : beerLambert(sigma, length);
}

}  // namespace

// The segment of one directInScattered call: what both kinds of light need.
struct VolumeScattering::DirectSegment {
  const Vec3& origin;
  const Vec3& d;
  double tEnd;
  const MediumProperties& medium;
  const MediumStack* media;
  bool walk;  // shadow rays through interfaces (issue 32, render/shadow_rays.h)
  Rgb sigmaT;
  const Rgb& sigmaS;
  bool grey;
  uint64_t& rng;
  int strata;
};

Rgb VolumeScattering::directInScattered(const Vec3& origin, const Vec3& d, double length,
                                        const MediumProperties& medium, Thread& thread, const MediumStack* media) const {
  const double tEnd = integrationLength(medium, length);
  if (!(tEnd > 0.0)) return Rgb(0.0);
  // Issue 32: shadow rays through index-matched boundaries (render/shadow_rays.h), from the
  // segment's own region.
  const Rgb sigmaT = medium.extinction();
  const DirectSegment seg{origin, d, tEnd, medium, media, media && shadows_.active(), sigmaT, medium.scattering,
                          sigmaT.r() == sigmaT.g() && sigmaT.r() == sigmaT.b(), thread.impl_->rng,
                          thread.impl_->visibilityStrata};
  Rgb total(0.0);
  for (const Light& light : scene_.lights) {
    const Rgb sum = light.isDirectional() ? sunInScattered(light, seg) : localLightInScattered(light, seg);
    total += finiteOrZero(sum, thread.nonFinite_);
  }
  return total;
}

// A sun: the phase angle is the same all along the segment.
Rgb VolumeScattering::sunInScattered(const Light& light, const DirectSegment& seg) const {
  const Vec3& origin = seg.origin;
  const Vec3& d = seg.d;
  const double tEnd = seg.tEnd;
  const MediumProperties& medium = seg.medium;
  const Rgb& sigmaT = seg.sigmaT;
  const Rgb& sigmaS = seg.sigmaS;
  const bool walk = seg.walk, grey = seg.grey;
  const MediumStack* media = seg.media;
  uint64_t& rng = seg.rng;
  const int strata = seg.strata;
  // The light travels along light.direction, the scattered light along w_o = -d.
  const Vec3 toLight = -light.direction;
  const double phase = henyeyGreenstein(medium.g, toLight.dot(d));
  // s in [0, 1] is the cumulative of the density sigma exp(-sigma t) / (1 - exp(-sigma tEnd))
  // on [0, tEnd], sigma the smallest extinction of the scattering bands (that of tEnd), so
  // that exp(-sigma_t,c t) / density decays in every band (uniform in t when sigma tEnd is
  // negligible).
  double sigma = std::numeric_limits<double>::infinity();
  for (int c = 0; c < 3; ++c)
    if (sigmaS[c] > 0.0) sigma = std::min(sigma, sigmaT[c]);
  const double mass = -std::expm1(-sigma * tEnd);  // 1 - exp(-sigma tEnd)
  const bool uniform = !(sigma * tEnd > 1e-9);
  auto pointAt = [&](double s) {
    double t, invPdf;
    if (uniform) {
      t = s * tEnd;
      invPdf = tEnd;
    } else {
      t = std::min(tEnd, -std::log1p(-s * mass) / sigma);
      invPdf = mass / (sigma * std::exp(-sigma * t));
    }
    LightPoint p;
    p.x = origin + d * t;
    p.toLight = toLight;
    p.distance = RayTracer::kInfinity;
    const Rgb toSun = walk ? shadows_.trace(p.x, toLight, RayTracer::kInfinity, *media, true).transmittance
                           : sunTransmittance(p.x, toLight, medium);
    p.value = transmittance(sigmaT, grey, t) * toSun * invPdf;
    return p;
  };
  auto visible = [&](const LightPoint& p) {
    return walk ? !shadows_.trace(p.x, p.toLight, RayTracer::kInfinity, *media).blocked
                : !tracer_.occluded(p.x, p.toLight, 0.0, RayTracer::kInfinity);
  };
  const Rgb unoccluded = gaussLegendre(pointAt, kUnoccludedStrata);
  if (unoccluded == Rgb(0.0)) return Rgb(0.0);
  return unoccluded * visibleFraction(pointAt, visible, strata, rng) * sigmaS * light.intensityRgb() * phase;
}

// A point or spot light: equiangular sampling over the parts of the segment the light reaches.
Rgb VolumeScattering::localLightInScattered(const Light& light, const DirectSegment& seg) const {
  const Vec3& origin = seg.origin;
  const Vec3& d = seg.d;
  const double tEnd = seg.tEnd;
  const MediumProperties& medium = seg.medium;
  const Rgb& sigmaT = seg.sigmaT;
  const Rgb& sigmaS = seg.sigmaS;
  const bool walk = seg.walk, grey = seg.grey;
  const MediumStack* media = seg.media;
  uint64_t& rng = seg.rng;
  const int strata = seg.strata;
  Rgb sum(0.0);
  // Only where the light reaches (inside a spot's outer cone: spotConeIntervals) are the
  // Gauss-Legendre nodes and the jittered shadow rays placed; each such interval [t0, t1] is
  // integrated on its own.
  const SpotCone cone(light);
  std::array<TimeInterval, 2> lit;
  const int litCount = spotConeIntervals(light, origin, d, 0.0, tEnd, lit);
  // Equiangular sampling (Kulla and Fajardo 2012): Delta the light's foot on the ray's line,
  // D its distance from the line; t = Delta + D tan(theta), theta = thetaA + s (thetaB -
  // thetaA); dt / r^2 = dtheta / D cancels the 1 / r^2 of the light's falloff.
  const Vec3 rel = light.position - origin;
  const double delta = rel.dot(d);
  const double eps = tracer_.epsilonAt(light.position);
  // A ray through the light itself: seen at the tracer's offset distance (finite).
  const double lineDistance = std::max((rel - d * delta).length(), eps);
  for (int interval = 0; interval < litCount; ++interval) {
    const double t0 = lit[size_t(interval)].first, t1 = lit[size_t(interval)].second;
    const double thetaA = std::atan2(t0 - delta, lineDistance);
    const double thetaB = std::atan2(t1 - delta, lineDistance);
    const double span = thetaB - thetaA;
    if (!(span > 0.0)) continue;
    auto pointAt = [&](double s) {
      const double t = std::clamp(delta + lineDistance * std::tan(thetaA + s * span), t0, t1);
      LightPoint p;
      p.x = origin + d * t;
      const Vec3 toLight = light.position - p.x;
      p.distance = toLight.length();
      if (!(p.distance > eps)) return p;
      p.toLight = toLight / p.distance;
      const double spot = cone.factor(-p.toLight);
      if (!(spot > 0.0)) return p;  // outside a spot's cone
      // The light travels along -toLight, the scattered light along -d: cos = toLight . d.
      const double phase = henyeyGreenstein(medium.g, p.toLight.dot(d));
      // I spot phase T(t + r) / r^2 dt = I spot phase T(t + r) (span / D) ds; through
      // interfaces T(t) times the shadow ray's own transmittance.
      const Rgb tr = walk ? transmittance(sigmaT, grey, t) *
                                shadows_.trace(p.x, p.toLight, p.distance - eps, *media, true).transmittance
                          : transmittance(sigmaT, grey, t + p.distance);
      p.value = tr * (spot * phase * span / lineDistance);
      return p;
    };
    // The unoccluded integral (gaussLegendre, specialized): the nodes theta_j = theta0 + j w
    // of each Gauss-Legendre offset follow by rotation (cos, sin), and on the line l . d =
    // -sin theta, r = D / cos theta.
    const double w = span / kUnoccludedStrata;
    const double cw = std::cos(w), sw = std::sin(w);
    Rgb unoccluded(0.0);
    // Through interfaces the shadow rays leave the region: the generic rule on pointAt.
    if (walk) unoccluded = gaussLegendre(pointAt, kUnoccludedStrata);
    for (const double offset : {0.5 - kGaussNode, 0.5 + kGaussNode}) {
      if (walk) break;
      double c = std::cos(thetaA + offset * w), sn = std::sin(thetaA + offset * w);
      for (int j = 0; j < kUnoccludedStrata; ++j) {
        if (c > 0.0) {
          const double t = std::clamp(delta + lineDistance * sn / c, t0, t1);
          const double r = lineDistance / c;
          double weight = henyeyGreenstein(medium.g, -sn);
          if (cone.spot) weight *= cone.factor(normalized(origin + d * t - light.position));
          if (weight > 0.0) unoccluded += transmittance(sigmaT, grey, t + r) * weight;
        }
        const double cNext = c * cw - sn * sw;
        sn = sn * cw + c * sw;
        c = cNext;
      }
    }
    if (!walk) unoccluded = unoccluded * (span / (lineDistance * 2.0 * kUnoccludedStrata));
    if (unoccluded == Rgb(0.0)) continue;
    auto visible = [&](const LightPoint& p) {
      return walk ? !shadows_.trace(p.x, p.toLight, p.distance - eps, *media).blocked
                  : !tracer_.occluded(p.x, p.toLight, 0.0, p.distance - eps);
    };
    sum += unoccluded * visibleFraction(pointAt, visible, strata, rng) * sigmaS * light.intensityRgb();
  }
  return sum;
}

Rgb VolumeScattering::bakedInScattered(const Vec3& origin, const Vec3& d, double length,
                                       const MediumProperties& medium, Thread& thread) const {
  Thread::Impl& th = *thread.impl_;
  if (!th.intersector || !th.caustics) return Rgb(0.0);
  const double tEnd = integrationLength(medium, length);
  if (!(tEnd > 0.0)) return Rgb(0.0);
  Intersector& vri = *th.intersector;
  // The index-space ray, from two mapped points (Transform::worldToIndex uses its map in place;
  // Ray::worldToIndex and VolumeRayIntersector::getWorldTime copy the map's shared_ptr, whose
  // reference count the threads then fight over).
  const openvdb::math::Transform& xform = lookup_->fluenceRgb().transform();
  const Vec3 eyeIndex = xform.worldToIndex(origin);
  const Vec3 dirIndex = xform.worldToIndex(origin + d) - eyeIndex;
  const double indexPerWorld = dirIndex.length();  // 1/h for a uniform scale
  if (!(indexPerWorld > 0.0)) return Rgb(0.0);
  const IndexRay indexRay(eyeIndex, dirIndex / indexPerWorld, 0.0, tEnd * indexPerWorld);
  if (th.dense) {
    IndexRay clipped = indexRay;
    if (!clipped.clip(vri.bbox())) return Rgb(0.0);  // misses the grid's box
    th.spans.assign(1, IndexRay::TimeSpan(clipped.t0(), clipped.t1()));
  } else {
    if (!vri.setIndexRay(indexRay)) return Rgb(0.0);  // misses the grid's box
    vri.hits(th.spans);
  }
  const double h = lookup_->fluenceRgb().voxelSize().x();
  const double toWorld = 1.0 / indexPerWorld;  // index-ray time -> world distance
  const Rgb sigmaT = medium.extinction();
  const Vec3 wo = -d;  // towards the camera
  const bool anisotropic = medium.g != 0.0;
  const bool grey = sigmaT.r() == sigmaT.g() && sigmaT.r() == sigmaT.b();
  const double u = th.marchOffset;
  const double stride = th.marchStride;
  CausticLookup::Sampler& sampler = *th.caustics;
  // Index-space march points (CausticLookup::Sampler::fluenceRgbAtIndex: cached leaves, one
  // stencil for both grids) where the grids share their transform, world lookups otherwise.
  const bool indexed = sampler.sharedTransform();
  const Vec3 dirUnitIndex = dirIndex / indexPerWorld;
  // The transmittance from one march point to the next (stride voxels on).
  const Rgb stepTransmittance = transmittance(sigmaT, grey, stride * h);
  Rgb sum(0.0);
  Vec3 flux(0.0);
  for (const IndexRay::TimeSpan& span : th.spans) {
    const double a = std::max(0.0, span.t0 * toWorld), b = std::min(tEnd, span.t1 * toWorld);
    if (!(b > a)) continue;
    // Samples on the lattice t = (k stride + u) h of the whole ray, so that spans join seamlessly;
    // the transmittance by one exp per span and a product per step.
    double k = std::ceil((a / h - u) / stride);
    Rgb tr = transmittance(sigmaT, grey, (k * stride + u) * h);
    for (;; k += 1.0, tr = tr * stepTransmittance) {
      const double t = (k * stride + u) * h;
      if (t >= b) break;
      if (t < a) continue;
      Rgb phiRgb;
      if (indexed) {
        phiRgb = sampler.fluenceRgbAtIndex(eyeIndex + dirUnitIndex * (t * indexPerWorld), anisotropic ? &flux : nullptr);
      } else {
        const Vec3 x = origin + d * t;
        phiRgb = sampler.fluenceRgbAt(x);
        if (anisotropic && phiRgb != Rgb(0.0)) flux = sampler.fluxAt(x);
      }
      if (phiRgb == Rgb(0.0)) continue;
      double scale = 1.0;  // max(0, phi + 3 g F . w_o) / phi
      if (anisotropic) {
        const double phi = meanComponent(phiRgb);
        if (!(phi > CausticLookup::kMinFluence)) continue;
        scale = std::max(0.0, 1.0 + 3.0 * medium.g * flux.dot(wo) / phi);
      }
      const Rgb ls = bandwiseMax(0.0, phiRgb);
      sum += tr * ls * scale;
    }
  }
  sum = sum * stride;
  return finiteOrZero(sum * medium.scattering * (h * kInv4Pi), thread.nonFinite_);
}

Rgb VolumeScattering::heterogeneousInScattered(const Vec3& origin, const Vec3& d, double length,
                                               const MediumProperties& medium, Thread& thread, const MediumStack* media) const {
  Thread::Impl& th = *thread.impl_;
  const bool walk = media && shadows_.active();  // shadow rays through interfaces (issue 32)
  thread_local OpticalDepthTable table;
  medium.density->tabulate(origin, d, length, medium.densityStep, table);
  if (table.cumulative.size() < 2) return Rgb(0.0);
  const int n = int(table.cumulative.size()) - 1;
  const Rgb sigmaT = medium.extinction();
  const Vec3 wo = -d;  // towards the camera
  const bool anisotropic = medium.g != 0.0;
  const int lightStride = std::max(1, n / kHeterogeneousLightSamples);
  const int lightPhase = int(uniform01(th.rng) * lightStride);
  const double u = uniform01(th.rng);
  Rgb sum(0.0);
  for (int k = 0; k < n; ++k) {
    const double rhoSpacing = table.cumulative[size_t(k) + 1] - table.cumulative[size_t(k)];  // density x spacing
    if (!(rhoSpacing > 0.0)) continue;
    const double t = table.start + (k + u) * table.spacing;
    const Rgb tr = beerLambert(sigmaT, table.at(t));
    if (maxComponent(tr) < kMinTransmittance) break;
    const Vec3 x = origin + d * t;
    Rgb ls(0.0);
    if (options_.direct && k % lightStride == lightPhase) {
      const double eps = tracer_.epsilonAt(x);
      for (const Light& light : scene_.lights) {
        Vec3 l;
        double r;
        Rgb arriving;
        if (light.isDirectional()) {
          l = -light.direction, r = RayTracer::kInfinity, arriving = light.intensityRgb();
        } else {
          const Vec3 toLight = light.position - x;
          r = toLight.length();
          if (!(r > eps)) continue;
          l = toLight / r;
          const double spot = light.spotFactor(-l);
          if (!(spot > 0.0)) continue;
          arriving = light.intensityRgb() * (spot / (r * r));
        }
        if (walk) {
          const ShadowRay shadow = shadows_.trace(x, l, r, *media);
          if (shadow.blocked) continue;
          arriving = arriving * shadow.transmittance;
        } else {
          if (tracer_.occluded(x, l, 0.0, r)) continue;
          arriving = arriving * medium.transmittance(x, l, r);
        }
        ls += arriving * (henyeyGreenstein(medium.g, (-l).dot(wo)) * lightStride);
      }
    }
    if (options_.caustics && th.caustics) {
      const Rgb phiRgb = th.caustics->fluenceRgbAt(x);
      if (phiRgb != Rgb(0.0)) {
        double scale = 1.0;  // max(0, phi + 3 g F . w_o) / phi, as bakedInScattered
        const double phi = meanComponent(phiRgb);
        if (anisotropic && phi > CausticLookup::kMinFluence) scale = std::max(0.0, 1.0 + 3.0 * medium.g * th.caustics->fluxAt(x).dot(wo) / phi);
        ls += bandwiseMax(0.0, phiRgb) * (scale * kInv4Pi);
      }
    }
    sum += tr * ls * rhoSpacing;
  }
  return finiteOrZero(sum * medium.scattering, thread.nonFinite_);
}

}  // namespace caustic::render
