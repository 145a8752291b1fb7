// glTF 2.0 input (issue 15, item 1; scene/scene_gltf.h, scene/gltf_units.h): a glTF scene bakes
// to the same grids as its native JSON twin (same triangles after the +Y-up -> +Z-up change, so
// the deterministic baker gives the same voxels); candela -> W/sr, the axis change and node
// transform composition against closed forms; the material mapping; malformed files give
// InputErrors naming the file and the JSON pointer.
#include "gltf_test_scene.h"

#include "bake_quietly.h"

#include "scene/errors.h"
#include "scene/gltf_units.h"
#include "scene/scene_file.h"
#include "scene/scene_gltf.h"
#include "scene/scene_json.h"
#include "expect_contains.h"

#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <thread>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

namespace caustic {
namespace {

namespace fs = std::filesystem;
using test::GltfQuad;

// The twin: flat_mirror.json's layout with coordinates that floats hold exactly. Native +Z up;
// the glTF has each point (x, y, z) as (x, z, -y).
const char* kNativeTwin = R"({
  "version": 1,
  "lights": [{"name": "key", "position": [0.0, -1.5, 1.25], "intensity": 1.0}],
  "materials": [
    {"name": "floor", "type": "diffuse", "albedo": [0.8, 0.8, 0.8]},
    {"name": "mirror", "type": "mirror", "reflectance": [0.95, 0.95, 0.95]}
  ],
  "shapes": [
    {"name": "floor", "type": "quad", "corner": [-2.0, -2.0, 0.0], "edge1": [4.0, 0.0, 0.0], "edge2": [0.0, 4.0, 0.0], "material": "floor"},
    {"name": "mirror", "type": "quad", "corner": [-0.25, 0.125, 0.5], "edge1": [0.5, 0.0, 0.0], "edge2": [0.0, -0.25, 0.5], "material": "mirror"}
  ],
  "camera": {"eye": [2.6, -2.4, 1.9], "look_at": [0.0, -0.25, 0.35], "fov_y_degrees": 40.0, "width": 64, "height": 48},
  "bake": {
    "bounds": {"min": [-0.85, -0.95, -0.1], "max": [0.85, 0.35, 1.1]},
    "voxel_size": 0.02, "light_image_resolution": 16, "light_image_max_level": 2, "max_specular_events": 4
  }
})";

const std::vector<GltfQuad> kTwinQuads = {
    {{-2.0f, 0.0f, 2.0f}, {4.0f, 0.0f, 0.0f}, {0.0f, 0.0f, -4.0f}},     // floor
    {{-0.25f, 0.5f, -0.125f}, {0.5f, 0.0f, 0.0f}, {0.0f, 0.5f, 0.25f}},  // mirror
};
const char* kTwinMaterials =
    R"({"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1.0], "metallicFactor": 0.0}},
       {"name": "mirror", "pbrMetallicRoughness": {"baseColorFactor": [0.95, 0.95, 0.95, 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.0}})";
// 683 cd = 1 W/sr; at (0, 1.25, 1.5) in glTF axes = (0, -1.5, 1.25) in the scene's.
const char* kTwinLightNode = R"({"translation": [0.0, 1.25, 1.5], "extensions": {"KHR_lights_punctual": {"light": 0}}})";
const char* kTwinLights = R"({"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 683.0, "name": "key"}]}})";

std::string twinGltf() {
  return test::quadGltfJson(kTwinQuads, kTwinMaterials, kTwinLightNode, kTwinLights, test::dataUri(test::quadBuffer(kTwinQuads)),
                            R"(, "extensionsUsed": ["KHR_lights_punctual"])");
}

template <typename GridT, typename Diff>
void expectSameGrid(const GridT& expected, const GridT& actual, const char* name, Diff relativeDifference) {
  ASSERT_EQ(expected.activeVoxelCount(), actual.activeVoxelCount()) << name;
  const auto acc = actual.getConstAccessor();
  std::size_t worst = 0;
  double worstDiff = 0.0;
  std::size_t n = 0;
  for (auto it = expected.cbeginValueOn(); it; ++it, ++n) {
    ASSERT_TRUE(acc.isValueOn(it.getCoord())) << name << " voxel " << it.getCoord() << " inactive in the glTF bake";
    const double d = relativeDifference(*it, acc.getValue(it.getCoord()));
    if (d > worstDiff) worstDiff = d, worst = n;
  }
  EXPECT_LE(worstDiff, 1e-6) << name << ": largest relative difference at active voxel " << worst;
}

