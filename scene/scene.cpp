// Scene model helpers: world-space bounds of shapes.
#include "scene.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace caustic {

namespace {

struct BoundsBuilder {
  Vec3 lo{std::numeric_limits<double>::infinity()};
  Vec3 hi{-std::numeric_limits<double>::infinity()};
  bool any = false;

  void add(const Vec3& p) {
    for (int i = 0; i < 3; ++i) {
      lo[i] = std::min(lo[i], p[i]);
      hi[i] = std::max(hi[i], p[i]);
    }
    any = true;
  }
  void add(const Bounds& b) {
    add(b.min);
    add(b.max);
  }
  // The 8 corners of an object-space box, transformed to world space.
  void addTransformedBox(const Vec3& objectMin, const Vec3& objectMax, const Mat4& objectToWorld) {
    for (int corner = 0; corner < 8; ++corner) {
      const Vec3 p(corner & 1 ? objectMax.x() : objectMin.x(), corner & 2 ? objectMax.y() : objectMin.y(),
                   corner & 4 ? objectMax.z() : objectMin.z());
      add(objectToWorld.transform(p));
    }
  }
  Bounds result() const { return any ? Bounds{lo, hi} : Bounds::none(); }
};

}  // namespace

Bounds worldBounds(const Shape& shape) {
  BoundsBuilder builder;
  switch (shape.kind) {
    case ShapeKind::Sphere: {
      const Vec3 half(shape.radius);
      builder.addTransformedBox(shape.center - half, shape.center + half, shape.objectToWorld);
      break;
    }
    case ShapeKind::Disk: {
      // A disk of radius r with unit normal n spans r * sqrt(1 - n_i^2) along axis i.
      const Vec3 n = normalized(shape.normal);
      Vec3 half;
      for (int i = 0; i < 3; ++i) half[i] = shape.radius * std::sqrt(std::max(0.0, 1.0 - n[i] * n[i]));
      builder.addTransformedBox(shape.center - half, shape.center + half, shape.objectToWorld);
      break;
    }
    case ShapeKind::TriangleMesh:
      for (const Vec3& p : shape.mesh.positions) builder.add(p);
      break;
  }
  return builder.result();
}

Bounds Scene::geometryBounds() const {
  BoundsBuilder builder;
  for (const Shape& shape : shapes) {
    const Bounds b = worldBounds(shape);
    // A mesh without vertices contributes nothing; flat shapes (zero thickness) still count.
    if (shape.kind != ShapeKind::TriangleMesh || !shape.mesh.positions.empty()) builder.add(b);
  }
  return builder.result();
}

bool dropDegenerateTriangles(TriangleMesh& mesh) {
  std::vector<std::array<uint32_t, 3>> kept;
  kept.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) {
    const Vec3 e1 = mesh.positions[t[1]] - mesh.positions[t[0]];
    const Vec3 e2 = mesh.positions[t[2]] - mesh.positions[t[0]];
    const double twiceArea = e1.cross(e2).length();
    if (!std::isfinite(twiceArea)) return false;
    if (twiceArea > kDegenerateTriangleArea * e1.length() * e2.length()) kept.push_back(t);
  }
  if (kept.size() == mesh.triangles.size()) return true;
  TriangleMesh compact;
  compact.droppedDegenerateTriangles = mesh.droppedDegenerateTriangles + (mesh.triangles.size() - kept.size());
  std::vector<uint32_t> remap(mesh.positions.size(), UINT32_MAX);
  for (const auto& t : kept) {
    std::array<uint32_t, 3> out;
    for (int c = 0; c < 3; ++c) {
      uint32_t& to = remap[t[c]];
      if (to == UINT32_MAX) {
        to = uint32_t(compact.positions.size());
        compact.positions.push_back(mesh.positions[t[c]]);
        if (!mesh.normals.empty()) compact.normals.push_back(mesh.normals[t[c]]);
        if (!mesh.uvs.empty()) compact.uvs.push_back(mesh.uvs[t[c]]);
      }
      out[c] = to;
    }
    compact.triangles.push_back(out);
  }
  mesh = std::move(compact);
  return true;
}

}  // namespace caustic
