#include "gltf_reader.h"

#include "input_file.h"
#include "scene_gltf.h"

#include <nlohmann/json.hpp>

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>

namespace caustic::gltf {
namespace {

namespace fs = std::filesystem;

std::string percentDecoded(const std::string& uri) {
  std::string out;
  for (std::size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] == '%' && i + 2 < uri.size() && std::isxdigit(static_cast<unsigned char>(uri[i + 1])) &&
        std::isxdigit(static_cast<unsigned char>(uri[i + 2]))) {
      out += char(std::stoi(uri.substr(i + 1, 2), nullptr, 16));
      i += 2;
    } else {
      out += uri[i];
    }
  }
  return out;
}

}  // namespace

// The JSON of a .glb (glTF 2.0 spec, 4.4 "Binary glTF Layout": 12-byte header, then the JSON chunk
// with its length and type), or the text of a .gltf; empty when it cannot be found.
std::string jsonText(const std::string& bytes, bool binary) {
  if (!binary) return bytes;
  if (bytes.size() < 20) return {};
  uint32_t length = 0, type = 0;
  std::memcpy(&length, bytes.data() + 12, 4);
  std::memcpy(&type, bytes.data() + 16, 4);
  if (type != 0x4E4F534Au || length > bytes.size() - 20) return {};
  return bytes.substr(20, length);
}

// Checks made on the JSON itself before tinygltf loads the file, where tinygltf's messages would
// not name the place (declared in gltf_reader.h).
void precheckJson(const std::string& text, const fs::path& baseDir, const GltfReader& reader) {
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded() || !doc.is_object()) return;  // tinygltf says what is wrong
  if (auto it = doc.find("extensionsRequired"); it != doc.end() && it->is_array()) {
    for (std::size_t i = 0; i < it->size(); ++i) {
      const auto& name = (*it)[i];
      if (name.is_string() && !kSupportedExtensions.count(name.get<std::string>()))
        reader.fail("/extensionsRequired/" + std::to_string(i),
                    "the file requires the extension " + name.dump() + ", which is not supported (supported: "
                    "KHR_lights_punctual, KHR_materials_transmission, KHR_materials_ior)");
    }
  }
  // tinygltf refuses an out-of-range index accessor (or its buffer view) with a message that names
  // neither the primitive nor the accessor.
  const auto array = [&](const char* key) -> const nlohmann::json* {
    const auto it = doc.find(key);
    return it != doc.end() && it->is_array() ? &*it : nullptr;
  };
  const nlohmann::json* meshes = array("meshes");
  const nlohmann::json* accessors = array("accessors");
  const nlohmann::json* views = array("bufferViews");
  const std::size_t accessorCount = accessors ? accessors->size() : 0, viewCount = views ? views->size() : 0;
  for (std::size_t m = 0; meshes && m < meshes->size(); ++m) {
    const auto& mesh = (*meshes)[m];
    const auto prims = mesh.is_object() ? mesh.find("primitives") : mesh.end();
    if (!mesh.is_object() || prims == mesh.end() || !prims->is_array()) continue;
    for (std::size_t p = 0; p < prims->size(); ++p) {
      const auto& prim = (*prims)[p];
      const auto idx = prim.is_object() ? prim.find("indices") : prim.end();
      if (!prim.is_object() || idx == prim.end() || !idx->is_number_integer()) continue;
      const long long a = idx->get<long long>();
      if (a < 0 || std::size_t(a) >= accessorCount)
        reader.fail("/meshes/" + std::to_string(m) + "/primitives/" + std::to_string(p) + "/indices",
                    "accessor index " + std::to_string(a) + " is out of range (the file has " + std::to_string(accessorCount) +
                        " accessors)");
      const auto& accessor = (*accessors)[std::size_t(a)];
      const auto view = accessor.is_object() ? accessor.find("bufferView") : accessor.end();
      if (!accessor.is_object() || view == accessor.end() || !view->is_number_integer() || view->get<long long>() < 0 ||
          std::size_t(view->get<long long>()) >= viewCount)
        reader.fail("/accessors/" + std::to_string(a) + "/bufferView",
                    "expected a buffer view index in [0, " + std::to_string(viewCount) + ") for the indices of /meshes/" +
                        std::to_string(m) + "/primitives/" + std::to_string(p));
    }
  }
  if (auto it = doc.find("buffers"); it != doc.end() && it->is_array()) {
    for (std::size_t i = 0; i < it->size(); ++i) {
      const auto& buffer = (*it)[i];
      if (!buffer.is_object()) continue;
      const auto uri = buffer.find("uri");
      if (uri == buffer.end() || !uri->is_string()) continue;
      const std::string u = uri->get<std::string>();
      if (u.rfind("data:", 0) == 0) continue;
      const fs::path file = baseDir / percentDecoded(u);
      std::ifstream in(file, std::ios::binary);
      if (!in)
        reader.fail("/buffers/" + std::to_string(i) + "/uri",
                    "cannot open buffer file '" + file.string() + "': " + std::strerror(errno));
      std::error_code ec;
      const auto size = fs::file_size(file, ec);
      if (!ec && size > kMaxGltfFileBytes)
        reader.fail("/buffers/" + std::to_string(i) + "/uri",
                    "buffer file '" + file.string() + "' is " + describeBytes(size) + ", over the limit of " +
                        describeBytes(kMaxGltfFileBytes));
    }
  }
}

