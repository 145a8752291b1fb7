// Texture coordinates on shapes (lightmaps); see surface_uv.h.
#include "surface_uv.h"

#include <cmath>

namespace caustic {
namespace {

// The disk's tangent frame in object space.
void diskFrame(const Shape& s, Vec3& t, Vec3& b) { orthonormalBasis(normalized(s.normal), t, b); }

}  // namespace

bool hasSurfaceUv(const Shape& shape) {
  if (shape.kind == ShapeKind::Disk) return true;
  return shape.kind == ShapeKind::TriangleMesh && !shape.mesh.uvs.empty();
}

Uv surfaceUv(const Shape& shape, int primitive, const Vec3& p) {
  if (shape.kind == ShapeKind::Disk) {
    Vec3 t, b;
    diskFrame(shape, t, b);
    const Vec3 q = shape.worldToObject.transform(p) - shape.center;
    return {0.5 + 0.5 * q.dot(t) / shape.radius, 0.5 - 0.5 * q.dot(b) / shape.radius};
  }
  const TriangleMesh& m = shape.mesh;
  const auto& tri = m.triangles[size_t(primitive)];
  const Vec3 e0 = m.positions[tri[1]] - m.positions[tri[0]], e1 = m.positions[tri[2]] - m.positions[tri[0]];
  const Vec3 d = p - m.positions[tri[0]];
  const double d00 = e0.dot(e0), d01 = e0.dot(e1), d11 = e1.dot(e1), d20 = d.dot(e0), d21 = d.dot(e1);
  const double den = d00 * d11 - d01 * d01;
  const double b1 = den != 0.0 ? (d11 * d20 - d01 * d21) / den : 0.0, b2 = den != 0.0 ? (d00 * d21 - d01 * d20) / den : 0.0;
  const Uv &a = m.uvs[tri[0]], &u1 = m.uvs[tri[1]], &u2 = m.uvs[tri[2]];
  return {a[0] + b1 * (u1[0] - a[0]) + b2 * (u2[0] - a[0]), a[1] + b1 * (u1[1] - a[1]) + b2 * (u2[1] - a[1])};
}

std::vector<UvTriangle> uvTriangles(const Shape& shape) {
  std::vector<UvTriangle> out;
  if (shape.kind == ShapeKind::Disk) {
    Vec3 t, b;
    diskFrame(shape, t, b);
    // World area per unit UV area: the images of the UV axes (2r t, -2r b) under the linear part.
    const Vec3 o = shape.objectToWorld.transform(shape.center);
    const Vec3 du = shape.objectToWorld.transform(shape.center + t * (2.0 * shape.radius)) - o;
    const Vec3 dv = shape.objectToWorld.transform(shape.center - b * (2.0 * shape.radius)) - o;
    const double density = du.cross(dv).length();
    const int n = 256;
    for (int k = 0; k < n; ++k) {
      const double a0 = 2.0 * M_PI * k / n, a1 = 2.0 * M_PI * (k + 1) / n;
      const std::array<Uv, 3> uv = {Uv{0.5, 0.5}, Uv{0.5 + 0.5 * std::cos(a0), 0.5 + 0.5 * std::sin(a0)},
                                    Uv{0.5 + 0.5 * std::cos(a1), 0.5 + 0.5 * std::sin(a1)}};
      out.push_back({uv, density * 0.125 * std::sin(a1 - a0)});
    }
    return out;
  }
  if (shape.kind != ShapeKind::TriangleMesh || shape.mesh.uvs.empty()) return out;
  const TriangleMesh& m = shape.mesh;
  for (const auto& tri : m.triangles) {
    const double area = 0.5 * (m.positions[tri[1]] - m.positions[tri[0]]).cross(m.positions[tri[2]] - m.positions[tri[0]]).length();
    out.push_back({{m.uvs[tri[0]], m.uvs[tri[1]], m.uvs[tri[2]]}, area});
  }
  return out;
}

}  // namespace caustic
