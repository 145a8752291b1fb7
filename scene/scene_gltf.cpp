// glTF 2.0 scenes (https://registry.khronos.org/glTF/specs/2.0/glTF-2.0.html) into the scene model,
// read with tinygltf (Debian's libtinygltf: the shared library, built with its own stb_image and
// nlohmann-json; images are never decoded here, see the image loader below). The format and the
// mapping are documented in docs/scene-format.md, "glTF 2.0 scenes"; units and axes in
// gltf_units.h.
//
// Mapped (spec sections in brackets):
//   scene (defaultScene, else scene 0) and its node trees [3.5, 3.5.3] -> world transforms, then
//       +Y up -> +Z up;
//   mesh primitives of mode TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN [3.7.2.1] with POSITION (float
//       VEC3) and optional NORMAL and indices [3.7.2.1, 3.6.2] -> world-space triangle meshes;
//   materials [3.9.2]: KHR_materials_transmission transmissionFactor > 0 -> dielectric with
//       KHR_materials_ior ior (1.5 when absent, as that extension defines), and
//       KHR_materials_dispersion's dispersion as the Abbe number 20 / dispersion; metallicFactor 1 and
//       roughnessFactor 0 -> mirror, reflectance = baseColorFactor rgb; otherwise diffuse, albedo =
//       baseColorFactor rgb. A primitive without material gets the spec's default material
//       [3.9.6], which is diffuse with albedo 1;
//   KHR_lights_punctual lights on nodes: point and spot lights (candela / 683 = W/sr, the spot's
//       cone angles as given), directional lights (lux / 683 = W/m^2), spot and directional
//       shining along the node's -Z;
//   the first camera met walking the scene's nodes [3.10] -> the render camera (perspective only).
// Refused with "FILE: /json/pointer: ...": extensionsRequired other than the five above, other
// primitive modes, accessors that are sparse, out of range, of the wrong type or non-finite,
// buffer files that cannot be read, node graphs that are not trees, a scene without a triangle
// or a light. Everything else that changes the look (textures, emission, alpha, partial
// metallic, rough transmission, other extensions, skins, morph targets) is ignored with one
// warning per kind. Animations of node translation, rotation and scale are sampled at the
// scene's frame time when one is given (caustic-bake --frames; gltf_animation.h), and ignored
// with a warning (the rest pose) otherwise.
#include "scene_gltf.h"

#include "errors.h"
#include "gltf_animation.h"
#include "gltf_reader.h"
#include "gltf_units.h"
#include "input_file.h"

#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

