// Scene JSON loading (scene/scene_json.h, docs/scene-format.md): values land in the scene model,
// geometry is oriented and transformed as documented, and every bad input gives a message naming
// the file, the place and what was expected.
#include "scene/errors.h"
#include "scene/scene.h"
#include "scene/scene_json.h"
#include "expect_contains.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>

namespace caustic {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

constexpr double kJsonTol = 1e-12;

// A valid scene with one light, one material of each kind and no shapes.
Json baseScene() {
  return Json::parse(R"({
    "version": 1,
    "lights": [{"name": "key", "position": [0, 0, 5], "intensity": 100}],
    "materials": [
      {"name": "floor", "type": "diffuse", "albedo": [0.5, 0.6, 0.7]},
      {"name": "chrome", "type": "mirror", "reflectance": [0.9, 0.9, 0.9]},
      {"name": "glass", "type": "dielectric", "ior": 1.33}
    ],
    "shapes": [],
    "camera": {"eye": [0, -5, 2], "look_at": [0, 0, 0], "fov_y_degrees": 40, "width": 64, "height": 48},
    "bake": {"voxel_size": 0.05, "light_image_resolution": 32, "max_specular_events": 4}
  })");
}

Json withShape(Json shape) {
  Json scene = baseScene();
  scene["shapes"].push_back(std::move(shape));
  return scene;
}

Scene parse(const Json& scene, const std::string& name = "test.json") { return parseScene(scene.dump(2), name); }

// The InputError message for `text`; fails the test when nothing is thrown.
std::string errorOfText(const std::string& text, const std::string& name = "test.json") {
  try {
    parseScene(text, name);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError for:\n" << text;
  return {};
}
std::string jsonErrorOf(const Json& scene) { return errorOfText(scene.dump(2)); }

Vec3 triangleNormal(const TriangleMesh& m, std::size_t t) {
  const auto& tri = m.triangles[t];
  return (m.positions[tri[1]] - m.positions[tri[0]]).cross(m.positions[tri[2]] - m.positions[tri[0]]);
}

void expectNear(const Vec3& actual, const Vec3& expected, double tol = kJsonTol) {
  EXPECT_NEAR(actual.x(), expected.x(), tol);
  EXPECT_NEAR(actual.y(), expected.y(), tol);
  EXPECT_NEAR(actual.z(), expected.z(), tol);
}
void expectNear(const Rgb& actual, const Rgb& expected, double tol = kJsonTol) {
  EXPECT_NEAR(actual.r(), expected.r(), tol);
  EXPECT_NEAR(actual.g(), expected.g(), tol);
  EXPECT_NEAR(actual.b(), expected.b(), tol);
}

// A fresh folder for OBJ and scene files, removed afterwards.
class SceneFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    static int counter = 0;
    dir_ = fs::temp_directory_path() / ("caustic_scene_json_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    fs::create_directories(p.parent_path());
    std::ofstream(p) << text;
    return p;
  }
  fs::path dir_;
};

// ---------------------------------------------------------------------------------------------
// Valid scenes

TEST(SceneJson, ValidSceneHasTheGivenValues) {
  Json j = baseScene();
  j["lights"].push_back({{"position", {1, 2, 3}}, {"intensity", 0}, {"color", {1, 0.5, 0}}});
  j["shapes"].push_back({{"name", "ball"}, {"type", "sphere"}, {"material", "glass"}, {"center", {0, 0, 1}}, {"radius", 0.5}});
  j["camera"]["up"] = {0, 1, 1};
  j["bake"]["bounds"] = {{"min", {-1, -1, -1}}, {"max", {1, 2, 3}}};
  j["bake"]["receiver_extension_voxels"] = 3;
  j["bake"]["memory_limit_gib"] = 0.5;
  j["render"] = {{"max_eye_depth", 3}, {"samples_per_pixel", 4}, {"exposure", -1.5}, {"background", {0.1, 0.2, 0.3}}};
  const Scene s = parse(j, "dir/scene.json");

  EXPECT_EQ(s.sourcePath, "dir/scene.json");
  ASSERT_EQ(s.lights.size(), 2u);
  EXPECT_EQ(s.lights[0].name, "key");
  expectNear(s.lights[0].position, Vec3(0, 0, 5));
  EXPECT_EQ(s.lights[0].intensity, 100.0);
  expectNear(s.lights[0].colour, Rgb(1.0));  // default
  EXPECT_EQ(s.lights[1].name, "light1");      // default name
  EXPECT_EQ(s.lights[1].intensity, 0.0);
  expectNear(s.lights[1].colour, Rgb(1, 0.5, 0));  // "color" synonym

  ASSERT_EQ(s.materials.size(), 3u);
  EXPECT_EQ(s.materials[0].kind, MaterialKind::Diffuse);
  expectNear(s.materials[0].albedo, Rgb(0.5, 0.6, 0.7));
  EXPECT_EQ(s.materials[1].kind, MaterialKind::Mirror);
  expectNear(s.materials[1].reflectance, Rgb(0.9));
  EXPECT_EQ(s.materials[2].kind, MaterialKind::Dielectric);
  EXPECT_EQ(s.materials[2].ior, 1.33);

  ASSERT_EQ(s.shapes.size(), 1u);
  EXPECT_EQ(s.shapes[0].name, "ball");
  EXPECT_EQ(s.shapes[0].kind, ShapeKind::Sphere);
  EXPECT_EQ(s.shapes[0].material, 2);
  EXPECT_EQ(&s.materialOf(0), &s.materials[2]);
  expectNear(s.shapes[0].center, Vec3(0, 0, 1));
  EXPECT_EQ(s.shapes[0].radius, 0.5);
  EXPECT_EQ(s.shapes[0].objectToWorld, Mat4::identity());

  expectNear(s.camera.eye, Vec3(0, -5, 2));
  expectNear(s.camera.lookAt, Vec3(0.0));
  expectNear(s.camera.up, Vec3(0, 1, 1) / std::sqrt(2.0));
  EXPECT_EQ(s.camera.fovYDegrees, 40.0);
  EXPECT_EQ(s.camera.width, 64);
  EXPECT_EQ(s.camera.height, 48);

  EXPECT_FALSE(s.bake.autoBounds);
  expectNear(s.bake.bounds.min, Vec3(-1));
  expectNear(s.bake.bounds.max, Vec3(1, 2, 3));
  EXPECT_EQ(s.bake.voxelSize, 0.05);
  EXPECT_EQ(s.bake.lightImageResolution, 32);
  EXPECT_EQ(s.bake.maxSpecularEvents, 4);
  EXPECT_EQ(s.bake.receiverExtension, 3.0);
  EXPECT_EQ(s.bake.memoryLimitGiB, 0.5);

  EXPECT_EQ(s.render.maxEyeDepth, 3);
  EXPECT_EQ(s.render.samplesPerPixel, 4);
  EXPECT_EQ(s.render.exposure, -1.5);
  expectNear(s.render.background, Rgb(0.1, 0.2, 0.3));
}

