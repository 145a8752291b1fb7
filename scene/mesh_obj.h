// Wavefront OBJ loading for "mesh" shapes (docs/scene-format.md). The mesh comes back in object
// space, exactly as the file has it; the scene loader applies the shape's transform and drops
// zero-area triangles.
#pragma once
#include "errors.h"
#include "scene.h"

#include <string>

namespace caustic {

// Where a scene names the OBJ file, for the place and heading of its errors (errors.h):
// "SCENE: /shapes/0/file: cannot read mesh 'NAME' (resolved to PATH): line 3: ...". Without it
// (namedAt empty) errors are placed at the file itself: "PATH:3: ...".
struct ObjNaming {
  FileLoc namedAt;   // the key that names the file
  std::string name;  // the file name as the key gives it
};

// Loads every face of every object and group in the OBJ file at `path` into one triangle mesh
// (tinyobjloader, polygons triangulated). Each distinct (position index, normal index) pair becomes
// one vertex, and only vertices some face uses are kept. Vertex normals are kept, normalised, when
// every face corner names one; otherwise `normals` is empty (flat shading).
// Throws InputError when the file cannot be opened or parsed, an index is out of range, a used
// vertex normal has zero length, a coordinate is not finite (its loc() has the line), or there are
// no triangles.
TriangleMesh loadObjMesh(const std::string& path, const ObjNaming& naming = {});

}  // namespace caustic