namespace caustic {
namespace {

using gltf::GltfReader;
using gltf::kSupportedExtensions;
using gltf::readIndexAccessor;
using gltf::readVec3Accessor;

namespace fs = std::filesystem;

constexpr double kSingularDeterminant = 1e-12;  // as scene_json.cpp, relative to (max |a_ij|)^3
constexpr double kMaxRadiometric = 1e30;        // as scene_json.cpp (W/sr, colour weights)
constexpr std::size_t kMaxNodeDepth = 1024;     // deeper node trees are refused (no exporter writes them)
constexpr std::size_t kMaxErrorChars = 600;     // tinygltf's own message, cut after this



std::string num(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}


Rgb rgbOf(const std::vector<double>& v, Rgb fallback) {
  return v.size() >= 3 ? Rgb(v[0], v[1], v[2]) : fallback;
}

bool hasTexture(const tinygltf::Material& m) {
  return m.pbrMetallicRoughness.baseColorTexture.index >= 0 || m.pbrMetallicRoughness.metallicRoughnessTexture.index >= 0 ||
         m.normalTexture.index >= 0 || m.occlusionTexture.index >= 0 || m.emissiveTexture.index >= 0;
}

double extensionNumber(const tinygltf::ExtensionMap& extensions, const std::string& extension, const std::string& key,
                       double fallback) {
  const auto it = extensions.find(extension);
  if (it == extensions.end() || !it->second.IsObject() || !it->second.Has(key)) return fallback;
  const tinygltf::Value& v = it->second.Get(key);
  return v.IsNumber() || v.IsInt() ? v.GetNumberAsDouble() : std::nan("");
}

Material mapMaterial(const tinygltf::Material& g, std::size_t index, GltfReader& reader) {
  const std::string at = "/materials/" + std::to_string(index);
  Material m;
  m.name = g.name.empty() ? "material" + std::to_string(index) : g.name;
  const auto& pbr = g.pbrMetallicRoughness;
  const Rgb base = rgbOf(pbr.baseColorFactor, Rgb(1.0));
  for (int c = 0; c < 3; ++c)
    if (!(base[c] >= 0.0 && base[c] <= 1.0))
      reader.fail(at + "/pbrMetallicRoughness/baseColorFactor/" + std::to_string(c), "expected a number in [0, 1], got " + num(base[c]));
  const double metallic = pbr.metallicFactor, roughness = pbr.roughnessFactor;
  if (!(metallic >= 0.0 && metallic <= 1.0))
    reader.fail(at + "/pbrMetallicRoughness/metallicFactor", "expected a number in [0, 1], got " + num(metallic));
  if (!(roughness >= 0.0 && roughness <= 1.0))
    reader.fail(at + "/pbrMetallicRoughness/roughnessFactor", "expected a number in [0, 1], got " + num(roughness));
  const double transmission = extensionNumber(g.extensions, "KHR_materials_transmission", "transmissionFactor", 0.0);
  if (!(transmission >= 0.0 && transmission <= 1.0))
    reader.fail(at + "/extensions/KHR_materials_transmission/transmissionFactor", "expected a number in [0, 1]");
  const double ior = extensionNumber(g.extensions, "KHR_materials_ior", "ior", 1.5);
  if (!(ior > 0.0) || !std::isfinite(ior))
    reader.fail(at + "/extensions/KHR_materials_ior/ior", "expected a number > 0 (index of refraction), got " + num(ior));

  if (hasTexture(g)) reader.warn("texture", at, "textures are ignored (only the factors are used)");
  if (rgbOf(g.emissiveFactor, Rgb(0.0)) != Rgb(0.0)) reader.warn("emission", at + "/emissiveFactor", "emission is ignored");
  if (!g.alphaMode.empty() && g.alphaMode != "OPAQUE") reader.warn("alpha", at + "/alphaMode", "alpha modes are ignored (opaque)");
  for (const auto& [name, value] : g.extensions)
    if (!kSupportedExtensions.count(name))
      // The same kind as the extensionsUsed entry below: one line per ignored extension, not two.
      reader.warn("extension " + name, at + "/extensions/" + name, "the material extension " + name + " is ignored");

  if (transmission > 0.0) {
    m.kind = MaterialKind::Dielectric;
    m.ior = ior;
    // KHR_materials_volume: attenuationColor (default white) and attenuationDistance (default
    // infinity) are the scene's attenuation colour and distance one to one; thicknessFactor is
    // for renderers without the volume's geometry and is not needed here.
    if (const auto vol = g.extensions.find("KHR_materials_volume"); vol != g.extensions.end() && vol->second.IsObject()) {
      const std::string volAt = at + "/extensions/KHR_materials_volume";
      m.attenuationDistance = extensionNumber(g.extensions, "KHR_materials_volume", "attenuationDistance",
                                              std::numeric_limits<double>::infinity());
      if (!(m.attenuationDistance > 0.0))
        reader.fail(volAt + "/attenuationDistance", "expected a number > 0, got " + num(m.attenuationDistance));
      if (vol->second.Has("attenuationColor")) {
        const tinygltf::Value& c = vol->second.Get("attenuationColor");
        if (!c.IsArray() || c.ArrayLen() != 3) reader.fail(volAt + "/attenuationColor", "expected an array of 3 numbers");
        for (int k = 0; k < 3; ++k) {
          const tinygltf::Value& e = c.Get(k);
          const double x = e.IsNumber() || e.IsInt() ? e.GetNumberAsDouble() : std::nan("");
          if (!(x > 0.0 && x <= 1.0))
            reader.fail(volAt + "/attenuationColor/" + std::to_string(k), "expected a number in (0, 1], got " + num(x));
          m.attenuationColour[k] = x;
        }
      }
    }
    // KHR_materials_dispersion: dispersion = 20 / V_d (0: none), the Abbe model of
    // scene/dispersion.h with n_d = the ior, one to one.
    const double dispersion = extensionNumber(g.extensions, "KHR_materials_dispersion", "dispersion", 0.0);
    if (!(dispersion >= 0.0 && dispersion <= 20.0))
      reader.fail(at + "/extensions/KHR_materials_dispersion/dispersion", "expected a number in [0, 20] (20 / V_d), got " + num(dispersion));
    if (dispersion > 0.0) {
      if (!(ior > 1.0))
        reader.fail(at + "/extensions/KHR_materials_ior/ior", "expected an ior > 1 for a dispersive material, got " + num(ior));
      m.dispersion.model = Dispersion::Model::Abbe;
      m.dispersion.nd = ior;
      m.dispersion.abbe = 20.0 / dispersion;
    }
    if (transmission < 1.0)
      reader.warn("partial transmission", at + "/extensions/KHR_materials_transmission/transmissionFactor",
                  "a transmission factor in (0, 1) is treated as 1 (a clear dielectric)");
    if (roughness > 0.0)
      reader.warn("rough transmission", at + "/pbrMetallicRoughness/roughnessFactor",
                  "roughness is ignored for transmissive materials (smooth dielectric)");
  } else if (metallic == 1.0 && roughness == 0.0) {
    m.kind = MaterialKind::Mirror;
    m.reflectance = base;
  } else {
    m.kind = MaterialKind::Diffuse;
    m.albedo = base;
    if (metallic > 0.0)
      reader.warn("metallic diffuse", at + "/pbrMetallicRoughness",
                  "metallic surfaces other than metallicFactor 1 with roughnessFactor 0 (a mirror) are treated as diffuse");
  }
  return m;
}

// The spec's default material (3.9.6): base colour 1, metallic 1, roughness 1; diffuse here.
Material defaultMaterial() {
  Material m;
  m.name = "glTF default material";
  m.kind = MaterialKind::Diffuse;
  m.albedo = Rgb(1.0);
  return m;
}

// The node's local matrix; `pose` replaces the translation, rotation or scale it animates.
Mat4 localMatrix(const tinygltf::Node& node, const std::string& at, const GltfReader& reader, const gltf::AnimatedTrs* pose) {
  if (!node.matrix.empty()) {
    if (node.matrix.size() != 16) reader.fail(at + "/matrix", "expected 16 numbers");
    std::array<double, 16> m;
    for (int i = 0; i < 16; ++i) {
      m[i] = node.matrix[i];
      if (!std::isfinite(m[i])) reader.fail(at + "/matrix/" + std::to_string(i), "expected a finite number");
    }
    if (m[3] != 0.0 || m[7] != 0.0 || m[11] != 0.0 || m[15] != 1.0)
      reader.fail(at + "/matrix", "expected an affine transform (last row 0, 0, 0, 1; glTF 2.0 spec 3.5.3)");
    return gltf::matrixFromColumnMajor(m);
  }
  auto vec = [&](const std::vector<double>& v, std::size_t n, const char* key, double fallback) {
    std::array<double, 4> out{fallback, fallback, fallback, fallback};
    if (v.empty()) return out;
    if (v.size() != n) reader.fail(at + "/" + key, "expected " + std::to_string(n) + " numbers");
    for (std::size_t i = 0; i < n; ++i) {
      if (!std::isfinite(v[i])) reader.fail(at + "/" + key + "/" + std::to_string(i), "expected a finite number");
      out[i] = v[i];
    }
    return out;
  };
  const auto t = vec(node.translation, 3, "translation", 0.0);
  auto r = vec(node.rotation, 4, "rotation", 0.0);
  if (node.rotation.empty()) r[3] = 1.0;
  if (!(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3] > 0.0)) reader.fail(at + "/rotation", "expected a unit quaternion");
  const auto s = vec(node.scale, 3, "scale", 1.0);
  Vec3 translation(t[0], t[1], t[2]), scale(s[0], s[1], s[2]);
  if (pose && pose->translation) translation = *pose->translation;
  if (pose && pose->rotation) r = *pose->rotation;
  if (pose && pose->scale) scale = *pose->scale;
  return gltf::matrixFromTrs(translation, r, scale);
}

// Triangles of a primitive (3.7.2.1, "mode"), as vertex indices.
std::vector<std::array<uint32_t, 3>> triangulate(const std::vector<uint32_t>& idx, int mode, const std::string& at,
                                                 const GltfReader& reader) {
  std::vector<std::array<uint32_t, 3>> tris;
  const std::size_t n = idx.size();
  if (mode == TINYGLTF_MODE_TRIANGLES) {
    if (n % 3 != 0) reader.fail(at, std::to_string(n) + " vertices are not a whole number of triangles");
    for (std::size_t i = 0; i + 2 < n; i += 3) tris.push_back({idx[i], idx[i + 1], idx[i + 2]});
  } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
    for (std::size_t i = 0; i + 2 < n; ++i)
      tris.push_back(i % 2 == 0 ? std::array<uint32_t, 3>{idx[i], idx[i + 1], idx[i + 2]}
                                : std::array<uint32_t, 3>{idx[i + 1], idx[i], idx[i + 2]});
  } else {  // TRIANGLE_FAN
    for (std::size_t i = 1; i + 1 < n; ++i) tris.push_back({idx[0], idx[i], idx[i + 1]});
  }
  return tris;
}