TEST(SceneJson, DefaultsWhenOptionalKeysAreOmitted) {
  Json j = baseScene();
  j.erase("shapes");
  j["materials"] = {{{"name", "a"}, {"type", "diffuse"}}, {{"name", "b"}, {"type", "mirror"}}, {{"name", "c"}, {"type", "dielectric"}}};
  j["bake"]["bounds"] = "auto";
  const Scene s = parse(j);
  const Material defaults;
  expectNear(s.materials[0].albedo, defaults.albedo);
  expectNear(s.materials[1].reflectance, defaults.reflectance);
  EXPECT_EQ(s.materials[2].ior, 1.5);
  EXPECT_TRUE(s.shapes.empty());
  EXPECT_TRUE(s.bake.autoBounds);
  EXPECT_EQ(s.bake.receiverExtension, BakeSettings{}.receiverExtension);
  EXPECT_EQ(s.bake.memoryLimitGiB, BakeSettings{}.memoryLimitGiB);
  EXPECT_EQ(s.render.maxEyeDepth, RenderSettings{}.maxEyeDepth);
  expectNear(s.camera.up, Vec3(0, 0, 1));
  EXPECT_TRUE(s.geometryBounds().empty());
}

TEST(SceneJson, DiskIsAnalyticWithUnitNormal) {
  const Scene s = parse(withShape(R"({"type": "disk", "material": "floor", "center": [1, 2, 3], "normal": [0, 0, -4], "radius": 2})"_json));
  EXPECT_EQ(s.shapes[0].kind, ShapeKind::Disk);
  expectNear(s.shapes[0].center, Vec3(1, 2, 3));
  expectNear(s.shapes[0].normal, Vec3(0, 0, -1));
  EXPECT_EQ(s.shapes[0].radius, 2.0);
  EXPECT_EQ(s.shapes[0].name, "shape0");
  const Bounds b = s.geometryBounds();
  expectNear(b.min, Vec3(-1, 0, 3));
  expectNear(b.max, Vec3(3, 4, 3));
}

TEST(SceneJson, QuadNormalIsEdge1CrossEdge2) {
  for (const double sign : {1.0, -1.0}) {
    Json quad = R"({"type": "quad", "material": "floor", "corner": [1, 1, 0]})"_json;
    quad["edge1"] = sign > 0 ? Json{2, 0, 0} : Json{0, 3, 0};
    quad["edge2"] = sign > 0 ? Json{0, 3, 0} : Json{2, 0, 0};
    const Scene s = parse(withShape(quad));
    const TriangleMesh& m = s.shapes[0].mesh;
    EXPECT_EQ(s.shapes[0].kind, ShapeKind::TriangleMesh);
    ASSERT_EQ(m.triangles.size(), 2u);
    EXPECT_TRUE(m.normals.empty());
    double area = 0.0;
    for (std::size_t t = 0; t < 2; ++t) {
      const Vec3 n = triangleNormal(m, t);
      expectNear(normalized(n), Vec3(0, 0, sign));
      area += 0.5 * n.length();
    }
    EXPECT_NEAR(area, 6.0, kJsonTol);  // |edge1 x edge2|
    const Bounds b = s.geometryBounds();
    expectNear(b.min, Vec3(1, 1, 0));
    expectNear(b.max, Vec3(3, 4, 0));
  }
}

// Outward: each face normal points away from the box centre, and the faces cover the surface once.
void expectClosedOutwardBox(const TriangleMesh& m, const Vec3& centre, double surfaceArea) {
  ASSERT_EQ(m.triangles.size(), 12u);
  EXPECT_TRUE(m.normals.empty());
  double area = 0.0;
  Vec3 areaVector(0.0);  // sum of n dA over a closed surface is zero
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    const auto& tri = m.triangles[t];
    const Vec3 centroid = (m.positions[tri[0]] + m.positions[tri[1]] + m.positions[tri[2]]) / 3.0;
    const Vec3 n = triangleNormal(m, t);
    EXPECT_GT(n.dot(centroid - centre), 0.0) << "triangle " << t << " faces inwards";
    area += 0.5 * n.length();
    areaVector += 0.5 * n;
  }
  EXPECT_NEAR(area, surfaceArea, 1e-9);
  expectNear(areaVector, Vec3(0.0), 1e-9);
}

TEST(SceneJson, BoxHasOutwardWindingAlsoUnderMirroringTransforms) {
  const Json box = R"({"type": "box", "material": "floor", "min": [0, 0, 0], "max": [1, 2, 3]})"_json;
  expectClosedOutwardBox(parse(withShape(box)).shapes[0].mesh, Vec3(0.5, 1, 1.5), 2 * (2 + 6 + 3));

  Json mirrored = box;  // negative determinant: the winding must be reversed to stay outward
  mirrored["transform"] = R"({"scale": [-1, 1, 1], "rotate": {"axis": [1, 1, 0], "degrees": 30}, "translate": [5, 0, 0]})"_json;
  const Scene s = parse(withShape(mirrored));
  const Vec3 centre = s.shapes[0].objectToWorld.transform(Vec3(0.5, 1, 1.5));
  expectClosedOutwardBox(s.shapes[0].mesh, centre, 2 * (2 + 6 + 3));
}

