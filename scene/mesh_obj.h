// Wavefront OBJ loading for "mesh" shapes (docs/scene-format.md). The mesh comes back in object
// space, exactly as the file has it; the scene loader applies the shape's transform, drops
// zero-area triangles and adds the scene file name and JSON pointer to any error.
#pragma once
#include "scene.h"

#include <stdexcept>
#include <string>

namespace caustic {

// Why an OBJ file could not be used. `what()` has no file name in it; the caller adds the place.
class MeshError : public std::runtime_error {
 public:
  enum class Kind { CannotOpen, Invalid };
  MeshError(Kind kind, const std::string& what) : std::runtime_error(what), kind_(kind) {}
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

// Loads every face of every object and group in the OBJ file at `path` into one triangle mesh
// (tinyobjloader, polygons triangulated). Each distinct (position index, normal index) pair becomes
// one vertex, and only vertices some face uses are kept. Vertex normals are kept, normalised, when
// every face corner names one; otherwise `normals` is empty (flat shading).
// Throws MeshError when the file cannot be opened or parsed, an index is out of range, a used
// vertex normal has zero length, a coordinate is not finite, or there are no triangles.
TriangleMesh loadObjMesh(const std::string& path);

}  // namespace caustic
