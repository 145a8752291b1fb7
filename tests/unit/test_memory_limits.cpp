// Issue 12, items 9-12 at the library level: the light-image memory estimate (bake/
// light_image_budget.h) bounds what built light images hold and refuses the issue's 4096 / level 8
// case while every example scene fits the default limit; the working-set check (bake/
// process_memory.h); capped input files (scene/input_file.h); a NUL byte reported with its place;
// the honest progress line; the scene hash, the .vdb metadata comparison and the content-derived
// file UUID; the reason given for an empty bake.
#include "bake/adaptive_light_image.h"
#include "bake/bake_report.h"
#include "bake/baker.h"
#include "bake/light_image_budget.h"
#include "bake/process_memory.h"
#include "bake/progress.h"
#include "bake/vdb_io.h"
#include "bake_quietly.h"
#include "render/caustics_match.h"
#include "scene/density_field.h"
#include "scene/errors.h"
#include "scene/input_file.h"
#include "scene/scene_hash.h"
#include "scene/scene_json.h"
#include "expect_contains.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace caustic {
namespace {

namespace fs = std::filesystem;

Scene dataScene(const std::string& name) { return loadScene(std::string(CAUSTICS_DATA_DIR) + "/scenes/" + name + ".json"); }

bake::RefinementSettings refinementOf(const Scene& scene) {
  bake::RefinementSettings r;
  r.baseResolution = scene.bake.lightImageResolution;
  r.maxLevel = scene.bake.lightImageMaxLevel;
  r.maxAngleRadians = scene.bake.refineAngleDegrees * M_PI / 180.0;
  r.maxFluxRatio = scene.bake.refineFluxRatio;
  r.maxBeamWidth = scene.bake.maxBeamWidthVoxels * scene.bake.voxelSize;
  r.minBeamWidth = scene.bake.minBeamWidthVoxels * scene.bake.voxelSize;
  r.weakBranchThroughput = scene.bake.weakBranchThroughput;
  return r;
}

bake::PathTraceSettings traceOf(const Scene& scene) {
  bake::PathTraceSettings t;
  t.maxSpecularEvents = scene.bake.maxSpecularEvents;
  return t;
}

// The estimate is above what built light images hold: their structure (vertices and cells) and
// the paths of the largest tile (as counted by vertexBytes, one tile at a time: one thread), for
// the glass sphere at several levels and for a tiny bead refined deep.
TEST(LightImageBudget, BoundsBuiltLightImages) {
  Scene sphere = dataScene("glass_sphere");
  const RayTracer tracer(sphere);
  for (int level = 0; level <= 3; ++level) {
    sphere.bake.lightImageResolution = 16;
    sphere.bake.lightImageMaxLevel = level;
    const bake::RefinementSettings r = refinementOf(sphere);
    const bake::LightImageEstimate e = bake::estimateLightImages(sphere, tracer, r, traceOf(sphere), 1);
    const bake::AdaptiveLightImage image(tracer, bake::LightEmitter(sphere, sphere.lights[0]), r, traceOf(sphere), 0.0, nullptr);
    const bake::LightImage& structure = image.structure();
    double largestTile = 0.0;
    for (size_t t = 0; t < image.tileCount(); ++t) {
      double bytes = 0.0;
      for (const auto& v : image.tile(t).vertices) bytes += bake::vertexBytes(v);
      largestTile = std::max(largestTile, bytes);
    }
    // A quadtree over the base cells (the tiles) with 4 children per refined cell.
    const double cells = double(structure.leaves.size()) + double(structure.leaves.size() - image.tileCount()) / 3.0;
    const double built = double(structure.vertices.size()) * bake::kBytesPerStructureVertex +
                         cells * bake::kBytesPerCell + largestTile;
    EXPECT_GE(e.vertices, double(structure.vertices.size())) << "level " << level;
    EXPECT_GE(e.cells, double(structure.leaves.size())) << "level " << level;
    EXPECT_GE(e.bytes(), built) << "level " << level << ": largest tile " << largestTile << " bytes";
    EXPECT_GT(e.probeRays, 0);
    // Not absurdly loose either: within 50x of the vertices built (the sphere fills its cone).
    EXPECT_LE(e.vertices, 50.0 * double(structure.vertices.size())) << "level " << level;
  }
  const Scene bead = parseScene(R"({
    "version": 1,
    "lights": [{"name": "key", "position": [0, 0, 3.0], "intensity": 10.0}],
    "materials": [{"name": "glass", "type": "dielectric", "ior": 1.5}],
    "shapes": [{"name": "bead", "type": "sphere", "center": [0, 0, 1.0], "radius": 0.0025, "material": "glass"}],
    "camera": {"eye": [0, -3, 1], "look_at": [0, 0, 1], "fov_y_degrees": 40, "width": 64, "height": 64},
    "bake": {"bounds": {"min": [-0.08, -0.08, 0.93], "max": [0.08, 0.08, 1.01]}, "voxel_size": 0.002,
             "light_image_resolution": 32, "light_image_max_level": 9, "max_specular_events": 2,
             "narrow_band_voxels": 0}})", "bead.json");
  const RayTracer beadTracer(bead);
  const bake::RefinementSettings r = refinementOf(bead);
  const bake::LightImageEstimate e = bake::estimateLightImages(bead, beadTracer, r, traceOf(bead));
  const bake::AdaptiveLightImage image(beadTracer, bake::LightEmitter(bead, bead.lights[0]), r, traceOf(bead), 0.0, nullptr);
  EXPECT_GE(e.vertices, double(image.structure().vertices.size()));
  // A level-0 mask times 4^9 would be ~10^6 cells per masked cell: the bead's own cone keeps it small.
  EXPECT_LT(e.bytes(), 1073741824.0 * 0.5);
}

