// Texture coordinates on a shape's surface, for lightmaps (issue 15, item 3; bake/lightmap.h).
// Convention: glTF's, u to the right and v down (v = 0 is an image's top row), so a lightmap
// written row by row from v = 0 goes on a glTF mesh's TEXCOORD_0 as it is, and on the same mesh
// imported into Blender (whose importer flips v).
//  * quads: (a, b) of corner + a edge1 + b edge2 (TriangleMesh::uvs);
//  * meshes: their glTF TEXCOORD_0 or OBJ vt (v flipped), interpolated across each triangle;
//  * disks: u = 0.5 + 0.5 x / r, v = 0.5 - 0.5 y / r, with (x, y) the object-space offset from
//    the centre along the disk's tangent frame (orthonormalBasis of its normal);
//  * spheres and meshes without texture coordinates (boxes): none.
#pragma once
#include "scene.h"

#include <array>
#include <vector>

namespace caustic {

using Uv = std::array<double, 2>;

bool hasSurfaceUv(const Shape& shape);

// The texture coordinates of world point p on the shape, on triangle `primitive` for meshes (p
// in or next to it: barycentric coordinates of its projection, not clamped).
Uv surfaceUv(const Shape& shape, int primitive, const Vec3& p);

// The surface as triangles in UV space with their world-space areas: a mesh's triangles; a disk
// as a 256-gon fan (area within 1e-4 of the disk's). What a texel's surface area is made of.
struct UvTriangle {
  std::array<Uv, 3> uv;
  double worldArea;
};
std::vector<UvTriangle> uvTriangles(const Shape& shape);

}  // namespace caustic