TEST(SceneJson, TransformAppliesScaleThenRotateThenTranslate) {
  Json sphere = R"({"type": "sphere", "material": "floor", "center": [0, 0, 0], "radius": 1})"_json;
  sphere["transform"] = R"({"translate": [1, 0, 0], "rotate": {"axis": [0, 0, 1], "degrees": 90}, "scale": 2})"_json;
  const Shape s = parse(withShape(sphere)).shapes[0];
  // (1,0,0) -> scale (2,0,0) -> rotate +90 about z (0,2,0) -> translate (1,2,0)
  expectNear(s.objectToWorld.transform(Vec3(1, 0, 0)), Vec3(1, 2, 0));
  expectNear(s.objectToWorld.transform3x3(Vec3(0, 1, 0)), Vec3(-2, 0, 0));
  expectNear(s.worldToObject.transform(Vec3(1, 2, 0)), Vec3(1, 0, 0));
  expectNear(s.center, Vec3(0.0));  // analytic: object space
  EXPECT_EQ(s.radius, 1.0);

  // The same map as a row-major matrix in column-vector convention (p' = M p).
  Json byMatrix = sphere;
  byMatrix["transform"] = R"({"matrix": [0, -2, 0, 1,  2, 0, 0, 0,  0, 0, 2, 0,  0, 0, 0, 1]})"_json;
  const Shape m = parse(withShape(byMatrix)).shapes[0];
  for (int i = 0; i < 4; ++i) {
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(m.objectToWorld(i, k), s.objectToWorld(i, k), kJsonTol);
  }
  const Bounds b = parse(withShape(byMatrix)).geometryBounds();
  expectNear(b.min, Vec3(-1, -2, -2));
  expectNear(b.max, Vec3(3, 2, 2));

  // Meshes get the transform applied to their vertices (world space).
  Json quad = R"({"type": "quad", "material": "floor", "corner": [1, 0, 0], "edge1": [1, 0, 0], "edge2": [0, 1, 0]})"_json;
  quad["transform"] = sphere["transform"];
  const TriangleMesh mesh = parse(withShape(quad)).shapes[0].mesh;
  expectNear(mesh.positions[0], Vec3(1, 2, 0));
  expectNear(normalized(triangleNormal(mesh, 0)), Vec3(0, 0, 1));
}

TEST_F(SceneFiles, MeshWithoutNormalsIsFlatAndDropsDegenerateTriangles) {
  write("meshes/quad.obj",
        "# a unit quad as one polygon, plus a zero-area triangle\n"
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 9 9 9\n"
        "f 1 2 3 4\n"
        "f 1 2 5\n");
  Json mesh = R"({"type": "mesh", "material": "floor", "file": "meshes/quad.obj", "transform": {"translate": [0, 0, 1]}})"_json;
  const fs::path scenePath = write("scene.json", withShape(mesh).dump());
  const Scene s = loadScene(scenePath.string());
  const TriangleMesh& m = s.shapes[0].mesh;
  ASSERT_EQ(m.triangles.size(), 2u);
  EXPECT_EQ(m.droppedDegenerateTriangles, 1u);
  EXPECT_TRUE(m.normals.empty());
  EXPECT_EQ(m.positions.size(), 4u);  // unused and dropped-only vertices are gone
  for (std::size_t t = 0; t < 2; ++t) expectNear(normalized(triangleNormal(m, t)), Vec3(0, 0, 1));
  const Bounds b = s.geometryBounds();
  expectNear(b.min, Vec3(0, 0, 1));
  expectNear(b.max, Vec3(1, 1, 1));
}

TEST_F(SceneFiles, MeshWithNormalsKeepsOneVertexPerPositionNormalPair) {
  // Two faces of a wedge share the edge 1-2 but have different normals there.
  write("wedge.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
        "vn 0 0 -1\nvn 1 1 0\n"
        "f 1//1 3//1 2//1\n"
        "f 2//2 3//2 4//2\n");
  Json mesh = R"({"type": "mesh", "material": "floor", "file": "wedge.obj", "transform": {"scale": [2, 1, 1]}})"_json;
  const Scene s = loadScene(write("scene.json", withShape(mesh).dump()).string());
  const TriangleMesh& m = s.shapes[0].mesh;
  ASSERT_EQ(m.triangles.size(), 2u);
  ASSERT_EQ(m.positions.size(), 6u);  // positions 2 and 3 appear with two normals each
  ASSERT_EQ(m.normals.size(), 6u);
  const Vec3 slanted = normalized(Vec3(0.5, 1, 0));  // inverse transpose of scale (2,1,1) on (1,1,0)
  for (std::size_t v = 0; v < 6; ++v) {
    EXPECT_NEAR(m.normals[v].length(), 1.0, kJsonTol);
    const bool bottom = std::abs(m.normals[v].z() + 1.0) < kJsonTol;
    if (!bottom) expectNear(m.normals[v], slanted);
  }
  expectNear(m.positions[m.triangles[0][2]], Vec3(2, 0, 0));  // vertex 2 scaled
}

// ---------------------------------------------------------------------------------------------
// Bad input: every message names the file, the place and what was expected.