TEST(LightImageBudget, RefusesTheIssueCaseAndFitsEveryExampleScene) {
  for (const char* name : {"glass_sphere", "ring", "flat_mirror", "pool", "bumpy_mirror"}) {
    const Scene scene = dataScene(name);
    const RayTracer tracer(scene);
    EXPECT_NO_THROW(bake::checkLightImagesFit(scene, tracer, refinementOf(scene), traceOf(scene), scene.bake.memoryLimitGiB))
        << name;
  }
  Scene scene = dataScene("glass_sphere");
  scene.bake.lightImageResolution = 4096;
  scene.bake.lightImageMaxLevel = 8;
  const RayTracer tracer(scene);
  try {
    bake::checkLightImagesFit(scene, tracer, refinementOf(scene), traceOf(scene), scene.bake.memoryLimitGiB);
    ADD_FAILURE() << "light_image_resolution 4096 with light_image_max_level 8 was not refused";
  } catch (const ResourceError& e) {
    EXPECT_CONTAINS(e.what(), "glass_sphere.json: /bake: the light image is too large");
    EXPECT_CONTAINS(e.what(), "bake.light_image_resolution 4096, bake.light_image_max_level 8");
    EXPECT_CONTAINS(e.what(), "GiB, over the limit of 8 GiB (bake.memory_limit_gib)");
    EXPECT_CONTAINS(e.what(), "upper bound");
  }
}

TEST(WorkingSet, ChecksTheResidentMemoryAgainstTheLimit) {
  const uint64_t rss = bake::residentBytes();
  EXPECT_GT(rss, uint64_t(1) << 20);  // a process linking OpenVDB holds more than a MiB
  EXPECT_NO_THROW(bake::checkWorkingSet(1e6, "testing"));
  EXPECT_NO_THROW(bake::checkWorkingSet(0.0, "testing"));  // 0: unchecked
  try {
    bake::checkWorkingSet(double(rss) / 1073741824.0 / 4.0, "testing the limit");
    ADD_FAILURE() << "a limit of a quarter of the resident memory passed";
  } catch (const ResourceError& e) {
    EXPECT_CONTAINS(e.what(), "while testing the limit");
    EXPECT_CONTAINS(e.what(), "bake.memory_limit_gib");
  }
}

class InputFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("caustic_input_files_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(InputFiles, RefusesDevicesAndFilesOverTheCap) {
  try {
    loadScene("/dev/zero");
    ADD_FAILURE() << "/dev/zero was read as a scene";
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), "/dev/zero: cannot open scene file: is not a regular file");
  }
  const fs::path big = dir_ / "big.json";
  { std::ofstream(big.string()) << "{}"; }
  fs::resize_file(big, kMaxSceneFileBytes + 1);  // sparse: no disk space used
  try {
    loadScene(big.string());
    ADD_FAILURE() << "a scene file over the cap was read";
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), big.string() + ": scene file refused: is 64.0 MiB, over the 64 MiB limit for scene files");
  }
  const fs::path small = dir_ / "small.txt";
  { std::ofstream(small.string()) << "0123456789"; }
  EXPECT_EQ(readInputFile(small.string(), 10, "test files"), "0123456789");
  EXPECT_THROW(readInputFile(small.string(), 9, "test files"), InputError);
}

TEST(SceneJson, NulByteIsReportedWithItsPlace) {
  const std::string text = std::string("{\n  \"version\": 1,\n  ") + '\0' + "\"lights\": []\n}\n";
  try {
    parseScene(text, "nul.json");
    ADD_FAILURE() << "a NUL byte was accepted";
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), "nul.json:3:3: malformed JSON: a NUL byte");
    EXPECT_CONTAINS(e.what(), "byte offset " + std::to_string(text.find('\0')));  // 0-based
  }
}