TEST(Gltf, BakesTheSameGridsAsItsNativeTwin) {
  const Scene native = parseScene(kNativeTwin, "twin.json");
  Scene gltf = parseGltfScene(twinGltf(), "twin.gltf");
  ASSERT_EQ(gltf.shapes.size(), 2u);
  ASSERT_EQ(gltf.lights.size(), 1u);
  EXPECT_EQ(gltf.lights[0].position, native.lights[0].position);
  EXPECT_EQ(gltf.lights[0].intensityRgb(), native.lights[0].intensityRgb());
  for (std::size_t s = 0; s < 2; ++s) {
    EXPECT_EQ(gltf.shapes[s].mesh.positions, native.shapes[s].mesh.positions) << "shape " << s;
    EXPECT_EQ(gltf.shapes[s].mesh.triangles, native.shapes[s].mesh.triangles) << "shape " << s;
  }
  EXPECT_EQ(gltf.materialOf(1).kind, MaterialKind::Mirror);
  EXPECT_EQ(gltf.materialOf(1).reflectance, native.materialOf(1).reflectance);
  gltf.bake = native.bake;

  const bake::BakeResult a = test::bakeQuietly(native);
  const bake::BakeResult b = test::bakeQuietly(gltf);
  // The mirror's reflection reaches the floor: the comparison is about a real caustic.
  ASSERT_GT(a.fluence->activeVoxelCount(), 1000u);
  float peak = 0.0f;
  for (auto it = a.fluence->cbeginValueOn(); it; ++it) peak = std::max(peak, *it);
  ASSERT_GT(peak, 0.0f);
  const auto relScalar = [](float x, float y) { return std::abs(double(x) - y) / std::max({std::abs(double(x)), std::abs(double(y)), 1e-30}); };
  const auto relVec = [](const openvdb::Vec3f& x, const openvdb::Vec3f& y) {
    return double((x - y).length()) / std::max({double(x.length()), double(y.length()), 1e-30});
  };
  expectSameGrid(*a.fluence, *b.fluence, "fluence", relScalar);
  expectSameGrid(*a.fluenceRgb, *b.fluenceRgb, "fluence_rgb", relVec);
  expectSameGrid(*a.flux, *b.flux, "flux", relVec);
}

TEST(Gltf, BinaryGlbGivesTheSameSceneAsTheGltf) {
  const std::string json = test::quadGltfJson(kTwinQuads, kTwinMaterials, kTwinLightNode, kTwinLights, "");
  const Scene fromGlb = parseGltfScene(test::glb(json, test::quadBuffer(kTwinQuads)), "twin.glb");
  const Scene fromGltf = parseGltfScene(twinGltf(), "twin.gltf");
  ASSERT_EQ(fromGlb.shapes.size(), fromGltf.shapes.size());
  for (std::size_t s = 0; s < fromGlb.shapes.size(); ++s)
    EXPECT_EQ(fromGlb.shapes[s].mesh.positions, fromGltf.shapes[s].mesh.positions);
  EXPECT_EQ(fromGlb.lights[0].position, fromGltf.lights[0].position);
}

TEST(GltfUnits, CandelaToWattsPerSteradianUses683LumensPerWatt) {
  EXPECT_DOUBLE_EQ(gltf::candelaToWattsPerSr(683.0), 1.0);
  EXPECT_DOUBLE_EQ(gltf::candelaToWattsPerSr(1366.0), 2.0);
  EXPECT_DOUBLE_EQ(gltf::candelaToWattsPerSr(0.0), 0.0);
  // Through the loader: 2 * 683 cd with colour (1, 0.5, 0.25) is (2, 1, 0.5) W/sr per band.
  const std::string lights =
      R"({"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 1366.0, "color": [1.0, 0.5, 0.25]}]}})";
  const Scene s = parseGltfScene(test::quadGltfJson({kTwinQuads[0]}, R"({})", kTwinLightNode, lights,
                                                    test::dataUri(test::quadBuffer({kTwinQuads[0]}))),
                                 "light.gltf");
  ASSERT_EQ(s.lights.size(), 1u);
  EXPECT_DOUBLE_EQ(s.lights[0].intensityRgb().r(), 2.0);
  EXPECT_DOUBLE_EQ(s.lights[0].intensityRgb().g(), 1.0);
  EXPECT_DOUBLE_EQ(s.lights[0].intensityRgb().b(), 0.5);
}