TEST(SceneJsonErrors, MalformedJsonGivesLineAndColumn) {
  // Missing comma: the parser stops at the closing quote of "lights" (line 3, column 10).
  EXPECT_CONTAINS(errorOfText("{\n  \"version\": 1\n  \"lights\": []\n}", "bad.json"),
                  "bad.json:3:10: malformed JSON: syntax error while parsing object");
  EXPECT_CONTAINS(errorOfText("{\"version\": 1,\n \"lights\": [1, 2,]}", "trail.json"), "trail.json:2:18: malformed JSON:");
  EXPECT_CONTAINS(errorOfText("{\"version\": 1", "cut.json"), "cut.json:1:14: malformed JSON: ");
  EXPECT_CONTAINS(errorOfText("", "empty.json"), "empty.json:1:1: malformed JSON: ");
  // Columns count characters, not bytes: "é" is two bytes, and the parser stops at "}", the
  // 10th character (nlohmann's own message says column 11).
  EXPECT_CONTAINS(errorOfText("{\"é\": tru}", "utf8.json"), "utf8.json:1:10: malformed JSON: ");
}

TEST(SceneJsonErrors, UnknownKeysNameThePointerAndTheAllowedKeys) {
  Json j = baseScene();
  j["lihgts"] = j["lights"];
  std::string e = jsonErrorOf(j);
  EXPECT_CONTAINS(e, "test.json: /lihgts: unknown key \"lihgts\" in the scene (did you mean \"lights\"?)");
  EXPECT_CONTAINS(e, "allowed keys: version, lights, materials, media, medium, shapes, camera, bake, render");

  j = baseScene();
  j["lights"][0]["intensty"] = 3;
  e = jsonErrorOf(j);
  EXPECT_CONTAINS(e, "test.json: /lights/0/intensty: unknown key \"intensty\" in a point light");
  EXPECT_CONTAINS(e, "allowed keys: name, type, position, intensity, colour, color");

  j = baseScene();
  j["materials"][0]["ior"] = 1.5;  // valid for dielectrics only
  e = jsonErrorOf(j);
  EXPECT_CONTAINS(e, "test.json: /materials/0/ior: unknown key \"ior\" in a diffuse material; allowed keys: name, type, albedo");

  e = jsonErrorOf(withShape(R"({"type": "sphere", "material": "floor", "center": [0, 0, 0], "radius": 1, "transform": {"rotate": {"axis": [0, 0, 1], "degree": 5}}})"_json));
  EXPECT_CONTAINS(e, "/shapes/0/transform/rotate/degree: unknown key \"degree\" in a rotation (did you mean \"degrees\"?)");
}

TEST(SceneJsonErrors, DuplicateKeysAreRejected) {
  EXPECT_CONTAINS(errorOfText(R"({"version": 1, "lights": [{"position": [0,0,0], "intensity": 1, "intensity": 2}]})"),
                  "test.json: /lights/0/intensity: duplicate key \"intensity\"");
}

TEST(SceneJsonErrors, WrongTypesAndMissingKeys) {
  Json j = baseScene();
  j["lights"][0]["intensity"] = "bright";
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /lights/0/intensity: expected a number >= 0 (W/sr), got \"bright\"");

  j = baseScene();
  j["lights"][0]["position"] = {1, 2};
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /lights/0/position: expected an [x, y, z] array of 3 numbers, got [1,2]");

  j = baseScene();
  j["lights"][0].erase("intensity");
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /lights/0/intensity: expected a number >= 0 (W/sr), got nothing (this key is required)");

  j = baseScene();
  j["lights"] = Json::array();
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /lights: expected a non-empty array of lights, got []");

  j = baseScene();
  j.erase("bake");
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /bake: expected the bake settings (a JSON object), got nothing");

  EXPECT_CONTAINS(errorOfText("[1, 2]"), "test.json: /: expected a JSON object (the scene), got [1,2]");

  j = baseScene();
  j["camera"]["width"] = 12.5;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /camera/width: expected an integer in 1..32768, got 12.5");
}

TEST(SceneJsonErrors, NewBakeSettings) {
  Json j = baseScene();
  j["bake"]["flux_model"] = "photons";
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /bake/flux_model: expected \"triangle-area\", \"wavefront\" or \"auto\"");
  j = baseScene();
  j["bake"]["flux_cutoff"] = 1.0;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /bake/flux_cutoff: expected a number in [0, 1)");
  j = baseScene();
  j["bake"]["tolerance"] = -0.1;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /bake/tolerance: expected a number >= 0");
  j = baseScene();
  j["bake"]["edge_refine_levels"] = 13;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /bake/edge_refine_levels: expected an integer");
  j = baseScene();
  j["bake"]["weak_media_coarsening"] = 0;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /bake/weak_media_coarsening: expected an integer");
  j = baseScene();
  j["bake"]["weak_media_coarsening"] = 1.5;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /bake/weak_media_coarsening: expected an integer");
  j = baseScene();
  EXPECT_EQ(parse(j, "test.json").bake.weakMediaCoarsening, 2);
  j["bake"]["weak_media_coarsening"] = 1;
  EXPECT_EQ(parse(j, "test.json").bake.weakMediaCoarsening, 1);
  j = baseScene();
  j["bake"]["flux_model"] = "wavefront";
  j["bake"]["tolerance"] = 0.05;
  j["bake"]["flux_cutoff"] = 1e-5;
  j["bake"]["edge_refine_levels"] = 0;
  j["bake"]["min_beam_width_voxels"] = 0;
  const Scene s = parse(j, "test.json");
  EXPECT_EQ(s.bake.fluxModel, FluxModel::Wavefront);
  EXPECT_EQ(s.bake.tolerance, 0.05);
  EXPECT_EQ(s.bake.fluxCutoff, 1e-5);
  EXPECT_EQ(s.bake.edgeRefineLevels, 0);
  EXPECT_EQ(s.bake.minBeamWidthVoxels, 0.0);
}