TEST(Progress, RemainingTimeOnlyFromAFairSample) {
  // One face of six after a second: no estimate (the issue's "~2 s left" on a run that never ended).
  const std::string faces = bake::progressLine("light image", 1, 6, 1.0);
  EXPECT_EQ(faces.find("left"), std::string::npos) << faces;
  EXPECT_CONTAINS(faces, "1 of 6 done, 1.0 s elapsed");
  // 1% of many items: no estimate yet, only the elapsed time.
  const std::string early = bake::progressLine("rasterizing", 10, 1000, 5.0);
  EXPECT_EQ(early.find("left"), std::string::npos) << early;
  EXPECT_CONTAINS(early, "5.0 s elapsed");
  // Half of them after 10 s: about 10 s left.
  EXPECT_CONTAINS(bake::progressLine("rasterizing", 500, 1000, 10.0), "~10 s left");
}

const char* kSceneText = R"({
  "version": 1,
  "lights": [{"name": "key", "position": [0, 0, 3.0], "intensity": 10.0}],
  "materials": [{"name": "glass", "type": "dielectric", "ior": 1.5}, {"name": "floor", "type": "diffuse"}],
  "shapes": [{"name": "ball", "type": "sphere", "center": [0, 0, 1.0], "radius": 0.5, "material": "glass"},
             {"name": "floor", "type": "quad", "corner": [-2, -2, 0], "edge1": [4, 0, 0], "edge2": [0, 4, 0], "material": "floor"}],
  "camera": {"eye": [0, -3, 1], "look_at": [0, 0, 1], "fov_y_degrees": 40, "width": 64, "height": 64},
  "bake": {"voxel_size": 0.05, "light_image_resolution": 16, "max_specular_events": 4}
})";

std::string edited(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

TEST(SceneHash, FollowsWhatChangesTheGridsOnly) {
  const std::string h = sceneContentHash(parseScene(kSceneText, "a.json"));
  EXPECT_EQ(h.rfind("fnv1a64:", 0), 0u) << h;
  EXPECT_EQ(h, sceneContentHash(parseScene(kSceneText, "elsewhere/b.json")));  // not the path
  EXPECT_EQ(h, sceneContentHash(parseScene(edited(kSceneText, "\"width\": 64", "\"width\": 640"), "a.json")));
  EXPECT_EQ(h, sceneContentHash(parseScene(edited(kSceneText, "\"light_image_resolution\": 16", "\"light_image_resolution\": 32"), "a.json")));
  EXPECT_NE(h, sceneContentHash(parseScene(edited(kSceneText, "\"intensity\": 10.0", "\"intensity\": 11.0"), "a.json")));
  EXPECT_NE(h, sceneContentHash(parseScene(edited(kSceneText, "\"radius\": 0.5", "\"radius\": 0.51"), "a.json")));
  EXPECT_NE(h, sceneContentHash(parseScene(edited(kSceneText, "\"ior\": 1.5", "\"ior\": 1.33"), "a.json")));
}

// Issue 31, item 6: a density grid replaced by another with the same path, bounds and maximum
// (a voxel inside changed) used to keep the hash, so caustic-render took caustics baked with the
// other smoke. The values are hashed too; the same grid read twice hashes the same.
TEST(SceneHash, CoversTheDensityGridsValues) {
  openvdb::initialize();
  auto densityScene = [](float inner) {
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(0.1));
    grid->tree().setValue(openvdb::Coord(0, 0, 0), 2.0f);  // the maximum and the bounds' corners
    grid->tree().setValue(openvdb::Coord(4, 4, 4), 1.0f);
    grid->tree().setValue(openvdb::Coord(2, 2, 2), inner);
    Scene scene = parseScene(kSceneText, "a.json");
    Medium m;
    m.name = "smoke";
    m.scattering = Rgb(0.5);
    m.density = std::make_shared<const DensityField>(grid, Mat4::identity(), 1.0, "smoke.vdb");
    m.densityStep = 0.05;
    scene.media.push_back(m);
    return scene;
  };
  const Scene a = densityScene(0.5f), b = densityScene(0.25f);
  ASSERT_EQ(a.media[0].density->maxDensity(), b.media[0].density->maxDensity());
  ASSERT_EQ(a.media[0].density->boundsMax(), b.media[0].density->boundsMax());
  EXPECT_NE(sceneContentHash(a), sceneContentHash(b));
  EXPECT_EQ(sceneContentHash(a), sceneContentHash(densityScene(0.5f)));
}