// Moves an object-space mesh into the scene (positions by `toScene`, normals by its inverse
// transpose, winding reversed where it flips handedness: glTF 2.0 spec 3.7.2.1, "When a mesh
// primitive uses any triangle-based topology, the determinant of the node's global transform
// defines the winding order"), then drops zero-area triangles and unused vertices.
void meshToScene(TriangleMesh& mesh, const Mat4& toScene, const std::string& at, const GltfReader& reader) {
  for (Vec3& p : mesh.positions) {
    p = toScene.transform(p);
    if (!isFinite(p)) reader.fail(at, "a vertex is not finite after the node transforms");
  }
  if (!mesh.normals.empty()) {
    const Mat4 normalToScene = toScene.inverse().transpose();
    for (Vec3& n : mesh.normals) {
      const Vec3 w = normalToScene.transform3x3(n);
      const double length = w.length();
      if (!(length > 0.0) || !std::isfinite(length)) reader.fail(at, "a vertex normal is zero or not finite");
      n = w / length;
    }
  }
  if (toScene.det() < 0.0)
    for (auto& t : mesh.triangles) std::swap(t[1], t[2]);
  if (!dropDegenerateTriangles(mesh)) reader.fail(at, "a triangle's area overflows");
}

class SceneBuilder {
 public:
  // `poses`: the animated nodes' translation, rotation and scale at the frame (null: the rest pose).
  SceneBuilder(const tinygltf::Model& model, GltfReader& reader, const gltf::NodePoses* poses)
      : model_(model), reader_(reader), poses_(poses) {}