TEST(SceneJsonErrors, OutOfRangeNumbers) {
  Json j = baseScene();
  j["lights"][0]["intensity"] = -3;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /lights/0/intensity: expected a number >= 0 (W/sr), got -3");

  j = baseScene();
  j["lights"][0]["colour"] = {1, -0.5, 1};
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /lights/0/colour/1: expected a number >= 0, got -0.5");

  for (const double ior : {0.0, -1.5}) {
    j = baseScene();
    j["materials"][2]["ior"] = ior;
    const std::string e = jsonErrorOf(j);
    EXPECT_CONTAINS(e, "test.json: /materials/2/ior: expected a number > 0 (index of refraction), got ");
    EXPECT_CONTAINS(e, ior == 0.0 ? "got 0.0" : "got -1.5");
  }

  j = baseScene();
  j["materials"][0]["albedo"] = {0.5, 1.2, 0.5};
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /materials/0/albedo/1: expected a number in [0, 1], got 1.2");

  for (const double size : {0.0, -0.1}) {
    j = baseScene();
    j["bake"]["voxel_size"] = size;
    EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /bake/voxel_size: expected a number > 0 (world units), got " + Json(size).dump());
  }

  j = baseScene();
  j["bake"]["light_image_resolution"] = 5000;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /bake/light_image_resolution: expected an integer in 1..4096, got 5000");
  j["bake"]["light_image_resolution"] = 0;
  EXPECT_CONTAINS(jsonErrorOf(j), "/bake/light_image_resolution: expected an integer in 1..4096, got 0");

  j = baseScene();
  j["bake"]["max_specular_events"] = 65;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /bake/max_specular_events: expected an integer in 0..64, got 65");
  j["bake"]["max_specular_events"] = -1;
  EXPECT_CONTAINS(jsonErrorOf(j), "/bake/max_specular_events: expected an integer in 0..64, got -1");

  j = baseScene();
  j["camera"]["fov_y_degrees"] = 180;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /camera/fov_y_degrees: expected a number of degrees in (0, 180), got 180");
  j["camera"]["fov_y_degrees"] = 0;
  EXPECT_CONTAINS(jsonErrorOf(j), "/camera/fov_y_degrees: expected a number of degrees in (0, 180), got 0");

  j = baseScene();
  j["camera"]["height"] = 0;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /camera/height: expected an integer in 1..32768, got 0");

  j = baseScene();
  j["bake"]["bounds"] = {{"min", {0, 0, 0}}, {"max", {1, 0, 1}}};
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /bake/bounds/max: expected a point greater than \"min\" in every component");

  j = baseScene();
  j["camera"]["look_at"] = j["camera"]["eye"];
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /camera/look_at: expected a point different from \"eye\"");
}

TEST(SceneJsonErrors, NumbersTooLargeForADouble) {
  const std::string text = R"({"version": 1, "lights": [{"position": [0, 0, 0], "intensity": 1e999}]})";
  EXPECT_CONTAINS(errorOfText(text), "test.json: /lights/0/intensity: expected a finite number, got 1e999 (too large for a double)");
  const std::string inArray = R"({"version": 1, "lights": [{"position": [0, -1e400, 0], "intensity": 1}]})";
  EXPECT_CONTAINS(errorOfText(inArray), "test.json: /lights/0/position/1: expected a finite number, got -1e400");

  // Finite inputs whose transform overflows.
  Json quad = R"({"type": "quad", "material": "floor", "corner": [1e308, 0, 0], "edge1": [1, 0, 0], "edge2": [0, 1, 0]})"_json;
  quad["transform"] = {{"scale", 10}};
  EXPECT_CONTAINS(jsonErrorOf(withShape(quad)), "test.json: /shapes/0: expected geometry that stays finite in world space");
}

TEST(SceneJsonErrors, BadShapes) {
  EXPECT_CONTAINS(jsonErrorOf(withShape(R"({"type": "sphere", "material": "floor", "center": [0, 0, 0], "radius": 0})"_json)),
                  "test.json: /shapes/0/radius: expected a number > 0 (world units before the transform), got 0");
  EXPECT_CONTAINS(jsonErrorOf(withShape(R"({"type": "sphere", "material": "floor", "center": [0, 0, 0], "radius": -2})"_json)),
                  "/shapes/0/radius: expected a number > 0");
  EXPECT_CONTAINS(jsonErrorOf(withShape(R"({"type": "sphere", "material": "glas", "center": [0, 0, 0], "radius": 1})"_json)),
                  "test.json: /shapes/0/material: expected the name of a material (one of \"chrome\", \"floor\", \"glass\"), got \"glas\"");
  EXPECT_CONTAINS(jsonErrorOf(withShape(R"({"type": "cube", "material": "floor"})"_json)),
                  "test.json: /shapes/0/type: expected a shape type (one of \"sphere\", \"disk\", \"quad\", \"box\", \"mesh\"), got \"cube\"");
  EXPECT_CONTAINS(jsonErrorOf(withShape(R"({"type": "disk", "material": "floor", "center": [0, 0, 0], "normal": [0, 0, 0], "radius": 1})"_json)),
                  "test.json: /shapes/0/normal: expected a non-zero, finite [x, y, z] vector, got [0,0,0]");
  EXPECT_CONTAINS(jsonErrorOf(withShape(R"({"type": "quad", "material": "floor", "corner": [0, 0, 0], "edge1": [1, 1, 0], "edge2": [2, 2, 0]})"_json)),
                  "test.json: /shapes/0: expected a quad of non-zero, finite area");
  EXPECT_CONTAINS(jsonErrorOf(withShape(R"({"type": "box", "material": "floor", "min": [0, 0, 0], "max": [1, 1, 0]})"_json)),
                  "test.json: /shapes/0/max: expected a point greater than \"min\" in every component");
  EXPECT_CONTAINS(jsonErrorOf(withShape(R"({"type": "box", "material": "floor", "min": [0, 0, 0], "max": [1, 1, 1], "radius": 1})"_json)),
                  "test.json: /shapes/0/radius: unknown key \"radius\" in a box shape");
}