namespace {

// Typed reads of accessor data with every bound checked (glTF 2.0 spec, 3.6.2 "Accessors").
class AccessorReader {
 public:
  AccessorReader(const tinygltf::Model& model, const GltfReader& reader) : model_(model), reader_(reader) {}

  // A float VEC3 accessor (POSITION, NORMAL), every component finite.
  std::vector<Vec3> vec3(int index, const std::string& usedAt) const {
    const std::vector<float> f = floats(index, usedAt, TINYGLTF_TYPE_VEC3, 3, "VEC3",
                                        "(quantized attributes, KHR_mesh_quantization, are not supported)");
    std::vector<Vec3> out(f.size() / 3);
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = Vec3(f[3 * i], f[3 * i + 1], f[3 * i + 2]);
    return out;
  }

  // A float VEC2 accessor (TEXCOORD_n), every component finite.
  std::vector<std::array<double, 2>> vec2(int index, const std::string& usedAt) const {
    const std::vector<float> f = floats(index, usedAt, TINYGLTF_TYPE_VEC2, 2, "VEC2",
                                        "(normalized integer texture coordinates are not supported)");
    std::vector<std::array<double, 2>> out(f.size() / 2);
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = {f[2 * i], f[2 * i + 1]};
    return out;
  }

  // An index accessor: SCALAR of UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT (3.7.2.1).
  std::vector<uint32_t> indices(int index, const std::string& usedAt) const {
    const std::string at = checkIndex(index, usedAt);
    const tinygltf::Accessor& a = model_.accessors[std::size_t(index)];
    std::size_t size = 0;
    switch (a.componentType) {
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: size = 1; break;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: size = 2; break;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: size = 4; break;
      default: size = 0;
    }
    if (a.type != TINYGLTF_TYPE_SCALAR || size == 0)
      reader_.fail(at, "expected a SCALAR accessor of UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT for " + usedAt);
    const Span s = span(a, at, size);
    std::vector<uint32_t> out(a.count);
    for (std::size_t i = 0; i < a.count; ++i) {
      const unsigned char* p = s.data + i * s.stride;
      if (size == 1) out[i] = p[0];
      else if (size == 2) { uint16_t v; std::memcpy(&v, p, 2); out[i] = v; }
      else std::memcpy(&out[i], p, 4);
    }
    return out;
  }

 private:
  struct Span {
    const unsigned char* data;
    std::size_t stride;
  };

