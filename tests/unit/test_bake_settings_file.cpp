// caustic-bake --settings (issue 30, item 2): the settings file is a partial overlay. Each key it
// gives replaces that one setting, over a native scene's own "bake" object or a glTF scene's
// defaults, and every other setting stays; the command line's options override the file in turn
// (scene < settings file < options). Unknown keys and bad values are still errors naming the file
// and the JSON pointer.
#include "bake/bake_command_line.h"

#include "gltf_test_scene.h"

#include "scene/errors.h"
#include "scene/scene.h"
#include "scene/scene_file.h"
#include "scene/scene_gltf.h"
#include "scene/scene_json.h"
#include "expect_contains.h"

#include <CLI/CLI.hpp>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace caustic {
namespace {

namespace fs = std::filesystem;

const std::string kGlassSphere = std::string(CAUSTICS_DATA_DIR) + "/scenes/glass_sphere.json";

// The settings (by their scene-file key) in which `a` and `b` differ: every BakeSettings field.
std::vector<std::string> differences(const BakeSettings& a, const BakeSettings& b) {
  std::vector<std::string> keys;
  auto check = [&](bool same, const char* key) {
    if (!same) keys.push_back(key);
  };
  bool sameBounds = a.autoBounds == b.autoBounds;
  for (int i = 0; i < 3; ++i)
    sameBounds = sameBounds && a.bounds.min[i] == b.bounds.min[i] && a.bounds.max[i] == b.bounds.max[i];
  check(sameBounds, "bounds");
  check(a.voxelSize == b.voxelSize, "voxel_size");
  check(a.lightImageResolution == b.lightImageResolution, "light_image_resolution");
  check(a.lightImageMaxLevel == b.lightImageMaxLevel, "light_image_max_level");
  check(a.quality == b.quality, "quality");
  check(a.refineAngleDegrees == b.refineAngleDegrees, "refine_angle_degrees");
  check(a.refineFluxRatio == b.refineFluxRatio, "refine_flux_ratio");
  check(a.refineFluxVariation == b.refineFluxVariation, "refine_flux_variation");
  check(a.maxBeamWidthVoxels == b.maxBeamWidthVoxels, "max_beam_width_voxels");
  check(a.minBeamWidthVoxels == b.minBeamWidthVoxels, "min_beam_width_voxels");
  check(a.edgeRefineLevels == b.edgeRefineLevels, "edge_refine_levels");
  check(a.boundaryBisections == b.boundaryBisections, "boundary_bisections");
  check(a.fluxCutoff == b.fluxCutoff, "flux_cutoff");
  check(a.fluxModel == b.fluxModel, "flux_model");
  check(a.tolerance == b.tolerance, "tolerance");
  check(a.weakBranchThroughput == b.weakBranchThroughput, "weak_branch_throughput");
  check(a.weakMediaCoarsening == b.weakMediaCoarsening, "weak_media_coarsening");
  check(a.refinePathThroughput == b.refinePathThroughput, "refine_path_throughput");
  check(a.maxSpecularEvents == b.maxSpecularEvents, "max_specular_events");
  check(a.wavelengthSamples == b.wavelengthSamples, "wavelengths/samples");
  check(a.wavelengthMinNm == b.wavelengthMinNm, "wavelengths/min_nm");
  check(a.wavelengthMaxNm == b.wavelengthMaxNm, "wavelengths/max_nm");
  check(a.spreadWavelengths == b.spreadWavelengths, "wavelengths/spread");
  check(a.receiverExtension == b.receiverExtension, "receiver_extension_voxels");
  check(a.narrowBandVoxels == b.narrowBandVoxels, "narrow_band_voxels");
  check(a.memoryLimitGiB == b.memoryLimitGiB, "memory_limit_gib");
  check(a.storeDirectLightInMedia == b.storeDirectLightInMedia, "store_direct_light_in_media");
  return keys;
}

using Keys = std::vector<std::string>;

// A folder of its own for the settings files, removed at the end of the test.
class BakeSettingsFile : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("caustic_settings_" + std::to_string(::getpid()) + "_" + info->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Writes `json` as settings.json and returns its path.
  std::string settings(const std::string& json) const {
    const std::string path = (dir_ / "settings.json").string();
    std::ofstream(path) << json;
    return path;
  }
  // The InputError message of applying `json` over `scene`; fails the test when nothing is thrown.
  std::string errorOf(Scene scene, const std::string& json) const {
    try {
      applyBakeOverrides(scene, {settings(json), 0.0});
    } catch (const InputError& e) {
      return e.what();
    }
    ADD_FAILURE() << "no InputError for " << json;
    return {};
  }

  fs::path dir_;
};

// The twin quads of test_gltf.cpp (a floor and a tilted mirror, a point light).
Scene gltfScene() {
  const std::vector<test::GltfQuad> quads = {
      {{-2.0f, 0.0f, 2.0f}, {4.0f, 0.0f, 0.0f}, {0.0f, 0.0f, -4.0f}},
      {{-0.25f, 0.5f, -0.125f}, {0.5f, 0.0f, 0.0f}, {0.0f, 0.5f, 0.25f}},
  };
  const char* materials =
      R"({"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1.0], "metallicFactor": 0.0}},
         {"name": "mirror", "pbrMetallicRoughness": {"baseColorFactor": [0.95, 0.95, 0.95, 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.0}})";
  const char* light = R"({"translation": [0.0, 1.25, 1.5], "extensions": {"KHR_lights_punctual": {"light": 0}}})";
  const char* lights = R"({"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 683.0, "name": "key"}]}})";
  return parseGltfScene(test::quadGltfJson(quads, materials, light, lights, test::dataUri(test::quadBuffer(quads)),
                                           R"(, "extensionsUsed": ["KHR_lights_punctual"])"),
                        "twin.gltf");
}