  Scene build() {
    checkLights();
    for (std::size_t i = 0; i < model_.materials.size(); ++i) scene_.materials.push_back(mapMaterial(model_.materials[i], i, reader_));
    warnIgnoredTopLevel();

    std::string sceneAt;
    std::vector<int> roots;
    if (!model_.scenes.empty()) {
      const int s = model_.defaultScene >= 0 ? model_.defaultScene : 0;
      if (std::size_t(s) >= model_.scenes.size()) reader_.fail("/scene", "scene index " + std::to_string(s) + " is out of range");
      sceneAt = "/scenes/" + std::to_string(s);
      roots = model_.scenes[std::size_t(s)].nodes;
    } else {  // no scenes: every node that is no node's child (3.5: the file is a library then)
      sceneAt = "/nodes";
      std::vector<bool> child(model_.nodes.size(), false);
      for (const auto& n : model_.nodes)
        for (int c : n.children)
          if (c >= 0 && std::size_t(c) < child.size()) child[std::size_t(c)] = true;
      for (std::size_t i = 0; i < child.size(); ++i)
        if (!child[i]) roots.push_back(int(i));
    }
    visited_.assign(model_.nodes.size(), false);
    for (std::size_t r = 0; r < roots.size(); ++r)
      visit(roots[r], Mat4::identity(), sceneAt + "/nodes/" + std::to_string(r), 0);

    if (scene_.shapes.empty())
      reader_.fail(sceneAt, "the scene has no triangle mesh with a triangle of non-zero area (a node with a mesh is needed)");
    if (scene_.lights.empty())
      reader_.fail(sceneAt, "the scene has no light (a node with a KHR_lights_punctual light is needed; from Blender, tick Include > Data > Punctual Lights in the glTF exporter)");
    if (!cameraFound_) scene_.camera = defaultCamera(scene_.geometryBounds());
    scene_.sourceUpAxis = "y";
    scene_.axisConversion = "(x, y, z)_gltf -> (x, -z, y)";
    return std::move(scene_);
  }