  // The components of a FLOAT accessor of `type` (n components per element), element by element,
  // every one finite.
  std::vector<float> floats(int index, const std::string& usedAt, int type, std::size_t n, const char* typeName,
                            const char* unsupported) const {
    const std::string at = checkIndex(index, usedAt);
    const tinygltf::Accessor& a = model_.accessors[std::size_t(index)];
    if (a.type != type || a.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT)
      reader_.fail(at, std::string("expected a ") + typeName + " accessor of FLOAT (componentType 5126) as " + usedAt +
                           " needs " + unsupported);
    const Span s = span(a, at, 4 * n);
    std::vector<float> out(a.count * n);
    for (std::size_t i = 0; i < a.count; ++i) {
      std::memcpy(&out[i * n], s.data + i * s.stride, 4 * n);
      for (std::size_t c = 0; c < n; ++c)
        if (!std::isfinite(out[i * n + c])) reader_.fail(at, "element " + std::to_string(i) + " is not finite");
    }
    return out;
  }

  std::string checkIndex(int index, const std::string& usedAt) const {
    if (index < 0 || std::size_t(index) >= model_.accessors.size())
      reader_.fail(usedAt, "accessor index " + std::to_string(index) + " is out of range (the file has " +
                               std::to_string(model_.accessors.size()) + " accessors)");
    return "/accessors/" + std::to_string(index);
  }

  Span span(const tinygltf::Accessor& a, const std::string& at, std::size_t elementBytes) const {
    if (a.sparse.isSparse) reader_.fail(at + "/sparse", "sparse accessors are not supported");
    if (a.count == 0) reader_.fail(at + "/count", "expected at least one element");
    if (a.bufferView < 0 || std::size_t(a.bufferView) >= model_.bufferViews.size())
      reader_.fail(at + "/bufferView", "expected a buffer view index in [0, " + std::to_string(model_.bufferViews.size()) +
                                           "), got " + std::to_string(a.bufferView));
    const std::string viewAt = "/bufferViews/" + std::to_string(a.bufferView);
    const tinygltf::BufferView& view = model_.bufferViews[std::size_t(a.bufferView)];
    if (view.buffer < 0 || std::size_t(view.buffer) >= model_.buffers.size())
      reader_.fail(viewAt + "/buffer", "buffer index " + std::to_string(view.buffer) + " is out of range");
    const std::vector<unsigned char>& data = model_.buffers[std::size_t(view.buffer)].data;
    const std::size_t stride = view.byteStride ? view.byteStride : elementBytes;
    if (stride < elementBytes)
      reader_.fail(viewAt + "/byteStride", "a stride of " + std::to_string(stride) + " bytes is less than an element (" +
                                               std::to_string(elementBytes) + " bytes)");
    // Everything in 64-bit sizes: count and offsets are bounded by the buffer sizes checked here.
    const uint64_t last = uint64_t(a.byteOffset) + uint64_t(stride) * (uint64_t(a.count) - 1) + elementBytes;
    if (a.count > data.size() || last > uint64_t(view.byteLength))
      reader_.fail(at, std::to_string(a.count) + " elements from byte " + std::to_string(a.byteOffset) +
                           " do not fit in the buffer view's " + std::to_string(view.byteLength) + " bytes");
    if (uint64_t(view.byteOffset) + uint64_t(view.byteLength) > data.size())
      reader_.fail(viewAt, "the view (" + std::to_string(view.byteLength) + " bytes from byte " +
                               std::to_string(view.byteOffset) + ") does not fit in buffer " + std::to_string(view.buffer) +
                               " (" + std::to_string(data.size()) + " bytes)");
    return {data.data() + view.byteOffset + a.byteOffset, stride};
  }

  const tinygltf::Model& model_;
  const GltfReader& reader_;
};

}  // namespace

std::vector<Vec3> readVec3Accessor(const tinygltf::Model& model, int index, const std::string& usedAt, const GltfReader& reader) {
  return AccessorReader(model, reader).vec3(index, usedAt);
}

std::vector<std::array<double, 2>> readVec2Accessor(const tinygltf::Model& model, int index, const std::string& usedAt,
                                                    const GltfReader& reader) {
  return AccessorReader(model, reader).vec2(index, usedAt);
}

std::vector<uint32_t> readIndexAccessor(const tinygltf::Model& model, int index, const std::string& usedAt,
                                        const GltfReader& reader) {
  return AccessorReader(model, reader).indices(index, usedAt);
}

}  // namespace caustic::gltf
