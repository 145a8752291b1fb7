// The light image of a point light: the six faces of a cube around the light (paper section 2.2:
// "each point light can require up to six light images, defining a cube around the source").
// Face f is a uniform (N+1)x(N+1) grid of vertices in gnomonic coordinates (u, v) in [-1, 1]; each
// vertex is the direction of one supporting light ray. Cells are split into two triangles; each
// triangle is the solid angle of one light beam (paper section 2, Fig. 2).
// Straight lines on a face are great circles on the sphere, so the triangles tile the sphere
// exactly and their solid angles sum to 4*pi.
#pragma once
#include "scene/scene.h"

#include <array>
#include <cstdint>
#include <vector>

namespace caustic::bake {

struct CubeFace {
  Vec3 axis;  // outward major axis (+-x, +-y, +-z)
  Vec3 u, v;  // face coordinates: direction = axis + u*uc + v*vc
};

// The six faces in a fixed order: +x, -x, +y, -y, +z, -z.
const std::array<CubeFace, 6>& cubeFaces();

// Unit direction through face coordinates (uc, vc) in [-1, 1]^2.
Vec3 faceDirection(const CubeFace& face, double uc, double vc);

// Unit direction of vertex (i, j), 0 <= i, j <= resolution, on face `face`.
Vec3 faceVertexDirection(const CubeFace& face, int resolution, int i, int j);

// Solid angle of the spherical triangle with unit corner directions a, b, c
// (Van Oosterom and Strackee 1983: tan(Omega/2) = |a.(b x c)| / (1 + a.b + b.c + c.a)).
double sphericalTriangleSolidAngle(const Vec3& a, const Vec3& b, const Vec3& c);

// A cone of directions from the light: every direction within halfAngle of axis.
struct DirectionCone {
  Vec3 axis;
  double halfAngle = 0.0;  // radians; pi: all directions
  int shape = -1;
};

// The cones, seen from the light, of the bounding spheres of the scene's specular shapes.
std::vector<DirectionCone> specularCones(const Scene& scene, const Vec3& lightPosition);

// The bounding cone of cell (i, j) of a face at `resolution` cells per edge, with fractional
// cell coordinates allowed (a cell of a finer level is (i, j) at a finer resolution).
DirectionCone cellCone(const CubeFace& face, int resolution, int i, int j);

// True if the two cones share a direction, or come within `margin` radians of each other.
bool conesMeet(const DirectionCone& a, const DirectionCone& b, double margin = 0.0);

// Which cells of a face can see a specular object: a cell is active when its cone of directions
// meets the cone, from the light, of a specular shape's bounding sphere (with a cell to spare). Faces and
// cells that see none are skipped: direct light is the renderer's job.
struct FaceMask {
  int resolution = 0;
  std::vector<uint8_t> cellActive;  // resolution*resolution, row-major (j*resolution + i)
  int activeCells = 0;
  bool cell(int i, int j) const { return cellActive[size_t(j) * resolution + i] != 0; }
};

FaceMask specularCellMask(const Scene& scene, const Vec3& lightPosition, const CubeFace& face,
                          int resolution);
// The same mask for given cones (specularCones); with `within`, only cells that also meet that
// cone (a spot's outer cone), with the same cell to spare.
FaceMask coneCellMask(const std::vector<DirectionCone>& cones, const CubeFace& face, int resolution,
                      const DirectionCone* within = nullptr);

}  // namespace caustic::bake