 private:
  void checkLights() {
    for (std::size_t i = 0; i < model_.lights.size(); ++i) {
      const tinygltf::Light& l = model_.lights[i];
      const std::string at = "/extensions/KHR_lights_punctual/lights/" + std::to_string(i);
      if (l.type != "point" && l.type != "spot" && l.type != "directional")
        reader_.fail(at + "/type", "expected \"point\", \"spot\" or \"directional\", got \"" + l.type + "\"");
      if (!(l.intensity >= 0.0) || gltf::candelaToWattsPerSr(l.intensity) > kMaxRadiometric)
        reader_.fail(at + "/intensity", std::string("expected a number in [0, 6.83e32] (") +
                                            (l.type == "directional" ? "lux" : "candela") + "), got " + num(l.intensity));
      if (l.type == "spot") {
        // KHR_lights_punctual: 0 <= innerConeAngle < outerConeAngle <= pi/2.
        const double inner = l.spot.innerConeAngle, outer = l.spot.outerConeAngle;
        if (!(outer > 0.0 && outer <= M_PI / 2.0))
          reader_.fail(at + "/spot/outerConeAngle", "expected a number in (0, pi/2] (radians), got " + num(outer));
        if (!(inner >= 0.0 && inner < outer))
          reader_.fail(at + "/spot/innerConeAngle", "expected a number in [0, outerConeAngle) (radians), got " + num(inner));
      }
      const Rgb colour = rgbOf(l.color, Rgb(1.0));
      for (int c = 0; c < 3; ++c)
        if (!(colour[c] >= 0.0 && colour[c] <= 1.0))
          reader_.fail(at + "/color/" + std::to_string(c), "expected a number in [0, 1], got " + num(colour[c]));
      if (l.range > 0.0) reader_.warn("light range", at + "/range", "light ranges are ignored (inverse-square falloff everywhere)");
    }
  }

  void warnIgnoredTopLevel() {
    for (std::size_t i = 0; i < model_.extensionsUsed.size(); ++i) {
      const std::string& e = model_.extensionsUsed[i];
      if (!kSupportedExtensions.count(e))
        reader_.warn("extension " + e, "/extensionsUsed/" + std::to_string(i), "the extension " + e + " is ignored");
    }
    if (!model_.animations.empty() && !poses_)
      reader_.warn("animation", "/animations",
                   "animations are ignored here (the rest pose is used; caustic-bake --frames bakes them)");
    if (!model_.skins.empty()) reader_.warn("skin", "/skins", "skins are ignored (the rest pose is used)");
  }

  void visit(int index, const Mat4& parent, const std::string& from, std::size_t depth) {
    if (index < 0 || std::size_t(index) >= model_.nodes.size())
      reader_.fail(from, "node index " + std::to_string(index) + " is out of range (the file has " +
                             std::to_string(model_.nodes.size()) + " nodes)");
    const std::string at = "/nodes/" + std::to_string(index);
    if (visited_[std::size_t(index)])
      reader_.fail(at, "the node is reached twice (from " + from +
                           "): nodes must form disjoint trees (glTF 2.0 spec 3.5.3), a node has at most one parent and is in one scene tree");
    if (depth > kMaxNodeDepth) reader_.fail(at, "the node tree is deeper than " + std::to_string(kMaxNodeDepth) + " levels");
    visited_[std::size_t(index)] = true;
    const tinygltf::Node& node = model_.nodes[std::size_t(index)];
    const gltf::AnimatedTrs* pose = nullptr;
    if (poses_)
      if (const auto it = poses_->find(index); it != poses_->end()) pose = &it->second;
    const Mat4 global = gltf::composeNode(parent, localMatrix(node, at, reader_, pose));
    const Mat4 toScene = global * gltf::yUpToZUp();

    if (node.mesh >= 0) addMesh(node, toScene, at);
    if (node.camera >= 0 && !cameraFound_) addCamera(node, toScene, at);
    if (const auto it = node.extensions.find("KHR_lights_punctual"); it != node.extensions.end()) addLight(it->second, toScene, at);
    if (!node.weights.empty()) reader_.warn("morph", at + "/weights", "morph targets are ignored");
    for (std::size_t c = 0; c < node.children.size(); ++c)
      visit(node.children[c], global, at + "/children/" + std::to_string(c), depth + 1);
  }

