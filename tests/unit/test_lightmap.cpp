// Lightmaps (issue 15, item 3; bake/lightmap.h): the caustic irradiance on a receiver in its UV
// space, from the beams' footprints.
//
// Lightmap.GlassSphereFloorPowerAndPhotonHits (data/scenes/glass_sphere.json at 32 + 5 levels with
// automatic bounds, a 64 x 64 lightmap of the floor):
//  (a) Power. The lightmap's power (sum over texels of E A) against the power that crosses the
//      voxel layer just below the floor (k = -1, the columns inside the floor), sum of -F.z h^2:
//      a different computation (the volume rasterizer, section_raster.cpp, against the footprint
//      splats) of the power the beams deliver to the floor. Every terminal section crosses that
//      layer whole (the receiver extension reaches 2.5 voxels deep wherever a beam meets the floor
//      less than 83 degrees from its normal); the depth rule moves power within a layer and never
//      changes its total. Tolerance 1e-3 (the issue's); measured 5.5e-4 (the half-voxel strip
//      along the floor's edge that the voxel columns and the texels cut differently).
//  (b) Texels against photon hits on the floor: 400,000 rays spread uniformly over the sphere's
//      cone from the light (traceSupportingRay, the baker's own tracer, but none of its beams,
//      light image or rasterizer), each terminal hit on the floor binned with power
//      I Omega_cone T / N into 8 x 8-texel bins (0.5 m). Each bin agrees within 4 sigma of the
//      photons' noise (sigma^2 = sum of w^2 in the bin) plus a model allowance: 0.5% in the four
//      bins around the axis that hold the caustic (measured 0.05%), 10% in the halo around it
//      (measured up to 9%). The halo's excess is the beams' own, not the lightmap's: the grid's
//      layer against caustic-photons' (4M photons) shows it too, +4% in those bins at 64 + 5
//      levels and +2% at 64 + 6 with refine_flux_variation 0.005 (it converges with refinement);
//      a flipped or transposed UV map, or a wrong scale, fails every bin.
// Lightmap.SunPatchIsExactAndWhereTheUvsSay: a sun on a flat mirror (as SunLight.* in
// test_sun_and_spot.cpp) puts rho E |r.n| on the floor inside the reflected patch, so every texel
// whose square lies inside the patch reads that within 1e-3, at the texel that the quad's
// (a, b) = glTF (u, v) convention says (row 0 is b in [0, 1/H]): a flipped or transposed map
// would put the patch elsewhere and fail. And the power: E rho A |d.n| within 1e-3.
#include "bake/baker.h"
#include "bake/light_paths.h"
#include "scene/errors.h"
#include "scene/mesh_obj.h"
#include "scene/ray_tracer.h"
#include "scene/scene_gltf.h"
#include "scene/scene_json.h"
#include "scene/surface_uv.h"

#include "bake_quietly.h"
#include "glass_sphere_scene.h"
#include "gltf_test_scene.h"
#include "expect_contains.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <unistd.h>

