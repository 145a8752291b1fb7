// Test helper: small glTF 2.0 files written in memory (a .gltf with a base64 data-URI buffer, or
// a .glb), for the glTF loader's tests.
#pragma once
#include <array>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace caustic::test {

inline std::string base64(const std::string& bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = (uint8_t(bytes[i]) << 16) | (uint8_t(bytes[i + 1]) << 8) | uint8_t(bytes[i + 2]);
    for (int s = 18; s >= 0; s -= 6) out += kAlphabet[(v >> s) & 63];
  }
  if (i < bytes.size()) {
    uint32_t v = uint8_t(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= uint8_t(bytes[i + 1]) << 8;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

// Quads in glTF's +Y-up axes, each as 4 float positions and the triangles (0,1,2), (0,2,3): the
// corners corner, corner + e1, corner + e1 + e2, corner + e2, as the native "quad" shape has them.
struct GltfQuad {
  std::array<float, 3> corner, edge1, edge2;
};

// The binary buffer: the positions of every quad (48 bytes each), then the 6 uint16 indices.
inline std::string quadBuffer(const std::vector<GltfQuad>& quads) {
  std::string bytes;
  for (const GltfQuad& q : quads) {
    for (int k = 0; k < 4; ++k) {
      for (int a = 0; a < 3; ++a) {
        const float v = q.corner[a] + ((k == 1 || k == 2) ? q.edge1[a] : 0.0f) + ((k == 2 || k == 3) ? q.edge2[a] : 0.0f);
        bytes.append(reinterpret_cast<const char*>(&v), 4);
      }
    }
  }
  const uint16_t idx[6] = {0, 1, 2, 0, 2, 3};
  bytes.append(reinterpret_cast<const char*>(idx), sizeof idx);
  return bytes;
}

// The JSON of a glTF whose mesh q is quad q with material q, on node q; `extraNodes` are appended
// to the nodes (and the scene), `materials`, `extensions` and the buffer's "uri" member are given
// as JSON text (`bufferUri` empty: no uri, the GLB's BIN chunk).
inline std::string quadGltfJson(const std::vector<GltfQuad>& quads, const std::string& materials,
                                const std::string& extraNodes, const std::string& extensions,
                                const std::string& bufferUri, const std::string& topLevelExtra = "") {
  const std::size_t n = quads.size();
  const std::size_t bytes = 48 * n + 12;
  std::string views, accessors, meshes, nodes, sceneNodes;
  for (std::size_t q = 0; q < n; ++q) {
    views += "{\"buffer\": 0, \"byteOffset\": " + std::to_string(48 * q) + ", \"byteLength\": 48},";
    accessors += "{\"bufferView\": " + std::to_string(q) + ", \"componentType\": 5126, \"count\": 4, \"type\": \"VEC3\"},";
    meshes += std::string(q ? "," : "") + "{\"primitives\": [{\"attributes\": {\"POSITION\": " + std::to_string(q) +
              "}, \"indices\": " + std::to_string(n) + ", \"material\": " + std::to_string(q) + "}]}";
    nodes += std::string(q ? "," : "") + "{\"mesh\": " + std::to_string(q) + "}";
    sceneNodes += std::string(q ? "," : "") + std::to_string(q);
  }
  views += "{\"buffer\": 0, \"byteOffset\": " + std::to_string(48 * n) + ", \"byteLength\": 12}";
  accessors += "{\"bufferView\": " + std::to_string(n) + ", \"componentType\": 5123, \"count\": 6, \"type\": \"SCALAR\"}";
  // Extra nodes are appended after the mesh nodes; each is a scene root.
  std::size_t extra = 0;
  if (!extraNodes.empty()) {
    nodes += "," + extraNodes;
    int depth = 0;
    for (char c : extraNodes) {  // count the top-level objects
      if (c == '{' && depth++ == 0) ++extra;
      if (c == '}') --depth;
    }
  }
  for (std::size_t e = 0; e < extra; ++e) sceneNodes += "," + std::to_string(n + e);
  std::string buffer = "{\"byteLength\": " + std::to_string(bytes) + (bufferUri.empty() ? "" : ", \"uri\": " + bufferUri) + "}";
  return "{\"asset\": {\"version\": \"2.0\"}, \"scene\": 0, \"scenes\": [{\"nodes\": [" + sceneNodes + "]}], \"nodes\": [" +
         nodes + "], \"meshes\": [" + meshes + "], \"materials\": [" + materials + "], \"accessors\": [" + accessors +
         "], \"bufferViews\": [" + views + "], \"buffers\": [" + buffer + "]" +
         (extensions.empty() ? "" : ", \"extensions\": " + extensions) + topLevelExtra + "}";
}

inline std::string dataUri(const std::string& bytes) {
  return "\"data:application/octet-stream;base64," + base64(bytes) + "\"";
}

// A .glb (glTF 2.0 spec 4.4): header, JSON chunk padded with spaces, BIN chunk padded with zeros.
inline std::string glb(std::string json, std::string bin) {
  while (json.size() % 4) json += ' ';
  while (bin.size() % 4) bin += '\0';
  auto u32 = [](uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); };
  const uint32_t total = 12 + 8 + uint32_t(json.size()) + 8 + uint32_t(bin.size());
  return "glTF" + u32(2) + u32(total) + u32(uint32_t(json.size())) + "JSON" + json + u32(uint32_t(bin.size())) +
         std::string("BIN\0", 4) + bin;
}

}  // namespace caustic::test
