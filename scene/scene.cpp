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

}  // namespace caustic