namespace caustic {
namespace {

using Json = nlohmann::json;

bake::BakeResult bakeWithLightmap(const Scene& scene, const std::string& receiver, int resolution) {
  const RayTracer tracer(scene);
  bake::BakeOptions options;
  options.quiet = true;
  options.lightmaps.push_back({receiver, "unused.exr", resolution, resolution});
  return bake::bakeCaustics(scene, tracer, options);
}

TEST(Lightmap, GlassSphereFloorPowerAndPhotonHits) {
  Scene scene = test::glassSphere(5, 0.2);
  scene.bake.autoBounds = true;  // the grid holds every beam, as the lightmap does
  const int n = 64;
  const bake::BakeResult result = bakeWithLightmap(scene, "floor", n);
  ASSERT_EQ(result.lightmaps.size(), 1u);
  const bake::Lightmap& map = result.lightmaps[0];
  EXPECT_NEAR(map.surfaceArea, 16.0, 1e-9);
  // (a) Power through the layer below the floor.
  const double h = scene.bake.voxelSize;
  double layer = 0.0;
  for (auto it = result.flux->cbeginValueOn(); it; ++it)
    if (it.getCoord().z() == -1 && std::abs(it.getCoord().x()) <= 99 && std::abs(it.getCoord().y()) <= 99) layer += -double((*it).z()) * h * h;
  ASSERT_GT(layer, 0.5);
  EXPECT_NEAR(map.powerW, layer, 1e-3 * layer);

  // (b) Photon hits, binned 8 x 8 texels (0.5 m x 0.5 m of the 4 m floor).
  const Light& light = scene.lights[0];
  const Vec3 centre(0.0, 0.0, 0.9);
  const double radius = 0.5, distance = (centre - light.position).length();
  const double cosMax = std::sqrt(1.0 - radius * radius / (distance * distance));
  const double omega = 2.0 * M_PI * (1.0 - cosMax);
  const Vec3 axis = normalized(centre - light.position);
  Vec3 t, b;
  orthonormalBasis(axis, t, b);
  const RayTracer tracer(scene);
  bake::PathTraceSettings trace;
  trace.maxSpecularEvents = scene.bake.maxSpecularEvents;
  const int photons = 400000, bins = n / 8;
  std::vector<double> sum(bins * bins, 0.0), sum2(bins * bins, 0.0);
  std::vector<int> count(bins * bins, 0);
  std::mt19937_64 rng(20261218);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<bake::LightPath> paths;
  int floorShape = -1;
  for (size_t s = 0; s < scene.shapes.size(); ++s)
    if (scene.shapes[s].name == "floor") floorShape = int(s);
  for (int k = 0; k < photons; ++k) {
    const double c = 1.0 - u(rng) * (1.0 - cosMax), phi = 2.0 * M_PI * u(rng), s = std::sqrt(std::max(0.0, 1.0 - c * c));
    paths.clear();
    bake::traceSupportingRay(tracer, light.position, normalized(axis * c + (t * std::cos(phi) + b * std::sin(phi)) * s), trace, paths);
    for (const bake::LightPath& p : paths) {
      if (p.terminal() != bake::PathEvent::DiffuseReceiver || int(p.objectPath.back() >> 3) - 1 != floorShape) continue;
      const Vec3 hit = p.nodes.back().position;
      // The floor quad: corner (-2, -2), edges 4 x and 4 y: (a, b) = ((x + 2) / 4, (y + 2) / 4).
      const int i = std::clamp(int((hit.x() + 2.0) / 4.0 * bins), 0, bins - 1), j = std::clamp(int((hit.y() + 2.0) / 4.0 * bins), 0, bins - 1);
      const double w = light.intensity * omega / photons * meanComponent(p.nodes.back().throughput);
      sum[j * bins + i] += w, sum2[j * bins + i] += w * w, ++count[j * bins + i];
    }
  }
  int compared = 0;
  double photonTotal = 0.0;
  for (int j = 0; j < bins; ++j)
    for (int i = 0; i < bins; ++i) {
      photonTotal += sum[j * bins + i];
      if (count[j * bins + i] < 100) continue;
      double baked = 0.0;
      for (int y = 8 * j; y < 8 * j + 8; ++y)
        for (int x = 8 * i; x < 8 * i + 8; ++x) baked += meanComponent(map.power[size_t(y) * n + x]);
      const double sigma = std::sqrt(sum2[j * bins + i]);
      // The four bins around the axis hold the caustic (93% of the power); the rest the halo.
      const bool caustic = (i == 3 || i == 4) && (j == 3 || j == 4);
      EXPECT_NEAR(baked, sum[j * bins + i], 4.0 * sigma + (caustic ? 5e-3 : 0.1) * sum[j * bins + i]) << "bin " << i << ", " << j;
      ++compared;
    }
  EXPECT_GE(compared, 4);
  EXPECT_NEAR(map.powerW, photonTotal, 0.01 * photonTotal);
}

TEST(Lightmap, SunPatchIsExactAndWhereTheUvsSay) {
  // A vertical mirror facing -x at x = 0.5, the sun travelling +x and down: the reflected patch
  // lies at x < 0.5 on the floor quad (corner (-2, -1), edges (3, 0, 0) and (0, 2, 0): u along
  // x, v along y, a non-square floor so that a transposed map fails too).
  const Vec3 d = normalized(Vec3(0.7, 0.2, -1.0));
  const Vec3 n(-1.0, 0.0, 0.0), r = d - n * (2.0 * d.dot(n));
  const double rho = 0.9, E = 200.0, h = 0.02;
  const Vec3 corner(0.5, -0.3, 0.3), e1(0.0, 0.0, 0.5), e2(0.0, 0.6, 0.0);  // e1 x e2 = (-0.3, 0, 0): faces -x
  const Json json = {
      {"version", 1},
      {"lights", Json::array({{{"type", "directional"}, {"direction", {d.x(), d.y(), d.z()}}, {"irradiance", E}}})},
      {"materials", Json::array({{{"name", "floor"}, {"type", "diffuse"}}, {{"name", "mirror"}, {"type", "mirror"}, {"reflectance", {rho, rho, rho}}}})},
      {"shapes", Json::array({{{"name", "floor"}, {"type", "quad"}, {"material", "floor"}, {"corner", {-2, -1, 0}}, {"edge1", {3, 0, 0}}, {"edge2", {0, 2, 0}}},
                              {{"name", "mirror"}, {"type", "quad"}, {"material", "mirror"}, {"corner", {corner.x(), corner.y(), corner.z()}},
                               {"edge1", {e1.x(), e1.y(), e1.z()}}, {"edge2", {e2.x(), e2.y(), e2.z()}}}})},
      {"camera", {{"eye", {0, -5, 2}}, {"look_at", {0, 0, 0}}, {"fov_y_degrees", 40}, {"width", 64}, {"height", 48}}},
      {"bake", {{"voxel_size", h}, {"light_image_resolution", 16}, {"light_image_max_level", 4}, {"max_specular_events", 4}}}};
  const Scene scene = parseScene(json.dump(), "sun.json");
  const int res = 96;
  const bake::BakeResult result = bakeWithLightmap(scene, "floor", res);
  const bake::Lightmap& map = result.lightmaps[0];
  // Inside the patch: a floor point X with X - t r on the mirror (t < 0: back along r).
  auto inPatch = [&](double x, double y) {
    const Vec3 X(x, y, 0.0);
    const double tt = (X - corner).dot(n) / r.dot(n);
    const Vec3 m = X - r * tt - corner;
    const double a = m.dot(e1) / e1.lengthSqr(), bb = m.dot(e2) / e2.lengthSqr();
    return tt >= 0.0 && a > 0.0 && a < 1.0 && bb > 0.0 && bb < 1.0;
  };
  const double expected = rho * E * std::abs(r.z());
  int inside = 0;
  double worst = 0.0;
  for (int j = 0; j < res; ++j)
    for (int i = 0; i < res; ++i) {
      // Texel (i, j) covers u in [i, i+1)/res, v in [j, j+1)/res: x = -2 + 3u, y = -1 + 2v.
      bool all = true;
      for (int c = 0; c < 4 && all; ++c) all = inPatch(-2.0 + 3.0 * (i + (c & 1)) / res, -1.0 + 2.0 * (j + (c >> 1)) / res);
      if (!all) continue;
      ++inside;
      worst = std::max(worst, std::abs(map.irradiance[3 * (size_t(j) * res + i)] / expected - 1.0));
    }
  EXPECT_GT(inside, 50);
  EXPECT_LT(worst, 1e-3);
  const double power = rho * E * e1.cross(e2).length() * std::abs(d.dot(n));
  EXPECT_NEAR(map.powerW, power, 1e-3 * power);
  EXPECT_EQ(map.uncoveredPowerW, 0.0) << "a quad's UVs cover every texel";
  EXPECT_EQ(bake::lightmapWarning(map), "");
}

TEST(Lightmap, ReceiversAreChecked) {
  const Scene scene = test::glassSphere(0, 0.2);
  auto errorOf = [&](const std::string& receiver) {
    try {
      bake::LightmapTargets(scene, {{receiver, "x.exr", 64, 64}});
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_CONTAINS(errorOf("flor"), "--lightmap flor: no shape of");
  EXPECT_CONTAINS(errorOf("flor"), "its diffuse shapes: floor");
  EXPECT_CONTAINS(errorOf("sphere"), "--lightmap sphere: the shape is a mirror or glass");
  EXPECT_EQ(errorOf("floor"), "");
  // A sphere receiver has no texture coordinates.
  Scene ball = scene;
  ball.materials[ball.shapes[1].material].kind = MaterialKind::Diffuse;
  try {
    bake::LightmapTargets(ball, {{"sphere", "x.exr", 64, 64}});
    ADD_FAILURE() << "a sphere has no UVs";
  } catch (const std::exception& e) {
    EXPECT_CONTAINS(e.what(), "the shape has no texture coordinates");
  }
  // Memory is checked before any tracing: 8192^2 texels at 44 bytes each is 2.75 GiB, over a
  // 2 GiB limit; 2048^2 (0.17 GiB) fits.
  Scene big = scene;
  big.bake.memoryLimitGiB = 2.0;
  try {
    bake::LightmapTargets(big, {{"floor", "x.exr", 8192, 8192}});
    ADD_FAILURE() << "2.75 GiB of lightmaps fit in 2";
  } catch (const ResourceError& e) {
    EXPECT_CONTAINS(e.what(), "1 lightmap(s) need 2.75 GiB (44 bytes per texel), over the limit of 2 GiB");
    EXPECT_CONTAINS(e.what(), "lower --lightmap-resolution");
  }
  EXPECT_NO_THROW(bake::LightmapTargets(big, {{"floor", "x.exr", 2048, 2048}}));
}

// A glTF of one UV-mapped quad, mesh `meshName` (4 positions on glTF's y = 0 plane, 4 UVs of
// accessor type `uvType`, 6 indices), placed by the `count` node objects `meshNodes` (JSON text),
// with a point light on the node after them.
std::string uvQuadGltf(const std::string& meshNodes, int count, const std::string& meshName,
                       const std::string& uvType = "VEC2") {
  std::string bytes;
  const float pos[12] = {0, 0, 0, 2, 0, 0, 2, 0, -1, 0, 0, -1};
  const float uv[8] = {0.1f, 0.9f, 0.6f, 0.9f, 0.6f, 0.4f, 0.1f, 0.4f};
  const uint16_t idx[6] = {0, 1, 2, 0, 2, 3};
  bytes.append(reinterpret_cast<const char*>(pos), sizeof pos);
  bytes.append(reinterpret_cast<const char*>(uv), sizeof uv);
  bytes.append(reinterpret_cast<const char*>(idx), sizeof idx);
  std::string sceneNodes;
  for (int n = 0; n <= count; ++n) sceneNodes += (n ? ", " : "") + std::to_string(n);
  return std::string(R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [)") + sceneNodes + R"(]}],
      "nodes": [)" + meshNodes + R"(, {"translation": [1, 2, 0], "extensions": {"KHR_lights_punctual": {"light": 0}}}],
      "extensionsUsed": ["KHR_lights_punctual"],
      "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 683}]}},
      "meshes": [{"name": ")" + meshName + R"(", "primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2}]}],
      "buffers": [{"byteLength": 92, "uri": )" + test::dataUri(bytes) + R"(}],
      "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 32},
                      {"buffer": 0, "byteOffset": 80, "byteLength": 12}],
      "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"},
                    {"bufferView": 1, "componentType": 5126, "count": 4, "type": ")" + uvType + R"("},
                    {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}]})";
}

