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

Vec3 faceVertexDirection(const CubeFace& face, int resolution, int i, int j) {
  const double uc = 2.0 * double(i) / resolution - 1.0;
  const double vc = 2.0 * double(j) / resolution - 1.0;
  return normalized(face.axis + face.u * uc + face.v * vc);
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
  for (size_t s = 0; s < scene.shapes.size(); ++s) {
    if (!scene.materialOf(int(s)).isSpecular()) continue;
    const Bounds b = shapeBounds(scene.shapes[s]);
    // Project the 8 corners onto the face plane at unit distance along the axis. Central
    // projection maps lines to lines, so the box's projection lies in the corners' hull. A box
    // that straddles the plane through the light projects to an unbounded region: take the face.
    double uMin = 1e300, uMax = -1e300, vMin = 1e300, vMax = -1e300;
    int inFront = 0;
    for (int corner = 0; corner < 8; ++corner) {
      const Vec3 p(corner & 1 ? b.max.x() : b.min.x(), corner & 2 ? b.max.y() : b.min.y(),
                   corner & 4 ? b.max.z() : b.min.z());
      const Vec3 w = p - lightPosition;
      const double depth = w.dot(face.axis);
      if (depth <= 0.0) continue;
      ++inFront;
      const double uc = w.dot(face.u) / depth, vc = w.dot(face.v) / depth;
      uMin = std::min(uMin, uc);
      uMax = std::max(uMax, uc);
      vMin = std::min(vMin, vc);
      vMax = std::max(vMax, vc);
    }
    if (inFront == 0) continue;
    if (inFront < 8) uMin = vMin = -1.0, uMax = vMax = 1.0;
    // Face coordinate c in [-1, 1] maps to cell (c + 1) / 2 * N; grow by one cell on each side.
    auto toCell = [&](double c) { return (c + 1.0) * 0.5 * resolution; };
    const int i0 = std::max(0, int(std::floor(toCell(std::max(uMin, -2.0)))) - 1);
    const int i1 = std::min(resolution - 1, int(std::floor(toCell(std::min(uMax, 2.0)))) + 1);
    const int j0 = std::max(0, int(std::floor(toCell(std::max(vMin, -2.0)))) - 1);
    const int j1 = std::min(resolution - 1, int(std::floor(toCell(std::min(vMax, 2.0)))) + 1);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) mask.cellActive[size_t(j) * resolution + i] = 1;
  }
  for (uint8_t a : mask.cellActive) mask.activeCells += a;
  return mask;
}

}  // namespace caustic::bake
