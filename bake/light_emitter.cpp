// Light emitters of the light image (paper section 2.2; issue 15, item 2). See light_emitter.h.
#include "light_emitter.h"

#include "light_paths.h"

#include <algorithm>
#include <cmath>

namespace caustic::bake {

LightEmitter::LightEmitter(const Scene& scene, const Light& light, const RayTracer* tracer) : light_(light) {
  light_.direction = normalized(light_.direction);
  if (!directional()) {
    cones_ = specularCones(scene, light_.position);
    if (tracer) startMedia_ = mediumStackAt(*tracer, light_.position);
    return;
  }
  // The rectangle across the specular shapes' bounding spheres (the spheres of specularCones),
  // seen along the light: a square in the frame (a, b) perpendicular to d, 2% wider than their
  // union so that no shape's outline lies on the light image's edge.
  const Vec3 d = light_.direction;
  Vec3 a, b;
  orthonormalBasis(d, a, b);
  struct Sphere {
    Vec3 centre;
    double radius;
  };
  std::vector<Sphere> spheres;
  double lo[2] = {1e300, 1e300}, hi[2] = {-1e300, -1e300};
  for (size_t s = 0; s < scene.shapes.size(); ++s) {
    if (!startsBeams(scene, int(s))) continue;  // interfaces start no beam (issue 32)
    const Bounds box = worldBounds(scene.shapes[s]);
    const Sphere sphere{(box.min + box.max) * 0.5, 0.5 * (box.max - box.min).length()};
    spheres.push_back(sphere);
    const double p[2] = {sphere.centre.dot(a), sphere.centre.dot(b)};
    for (int k = 0; k < 2; ++k) lo[k] = std::min(lo[k], p[k] - sphere.radius), hi[k] = std::max(hi[k], p[k] + sphere.radius);
  }
  if (spheres.empty()) return;
  const double side = std::max({hi[0] - lo[0], hi[1] - lo[1], 1e-9}) * 1.02;
  const double centre[2] = {0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])};
  // The plane: upstream of every shape along d (the bounds' corners), by 1% of the scene's size.
  const Bounds all = scene.geometryBounds();
  double start = 1e300;
  for (int c = 0; c < 8; ++c) {
    const Vec3 corner((c & 1) ? all.max.x() : all.min.x(), (c & 2) ? all.max.y() : all.min.y(),
                      (c & 4) ? all.max.z() : all.min.z());
    start = std::min(start, corner.dot(d));
  }
  start -= 0.01 * std::max((all.max - all.min).length(), side);
  rect_.direction = d;
  rect_.edgeU = a * side;
  rect_.edgeV = b * side;
  rect_.corner = a * (centre[0] - 0.5 * side) + b * (centre[1] - 0.5 * side) + d * start;
  for (const Sphere& s : spheres)
    discs_.push_back({2.0 * (s.centre.dot(a) - (centre[0] - 0.5 * side)) / side - 1.0,
                      2.0 * (s.centre.dot(b) - (centre[1] - 0.5 * side)) / side - 1.0, 2.0 * s.radius / side});
}

int LightEmitter::faceCount() const {
  if (directional()) return discs_.empty() ? 0 : 1;
  return cones_.empty() ? 0 : 6;
}

Vec3 LightEmitter::coordinate(int face, double u, double v) const {
  if (directional()) return rect_.corner + rect_.edgeU * (0.5 * (u + 1.0)) + rect_.edgeV * (0.5 * (v + 1.0));
  return faceDirection(cubeFaces()[face], u, v);
}

double LightEmitter::measure(const Vec3& a, const Vec3& b, const Vec3& c) const {
  if (directional()) return 0.5 * (b - a).cross(c - a).length();
  return sphericalTriangleSolidAngle(a, b, c);
}

EmittedRay LightEmitter::ray(const Vec3& coordinate) const {
  // A directional light's rays start on a plane upstream of every shape (in the air).
  if (directional()) return {coordinate, rect_.direction, Rgb(1.0), true, MediumStack{}, wavelengthShares_};
  return {light_.position, coordinate, Rgb(light_.spotFactor(coordinate)), false, startMedia_, wavelengthShares_};
}

namespace {
// Distance in face units from (u, v) to the square cell [u0, u0 + s] x [v0, v0 + s].
double distanceToCell(double u, double v, double u0, double v0, double s) {
  const double du = std::max({u0 - u, 0.0, u - (u0 + s)}), dv = std::max({v0 - v, 0.0, v - (v0 + s)});
  return std::sqrt(du * du + dv * dv);
}
}  // namespace

FaceMask LightEmitter::mask(int face, int resolution) const {
  if (!directional()) {
    // A spot lights no cell beyond its outer cone (with the same cell to spare).
    const DirectionCone spot{light_.direction, light_.outerConeRadians, -1};
    return coneCellMask(cones_, cubeFaces()[face], resolution, light_.type == LightType::Spot ? &spot : nullptr);
  }
  FaceMask m;
  m.resolution = resolution;
  m.cellActive.assign(size_t(resolution) * resolution, 0);
  const double s = 2.0 / resolution;
  for (int j = 0; j < resolution; ++j)
    for (int i = 0; i < resolution; ++i) {
      bool active = false;
      for (const Disc& d : discs_)
        if (distanceToCell(d.u, d.v, -1.0 + i * s, -1.0 + j * s, s) <= d.radius + s) active = true;
      if (active) {
        m.cellActive[size_t(j) * resolution + i] = 1;
        ++m.activeCells;
      }
    }
  return m;
}

bool LightEmitter::smallShapeInCell(int face, int resolution, int i, int j) const {
  if (directional()) {
    const double s = 2.0 / resolution;
    for (const Disc& d : discs_)
      if (d.radius < std::sqrt(0.5) * s && distanceToCell(d.u, d.v, -1.0 + i * s, -1.0 + j * s, s) <= d.radius) return true;
    return false;
  }
  const DirectionCone cone = cellCone(cubeFaces()[face], resolution, i, j);
  for (const DirectionCone& s : cones_)
    if (s.halfAngle < cone.halfAngle && conesMeet(cone, s)) return true;
  return false;
}

double LightEmitter::emittedPowerW() const {
  const double e = meanComponent(emission());
  if (directional()) return discs_.empty() ? 0.0 : e * rect_.edgeU.cross(rect_.edgeV).length();
  if (light_.type == LightType::Point) return 4.0 * M_PI * e;
  // 2 pi * integral of the falloff over cos(theta) in [cos(outer), 1], midpoint rule.
  const double c0 = std::cos(light_.outerConeRadians);
  const int n = 4096;
  Vec3 t, b;
  orthonormalBasis(light_.direction, t, b);
  double sum = 0.0;
  for (int k = 0; k < n; ++k) {
    const double c = c0 + (1.0 - c0) * (k + 0.5) / n;
    const double sinTheta = std::sqrt(std::max(0.0, 1.0 - c * c));
    sum += light_.spotFactor(light_.direction * c + t * sinTheta);
  }
  return 2.0 * M_PI * e * sum * (1.0 - c0) / n;
}

}  // namespace caustic::bake