TEST(CausticsMatch, NamesEachFieldWithBothValues) {
  const Scene scene = parseScene(kSceneText, "a.json");
  openvdb::MetaMap meta;
  meta.insertMeta("caustic_scene", openvdb::StringMetadata("a.json"));
  meta.insertMeta("caustic_voxel_size", openvdb::DoubleMetadata(0.05));
  meta.insertMeta("caustic_bounds_auto", openvdb::BoolMetadata(true));
  meta.insertMeta("caustic_scene_hash", openvdb::StringMetadata(sceneContentHash(scene)));
  EXPECT_TRUE(render::causticsMismatches(meta, "c.vdb", scene).empty());
  meta.insertMeta("caustic_voxel_size", openvdb::DoubleMetadata(0.04));
  meta.insertMeta("caustic_scene_hash", openvdb::StringMetadata("fnv1a64:0000000000000000"));
  const auto m = render::causticsMismatches(meta, "c.vdb", scene);
  ASSERT_EQ(m.size(), 2u);
  EXPECT_CONTAINS(m[0], "caustic_voxel_size is 0.04 in c.vdb (baked from a.json), but /bake/voxel_size is 0.05 in a.json");
  EXPECT_CONTAINS(m[1], "caustic_scene_hash is fnv1a64:0000000000000000 in c.vdb");
  EXPECT_CONTAINS(m[1], "a.json hashes to " + sceneContentHash(scene));
}

std::string readBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST_F(InputFiles, VdbFileUuidIsDerivedFromTheContent) {
  openvdb::initialize();
  auto grid = openvdb::FloatGrid::create(0.0f);
  grid->setName("g");
  grid->tree().setValue(openvdb::Coord(1, 2, 3), 4.0f);
  const std::string a = (dir_ / "a.vdb").string(), b = (dir_ / "b.vdb").string();
  bake::writeVdbFile(a, "test grid", openvdb::GridCPtrVec{grid});
  bake::writeVdbFile(b, "test grid", openvdb::GridCPtrVec{grid});
  const std::string bytesA = readBytes(a);
  EXPECT_EQ(bytesA, readBytes(b)) << "two writes of the same grid differ";
  openvdb::io::File file(a);
  file.open();
  EXPECT_EQ(file.getUniqueTag(), bake::contentUuid(bytesA));
  file.close();
  grid->tree().setValue(openvdb::Coord(1, 2, 3), 5.0f);
  bake::writeVdbFile(b, "test grid", openvdb::GridCPtrVec{grid});
  EXPECT_NE(readBytes(b).substr(0, 64), bytesA.substr(0, 64)) << "another grid, the same UUID";
}

TEST(EmptyBake, SaysWhyTheGridIsEmpty) {
  const Scene noSpecular = parseScene(edited(kSceneText, "\"material\": \"glass\"", "\"material\": \"floor\""), "d.json");
  const auto result = test::bakeQuietly(noSpecular);
  EXPECT_EQ(result.stats.activeVoxels, 0u);
  EXPECT_CONTAINS(bake::emptyGridReason(noSpecular, result.stats), "no mirror or dielectric shape");
}

// Issue 31: fog so dense that no path reaches the glass is named as the reason (it was blamed on
// the receivers). The light is 1.5 units above the ball's box: at sigma_t = 250 the optical depth is
// 375, far past the throughput floor 1e-6 (13.8); at sigma_t = 0.15 (depth 0.23) the fog bakes.
TEST(EmptyBake, OpaqueFogIsTheReasonNotTheReceivers) {
  auto fog = [&](const std::string& sigmaA, const std::string& sigmaS) {
    std::string text = edited(kSceneText, "\"version\": 1,", "\"version\": 2, \"media\": [{\"name\": \"murk\", \"sigma_a\": " +
                                                                  sigmaA + ", \"sigma_s\": " + sigmaS + "}], \"medium\": \"murk\",");
    return parseScene(text, "fog.json");
  };
  const Scene opaque = fog("50", "200");
  const auto dark = test::bakeQuietly(opaque);
  EXPECT_EQ(dark.stats.activeVoxels, 0u);
  const std::string why = bake::emptyGridReason(opaque, dark.stats);
  EXPECT_CONTAINS(why, "the medium 'murk' that fills the air is opaque to the lights");
  EXPECT_CONTAINS(why, "optical depth from a light to a mirror or glass shape is 375 (light 'key' to 'ball', 1.5 scene units)");
  EXPECT_EQ(why.find("diffuse"), std::string::npos) << why;
  const Scene thin = fog("0.03", "0.12");
  EXPECT_GT(test::bakeQuietly(thin).stats.activeVoxels, 0u);
}

}  // namespace
}  // namespace caustic