TEST(GltfUnits, YUpBecomesZUpByARotationAboutX) {
  EXPECT_EQ(gltf::toSceneAxes(Vec3(1, 2, 3)), Vec3(1, -3, 2));
  EXPECT_EQ(gltf::yUpToZUp().transform(Vec3(1, 2, 3)), Vec3(1, -3, 2));
  EXPECT_DOUBLE_EQ(gltf::yUpToZUp().det(), 1.0);  // a rotation: winding and handedness kept
  // glTF's up (+Y) is the scene's up (+Z); glTF's forward (-Z, a camera's view) is the scene's +Y.
  EXPECT_EQ(gltf::toSceneAxes(Vec3(0, 1, 0)), Vec3(0, 0, 1));
  EXPECT_EQ(gltf::toSceneAxes(Vec3(0, 0, -1)), Vec3(0, 1, 0));
}

TEST(GltfUnits, NodeTransformsComposeParentTimesLocalAsTrs) {
  // Child: scale 2, rotate +90 degrees about +Y (x -> -z), translate (0, 0, 1); parent: translate (1, 0, 0).
  const double h = std::sqrt(0.5);
  const Mat4 child = gltf::matrixFromTrs(Vec3(0, 0, 1), {0.0, h, 0.0, h}, Vec3(2, 2, 2));
  const Mat4 parent = gltf::matrixFromTrs(Vec3(1, 0, 0), {0.0, 0.0, 0.0, 1.0}, Vec3(1, 1, 1));
  const Vec3 p = gltf::composeNode(parent, child).transform(Vec3(1, 0, 0));
  // (1,0,0) -> scale (2,0,0) -> rotate (0,0,-2) -> translate (0,0,-1) -> parent (1,0,-1).
  EXPECT_NEAR(p.x(), 1.0, 1e-12);
  EXPECT_NEAR(p.y(), 0.0, 1e-12);
  EXPECT_NEAR(p.z(), -1.0, 1e-12);
  // The column-major `matrix` form of the same child transform gives the same matrix.
  const std::array<double, 16> columnMajor = {0, 0, -2, 0, 0, 2, 0, 0, 2, 0, 0, 0, 0, 0, 1, 1};
  const Mat4 fromMatrix = gltf::matrixFromColumnMajor(columnMajor);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) EXPECT_NEAR(fromMatrix(r, c), child(r, c), 1e-12) << r << "," << c;

  // Through the loader: a light two levels down the hierarchy (matrix parent, TRS child).
  const std::string nodes =
      R"({"matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0, 1,0,0,1], "children": [2]},
         {"translation": [0, 0, 1], "rotation": [0, 0.7071067811865476, 0, 0.7071067811865476], "scale": [2, 2, 2],
          "children": [3]},
         {"translation": [1, 0, 0], "extensions": {"KHR_lights_punctual": {"light": 0}}})";
  // Only node 1 (after the mesh node) is a scene root: nodes 2 and 3 are its descendants.
  std::string json = test::quadGltfJson({kTwinQuads[0]}, "{}", nodes, kTwinLights, test::dataUri(test::quadBuffer({kTwinQuads[0]})));
  const std::string roots = "\"nodes\": [0,1,2,3]";
  ASSERT_NE(json.find(roots), std::string::npos);
  json.replace(json.find(roots), roots.size(), "\"nodes\": [0,1]");
  const Scene s = parseGltfScene(json, "tree.gltf");
  ASSERT_EQ(s.lights.size(), 1u);
  // glTF (1, 0, -1) as above, in the scene's axes (x, -z, y) = (1, 1, 0).
  EXPECT_NEAR(s.lights[0].position.x(), 1.0, 1e-12);
  EXPECT_NEAR(s.lights[0].position.y(), 1.0, 1e-12);
  EXPECT_NEAR(s.lights[0].position.z(), 0.0, 1e-12);
}