TEST_F(BakeSettingsFile, OneKeyOverANativeSceneChangesOnlyThatKey) {
  const Scene original = loadScene(kGlassSphere);
  ASSERT_EQ(original.bake.lightImageMaxLevel, 5);  // the scene's own, not the default
  Scene s = original;
  const std::string path = settings(R"({"light_image_max_level": 3})");
  applyBakeOverrides(s, {path, 0.0});
  EXPECT_EQ(s.bake.lightImageMaxLevel, 3);
  EXPECT_EQ(differences(s.bake, original.bake), Keys{"light_image_max_level"});
  EXPECT_FALSE(s.bakeSettingsFromScene);
  EXPECT_EQ(s.inputFiles.back(), path);  // no output may overwrite it

  // A nested object merges key by key too; an empty file changes nothing.
  Scene w = original;
  applyBakeOverrides(w, {settings(R"({"wavelengths": {"samples": 16}})"), 0.0});
  EXPECT_EQ(w.bake.wavelengthSamples, 16);
  EXPECT_EQ(differences(w.bake, original.bake), Keys{"wavelengths/samples"});
  Scene e = original;
  applyBakeOverrides(e, {settings("{}"), 0.0});
  EXPECT_EQ(differences(e.bake, original.bake), Keys{});
}

TEST_F(BakeSettingsFile, OneKeyOverAGltfSceneKeepsTheDerivedDefaults) {
  const Scene original = gltfScene();
  const BakeSettings defaults = defaultBakeSettings(original.geometryBounds());
  ASSERT_EQ(differences(original.bake, defaults), Keys{});
  ASSERT_DOUBLE_EQ(original.bake.voxelSize, 4.0 / kDefaultVoxelsAcross);  // the 4 m floor
  Scene s = original;
  applyBakeOverrides(s, {settings(R"({"light_image_max_level": 5})"), 0.0});
  EXPECT_EQ(s.bake.lightImageMaxLevel, 5);
  // The voxel size still from the size; the level given turns the glTF's quality off.
  EXPECT_EQ(differences(s.bake, defaults), (Keys{"light_image_max_level", "quality"}));
  // The same with --voxel-size: only the two keys given change.
  Scene v = original;
  applyBakeOverrides(v, {settings(R"({"light_image_max_level": 5})"), 0.03});
  EXPECT_DOUBLE_EQ(v.bake.voxelSize, 0.03);
  EXPECT_EQ(differences(v.bake, defaults), (Keys{"voxel_size", "light_image_max_level", "quality"}));
}

