#include "gltf_reader.h"

#include "input_file.h"
#include "scene_gltf.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>

#include <sys/stat.h>

namespace caustic::gltf {
namespace {

namespace fs = std::filesystem;

// The uri as tinygltf decodes it before opening the file (dlib::urldecode in tiny_gltf.h: '+' is a
// space, "%XY" a byte, a non-hex digit counting as 0), so that the checks here look at the file
// tinygltf reads.
unsigned char hexDigit(unsigned char c) {
  if (c >= '0' && c <= '9') return static_cast<unsigned char>(c - '0');
  if (c >= 'a' && c <= 'f') return static_cast<unsigned char>(c - 'a' + 10);
  if (c >= 'A' && c <= 'F') return static_cast<unsigned char>(c - 'A' + 10);
  return 0;
}

std::string uriDecoded(const std::string& uri) {
  std::string out;
  for (std::size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] == '+') {
      out += ' ';
    } else if (uri[i] == '%' && uri.size() > i + 2) {
      out += char((hexDigit(static_cast<unsigned char>(uri[i + 1])) << 4) | hexDigit(static_cast<unsigned char>(uri[i + 2])));
      i += 2;
    } else {
      out += uri[i];
    }
  }
  return out;
}

// tinygltf's JoinPath.
std::string joinPath(const std::string& folder, const std::string& name) {
  if (folder.empty()) return name;
  return folder.back() == '/' ? folder + name : folder + "/" + name;
}

// "~" and "/" in a JSON pointer token (RFC 6901).
std::string pointerToken(const std::string& key) {
  std::string out;
  for (char c : key) out += c == '~' ? std::string("~0") : c == '/' ? std::string("~1") : std::string(1, c);
  return out;
}

// Refuses arrays and objects nested deeper than kMaxGltfNestingDepth, naming the JSON pointer of
// the first value too deep. A lexical scan: it needs no valid JSON (malformed text is left to
// tinygltf's parser, which stops at the error) and no recursion.
void checkNestingDepth(const std::string& text, const GltfReader& reader) {
  struct Frame {
    bool array;
    std::size_t index = 0;
    std::string key;
  };
  std::vector<Frame> frames;
  bool expectKey = false;
  const auto pointer = [&frames] {
    std::string p;
    for (const Frame& f : frames) p += "/" + (f.array ? std::to_string(f.index) : pointerToken(f.key));
    return p.empty() ? std::string("/") : p;
  };
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '"') {
      std::string token;
      for (++i; i < text.size() && text[i] != '"'; ++i) {
        if (text[i] == '\\' && i + 1 < text.size()) ++i;
        if (token.size() < 200) token += text[i];
      }
      if (expectKey && !frames.empty() && !frames.back().array) frames.back().key = token;
    } else if (c == '{' || c == '[') {
      if (frames.size() >= kMaxGltfNestingDepth)
        reader.fail(pointer(), "arrays and objects nested deeper than " + std::to_string(kMaxGltfNestingDepth) +
                                   " levels (glTF itself needs at most 8; extras are held to the same limit)");
      frames.push_back({c == '[', 0, {}});
      expectKey = c == '{';
    } else if (c == '}' || c == ']') {
      if (!frames.empty()) frames.pop_back();
      expectKey = false;
    } else if (c == ',') {
      if (!frames.empty() && frames.back().array) ++frames.back().index;
      expectKey = !frames.empty() && !frames.back().array;
    } else if (c == ':') {
      expectKey = false;
    }
  }
}