TEST(SceneJsonErrors, SingularTransforms) {
  Json sphere = R"({"type": "sphere", "material": "floor", "center": [0, 0, 0], "radius": 1})"_json;
  sphere["transform"] = {{"scale", {1, 0, 1}}};
  EXPECT_CONTAINS(jsonErrorOf(withShape(sphere)), "test.json: /shapes/0/transform/scale/1: expected a non-zero number, got 0");
  sphere["transform"] = {{"matrix", {1, 0, 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 0, 0, 0, 1}}};
  EXPECT_CONTAINS(jsonErrorOf(withShape(sphere)), "test.json: /shapes/0/transform: expected an invertible transform with a finite determinant, got a determinant of 0");
  sphere["transform"] = {{"matrix", {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 1}}};
  EXPECT_CONTAINS(jsonErrorOf(withShape(sphere)), "test.json: /shapes/0/transform/matrix/14: expected 0 (the last row of an affine matrix is 0 0 0 1), got 1");
  sphere["transform"] = {{"matrix", {1, 0, 0}}};
  EXPECT_CONTAINS(jsonErrorOf(withShape(sphere)), "/shapes/0/transform/matrix: expected an array of 16 numbers");
  sphere["transform"] = {{"matrix", Json::array()}, {"scale", 2}};
  EXPECT_CONTAINS(jsonErrorOf(withShape(sphere)), "/shapes/0/transform/scale: \"matrix\" cannot be combined with translate, rotate or scale");
}

TEST(SceneJsonErrors, MaterialNamesAreUnique) {
  Json j = baseScene();
  j["materials"].push_back({{"name", "glass"}, {"type", "mirror"}});
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /materials/3/name: expected a material name not used before, got \"glass\" (already the name of /materials/2)");
}

TEST(SceneJsonErrors, BadVersion) {
  Json j = baseScene();
  j["version"] = 4;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /version: expected format version 1 to 3 (\"version\": 3), got 4 (this program reads versions 1 to 3)");
  j["version"] = "1";
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /version: expected format version 1 to 3 (\"version\": 3), got \"1\"");
  j.erase("version");
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /version: expected format version 1 to 3 (\"version\": 3), got nothing");
  // The version is checked before anything else, so a future format fails with the version message.
  EXPECT_CONTAINS(errorOfText(R"({"version": 4, "emitters": []})"), "/version: expected format version 1 to 3");
}

// Version 2: participating media (scene/medium.h). Version-1 files read as before.
TEST(SceneJson, MediaFillTheAirAndDielectricInsides) {
  Json j = baseScene();
  j["version"] = 2;
  j["media"] = Json::array({{{"name", "fog"}, {"sigma_a", 0.1}, {"sigma_s", {0.2, 0.3, 0.4}}, {"g", 0.5}},
                            {{"name", "ink"}, {"sigma_a", {1.0, 2.0, 3.0}}}});
  j["medium"] = "fog";
  j["materials"].push_back({{"name", "boundary"}, {"type", "interface"}});
  j["shapes"].push_back({{"type", "box"}, {"min", {0, 0, 0}}, {"max", {1, 1, 1}}, {"material", "boundary"}, {"medium", "ink"}});
  const Scene s = parseScene(j.dump(), "test.json");
  ASSERT_EQ(s.media.size(), 2u);
  EXPECT_EQ(s.sceneMedium, 0);
  EXPECT_EQ(s.media[0].absorption, Rgb(0.1));
  EXPECT_EQ(s.media[0].scattering, Rgb(0.2, 0.3, 0.4));
  EXPECT_EQ(s.media[0].g, 0.5);
  EXPECT_EQ(s.shapes.back().medium, 1);
  EXPECT_EQ(s.materialOf(int(s.shapes.size()) - 1).kind, MaterialKind::Dielectric);
  EXPECT_EQ(s.materialOf(int(s.shapes.size()) - 1).ior, 1.0);
  for (const Shape& shape : std::vector<Shape>(s.shapes.begin(), s.shapes.end() - 1)) EXPECT_EQ(shape.medium, -1);
}

TEST(SceneJsonErrors, MediaErrorsSayWhere) {
  Json j = baseScene();
  j["media"] = Json::array({{{"name", "fog"}, {"sigma_s", 0.2}}});
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /media: participating media need \"version\": 2 (this file says version 1)");
  j["version"] = 2;
  j["medium"] = "smoke";
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /medium: expected the name of a medium (one of \"fog\")");
  j["medium"] = "fog";
  j["media"][0]["g"] = 1.0;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /media/0/g: expected a Henyey-Greenstein anisotropy in (-1, 1), got 1");
  j["media"][0]["g"] = 0.0;
  j["media"][0]["sigma_s"] = -1.0;
  EXPECT_CONTAINS(jsonErrorOf(j), "/media/0/sigma_s");
  j["media"][0].erase("sigma_s");
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /media/0: expected a medium with sigma_a or sigma_s > 0 in some band");
  j["media"][0]["sigma_s"] = 0.2;
  j["media"][0]["density"] = 1.0;
  EXPECT_CONTAINS(jsonErrorOf(j), "/media/0");
  j["media"][0].erase("density");
  // A medium fills a closed dielectric: not a diffuse shape, not a quad.
  j["shapes"].push_back({{"type", "sphere"}, {"center", {0, 0, 0}}, {"radius", 1.0}, {"material", "floor"}, {"medium", "fog"}});
  EXPECT_CONTAINS(jsonErrorOf(j), "/shapes/0/medium: ");
  j["shapes"][0].erase("medium");
  j["materials"].push_back({{"name", "boundary"}, {"type", "interface"}});
  j["shapes"].push_back({{"type", "quad"}, {"corner", {0, 0, 0}}, {"edge1", {1, 0, 0}}, {"edge2", {0, 1, 0}}, {"material", "boundary"}, {"medium", "fog"}});
  EXPECT_CONTAINS(jsonErrorOf(j), "has no inside to fill");
}