TEST(Gltf, MaterialsMapToDielectricMirrorAndDiffuse) {
  const std::vector<GltfQuad> quads(4, kTwinQuads[1]);
  const std::string materials =
      R"({"extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}, "KHR_materials_ior": {"ior": 1.33}},
          "pbrMetallicRoughness": {"roughnessFactor": 0.0}},
         {"extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}}, "pbrMetallicRoughness": {"roughnessFactor": 0.0}},
         {"pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.8, 0.7, 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.0}},
         {"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.25, 0.125, 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.5}})";
  std::vector<std::string> warnings;
  const Scene s = parseGltfScene(test::quadGltfJson(quads, materials, kTwinLightNode, kTwinLights, test::dataUri(test::quadBuffer(quads))),
                                 "materials.gltf", &warnings);
  ASSERT_EQ(s.shapes.size(), 4u);
  EXPECT_EQ(s.materialOf(0).kind, MaterialKind::Dielectric);
  EXPECT_DOUBLE_EQ(s.materialOf(0).ior, 1.33);
  EXPECT_EQ(s.materialOf(1).kind, MaterialKind::Dielectric);
  EXPECT_DOUBLE_EQ(s.materialOf(1).ior, 1.5);  // KHR_materials_ior absent: 1.5
  EXPECT_EQ(s.materialOf(2).kind, MaterialKind::Mirror);
  EXPECT_EQ(s.materialOf(2).reflectance, Rgb(0.9, 0.8, 0.7));
  EXPECT_EQ(s.materialOf(3).kind, MaterialKind::Diffuse);  // rough metal: diffuse, with a warning
  EXPECT_EQ(s.materialOf(3).albedo, Rgb(0.5, 0.25, 0.125));
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_CONTAINS(warnings[0], "materials.gltf: /materials/3/pbrMetallicRoughness: metallic surfaces");
  EXPECT_FALSE(s.bakeSettingsFromScene);
  EXPECT_EQ(s.sourceUpAxis, "y");
}

TEST(Gltf, BakeSettingsDefaultFromTheSceneSize) {
  const Scene s = parseGltfScene(twinGltf(), "twin.gltf");
  // The floor is 4 wide: 4 / 256 voxels.
  EXPECT_DOUBLE_EQ(s.bake.voxelSize, 4.0 / 256.0);
  EXPECT_TRUE(s.bake.autoBounds);
  EXPECT_EQ(s.bake.lightImageResolution, BakeSettings().lightImageResolution);
}

TEST(Gltf, NormalsFollowTheNodeTransformIntoTheSceneAxes) {
  // One quad with vertex normals +Y (glTF), on a node scaled by 3 and rotated +90 degrees about
  // glTF's +Z: the normal becomes glTF (-1, 0, 0), in scene axes (x, -z, y) = (-1, 0, 0), unit length.
  std::string bytes = test::quadBuffer({kTwinQuads[0]});
  std::string normals;
  for (int k = 0; k < 4; ++k) {
    const float n[3] = {0.0f, 1.0f, 0.0f};
    normals.append(reinterpret_cast<const char*>(n), 12);
  }
  bytes.insert(48, normals);
  const double h = std::sqrt(0.5);
  const std::string json =
      R"({"asset": {"version": "2.0"}, "scenes": [{"nodes": [0, 1]}],
          "nodes": [{"mesh": 0, "scale": [3, 3, 3], "rotation": [0, 0, )" + std::to_string(h) + ", " + std::to_string(h) + R"(]}, )" +
      kTwinLightNode + R"(],
          "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2}]}],
          "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"},
                        {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
                        {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}],
          "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 48},
                          {"buffer": 0, "byteOffset": 96, "byteLength": 12}],
          "buffers": [{"byteLength": 108, "uri": )" + test::dataUri(bytes) + R"(}],
          "extensions": )" + kTwinLights + "}";
  const Scene s = parseGltfScene(json, "normals.gltf");
  ASSERT_EQ(s.shapes.size(), 1u);
  const TriangleMesh& m = s.shapes[0].mesh;
  ASSERT_EQ(m.normals.size(), m.positions.size());
  for (const Vec3& n : m.normals) {
    EXPECT_NEAR(n.x(), -1.0, 1e-6);
    EXPECT_NEAR(n.y(), 0.0, 1e-6);
    EXPECT_NEAR(n.z(), 0.0, 1e-6);
  }
  // The material-less primitive gets the spec's default material: diffuse, albedo 1.
  EXPECT_EQ(s.materialOf(0).kind, MaterialKind::Diffuse);
  EXPECT_EQ(s.materialOf(0).albedo, Rgb(1.0));
}