// Issue 30: --lightmap takes the names a Blender user sees. A mesh placed by two named nodes (two
// objects sharing one mesh): its MESH/PRIMITIVE name is ambiguous and the error lists both forms;
// each object's name alone, or OBJECT/PRIMITIVE, names one shape; an unknown name lists both forms.
TEST(Lightmap, ReceiversAreNamedByObjectOrByMeshAndPrimitive) {
  const std::string json = uvQuadGltf(
      R"({"mesh": 0, "name": "FloorA"}, {"mesh": 0, "name": "FloorB", "translation": [0, 0, 3]})", 2, "Plane");
  const Scene scene = parseGltfScene(json, "objects.gltf");
  ASSERT_EQ(scene.shapes.size(), 2u);
  EXPECT_EQ(scene.shapes[0].name, "Plane/0");
  EXPECT_EQ(scene.shapes[0].objectName, "FloorA");
  EXPECT_EQ(scene.shapes[1].objectName, "FloorB");
  auto target = [&](const std::string& name) { return bake::LightmapTargets(scene, {{name, "x.exr", 8, 8}}).shape(0); };
  EXPECT_EQ(target("FloorA"), 0);
  EXPECT_EQ(target("FloorB"), 1);
  EXPECT_EQ(target("FloorB/0"), 1);
  auto errorOf = [&](const std::string& name) {
    try {
      bake::LightmapTargets(scene, {{name, "x.exr", 8, 8}});
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_CONTAINS(errorOf("Plane/0"), "several shapes of objects.gltf have this name (Plane/0 (object FloorA), "
                                      "Plane/0 (object FloorB)): name one as MESH/PRIMITIVE or OBJECT/PRIMITIVE");
  EXPECT_CONTAINS(errorOf("Floor"), "its diffuse shapes: Plane/0 (object FloorA), Plane/0 (object FloorB)");
  EXPECT_CONTAINS(errorOf("FloorA/1"), "no shape of objects.gltf has this name");
}

// Texture coordinates: glTF TEXCOORD_0 as given (the scene keeps glTF's convention), OBJ vt with
// v flipped, quads (a, b); surfaceUv interpolates them.
TEST(LightmapUvs, GltfObjAndQuadsCarryTheirTextureCoordinates) {
  // One quad (4 positions, 4 UVs, 6 indices) on the glTF's y = 0 plane.
  auto gltf = [&](const std::string& uvAccessorType) { return uvQuadGltf(R"({"mesh": 0})", 1, "Floor", uvAccessorType); };
  const Scene scene = parseGltfScene(gltf("VEC2"), "uv.gltf");
  ASSERT_EQ(scene.shapes.size(), 1u);
  const Shape& floor = scene.shapes[0];
  ASSERT_EQ(floor.mesh.uvs.size(), 4u);
  EXPECT_TRUE(hasSurfaceUv(floor));
  // The glTF point (1, 0, -0.5) is the quad's centre: UV (0.35, 0.65); in the scene it is (1, 0.5, 0).
  const Uv centre = surfaceUv(floor, 0, Vec3(1.0, 0.5, 0.0));
  EXPECT_NEAR(centre[0], 0.35, 1e-6);
  EXPECT_NEAR(centre[1], 0.65, 1e-6);
  try {
    parseGltfScene(gltf("VEC3"), "uv.gltf");
    ADD_FAILURE() << "a VEC3 TEXCOORD_0 must be refused";
  } catch (const std::exception& e) {
    EXPECT_CONTAINS(e.what(), "uv.gltf: /accessors/1: expected a VEC2 accessor of FLOAT");
  }

  // OBJ: vt's v points up; the scene's (glTF's) down.
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("lightmap_uv_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string obj = (dir / "quad.obj").string();
  std::ofstream(obj) << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n";
  const TriangleMesh mesh = loadObjMesh(obj);
  ASSERT_EQ(mesh.uvs.size(), 4u);
  EXPECT_EQ(mesh.uvs[0], (Uv{0.0, 1.0}));
  EXPECT_EQ(mesh.uvs[2], (Uv{1.0, 0.0}));
  std::ofstream(obj) << "v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nf 1/1 2/1 3\n";  // one corner without vt: none
  EXPECT_TRUE(loadObjMesh(obj).uvs.empty());
  std::filesystem::remove_all(dir);

  // A quad: (a, b) of corner + a edge1 + b edge2.
  const Scene sphere = test::glassSphere(0, 0.2);
  const Uv q = surfaceUv(sphere.shapes[0], 0, Vec3(1.0, -1.0, 0.0));  // floor: corner (-2, -2), edges 4 x, 4 y
  EXPECT_NEAR(q[0], 0.75, 1e-12);
  EXPECT_NEAR(q[1], 0.25, 1e-12);
}

// Power on texels that no UV triangle covers is in no texel's irradiance: the user is told
// (issue 31: an all-zero lightmap from degenerate UVs exited 0 without a word while its header
// said 1.58 W). At most kMaxUncoveredPowerFraction of it uncovered is rounding at UV seams, no warning.
TEST(Lightmap, PowerOutsideTheUvsIsWarnedAbout) {
  bake::Lightmap m;
  m.receiver = "Floor/0";
  m.powerW = 1.58;
  m.uncoveredPowerW = 1.58;
  m.surfaceArea = 0.0;
  const std::string all = bake::lightmapWarning(m);
  EXPECT_NE(all.find("Floor/0"), std::string::npos) << all;
  EXPECT_NE(all.find("0%"), std::string::npos) << all;
  EXPECT_NE(all.find("no area"), std::string::npos) << all;
  m.surfaceArea = 4.0;
  m.uncoveredPowerW = 0.79;
  EXPECT_NE(bake::lightmapWarning(m).find("50%"), std::string::npos) << bake::lightmapWarning(m);
  m.uncoveredPowerW = 0.5 * bake::kMaxUncoveredPowerFraction * m.powerW;
  EXPECT_EQ(bake::lightmapWarning(m), "");
  m.powerW = 0.0;
  m.uncoveredPowerW = 0.0;
  EXPECT_EQ(bake::lightmapWarning(m), "") << "an unlit receiver is not a UV problem";
}

}  // namespace
}  // namespace caustic

