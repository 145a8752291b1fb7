// Default-settings accuracy against converged references (issue "Adaptive, energy-exact beams",
// tests and figures): for glass_sphere and ring, the relative L1 error of the voxel fluence
// baked with the scene's shipped settings, against a converged reference, must be at most 1%.
//
// The references (tests/data/references/<scene>.vdb, fluence only) are this baker at a much finer
// light image, cross-checked by an independent photon track-length estimate: tools/make_references
// refuses to write one whose two estimates disagree by more than 1% (their figures are in
// <scene>.json next to it). They are regenerated when a grid convention changes (voxel filter,
// receiver extension, band); this test then holds the new default bake to the new reference.
//
// Measured when the references were last made (issue 11, exact box filter, 2 cores): glass sphere
// 0.26% (bake ~13 s), ring 0.093% (~2 s); see the closing notes of issue 11 for the ladders.
#include "bake/baker.h"
#include "bake_quietly.h"
#include "bench/grid_error.h"
#include "scene/scene_json.h"

#include <gtest/gtest.h>

#include <fstream>

using namespace caustic;

namespace {

std::string referenceDataPath(const std::string& rel) { return std::string(CAUSTICS_DATA_DIR) + "/" + rel; }
std::string referencePath(const std::string& name) {
  return std::string(CAUSTICS_TEST_DATA_DIR) + "/references/" + name + ".vdb";
}

void expectWithinOnePercent(const std::string& name) {
  const Scene scene = loadScene(referenceDataPath("scenes/" + name + ".json"));
  const bake::BakeResult result = test::bakeQuietly(scene);
  ASSERT_TRUE(result.fluence);
  const openvdb::FloatGrid::Ptr reference = bench::readFluenceGrid(referencePath(name));
  const bench::GridError err = bench::compareFluence(*result.fluence, *reference);
  EXPECT_GT(err.voxels, 1000u);
  EXPECT_LE(err.relL1, 0.01) << name << ": relative L1 " << err.relL1 << ", bias " << err.relBias() << " over "
                             << err.voxels << " voxels (" << err.testOnlyVoxels << " only baked, "
                             << err.referenceOnlyVoxels << " only in the reference)";
  ::testing::Test::RecordProperty("relative_l1", std::to_string(err.relL1));
  ::testing::Test::RecordProperty("relative_bias", std::to_string(err.relBias()));
  ::testing::Test::RecordProperty("beams", std::to_string(result.stats.beams));
  ::testing::Test::RecordProperty("seconds", std::to_string(result.stats.seconds));
}

}  // namespace

TEST(ReferenceAccuracy, GlassSphereDefaultSettingsWithinOnePercent) { expectWithinOnePercent("glass_sphere"); }
TEST(ReferenceAccuracy, RingDefaultSettingsWithinOnePercent) { expectWithinOnePercent("ring"); }