  void addMesh(const tinygltf::Node& node, const Mat4& toScene, const std::string& nodeAt) {
    if (std::size_t(node.mesh) >= model_.meshes.size()) reader_.fail(nodeAt + "/mesh", "mesh index " + std::to_string(node.mesh) + " is out of range");
    double scale = 0.0;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) scale = std::max(scale, std::abs(toScene(r, c)));
    if (!(std::abs(toScene.det()) > kSingularDeterminant * scale * scale * scale))
      reader_.fail(nodeAt, "the node's global transform is singular (a mesh needs an invertible transform)");
    const tinygltf::Mesh& mesh = model_.meshes[std::size_t(node.mesh)];
    const std::string meshAt = "/meshes/" + std::to_string(node.mesh);
    for (std::size_t p = 0; p < mesh.primitives.size(); ++p) {
      const tinygltf::Primitive& prim = mesh.primitives[p];
      const std::string at = meshAt + "/primitives/" + std::to_string(p);
      const int mode = prim.mode < 0 ? TINYGLTF_MODE_TRIANGLES : prim.mode;
      if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP && mode != TINYGLTF_MODE_TRIANGLE_FAN)
        reader_.fail(at + "/mode", "mode " + std::to_string(mode) +
                                       " is not a triangle mode (points and lines are not surfaces; expected 4 TRIANGLES, 5 "
                                       "TRIANGLE_STRIP or 6 TRIANGLE_FAN)");
      const auto pos = prim.attributes.find("POSITION");
      if (pos == prim.attributes.end()) reader_.fail(at + "/attributes", "expected a POSITION attribute");
      TriangleMesh m;
      m.positions = readVec3Accessor(model_, pos->second, at + "/attributes/POSITION", reader_);
      if (const auto nrm = prim.attributes.find("NORMAL"); nrm != prim.attributes.end()) {
        m.normals = readVec3Accessor(model_, nrm->second, at + "/attributes/NORMAL", reader_);
        if (m.normals.size() != m.positions.size())
          reader_.fail(at + "/attributes/NORMAL", std::to_string(m.normals.size()) + " normals for " +
                                                      std::to_string(m.positions.size()) + " positions");
        for (const Vec3& n : m.normals)
          if (!(n.length() > 0.0)) reader_.fail("/accessors/" + std::to_string(nrm->second), "a vertex normal has zero length");
      }
      if (const auto uv = prim.attributes.find("TEXCOORD_0"); uv != prim.attributes.end()) {
        m.uvs = readVec2Accessor(model_, uv->second, at + "/attributes/TEXCOORD_0", reader_);
        if (m.uvs.size() != m.positions.size())
          reader_.fail(at + "/attributes/TEXCOORD_0", std::to_string(m.uvs.size()) + " texture coordinates for " +
                                                          std::to_string(m.positions.size()) + " positions");
      }
      std::vector<uint32_t> idx;
      if (prim.indices >= 0) {
        idx = readIndexAccessor(model_, prim.indices, at + "/indices", reader_);
        for (std::size_t i = 0; i < idx.size(); ++i)
          if (idx[i] >= m.positions.size())
            reader_.fail("/accessors/" + std::to_string(prim.indices), "index " + std::to_string(idx[i]) + " (element " +
                                                                          std::to_string(i) + ") is out of range: POSITION has " +
                                                                          std::to_string(m.positions.size()) + " vertices");
      } else {
        idx.resize(m.positions.size());
        for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = uint32_t(i);
      }
      m.triangles = triangulate(idx, mode, at, reader_);
      if (!prim.targets.empty()) reader_.warn("morph", at + "/targets", "morph targets are ignored");
      const std::size_t loaded = m.triangles.size();
      meshToScene(m, toScene, at, reader_);
      if (m.triangles.empty()) {
        reader_.warn("degenerate primitive", at, "a primitive whose " + std::to_string(loaded) + " triangles all have zero area is skipped");
        continue;
      }
      Shape shape;
      shape.name = (mesh.name.empty() ? "mesh" + std::to_string(node.mesh) : mesh.name) + "/" + std::to_string(p);
      shape.objectName = node.name;
      shape.kind = ShapeKind::TriangleMesh;
      shape.material = materialIndex(prim.material, at + "/material");
      shape.objectToWorld = toScene;
      shape.worldToObject = toScene.inverse();
      shape.mesh = std::move(m);
      scene_.shapes.push_back(std::move(shape));
    }
  }

  int materialIndex(int gltfMaterial, const std::string& at) {
    if (gltfMaterial >= 0) {
      if (std::size_t(gltfMaterial) >= model_.materials.size())
        reader_.fail(at, "material index " + std::to_string(gltfMaterial) + " is out of range (the file has " +
                             std::to_string(model_.materials.size()) + " materials)");
      return gltfMaterial;
    }
    if (defaultMaterial_ < 0) {
      defaultMaterial_ = int(scene_.materials.size());
      scene_.materials.push_back(defaultMaterial());
    }
    return defaultMaterial_;
  }

  void addCamera(const tinygltf::Node& node, const Mat4& toScene, const std::string& nodeAt) {
    if (std::size_t(node.camera) >= model_.cameras.size()) reader_.fail(nodeAt + "/camera", "camera index out of range");
    const tinygltf::Camera& cam = model_.cameras[std::size_t(node.camera)];
    const std::string at = "/cameras/" + std::to_string(node.camera);
    if (cam.type != "perspective") {
      reader_.warn("orthographic camera", at, "only perspective cameras are used; the default camera is used instead");
      return;
    }
    // 3.10.1: the camera looks along its local -Z with +Y up.
    Camera c;
    c.eye = toScene.transform(Vec3(0.0));
    const Vec3 view = normalized(toScene.transform3x3(Vec3(0.0, 0.0, -1.0)));
    c.up = normalized(toScene.transform3x3(Vec3(0.0, 1.0, 0.0)));
    c.lookAt = c.eye + view;
    if (!isFinite(c.eye) || !(view.length() > 0.5) || !(view.cross(c.up).length() > 1e-9))
      reader_.fail(nodeAt, "the camera's transform is degenerate");
    const double yfovDegrees = cam.perspective.yfov * 180.0 / M_PI;
    if (!(yfovDegrees > 0.0 && yfovDegrees < 180.0))
      reader_.fail(at + "/perspective/yfov", "expected an angle in (0, pi) radians, got " + num(cam.perspective.yfov));
    c.fovYDegrees = yfovDegrees;
    if (cam.perspective.aspectRatio > 0.0) {
      c.height = 512;
      c.width = std::clamp(int(std::lround(512.0 * cam.perspective.aspectRatio)), 1, 32768);
    }
    scene_.camera = c;
    cameraFound_ = true;
  }

  void addLight(const tinygltf::Value& ext, const Mat4& toScene, const std::string& nodeAt) {
    const std::string at = nodeAt + "/extensions/KHR_lights_punctual/light";
    if (!ext.IsObject() || !ext.Has("light") || !(ext.Get("light").IsInt() || ext.Get("light").IsNumber()))
      reader_.fail(at, "expected a light index");
    const int index = ext.Get("light").GetNumberAsInt();
    if (index < 0 || std::size_t(index) >= model_.lights.size())
      reader_.fail(at, "light index " + std::to_string(index) + " is out of range (the file has " +
                           std::to_string(model_.lights.size()) + " lights)");
    const tinygltf::Light& l = model_.lights[std::size_t(index)];
    Light light;
    light.name = l.name.empty() ? "light" + std::to_string(index) : l.name;
    light.type = l.type == "spot" ? LightType::Spot : l.type == "directional" ? LightType::Directional : LightType::Point;
    light.position = toScene.transform(Vec3(0.0));
    if (!isFinite(light.position)) reader_.fail(nodeAt, "the light's position is not finite");
    // Spot and directional lights shine along the node's local -Z (KHR_lights_punctual).
    const Vec3 axis = toScene.transform(Vec3(0.0, 0.0, -1.0)) - light.position;
    if (light.type != LightType::Point) {
      if (!(axis.length() > 0.0) || !isFinite(axis)) reader_.fail(nodeAt, "the light's direction (the node's -Z) is zero or not finite");
      light.direction = normalized(axis);
    }
    light.intensity = light.isDirectional() ? gltf::luxToWattsPerSquareMetre(l.intensity) : gltf::candelaToWattsPerSr(l.intensity);
    if (light.type == LightType::Spot) {
      light.innerConeRadians = l.spot.innerConeAngle;
      light.outerConeRadians = l.spot.outerConeAngle;
      light.coneWidthFloor = Light::kGltfConeWidthFloor;  // the extension's falloff, clamp included
    }
    light.colour = rgbOf(l.color, Rgb(1.0));
    scene_.lights.push_back(light);
  }

  // Looks at the centre of the bounds from the -Y side and above, far enough for the bounding
  // sphere to fit the default 40-degree field of view.
  static Camera defaultCamera(const Bounds& b) {
    Camera c;
    const Vec3 centre = (b.min + b.max) * 0.5;
    const double radius = std::max(0.5 * (b.max - b.min).length(), 1e-3);
    const double distance = 1.1 * radius / std::sin(0.5 * c.fovYDegrees * M_PI / 180.0);
    c.lookAt = centre;
    c.eye = centre + normalized(Vec3(0.0, -1.0, 0.6)) * distance;
    c.up = Vec3(0.0, 0.0, 1.0);
    return c;
  }

  const tinygltf::Model& model_;
  GltfReader& reader_;
  const gltf::NodePoses* poses_;
  Scene scene_;
  std::vector<bool> visited_;
  int defaultMaterial_ = -1;
  bool cameraFound_ = false;
};

