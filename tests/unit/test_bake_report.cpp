// The bake summary and --stats name what the bake was asked for and what it reached (issue 30,
// item 1: a default glTF bake looked faceted and nothing said it was an unrefined light image).
#include "bake/bake_report.h"
#include "expect_contains.h"

#include <gtest/gtest.h>

#include <string>

namespace caustic {
namespace {

TEST(BakeReport, SummaryAndStatsNameTheVoxelSizeAndTheLightImageLevels) {
  bake::BakeStats s;
  s.voxelSize = 0.02;
  s.lightImageResolution = 64;
  s.lightImageMaxLevel = 5;
  s.leavesPerLevel = {10, 0, 4, 7};  // the finest leaves at level 3
  std::string summary = bake::formatSummary(s, 0);
  EXPECT_CONTAINS(summary, "voxel size 0.02, light image 64 + 5 levels (finest leaves at level 3)\n");
  EXPECT_EQ(summary.find("no refinement"), std::string::npos);
  const nlohmann::json j = bake::statsToJson(s);
  EXPECT_EQ(j.at("voxel_size").get<double>(), 0.02);
  EXPECT_EQ(j.at("light_image_resolution").get<int>(), 64);
  EXPECT_EQ(j.at("light_image_max_level").get<int>(), 5);
  EXPECT_EQ(j.at("light_image_level_reached").get<int>(), 3);
  // An unrefined light image (a glTF scene's default) says so, and what to change.
  s.lightImageMaxLevel = 0;
  s.leavesPerLevel = {844};
  summary = bake::formatSummary(s, 0);
  EXPECT_CONTAINS(summary, "light image 64 + 0 levels (finest leaves at level 0): no refinement (raise bake.light_image_max_level");
}

}  // namespace
}  // namespace caustic