TEST(Gltf, FirstCameraBecomesTheRenderCamera) {
  // A camera at glTF (0, 1, 5) looking along its -Z: in scene axes at (0, -5, 1) looking along +Y, up +Z.
  const std::string nodes = std::string(kTwinLightNode) + R"(, {"camera": 0, "translation": [0, 1, 5]})";
  const std::string cameras =
      R"(, "cameras": [{"type": "perspective", "perspective": {"yfov": 0.5, "aspectRatio": 2.0, "znear": 0.1}}])";
  const Scene s = parseGltfScene(test::quadGltfJson(kTwinQuads, kTwinMaterials, nodes, kTwinLights,
                                                    test::dataUri(test::quadBuffer(kTwinQuads)), cameras),
                                 "camera.gltf");
  EXPECT_NEAR(s.camera.eye.x(), 0.0, 1e-12);
  EXPECT_NEAR(s.camera.eye.y(), -5.0, 1e-12);
  EXPECT_NEAR(s.camera.eye.z(), 1.0, 1e-12);
  const Vec3 view = normalized(s.camera.lookAt - s.camera.eye);
  EXPECT_NEAR(view.y(), 1.0, 1e-12);
  EXPECT_NEAR(s.camera.up.z(), 1.0, 1e-12);
  EXPECT_NEAR(s.camera.fovYDegrees, 0.5 * 180.0 / M_PI, 1e-12);
  EXPECT_EQ(s.camera.width, 1024);
  EXPECT_EQ(s.camera.height, 512);
}

TEST(Gltf, EachKindOfIgnoredFeatureIsWarnedOnce) {
  const char* textured =
      R"({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0.0}, "emissiveFactor": [1, 0, 0]},
         {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0.0}, "emissiveFactor": [0, 1, 0]})";
  std::vector<std::string> warnings;
  parseGltfScene(test::quadGltfJson(kTwinQuads, textured, kTwinLightNode, kTwinLights, test::dataUri(test::quadBuffer(kTwinQuads))),
                 "textured.gltf", &warnings);
  int texture = 0, emission = 0;
  for (const std::string& w : warnings) {
    texture += w.find("textures are ignored") != std::string::npos;
    emission += w.find("emission is ignored") != std::string::npos;
  }
  EXPECT_EQ(texture, 1);
  EXPECT_EQ(emission, 1);
}

