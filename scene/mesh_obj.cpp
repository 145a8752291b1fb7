// Wavefront OBJ loading through tinyobjloader (v2 ObjReader API); see mesh_obj.h.
#include "mesh_obj.h"

#include "input_file.h"

#include <tiny_obj_loader.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <array>
#include <map>
#include <sstream>
#include <utility>

namespace caustic {

namespace {

// Throws the errors of one OBJ file, placed as its ObjNaming says.
class ObjErrors {
 public:
  ObjErrors(const std::string& path, const ObjNaming& naming) : path_(path), naming_(naming) {}
  // "cannot open mesh 'NAME' (resolved to PATH)", or nothing when no scene names the file.
  std::string heading(const char* verb) const {
    if (naming_.namedAt.empty()) return {};
    return std::string(verb) + " mesh '" + naming_.name + "' (resolved to " + path_ + ")";
  }
  InputFileNaming fileNaming() const { return {naming_.namedAt, heading("cannot open"), heading("cannot read")}; }
  // `line` 0: not on one line.
  [[noreturn]] void fail(const std::string& message, int line = 0) const {
    throw InputError(naming_.namedAt, heading("cannot read"), FileLoc{path_, "", line}, message);
  }

 private:
  const std::string& path_;
  const ObjNaming& naming_;
};

// tinyobjloader reports indices past the end of the vertex arrays only as a warning.
bool warnsOutOfBounds(const std::string& warning) {
  return warning.find("out of bounds") != std::string::npos;
}

std::string firstLine(std::string text) {
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
  const std::size_t newline = text.find('\n');
  return newline == std::string::npos ? text : text.substr(0, newline) + " ...";
}

// A whole token in the number syntax tinyobjloader reads, [+-]?(digits[.digits]|.digits)([eE][+-]?digits)?,
// with its value.
bool objNumber(const char* begin, const char* end, double* value) {
  const char* p = begin;
  auto digits = [&] {
    const char* start = p;
    while (p < end && *p >= '0' && *p <= '9') ++p;
    return p > start;
  };
  if (p < end && (*p == '+' || *p == '-')) ++p;
  bool any = digits();
  if (p < end && *p == '.') {
    ++p;
    any = digits() || any;
  }
  if (!any) return false;
  if (p < end && (*p == 'e' || *p == 'E')) {
    ++p;
    if (p < end && (*p == '+' || *p == '-')) ++p;
    if (!digits()) return false;
  }
  if (p != end) return false;
  // from_chars takes no '+' and is independent of the locale.
  const auto [ptr, ec] = std::from_chars(*begin == '+' ? begin + 1 : begin, end, *value);
  if (ec == std::errc::result_out_of_range) {  // |x| beyond a double: report it as too large
    *value = std::numeric_limits<double>::infinity();
    return true;
  }
  return ec == std::errc() && ptr == end;
}

// tinyobjloader reads a coordinate it cannot parse ("nan", "inf", "0x1p3", "1,5") as 0, one with
// trailing garbage ("1.5abc") as its prefix and a missing coordinate as 0, without a warning; so
// the "v", "vn" and "vt" lines are checked first: every value a finite decimal number within the
// single precision tinyobjloader stores, and the right count of them. Throws at the line.
void checkCoordinateLines(const std::string& text, const ObjErrors& errors) {
  std::size_t lineNumber = 0;
  std::size_t at = 0;
  while (at <= text.size()) {
    std::size_t stop = text.find_first_of("\r\n", at);
    if (stop == std::string::npos) stop = text.size();
    ++lineNumber;
    // "\r\n" is one line end (as tinyobjloader's safeGetline reads it).
    const std::size_t next = (stop < text.size() && text[stop] == '\r' && stop + 1 < text.size() && text[stop + 1] == '\n') ? stop + 2 : stop + 1;
    const char* p = text.data() + at;
    const char* end = text.data() + stop;
    at = next;
    while (p < end && (*p == ' ' || *p == '\t')) ++p;
    if (end - p < 2 || p[0] != 'v') continue;
    const char* what = nullptr;
    int minCount = 0, maxCount = 0;
    if (p[1] == ' ' || p[1] == '\t') {
      what = "vertex position", minCount = 3, maxCount = 7, p += 1;  // x y z [w] or x y z r g b
    } else if (p[1] == 'n' && end - p > 2 && (p[2] == ' ' || p[2] == '\t')) {
      what = "vertex normal", minCount = 3, maxCount = 3, p += 2;
    } else if (p[1] == 't' && end - p > 2 && (p[2] == ' ' || p[2] == '\t')) {
      what = "texture coordinate", minCount = 1, maxCount = 3, p += 2;
    } else {
      continue;
    }
    const int line = int(lineNumber);
    int count = 0;
    while (true) {
      while (p < end && (*p == ' ' || *p == '\t')) ++p;
      if (p == end || *p == '#') break;
      const char* tokenEnd = p;
      while (tokenEnd < end && *tokenEnd != ' ' && *tokenEnd != '\t') ++tokenEnd;
      std::string token(p, tokenEnd);
      if (token.size() > 40) token = token.substr(0, 37) + "...";
      double value = 0.0;
      if (!objNumber(p, tokenEnd, &value))
        errors.fail(std::string(what) + " coordinate '" + token + "' is not a finite decimal number (such as 0.5 or -1.2e3)",
                    line);
      if (!(std::abs(value) <= double(std::numeric_limits<float>::max())))
        errors.fail(std::string(what) + " coordinate '" + token +
                        "' is outside the single-precision range the OBJ reader stores (|x| <= 3.4e38)",
                    line);
      ++count;
      p = tokenEnd;
    }
    if (count < minCount || count > maxCount) {
      std::ostringstream msg;
      msg << "a " << what << " needs " << minCount;
      if (maxCount > minCount) msg << " to " << maxCount;
      msg << " numbers, got " << count;
      errors.fail(msg.str(), line);
    }
  }
}

}  // namespace

TriangleMesh loadObjMesh(const std::string& path, const ObjNaming& naming) {
  const ObjErrors errors(path, naming);
  checkCoordinateLines(readInputFile(path, kMaxObjFileBytes, "OBJ files", errors.fileNaming()), errors);

  tinyobj::ObjReaderConfig config;
  config.triangulate = true;
  config.vertex_color = false;
  tinyobj::ObjReader reader;
  if (!reader.ParseFromFile(path, config)) {
    const std::string why = reader.Error().empty() ? "the OBJ parser failed" : reader.Error();
    errors.fail(firstLine(why));
  }
  if (warnsOutOfBounds(reader.Warning())) {
    errors.fail("index out of range: " + firstLine(reader.Warning()));
  }

  const tinyobj::attrib_t& attrib = reader.GetAttrib();
  const long numPositions = static_cast<long>(attrib.vertices.size() / 3);
  const long numNormals = static_cast<long>(attrib.normals.size() / 3);
  const long numTexcoords = static_cast<long>(attrib.texcoords.size() / 2);

  // Smooth shading only when every face corner of every shape names a normal.
  // Texture coordinates likewise, only when every corner names one (lightmaps, bake/lightmap.h).
  bool hasNormals = numNormals > 0, hasUvs = numTexcoords > 0;
  std::size_t faceCount = 0;
  for (const tinyobj::shape_t& shape : reader.GetShapes()) {
    for (const tinyobj::index_t& corner : shape.mesh.indices) {
      if (corner.normal_index < 0) hasNormals = false;
      if (corner.texcoord_index < 0) hasUvs = false;
    }
    faceCount += shape.mesh.num_face_vertices.size();
  }
  if (faceCount == 0) errors.fail("the file has no faces");

  TriangleMesh mesh;
  std::map<std::array<long, 3>, uint32_t> vertexOf;  // (position, normal or -1, texcoord or -1) -> vertex
  auto vertex = [&](const tinyobj::index_t& corner) -> uint32_t {
    const long p = corner.vertex_index;
    const long n = hasNormals ? corner.normal_index : -1;
    const long t = hasUvs ? corner.texcoord_index : -1;
    if (hasUvs && t >= numTexcoords) {
      errors.fail("texture coordinate index " + std::to_string(t + 1) + " out of range (the file has " +
                          std::to_string(numTexcoords) + " texture coordinates)");
    }
    if (p < 0 || p >= numPositions) {
      errors.fail("position index " + std::to_string(p + 1) + " out of range (the file has " +
                          std::to_string(numPositions) + " vertices)");
    }
    if (hasNormals && n >= numNormals) {
      errors.fail("normal index " + std::to_string(n + 1) + " out of range (the file has " +
                          std::to_string(numNormals) + " normals)");
    }
    const auto [it, inserted] = vertexOf.emplace(std::array<long, 3>{p, n, t}, uint32_t(mesh.positions.size()));
    if (inserted) {
      const Vec3 position(attrib.vertices[3 * p], attrib.vertices[3 * p + 1], attrib.vertices[3 * p + 2]);
      if (!isFinite(position)) {
        errors.fail("vertex " + std::to_string(p + 1) + " is not finite");
      }
      mesh.positions.push_back(position);
      if (hasNormals) {
        const Vec3 normal(attrib.normals[3 * n], attrib.normals[3 * n + 1], attrib.normals[3 * n + 2]);
        const double length = normal.length();
        if (!(length > 0.0) || !std::isfinite(length)) {
          errors.fail("vertex normal " + std::to_string(n + 1) +
                                                        " has zero or non-finite length");
        }
        mesh.normals.push_back(normal / length);
      }
      if (hasUvs) {
        const double u = attrib.texcoords[2 * t], v = attrib.texcoords[2 * t + 1];
        if (!std::isfinite(u) || !std::isfinite(v))
          errors.fail("texture coordinate " + std::to_string(t + 1) + " is not finite");
        mesh.uvs.push_back({u, 1.0 - v});  // OBJ's v points up, glTF's (the scene's) down
      }
    }
    return it->second;
  };

  for (const tinyobj::shape_t& shape : reader.GetShapes()) {
    std::size_t offset = 0;
    for (const auto cornerCount : shape.mesh.num_face_vertices) {
      if (cornerCount != 3) {
        errors.fail("a face with " + std::to_string(int(cornerCount)) + " corners was not triangulated");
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
