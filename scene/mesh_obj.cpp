// Wavefront OBJ loading through tinyobjloader (v2 ObjReader API); see mesh_obj.h.
#include "mesh_obj.h"

#include <tiny_obj_loader.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <utility>

namespace caustic {

namespace {

// tinyobjloader reports indices past the end of the vertex arrays only as a warning.
bool warnsOutOfBounds(const std::string& warning) {
  return warning.find("out of bounds") != std::string::npos;
}

std::string firstLine(std::string text) {
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
  const std::size_t newline = text.find('\n');
  return newline == std::string::npos ? text : text.substr(0, newline) + " ...";
}

}  // namespace

TriangleMesh loadObjMesh(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    throw MeshError(MeshError::Kind::CannotOpen, "is a directory");
  }
  {
    std::ifstream probe(path);
    if (!probe) throw MeshError(MeshError::Kind::CannotOpen, std::strerror(errno));
  }

  tinyobj::ObjReaderConfig config;
  config.triangulate = true;
  config.vertex_color = false;
  tinyobj::ObjReader reader;
  if (!reader.ParseFromFile(path, config)) {
    const std::string why = reader.Error().empty() ? "the OBJ parser failed" : reader.Error();
    throw MeshError(MeshError::Kind::Invalid, firstLine(why));
  }
  if (warnsOutOfBounds(reader.Warning())) {
    throw MeshError(MeshError::Kind::Invalid, "index out of range: " + firstLine(reader.Warning()));
  }

  const tinyobj::attrib_t& attrib = reader.GetAttrib();
  const long numPositions = static_cast<long>(attrib.vertices.size() / 3);
  const long numNormals = static_cast<long>(attrib.normals.size() / 3);

  // Smooth shading only when every face corner of every shape names a normal.
  bool hasNormals = numNormals > 0;
  std::size_t faceCount = 0;
  for (const tinyobj::shape_t& shape : reader.GetShapes()) {
    for (const tinyobj::index_t& corner : shape.mesh.indices) {
      if (corner.normal_index < 0) hasNormals = false;
    }
    faceCount += shape.mesh.num_face_vertices.size();
  }
  if (faceCount == 0) throw MeshError(MeshError::Kind::Invalid, "the file has no faces");

  TriangleMesh mesh;
  std::map<std::pair<long, long>, uint32_t> vertexOf;  // (position, normal or -1) -> vertex
  auto vertex = [&](const tinyobj::index_t& corner) -> uint32_t {
    const long p = corner.vertex_index;
    const long n = hasNormals ? corner.normal_index : -1;
    if (p < 0 || p >= numPositions) {
      throw MeshError(MeshError::Kind::Invalid,
                      "position index " + std::to_string(p + 1) + " out of range (the file has " +
                          std::to_string(numPositions) + " vertices)");
    }
    if (hasNormals && n >= numNormals) {
      throw MeshError(MeshError::Kind::Invalid,
                      "normal index " + std::to_string(n + 1) + " out of range (the file has " +
                          std::to_string(numNormals) + " normals)");
    }
    const auto [it, inserted] = vertexOf.emplace(std::make_pair(p, n), uint32_t(mesh.positions.size()));
    if (inserted) {
      const Vec3 position(attrib.vertices[3 * p], attrib.vertices[3 * p + 1], attrib.vertices[3 * p + 2]);
      if (!isFinite(position)) {
        throw MeshError(MeshError::Kind::Invalid, "vertex " + std::to_string(p + 1) + " is not finite");
      }
      mesh.positions.push_back(position);
      if (hasNormals) {
        const Vec3 normal(attrib.normals[3 * n], attrib.normals[3 * n + 1], attrib.normals[3 * n + 2]);
        const double length = normal.length();
        if (!(length > 0.0) || !std::isfinite(length)) {
          throw MeshError(MeshError::Kind::Invalid, "vertex normal " + std::to_string(n + 1) +
                                                        " has zero or non-finite length");
        }
        mesh.normals.push_back(normal / length);
      }
    }
    return it->second;
  };

  for (const tinyobj::shape_t& shape : reader.GetShapes()) {
    std::size_t offset = 0;
    for (const auto cornerCount : shape.mesh.num_face_vertices) {
      if (cornerCount != 3) {
        throw MeshError(MeshError::Kind::Invalid,
                        "a face with " + std::to_string(int(cornerCount)) + " corners was not triangulated");
      }
      const auto& corners = shape.mesh.indices;
      mesh.triangles.push_back({vertex(corners[offset]), vertex(corners[offset + 1]),
                                vertex(corners[offset + 2])});
      offset += 3;
    }
  }
  return mesh;
}

}  // namespace caustic