std::string listOf(const std::set<std::string>& names) {
  std::string out;
  for (const std::string& n : names) out += (out.empty() ? "" : ", ") + n;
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
ExternalFiles precheckJson(const std::string& text, const fs::path& baseDir, const GltfReader& reader) {
  ExternalFiles files;
  checkNestingDepth(text, reader);
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded() || !doc.is_object()) return files;  // tinygltf says what is wrong
  if (auto it = doc.find("extensionsRequired"); it != doc.end() && it->is_array()) {
    for (std::size_t i = 0; i < it->size(); ++i) {
      const auto& name = (*it)[i];
      if (name.is_string() && !kSupportedExtensions.count(name.get<std::string>()))
        reader.fail("/extensionsRequired/" + std::to_string(i),
                    "the file requires the extension " + name.dump() + ", which is not supported (supported: " +
                        listOf(kSupportedExtensions) + ")");
    }
  }
  // Sizes, offsets and counts must be integers in [0, 2^64): tinygltf takes a negative number, a
  // fraction or 2^64 and beyond (which the JSON parser holds as a double) for an absent optional
  // member, so a "byteOffset" of 2^64 would silently read from byte 0.
  const auto checkUnsigned = [&](const char* array, std::initializer_list<const char*> keys) {
    const auto it = doc.find(array);
    if (it == doc.end() || !it->is_array()) return;
    for (std::size_t i = 0; i < it->size(); ++i) {
      const auto& item = (*it)[i];
      if (!item.is_object()) continue;
      for (const char* key : keys) {
        const auto v = item.find(key);
        if (v == item.end() || v->is_number_unsigned() || (v->is_number_integer() && v->get<long long>() >= 0)) continue;
        std::string got = v->dump();
        if (got.size() > 40) got = got.substr(0, 40) + "...";
        reader.fail(std::string("/") + array + "/" + std::to_string(i) + "/" + key,
                    "expected an integer in [0, 2^64), got " + got);
      }
    }
  };
  checkUnsigned("accessors", {"bufferView", "byteOffset", "count"});
  checkUnsigned("bufferViews", {"buffer", "byteOffset", "byteLength", "byteStride"});
  checkUnsigned("buffers", {"byteLength"});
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
  const std::string folder = baseDir.string();
  if (auto it = doc.find("buffers"); it != doc.end() && it->is_array()) {
    for (std::size_t i = 0; i < it->size(); ++i) {
      const auto& buffer = (*it)[i];
      if (!buffer.is_object()) continue;
      const auto uri = buffer.find("uri");
      if (uri == buffer.end() || !uri->is_string()) continue;
      const std::string u = uri->get<std::string>();
      if (u.rfind("data:", 0) == 0) continue;
      const std::string file = joinPath(folder, uriDecoded(u));
      const std::string at = "/buffers/" + std::to_string(i) + "/uri";
      // stat, never open: opening a FIFO blocks until someone writes to it.
      struct stat st {};
      if (::stat(file.c_str(), &st) != 0)
        reader.fail(at, "cannot open buffer file '" + file + "': " + std::strerror(errno));
      if (S_ISDIR(st.st_mode)) reader.fail(at, "buffer file '" + file + "' is a folder, not a file");
      if (!S_ISREG(st.st_mode))
        reader.fail(at, "buffer file '" + file +
                            "' is not a regular file (a FIFO, a device or a socket); only regular files are read");
      if (std::uintmax_t(st.st_size) > kMaxGltfFileBytes)
        reader.fail(at, "buffer file '" + file + "' is " + describeBytes(std::uintmax_t(st.st_size)) +
                            ", over the limit of " + describeBytes(kMaxGltfFileBytes));
      files.buffers.push_back(file);
    }
  }
  if (auto it = doc.find("images"); it != doc.end() && it->is_array()) {
    for (const auto& image : *it) {
      if (!image.is_object()) continue;
      const auto uri = image.find("uri");
      if (uri == image.end() || !uri->is_string()) continue;
      const std::string u = uri->get<std::string>();
      if (u.rfind("data:", 0) == 0) continue;
      files.images.push_back(joinPath(folder, uriDecoded(u)));
    }
  }
  return files;
}

namespace {

// The buffer files the precheck accepted, as tinygltf names them (the file's folder joined with
// the decoded uri: the precheck made sure they are there, so tinygltf does not look in ".").
struct FileSystem {
  std::set<std::string> buffers;
};

bool fileExists(const std::string& path, void*) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

std::string expandFilePath(const std::string& path, void*) { return path; }  // no "~" or $VAR expansion

bool readWholeFile(std::vector<unsigned char>* out, std::string* err, const std::string& path, void* user) {
  const FileSystem& fsys = *static_cast<const FileSystem*>(user);
  if (!fsys.buffers.count(path)) {
    // Not a buffer, so an image (in the file's folder or, where it is not there, in "."): never
    // read, textures are ignored and the image loader skips it.
    out->assign(1, 0);
    return true;
  }
  try {
    const std::string bytes = readInputFile(path, kMaxGltfFileBytes, "glTF buffers");
    out->assign(bytes.begin(), bytes.end());
    return true;
  } catch (const InputError& e) {  // tinygltf's callbacks report by return value: the reason goes in *err
    if (err) *err = e.message();
    return false;
  }
}

bool refuseWrite(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
  if (err) *err = "writing is not supported";
  return false;
}

}  // namespace

