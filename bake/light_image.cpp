// Light-image geometry: cube faces, vertex directions, beam solid angles, and the mask of cells
// that see specular objects (paper sections 2 and 2.2).
#include "light_image.h"

#include "light_paths.h"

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


std::vector<DirectionCone> specularCones(const Scene& scene, const Vec3& lightPosition) {
  // Each specular shape is bounded by the sphere around its world bounds; from the light that
  // sphere is a cone of half-angle asin(radius / distance) (every direction if the light is inside).
  std::vector<DirectionCone> cones;
  for (size_t s = 0; s < scene.shapes.size(); ++s) {
    if (!startsBeams(scene, int(s))) continue;  // interfaces start no beam (issue 32)
    const Bounds b = worldBounds(scene.shapes[s]);
    const Vec3 centre = (b.min + b.max) * 0.5;
    const double radius = 0.5 * (b.max - b.min).length();
    const Vec3 toCentre = centre - lightPosition;
    const double distance = toCentre.length();
    if (distance <= radius) cones.push_back({Vec3(0, 0, 1), M_PI, int(s)});
    else cones.push_back({toCentre / distance, std::asin(radius / distance), int(s)});
  }
  return cones;
}

DirectionCone cellCone(const CubeFace& face, int resolution, int i, int j) {
  DirectionCone cone;
  cone.axis = faceDirection(face, (2.0 * (i + 0.5)) / resolution - 1.0, (2.0 * (j + 0.5)) / resolution - 1.0);
  for (int c = 0; c < 4; ++c)
    cone.halfAngle = std::max(cone.halfAngle, std::acos(std::clamp(
        cone.axis.dot(faceVertexDirection(face, resolution, i + (c & 1), j + (c >> 1))), -1.0, 1.0)));
  return cone;
}

bool conesMeet(const DirectionCone& a, const DirectionCone& b, double margin) {
  const double angle = std::acos(std::clamp(a.axis.dot(b.axis), -1.0, 1.0));
  return angle <= a.halfAngle + b.halfAngle + margin;
}

FaceMask specularCellMask(const Scene& scene, const Vec3& lightPosition, const CubeFace& face,
                          int resolution) {
  return coneCellMask(specularCones(scene, lightPosition), face, resolution);
}

FaceMask coneCellMask(const std::vector<DirectionCone>& cones, const CubeFace& face, int resolution,
                      const DirectionCone* within) {
  FaceMask mask;
  mask.resolution = resolution;
  mask.cellActive.assign(size_t(resolution) * resolution, 0);
  // A cell is active when its cone meets a specular shape's cone, with one cell to spare.
  auto test = [&](int i, int j) {
    const DirectionCone cell = cellCone(face, resolution, i, j);
    if (within && !conesMeet(cell, *within, cell.halfAngle)) return;
    for (const DirectionCone& cone : cones) {
      if (conesMeet(cell, cone, cell.halfAngle)) {
        mask.cellActive[size_t(j) * resolution + i] = 1;
        ++mask.activeCells;
        break;
      }
    }
  };
  if (cones.empty()) return mask;
  // Blocks of kBlock x kBlock cells are skipped whole where the block's cone, with the block's
  // own half-angle to spare, meets none of the cones (a cell inside it could not either: its
  // axis lies within the block's half-angle minus its own of the block's). A 2048 light image of
  // a narrow spot tests 1/256 of its 25M cells.
  constexpr int kBlock = 16;
  if (resolution % kBlock != 0 || resolution < 4 * kBlock) {
    for (int j = 0; j < resolution; ++j)
      for (int i = 0; i < resolution; ++i) test(i, j);
    return mask;
  }
  const int blocks = resolution / kBlock;
  for (int bj = 0; bj < blocks; ++bj)
    for (int bi = 0; bi < blocks; ++bi) {
      const DirectionCone block = cellCone(face, blocks, bi, bj);
      if (within && !conesMeet(block, *within, block.halfAngle)) continue;
      bool any = false;
      for (const DirectionCone& cone : cones) any = any || conesMeet(block, cone, block.halfAngle);
      if (!any) continue;
      for (int j = bj * kBlock; j < (bj + 1) * kBlock; ++j)
        for (int i = bi * kBlock; i < (bi + 1) * kBlock; ++i) test(i, j);
    }
  return mask;
}

}  // namespace caustic::bake