// The message of the InputError that parsing `json` throws ("" if none).
std::string errorOf(const std::string& json, const std::string& name = "bad.gltf") {
  try {
    parseGltfScene(json, name);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

std::string twinWith(const std::string& from, const std::string& to) {
  std::string json = twinGltf();
  const auto at = json.find(from);
  if (at == std::string::npos) return "(pattern not found: " + from + ")";
  return json.replace(at, from.size(), to);
}

TEST(GltfErrors, NameTheFileAndTheJsonPointer) {
  EXPECT_CONTAINS(errorOf(twinWith("\"indices\": 2, \"material\": 1}", "\"indices\": 2, \"material\": 1, \"mode\": 1}")),
                  "bad.gltf: /meshes/1/primitives/0/mode: mode 1 is not a triangle mode");
  EXPECT_CONTAINS(errorOf(twinWith("\"type\": \"point\"", "\"type\": \"spot\", \"spot\": {\"innerConeAngle\": 0.9, \"outerConeAngle\": 0.5}")),
                  "bad.gltf: /extensions/KHR_lights_punctual/lights/0/spot/innerConeAngle: expected a number in [0, outerConeAngle)");
  EXPECT_CONTAINS(errorOf(twinWith("\"type\": \"point\"", "\"type\": \"spot\", \"spot\": {\"outerConeAngle\": 2}")),
                  "bad.gltf: /extensions/KHR_lights_punctual/lights/0/spot/outerConeAngle: expected a number in (0, pi/2]");
  EXPECT_CONTAINS(errorOf(twinWith("\"type\": \"point\"", "\"type\": \"area\"")),
                  "/extensions/KHR_lights_punctual/lights/0/type: expected \"point\", \"spot\" or \"directional\", got \"area\"");
  EXPECT_CONTAINS(errorOf(twinWith("\"attributes\": {\"POSITION\": 1}", "\"attributes\": {\"POSITION\": 7}")),
                  "bad.gltf: /meshes/1/primitives/0/attributes/POSITION: accessor index 7 is out of range");
  EXPECT_CONTAINS(errorOf(twinWith("\"count\": 6", "\"count\": 60")), "bad.gltf: /accessors/2/count: 60 elements");
  EXPECT_CONTAINS(errorOf(twinWith("\"indices\": 2, \"material\": 1}", "\"indices\": 9, \"material\": 1}")),
                  "bad.gltf: /meshes/1/primitives/0/indices: accessor index 9 is out of range");
  EXPECT_CONTAINS(errorOf(twinWith("\"indices\": 2, \"material\": 1}", "\"indices\": 9, \"material\": 1}")),
                  "bad.gltf: /meshes/1/primitives/0/indices: accessor index 9 is out of range");
  EXPECT_CONTAINS(errorOf(twinWith("\"extensionsUsed\"", "\"extensionsRequired\": [\"KHR_draco_mesh_compression\"], \"extensionsUsed\"")),
                  "bad.gltf: /extensionsRequired/0: the file requires the extension \"KHR_draco_mesh_compression\"");
  EXPECT_CONTAINS(errorOf(twinWith(test::dataUri(test::quadBuffer(kTwinQuads)), "\"no_such_buffer.bin\"")),
                  "bad.gltf: /buffers/0/uri: cannot open buffer file");
  EXPECT_CONTAINS(errorOf(twinWith("\"light\": 0", "\"light\": 3")),
                  "bad.gltf: /nodes/2/extensions/KHR_lights_punctual/light: light index 3 is out of range");
  EXPECT_CONTAINS(errorOf(twinWith("\"scenes\": [{\"nodes\": [0,1,2]}]", "\"scenes\": [{\"nodes\": [2]}]")),
                  "bad.gltf: /scenes/0: the scene has no triangle mesh");
  EXPECT_CONTAINS(errorOf(twinWith("{\"mesh\": 0}", "{\"mesh\": 0, \"children\": [0]}")),
                  "bad.gltf: /nodes/0: the node is reached twice");
  EXPECT_CONTAINS(errorOf("{\"asset\": {\"version\": \"2.0\"}, "), "bad.gltf: not a valid glTF 2.0 file");
  EXPECT_CONTAINS(errorOf("glTF\x02\0\0\0", "bad.glb"), "bad.glb: not a valid glTF 2.0 binary");
}

TEST(GltfErrors, SettingsFileAndVoxelSizeOverrideTheDefaults) {
  const fs::path dir = fs::temp_directory_path() / ("caustic_gltf_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path settings = dir / "settings.json";
  {
    std::ofstream(settings) << R"({"voxel_size": 0.05, "light_image_resolution": 8, "max_specular_events": 2})";
  }
  Scene s = parseGltfScene(twinGltf(), "twin.gltf");
  applyBakeOverrides(s, {settings.string(), 0.0});
  EXPECT_DOUBLE_EQ(s.bake.voxelSize, 0.05);
  EXPECT_EQ(s.bake.lightImageResolution, 8);
  applyBakeOverrides(s, {"", 0.03});
  EXPECT_DOUBLE_EQ(s.bake.voxelSize, 0.03);
  {
    std::ofstream(settings) << R"({"voxel_size": 0.05, "light_image_resolution": 8, "max_specular_event": 2})";
  }
  try {
    applyBakeOverrides(s, {settings.string(), 0.0});
    ADD_FAILURE() << "a misspelt key is accepted";
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), settings.string() + ": /max_specular_event: unknown key \"max_specular_event\"");
  }
  fs::remove_all(dir);
}

// Issue 31, item 3: offsets near 2^64 used to wrap around in the bound checks: 2^64 - 12000 read
// before the buffer (SIGSEGV), 2^64 - 1 and a buffer view's 2^64 - 16 baked wrong geometry. Each is
// refused naming the member.
TEST(GltfErrors, OffsetsThatWrapAroundAreRefused) {
  const std::string position0 = "{\"bufferView\": 0, \"componentType\": 5126, \"count\": 4,";
  auto accessorWith = [&](const std::string& members) {
    return twinWith(position0, "{\"bufferView\": 0, " + members + "\"componentType\": 5126, \"count\": 4,");
  };
  EXPECT_CONTAINS(errorOf(twinWith(position0, "{\"bufferView\": 0, \"byteOffset\": 18446744073709539616, \"componentType\": "
                                              "5126, \"count\": 1000,")),
                  "bad.gltf: /accessors/0/byteOffset: an element at byte 18446744073709539616 does not fit in the buffer "
                  "view's 48 bytes");
  EXPECT_CONTAINS(errorOf(accessorWith("\"byteOffset\": 18446744073709551615, ")), "bad.gltf: /accessors/0/byteOffset:");
  EXPECT_CONTAINS(errorOf(accessorWith("\"byteOffset\": 40, ")), "bad.gltf: /accessors/0/byteOffset:");
  EXPECT_CONTAINS(errorOf(accessorWith("\"byteOffset\": 4, ")), "bad.gltf: /accessors/0/count: 4 elements from byte 4");
  EXPECT_CONTAINS(errorOf(twinWith("{\"buffer\": 0, \"byteOffset\": 0, \"byteLength\": 48}",
                                   "{\"buffer\": 0, \"byteOffset\": 18446744073709551600, \"byteLength\": 48}")),
                  "bad.gltf: /bufferViews/0/byteOffset: byte 18446744073709551600 is past the end of buffer 0 (108 bytes)");
  EXPECT_CONTAINS(errorOf(twinWith("{\"buffer\": 0, \"byteOffset\": 0, \"byteLength\": 48}",
                                   "{\"buffer\": 0, \"byteOffset\": 96, \"byteLength\": 18446744073709551600}")),
                  "bad.gltf: /bufferViews/0/byteLength: the view (18446744073709551600 bytes from byte 96) does not fit");
  // tinygltf takes 2^64 and beyond (a double to the JSON parser), a negative number or a fraction
  // for an absent byteOffset, that is 0: refused before it.
  EXPECT_CONTAINS(errorOf(accessorWith("\"byteOffset\": 18446744073709551616, ")),
                  "bad.gltf: /accessors/0/byteOffset: expected an integer in [0, 2^64), got 1.8446744073709552e+19");
  EXPECT_CONTAINS(errorOf(accessorWith("\"byteOffset\": -12, ")), "bad.gltf: /accessors/0/byteOffset: expected an integer in [0, 2^64), got -12");
  EXPECT_CONTAINS(errorOf(twinWith("{\"buffer\": 0, \"byteOffset\": 0, \"byteLength\": 48}", "{\"buffer\": 0, \"byteOffset\": 0.5, \"byteLength\": 48}")),
                  "bad.gltf: /bufferViews/0/byteOffset: expected an integer in [0, 2^64), got 0.5");
  // Offsets that fit still load.
  EXPECT_EQ(errorOf(twinGltf()), "");
}

// Issue 31, item 4: 10^5 nested arrays in asset.extras crashed tinygltf (stack overflow); the
// glTF JSON (and a .glb's JSON chunk) is held to the scene file's 64 levels.
TEST(GltfErrors, DeepNestingIsRefusedBeforeTinygltf) {
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  const std::string gltf = twinWith("\"asset\": {\"version\": \"2.0\"}", "\"asset\": {\"version\": \"2.0\", \"extras\": " + deep + "}");
  const std::string message = errorOf(gltf);
  EXPECT_CONTAINS(message, "bad.gltf: /asset/extras/0/0/0/");
  EXPECT_CONTAINS(message, ": arrays and objects nested deeper than 64 levels");
  EXPECT_CONTAINS(errorOf(test::glb(gltf, ""), "bad.glb"), "bad.glb: /asset/extras/0/0/0/");
  // 64 levels in all are accepted (the document, asset and 62 arrays, extras the first of them).
  const std::string fits = std::string(62, '[') + std::string(62, ']');
  EXPECT_EQ(errorOf(twinWith("\"asset\": {\"version\": \"2.0\"}", "\"asset\": {\"version\": \"2.0\", \"extras\": " + fits + "}")), "");
  const std::string over = std::string(63, '[') + std::string(63, ']');
  EXPECT_CONTAINS(errorOf(twinWith("\"asset\": {\"version\": \"2.0\"}", "\"asset\": {\"version\": \"2.0\", \"extras\": " + over + "}")),
                  "nested deeper than 64 levels");
}

TEST(GltfErrors, TheUnsupportedExtensionMessageListsEverySupportedOne) {
  const std::string message =
      errorOf(twinWith("\"extensionsUsed\"", "\"extensionsRequired\": [\"KHR_texture_basisu\"], \"extensionsUsed\""));
  for (const char* e : {"KHR_lights_punctual", "KHR_materials_transmission", "KHR_materials_ior", "KHR_materials_volume",
                        "KHR_materials_dispersion"})
    EXPECT_CONTAINS(message, e);
}

// Issue 31, items 7 and 8: external files. A buffer that is a FIFO or a folder is refused naming
// the file and /buffers/i/uri (a FIFO used to hang, a folder gave "out of memory"); an image file
// is never opened (textures are ignored): a FIFO there does not block, a huge file is not read.
// Every external file is in Scene::inputFiles (outputs may not overwrite them).
TEST(GltfErrors, ExternalFilesAreStatedNotOpened) {
  const fs::path dir = fs::temp_directory_path() / ("caustic_gltf_external_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string bin = test::quadBuffer(kTwinQuads);
  std::ofstream(dir / "scene.bin", std::ios::binary) << bin;
  const std::string withFile = twinWith(test::dataUri(bin), "\"scene.bin\"");
  const std::string withImage =
      withFile.substr(0, withFile.size() - 1) + ", \"images\": [{\"uri\": \"tex%20fifo.png\"}, {\"uri\": \"huge.png\"}]}";
  ASSERT_EQ(::mkfifo((dir / "tex fifo.png").c_str(), 0600), 0);
  {
    std::ofstream huge(dir / "huge.png", std::ios::binary);
    huge.seekp((std::streamoff(3) << 30) - 1);  // 3 GiB, sparse
    huge.put('\0');
  }
  // Whoever opens the FIFO for reading is let go after a while (so a regression fails, not hangs).
  std::atomic<bool> done{false}, opened{false};
  std::thread watchdog([&] {
    for (int i = 0; i < 300 && !done; ++i) {
      const int fd = ::open((dir / "tex fifo.png").c_str(), O_WRONLY | O_NONBLOCK);
      if (fd >= 0) {
        opened = true;
        ::close(fd);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
  const std::string gltfPath = (dir / "scene.gltf").string();
  std::ofstream(gltfPath) << withImage;
  std::string error;
  Scene scene;
  try {
    scene = loadGltfScene(gltfPath);
  } catch (const InputError& e) {
    error = e.what();
  }
  done = true;
  watchdog.join();
  EXPECT_EQ(error, "");
  EXPECT_FALSE(opened) << "the image FIFO was opened";
  EXPECT_EQ(scene.inputFiles, (std::vector<std::string>{gltfPath, (dir / "scene.bin").string(), (dir / "tex fifo.png").string(),
                                                        (dir / "huge.png").string()}));

  // Buffers: a FIFO, a folder.
  fs::remove(dir / "scene.bin");
  ASSERT_EQ(::mkfifo((dir / "scene.bin").c_str(), 0600), 0);
  EXPECT_CONTAINS(errorOf(withFile, gltfPath), gltfPath + ": /buffers/0/uri: buffer file '" + (dir / "scene.bin").string() +
                                                   "' is not a regular file (a FIFO, a device or a socket)");
  fs::remove(dir / "scene.bin");
  fs::create_directory(dir / "scene.bin");
  EXPECT_CONTAINS(errorOf(withFile, gltfPath), gltfPath + ": /buffers/0/uri: buffer file '" + (dir / "scene.bin").string() +
                                                   "' is a folder, not a file");
  fs::remove_all(dir);
}

}  // namespace
}  // namespace caustic