tinygltf::FsCallbacks fileSystemCallbacks(const ExternalFiles& files) {
  // Kept per thread until the next load on that thread (the callbacks only get a pointer).
  thread_local FileSystem fsys;
  fsys.buffers = std::set<std::string>(files.buffers.begin(), files.buffers.end());
  return tinygltf::FsCallbacks{fileExists, expandFilePath, readWholeFile, refuseWrite, &fsys};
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

  // A float SCALAR accessor (an animation sampler's key times), every element finite.
  std::vector<double> scalars(int index, const std::string& usedAt) const {
    const std::vector<float> f = floats(index, usedAt, TINYGLTF_TYPE_SCALAR, 1, "SCALAR", "(key times in seconds)");
    return std::vector<double>(f.begin(), f.end());
  }

  // A VEC4 accessor of rotations (x, y, z, w): FLOAT, or normalized BYTE, UNSIGNED_BYTE, SHORT or
  // UNSIGNED_SHORT decoded as the glTF 2.0 spec's table of animation sampler outputs (3.11) and
  // 3.6.2.3 "Data Types" say: c / 127 (at least -1), c / 255, c / 32767 (at least -1), c / 65535.
  std::vector<std::array<double, 4>> rotations(int index, const std::string& usedAt) const {
    const std::string at = checkIndex(index, usedAt);
    const tinygltf::Accessor& a = model_.accessors[std::size_t(index)];
    const int type = a.componentType;
    if (a.type != TINYGLTF_TYPE_VEC4 ||
        !(type == TINYGLTF_COMPONENT_TYPE_FLOAT ||
          (a.normalized && (type == TINYGLTF_COMPONENT_TYPE_BYTE || type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
                            type == TINYGLTF_COMPONENT_TYPE_SHORT || type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT))))
      reader_.fail(at, "expected a VEC4 accessor of FLOAT, or of normalized BYTE, UNSIGNED_BYTE, SHORT or UNSIGNED_SHORT, "
                       "as " + usedAt + " needs (rotations as quaternions x, y, z, w)");
    std::vector<std::array<double, 4>> out(a.count);
    if (type == TINYGLTF_COMPONENT_TYPE_FLOAT) {
      const std::vector<float> f = floats(index, usedAt, TINYGLTF_TYPE_VEC4, 4, "VEC4", "(rotations as quaternions)");
      for (std::size_t i = 0; i < a.count; ++i) out[i] = {f[4 * i], f[4 * i + 1], f[4 * i + 2], f[4 * i + 3]};
      return out;
    }
    const std::size_t size = type == TINYGLTF_COMPONENT_TYPE_BYTE || type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ? 1 : 2;
    const Span s = span(a, at, 4 * size);
    for (std::size_t i = 0; i < a.count; ++i) {
      for (std::size_t c = 0; c < 4; ++c) {
        const unsigned char* p = s.data + i * s.stride + c * size;
        double v = 0.0;
        if (type == TINYGLTF_COMPONENT_TYPE_BYTE) v = std::max(double(int8_t(p[0])) / 127.0, -1.0);
        else if (type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE) v = double(p[0]) / 255.0;
        else if (type == TINYGLTF_COMPONENT_TYPE_SHORT) { int16_t x; std::memcpy(&x, p, 2); v = std::max(double(x) / 32767.0, -1.0); }
        else { uint16_t x; std::memcpy(&x, p, 2); v = double(x) / 65535.0; }
        out[i][c] = v;
      }
    }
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
    // Overflow-checked throughout (offsets and counts are 64-bit numbers from the file, up to
    // 2^64 - 1): every comparison is of the form "offset > size || length > size - offset".
    const uint64_t bufferBytes = data.size();
    if (uint64_t(view.byteOffset) > bufferBytes)
      reader_.fail(viewAt + "/byteOffset", "byte " + std::to_string(view.byteOffset) + " is past the end of buffer " +
                                               std::to_string(view.buffer) + " (" + std::to_string(bufferBytes) + " bytes)");
    if (uint64_t(view.byteLength) > bufferBytes - uint64_t(view.byteOffset))
      reader_.fail(viewAt + "/byteLength", "the view (" + std::to_string(view.byteLength) + " bytes from byte " +
                                               std::to_string(view.byteOffset) + ") does not fit in buffer " +
                                               std::to_string(view.buffer) + " (" + std::to_string(bufferBytes) + " bytes)");
    const uint64_t viewBytes = view.byteLength;
    if (uint64_t(a.byteOffset) > viewBytes || uint64_t(elementBytes) > viewBytes - uint64_t(a.byteOffset))
      reader_.fail(at + "/byteOffset", "an element at byte " + std::to_string(a.byteOffset) +
                                           " does not fit in the buffer view's " + std::to_string(viewBytes) + " bytes");
    // The last element starts (count - 1) strides after the first, and must end inside the view.
    const uint64_t room = viewBytes - uint64_t(a.byteOffset) - uint64_t(elementBytes);
    if (uint64_t(a.count) - 1 > room / uint64_t(stride))
      reader_.fail(at + "/count", std::to_string(a.count) + " elements from byte " + std::to_string(a.byteOffset) +
                                      " do not fit in the buffer view's " + std::to_string(viewBytes) + " bytes");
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

std::vector<double> readScalarAccessor(const tinygltf::Model& model, int index, const std::string& usedAt, const GltfReader& reader) {
  return AccessorReader(model, reader).scalars(index, usedAt);
}

std::vector<std::array<double, 4>> readRotationAccessor(const tinygltf::Model& model, int index, const std::string& usedAt,
                                                        const GltfReader& reader) {
  return AccessorReader(model, reader).rotations(index, usedAt);
}

}  // namespace caustic::gltf