// Images are never used (textures are ignored): accept them without decoding (and, for files,
// without reading them: gltf::fileSystemCallbacks hands tinygltf a placeholder byte).
bool skipImage(tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int, void*) {
  return true;
}

std::string firstLines(const std::string& text) {
  std::string s = text;
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  for (char& ch : s)
    if (ch == '\n') ch = ';';
  return s.size() > kMaxErrorChars ? s.substr(0, kMaxErrorChars) + "..." : s;
}

}  // namespace

BakeSettings defaultBakeSettings(const Bounds& geometry) {
  BakeSettings b;
  b.autoBounds = true;
  double extent = 0.0;
  if (geometry.hasPoints())
    for (int a = 0; a < 3; ++a) extent = std::max(extent, geometry.max[a] - geometry.min[a]);
  b.voxelSize = std::max(extent / kDefaultVoxelsAcross, kMinVoxelSize);
  // Each light's maximum light-image level from the voxel size (issue 30, item 1): a uniform
  // light image (level 0) left a Blender sphere's caustic 26% off a fine bake, faceted.
  b.quality = LightImageQuality::Default;
  return b;
}

Scene parseGltfScene(const std::string& bytes, const std::string& sourceName, std::vector<std::string>* warnings,
                     const SceneFrame* frame) {
  GltfReader reader(sourceName, warnings);
  const fs::path folder = fs::path(sourceName).parent_path();
  const fs::path baseDir = folder.empty() ? fs::path(".") : folder;
  const bool binary = bytes.size() >= 4 && bytes.compare(0, 4, "glTF") == 0;
  if (bytes.size() > std::numeric_limits<unsigned int>::max())
    throw InputError(FileLoc{sourceName}, "the file is too large for tinygltf (4 GiB)");
  const gltf::ExternalFiles external = gltf::precheckJson(gltf::jsonText(bytes, binary), baseDir, reader);

  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(skipImage, nullptr);
  loader.SetFsCallbacks(gltf::fileSystemCallbacks(external));
  tinygltf::Model model;
  std::string err, warn;
  const bool ok = binary ? loader.LoadBinaryFromMemory(&model, &err, &warn, reinterpret_cast<const unsigned char*>(bytes.data()),
                                                       unsigned(bytes.size()), baseDir.string())
                         : loader.LoadASCIIFromString(&model, &err, &warn, bytes.data(), unsigned(bytes.size()), baseDir.string());
  if (!ok || !err.empty())
    throw InputError(FileLoc{sourceName}, std::string("not a valid glTF 2.0 ") + (binary ? "binary (.glb)" : "file") + ": " +
                     (err.empty() ? std::string("tinygltf could not load it") : firstLines(err)));
  if (!warn.empty()) reader.warn("tinygltf", "/", "tinygltf: " + firstLines(warn));

  Scene scene;
  if (frame && !model.animations.empty()) {
    const gltf::NodePoses poses = gltf::sampleAnimations(gltf::readAnimationChannels(model, reader), frame->timeSeconds);
    scene = SceneBuilder(model, reader, &poses).build();
  } else {
    scene = SceneBuilder(model, reader, nullptr).build();
  }
  // The default voxel size comes from the rest pose (the nodes' own transforms), the same at every
  // frame: the frames of a sequence share one voxel lattice.
  Bounds restBounds = scene.geometryBounds();
  if (frame && !model.animations.empty()) {
    GltfReader quiet(sourceName, nullptr);
    restBounds = SceneBuilder(model, quiet, nullptr).build().geometryBounds();
  }
  scene.frame = frame ? std::optional<SceneFrame>(*frame) : std::nullopt;
  scene.sourcePath = sourceName;
  scene.inputFiles = {sourceName};
  for (const auto* files : {&external.buffers, &external.images})
    scene.inputFiles.insert(scene.inputFiles.end(), files->begin(), files->end());
  scene.bake = defaultBakeSettings(restBounds);
  scene.bakeSettingsFromScene = false;
  return scene;
}

Scene loadGltfScene(const std::string& path, std::vector<std::string>* warnings, const SceneFrame* frame) {
  const std::string bytes = readInputFile(path, kMaxGltfFileBytes, "glTF files", {{}, "cannot open glTF file", "glTF file refused"});
  return parseGltfScene(bytes, path, warnings, frame);
}

}  // namespace caustic