TEST_F(SceneFiles, MissingFilesSayWhereTheyWereLookedFor) {
  const fs::path missingScene = dir_ / "nope.json";
  try {
    loadScene(missingScene.string());
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), missingScene.string() + ": cannot open scene file");
  }

  const Json mesh = R"({"type": "mesh", "material": "floor", "file": "sub/missing.obj"})"_json;
  const fs::path scenePath = write("scene.json", withShape(mesh).dump());
  try {
    loadScene(scenePath.string());
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    const std::string resolved = fs::absolute(dir_ / "sub" / "missing.obj").lexically_normal().string();
    EXPECT_CONTAINS(e.what(), scenePath.string() + ": /shapes/0/file: cannot open mesh 'sub/missing.obj' (resolved to " + resolved + ")");
  }
}

TEST_F(SceneFiles, BadMeshFiles) {
  write("empty.obj", "# only vertices\nv 0 0 0\nv 1 0 0\n");
  write("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n");
  write("flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n");
  const auto messageFor = [&](const std::string& file) {
    Json mesh = R"({"type": "mesh", "material": "floor"})"_json;
    mesh["file"] = file;
    const fs::path scenePath = write("scene.json", withShape(mesh).dump());
    try {
      loadScene(scenePath.string());
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    ADD_FAILURE() << "no InputError for " << file;
    return std::string();
  };
  EXPECT_CONTAINS(messageFor("empty.obj"), "/shapes/0/file: cannot read mesh 'empty.obj' (resolved to ");
  EXPECT_CONTAINS(messageFor("empty.obj"), "no faces");
  EXPECT_CONTAINS(messageFor("range.obj"), "/shapes/0/file: cannot read mesh 'range.obj'");
  EXPECT_CONTAINS(messageFor("range.obj"), "out of range");
  EXPECT_CONTAINS(messageFor("flat.obj"), "/shapes/0: expected a mesh with at least one triangle of non-zero area, got 1 triangles, all of zero area");
}

// Issue 12: non-finite, hexadecimal, garbled or missing OBJ coordinates are refused with the line
// (tinyobjloader reads them as 0 without a warning); well-formed decimal variants still load.
TEST_F(SceneFiles, ObjCoordinatesMustBeFiniteDecimalNumbers) {
  const std::string faces = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  const auto messageFor = [&](const std::string& name, const std::string& text) {
    write(name, text);
    Json mesh = R"({"type": "mesh", "material": "floor"})"_json;
    mesh["file"] = name;
    const fs::path scenePath = write("scene.json", withShape(mesh).dump());
    try {
      loadScene(scenePath.string());
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    ADD_FAILURE() << "no InputError for " << name << ":\n" << text;
    return std::string();
  };
  const struct {
    const char* name;
    std::string text;
    const char* expected;
  } cases[] = {
      {"nan.obj", "v 0 0 0\nv 1 0 0\nv nan 0.5 0.5\nf 1 2 3\n", "line 3: vertex position coordinate 'nan' is not a finite decimal number"},
      {"inf.obj", "v 0 0 0\nv 1 0 0\nv 0 -inf 0\nf 1 2 3\n", "line 3: vertex position coordinate '-inf' is not a finite"},
      {"hex.obj", "# hex\nv 0x1p3 0 0\n" + faces, "line 2: vertex position coordinate '0x1p3' is not a finite"},
      {"garbage.obj", "v 1.5abc 0 0\n" + faces, "line 1: vertex position coordinate '1.5abc' is not a finite"},
      {"comma.obj", "v 1,5 0 0\n" + faces, "line 1: vertex position coordinate '1,5'"},
      {"huge.obj", "v 1e39 0 0\n" + faces, "line 1: vertex position coordinate '1e39' is outside the single-precision range"},
      {"overflow.obj", "v 1e999 0 0\n" + faces, "line 1: vertex position coordinate '1e999' is outside"},
      {"short.obj", "v 1 2\n" + faces, "line 1: a vertex position needs 3 to 7 numbers, got 2"},
      {"normal.obj", faces + "vn 0 nan 1\n", "line 5: vertex normal coordinate 'nan'"},
      {"normal2.obj", faces + "vn 0 1\n", "line 5: a vertex normal needs 3 numbers, got 2"},
      {"uv.obj", faces + "vt inf 0\n", "line 5: texture coordinate coordinate 'inf'"},
      {"crlf.obj", "v 0 0 0\r\nv 1 0 0\r\nv 0 NaN 0\r\nf 1 2 3\r\n", "line 3: vertex position coordinate 'NaN'"},
  };
  for (const auto& c : cases) {
    const std::string message = messageFor(c.name, c.text);
    EXPECT_CONTAINS(message, std::string("/shapes/0/file: cannot read mesh '") + c.name + "' (resolved to ");
    EXPECT_CONTAINS(message, c.expected);
  }

  // Valid spellings: signs, leading or trailing dots, exponents, a vertex colour, a comment, CRLF.
  write("good.obj", "v -.5 +0. 2e-1 # first\r\nv 1.0E+0 0 0 0.1 0.2 0.3\r\nv\t0\t1\t0\r\nvn 0 0 1\nvt 0.5 0.5\nf 1 2 3\n");
  Json mesh = R"({"type": "mesh", "material": "floor", "file": "good.obj"})"_json;
  const Scene s = loadScene(write("scene.json", withShape(mesh).dump()).string());
  ASSERT_EQ(s.shapes[0].mesh.positions.size(), 3u);
  expectNear(s.shapes[0].mesh.positions[0], Vec3(-0.5, 0.0, 0.2), 1e-7);
  expectNear(s.shapes[0].mesh.positions[1], Vec3(1.0, 0.0, 0.0), 1e-7);
}

// Issue 12: deeply nested JSON (10^5 arrays) is refused while parsing, without a stack overflow,
// and no message prints an unbounded value.
TEST(SceneJsonErrors, NestingDepthAndMessageSizeAreBounded) {
  const std::size_t depth = 100000;
  std::string deep = R"({"version": 1, "lights": )" + std::string(depth, '[') + std::string(depth, ']') + "}";
  std::string message = errorOfText(deep);
  EXPECT_CONTAINS(message, "test.json: /lights/0/0/0/0/0/0/0/0/0");
  EXPECT_CONTAINS(message, "arrays and objects nested deeper than 64 levels (a scene needs at most 6)");
  EXPECT_LT(message.size(), 400u) << message;
  // The same depth of objects.
  std::string objects = R"({"version": 1, "lights": )";
  for (std::size_t i = 0; i < depth; ++i) objects += R"({"a": )";
  objects += "1" + std::string(depth, '}') + "}";
  message = errorOfText(objects);
  EXPECT_CONTAINS(message, "test.json: /lights/a/a/a/a");
  EXPECT_CONTAINS(message, "nested deeper than 64 levels");

  // Within the limit, a wrong value deep down is described, cut after 60 characters.
  const std::size_t within = 60;
  message = errorOfText(R"({"version": 1, "lights": [)" + std::string(within, '[') + "1" + std::string(within, ']') + "]}");
  EXPECT_CONTAINS(message, "test.json: /lights/0: expected a light (a JSON object), got [[[[");
  EXPECT_LT(message.size(), 300u) << message;

  // A huge string, a huge array and a huge unknown key give short messages (and quickly).
  Json j = baseScene();
  j["lights"][0]["intensity"] = std::string(1 << 20, 'x');
  message = jsonErrorOf(j);
  EXPECT_CONTAINS(message, "test.json: /lights/0/intensity: expected a number >= 0 (W/sr), got \"xxxx");
  EXPECT_LT(message.size(), 300u);
  j = baseScene();
  j["lights"][0]["position"] = Json::array();
  for (int i = 0; i < 200000; ++i) j["lights"][0]["position"].push_back(i);
  message = jsonErrorOf(j);
  EXPECT_CONTAINS(message, "/lights/0/position: expected an [x, y, z] array of 3 numbers, got [0,1,2,3,");
  EXPECT_LT(message.size(), 300u);
  j = baseScene();
  j["lights"][0][std::string(1 << 20, 'k')] = 1;
  message = jsonErrorOf(j);
  EXPECT_CONTAINS(message, "unknown key \"kkkk");
  EXPECT_LT(message.size(), 1000u);
  // A lexer error quotes what it last read: a long string literal is cut.
  message = errorOfText(R"({"version": 1, "lights": [{"name": ")" + std::string(100000, 'n') + "\x01\"}]}");
  EXPECT_CONTAINS(message, "malformed JSON");
  EXPECT_LT(message.size(), 600u) << message;
}

// Issue 12: radiometric inputs whose products overflow 32-bit floats are refused with the range.
TEST(SceneJsonErrors, RadiometricValuesMustFitFloats) {
  Json j = baseScene();
  j["lights"][0]["intensity"] = 1e300;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /lights/0/intensity: expected a number in [0, 1e+30] (W/sr; the grids and images "
                              "store 32-bit floats, at most about 3.4e38, and larger inputs overflow to infinity), got 1e+300");
  j["lights"][0]["intensity"] = 1e30;
  EXPECT_NO_THROW(parse(j));
  j["lights"][0]["colour"] = {1, 2, 1};
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /lights/0/colour/1: expected a number in [0, 1e+30] (W/sr, intensity times colour");
  EXPECT_CONTAINS(jsonErrorOf(j), "got 2 with intensity 1e+30");
  j["lights"][0]["intensity"] = 1;
  j["lights"][0]["colour"] = {1, 1e31, 1};
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /lights/0/colour/1: expected a number in [0, 1e+30]");
  j = baseScene();
  j["render"] = {{"background", {0, 0, 1e35}}};
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /render/background/2: expected a number in [0, 1e+30] (W/(sr m^2)");
}

// Issue 12: voxel sizes that OpenVDB refuses, or whose indices leave its range, fail at load with
// the JSON path (they used to fail after the whole light image with "Non-zero scale values required").
TEST(SceneJsonErrors, VoxelSizeIsCheckedAtLoad) {
  Json j = baseScene();
  j["bake"]["voxel_size"] = 1e-6;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /bake/voxel_size: expected a number >= 1.5e-05 (world units; OpenVDB's grid "
                              "transform needs voxel_size^3 >= 3e-15), got 1e-06");
  j["bake"]["voxel_size"] = 1.5e-5;
  EXPECT_NO_THROW(parse(j));

  j["bake"]["voxel_size"] = 2e-5;
  j["bake"]["bounds"] = {{"min", {-1e5, 0, 0}}, {"max", {1, 1, 1}}};
  std::string message = jsonErrorOf(j);
  EXPECT_CONTAINS(message, "test.json: /bake/voxel_size: expected a voxel size that keeps voxel indices within OpenVDB's range "
                           "(|coordinate| / voxel_size <= 2^30 along every axis), got 2e-05, with the bounds reaching 100000");
  // Automatic bounds: the geometry is where the grid can reach.
  j = withShape(R"({"type": "quad", "material": "floor", "corner": [30000, 0, 0], "edge1": [1, 0, 0], "edge2": [0, 1, 0]})"_json);
  j["bake"]["voxel_size"] = 2e-5;
  EXPECT_CONTAINS(jsonErrorOf(j), "with the geometry (automatic bounds) reaching 30001");
  j["bake"]["voxel_size"] = 1e-4;
  EXPECT_NO_THROW(parse(j));

  j = baseScene();
  j["bake"]["narrow_band_voxels"] = 1e300;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /bake/narrow_band_voxels: expected a number in [0, 1e6]");
  j = baseScene();
  j["bake"]["receiver_extension_voxels"] = 1e7;
  EXPECT_CONTAINS(jsonErrorOf(j), "test.json: /bake/receiver_extension_voxels: expected a number in [0, 1e6]");
}

}  // namespace
}  // namespace caustic