TEST_F(BakeSettingsFile, BadKeysAndValuesNameTheFileAndThePlace) {
  const Scene sphere = loadScene(kGlassSphere);
  const std::string file = (dir_ / "settings.json").string();
  EXPECT_CONTAINS(errorOf(sphere, R"({"light_image_max_levle": 3})"),
                  file + ": /light_image_max_levle: unknown key \"light_image_max_levle\" in the bake settings");
  EXPECT_CONTAINS(errorOf(gltfScene(), R"({"flux_cutof": 0.1})"), file + ": /flux_cutof: unknown key \"flux_cutof\"");
  EXPECT_CONTAINS(errorOf(sphere, R"({"wavelengths": {"sample": 16}})"), file + ": /wavelengths/sample: unknown key");
  EXPECT_CONTAINS(errorOf(sphere, R"({"light_image_max_level": 21})"), file + ": /light_image_max_level: expected");
  EXPECT_CONTAINS(errorOf(sphere, R"({"voxel_size": 0})"), file + ": /voxel_size: expected a number > 0");
  EXPECT_CONTAINS(errorOf(sphere, "[]"), file + ": /: expected the bake settings (a JSON object)");
  // Checks that tie two keys together use the scene's value of the one the file leaves out
  // (the sphere's light image is 64 cells at 5 levels), and name the key the file gives.
  EXPECT_CONTAINS(errorOf(sphere, R"({"light_image_max_level": 15})"),
                  file + ": /light_image_max_level: expected a level with light_image_resolution * 2^level <= 2^20, got 15");
  Scene deep = sphere;
  deep.bake.lightImageMaxLevel = 10;
  EXPECT_CONTAINS(errorOf(deep, R"({"light_image_resolution": 4096})"),
                  file + ": /light_image_resolution: expected a resolution with light_image_resolution * "
                         "2^light_image_max_level <= 2^20 (light_image_max_level 10, not given here), got 4096");
  EXPECT_CONTAINS(errorOf(sphere, R"({"wavelengths": {"min_nm": 790}})"),
                  file + ": /wavelengths/min_nm: expected a wavelength less than max_nm (780.0 nm, not given here), got 790.0");
  EXPECT_CONTAINS(errorOf(sphere, R"({"wavelengths": {"min_nm": 500, "max_nm": 450}})"),
                  file + ": /wavelengths/max_nm: expected a wavelength greater than min_nm (500.0 nm), got 450.0");
  // The voxel index range: blamed on the key the file changed.
  EXPECT_CONTAINS(errorOf(sphere, R"({"bounds": {"min": [-1e9, -1, -1], "max": [1, 1, 1]}})"),
                  file + ": /bounds: the voxel size 0.02 puts voxel indices outside OpenVDB's range");
  EXPECT_CONTAINS(errorOf(sphere, R"({"voxel_size": 1e-5})"), file + ": /voxel_size: expected a number >= 1.5e-05");
}

// The scene's own bake object keeps its required keys: only the settings file is partial.
TEST_F(BakeSettingsFile, TheScenesOwnBakeObjectStillRequiresItsKeys) {
  std::ifstream in(kGlassSphere);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string key = "\"light_image_resolution\": 64,";
  const auto at = text.find(key);
  ASSERT_NE(at, std::string::npos);
  text.erase(at, key.size());
  try {
    parseScene(text, "sphere.json");
    ADD_FAILURE() << "a bake object without light_image_resolution is accepted";
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), "sphere.json: /bake/light_image_resolution: expected an integer in 1..4096, got nothing (this key is required)");
  }
}

// Scene < settings file < command line, through caustic-bake's own option parser.
TEST_F(BakeSettingsFile, OptionsBeatTheFileWhichBeatsTheScene) {
  const Scene original = loadScene(kGlassSphere);
  const std::string path =
      settings(R"({"tolerance": 0.1, "flux_model": "wavefront", "voxel_size": 0.05, "light_image_max_level": 4})");
  bake::BakeCommandLine command;
  CLI::App app;
  command.addOptions(app);
  std::vector<std::string> args = {"caustic-bake", kGlassSphere,   "-o",           "out.vdb",    "--settings",
                                   path,           "--tolerance",  "0.2",          "--voxel-size", "0.03"};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  app.parse(int(argv.size()), argv.data());

  Scene s = original;
  applyBakeOverrides(s, command.overrides);
  command.applyTo(s);
  EXPECT_DOUBLE_EQ(s.bake.tolerance, 0.2);                   // --tolerance over the file's 0.1
  EXPECT_DOUBLE_EQ(s.bake.voxelSize, 0.03);                  // --voxel-size over the file's 0.05
  EXPECT_EQ(s.bake.fluxModel, FluxModel::Wavefront);         // the file's, no option
  EXPECT_EQ(s.bake.lightImageMaxLevel, 4);                   // the file's over the scene's 5
  EXPECT_EQ(differences(s.bake, original.bake), (Keys{"voxel_size", "light_image_max_level", "flux_model", "tolerance"}));
}

}  // namespace
}  // namespace caustic
