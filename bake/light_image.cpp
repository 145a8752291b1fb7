// Light-image geometry: cube faces, vertex directions, beam solid angles, and the mask of cells
// that see specular objects (paper sections 2 and 2.2).
#include "light_image.h"

#include <cmath>

namespace caustic::bake {

const std::array<CubeFace, 6>& cubeFaces() {
  static const std::array<CubeFace, 6> faces = {{
      {Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)},
      {Vec3(-1, 0, 0), Vec3(0, 0, 1), Vec3(0, 1, 0)},
      {Vec3(0, 1, 0), Vec3(0, 0, 1), Vec3(1, 0, 0)},
      {Vec3(0, -1, 0), Vec3(1, 0, 0), Vec3(0, 0, 1)},
      {Vec3(0, 0, 1), Vec3(1, 0, 0), Vec3(0, 1, 0)},
      {Vec3(0, 0, -1), Vec3(0, 1, 0), Vec3(1, 0, 0)},
  }};
  return faces;
}

Vec3 faceDirection(const CubeFace& face, double uc, double vc) {
  return normalized(face.axis + face.u * uc + face.v * vc);
}

Vec3 faceVertexDirection(const CubeFace& face, int resolution, int i, int j) {
  return faceDirection(face, 2.0 * double(i) / resolution - 1.0, 2.0 * double(j) / resolution - 1.0);
}

double sphericalTriangleSolidAngle(const Vec3& a, const Vec3& b, const Vec3& c) {
  const double triple = std::abs(a.dot(b.cross(c)));
  const double denom = 1.0 + a.dot(b) + b.dot(c) + c.dot(a);
  return 2.0 * std::atan2(triple, denom);
}

namespace {

// Axis-aligned world bounds of a shape.
Bounds shapeBounds(const Shape& shape) {
  Bounds b{Vec3(1e300), Vec3(-1e300)};
  auto grow = [&](const Vec3& p) {
    b.min = minComponent(b.min, p);
    b.max = maxComponent(b.max, p);
  };
  if (shape.kind == ShapeKind::TriangleMesh) {
    for (const Vec3& p : shape.mesh.positions) grow(p);
  } else {
    const double r = shape.radius;
    for (int corner = 0; corner < 8; ++corner)
      grow(shape.objectToWorld.transform(
          shape.center + Vec3(corner & 1 ? r : -r, corner & 2 ? r : -r, corner & 4 ? r : -r)));
  }
  return b;
}

}  // namespace

FaceMask specularCellMask(const Scene& scene, const Vec3& lightPosition, const CubeFace& face,
                          int resolution) {
  FaceMask mask;
  mask.resolution = resolution;
  mask.cellActive.assign(size_t(resolution) * resolution, 0);
  // Each specular shape is bounded by the sphere around its world bounds; from the light that
  // sphere is a cone of half-angle asin(radius / distance) (every direction, if the light is
  // inside it). A cell is active when its own bounding cone (centre direction, angular radius to
  // its farthest corner) meets a shape's cone, with one cell's angular size to spare.
  struct Cone {
    Vec3 axis;
    double halfAngle;
  };
  std::vector<Cone> cones;
  for (size_t s = 0; s < scene.shapes.size(); ++s) {
    if (!scene.materialOf(int(s)).isSpecular()) continue;
    const Bounds b = shapeBounds(scene.shapes[s]);
    const Vec3 centre = (b.min + b.max) * 0.5;
    const double radius = 0.5 * (b.max - b.min).length();
    const Vec3 toCentre = centre - lightPosition;
    const double distance = toCentre.length();
    if (distance <= radius) cones.push_back({face.axis, M_PI});
    else cones.push_back({toCentre / distance, std::asin(radius / distance)});
  }
  for (int j = 0; j < resolution && !cones.empty(); ++j) {
    for (int i = 0; i < resolution; ++i) {
      const Vec3 centre = faceDirection(face, (2.0 * (i + 0.5)) / resolution - 1.0,
                                        (2.0 * (j + 0.5)) / resolution - 1.0);
      double cellRadius = 0.0;
      for (int c = 0; c < 4; ++c)
        cellRadius = std::max(cellRadius, std::acos(std::clamp(
            centre.dot(faceVertexDirection(face, resolution, i + (c & 1), j + (c >> 1))), -1.0, 1.0)));
      for (const Cone& cone : cones) {
        const double angle = std::acos(std::clamp(centre.dot(cone.axis), -1.0, 1.0));
        if (angle <= cone.halfAngle + 2.0 * cellRadius) {
          mask.cellActive[size_t(j) * resolution + i] = 1;
          ++mask.activeCells;
          break;
        }
      }
    }
  }
  return mask;
}

}  // namespace caustic::bake
