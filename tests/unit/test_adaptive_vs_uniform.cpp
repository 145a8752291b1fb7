// Adaptive against uniform light image at equal error (issue "Adaptive, energy-exact beams",
// tests and figures: adaptive uses at least 5x fewer beams on the ring and on the glass sphere).
//
// Stated without interpolation: a uniform light image given at least 5 times the adaptive bake's
// beams must still be less accurate than it, against the stored converged reference
// (tests/data/references, cross-checked by photons). Then the uniform image needs more than 5
// times the beams to reach the adaptive error. tools/bench measures the same ratio on its
// ladders, interpolated at 1% relative L1 (docs/benchmarks.md).
//
// The adaptive settings are the bench's ladder points nearest 1%: glass sphere 32 + 5 levels,
// ring 32 + 4 (both with their default edge refinement); the uniform resolution is the one at
// about 5 times those beams (beams grow as its square), without edge refinement (the bench's
// uniform series). The exact box filter (issue 11) with 12 boundary bisections gives the adaptive
// bakes more beams (glass 327,440, ring 144,388), so the uniform resolutions went 1400 -> 1700 and
// 1200 -> 1300 to keep the 5x premise. Measured before that change on 2 cores (Release):
//   glass sphere: adaptive 243,536 beams, 0.626% rel. L1 (7.6 s);
//                 uniform 1400: 1,227,546 beams (5.04x), 0.751% (9.0 s);
//   ring:         adaptive 132,640 beams, 0.730% (1.3 s);
//                 uniform 1200: 668,061 beams (5.04x), 1.269% (26 s).
#include "bake/baker.h"
#include "bake_quietly.h"
#include "bench/grid_error.h"
#include "scene/scene_json.h"

#include <gtest/gtest.h>

using namespace caustic;

namespace {

struct Run {
  uint64_t beams = 0;
  double relL1 = 0.0;
};

Run bakeAgainstReference(const std::string& name, int resolution, int maxLevel, int edgeLevels) {
  Scene scene = loadScene(std::string(CAUSTICS_DATA_DIR) + "/scenes/" + name + ".json");
  scene.bake.lightImageResolution = resolution;
  scene.bake.lightImageMaxLevel = maxLevel;
  if (edgeLevels >= 0) scene.bake.edgeRefineLevels = edgeLevels;
  const bake::BakeResult result = test::bakeQuietly(scene);
  const openvdb::FloatGrid::Ptr reference =
      bench::readFluenceGrid(std::string(CAUSTICS_TEST_DATA_DIR) + "/references/" + name + ".vdb");
  return {result.stats.beams, bench::compareFluence(*result.fluence, *reference).relL1};
}

void expectFiveTimesFewerBeams(const std::string& name, int adaptiveLevels, int uniformResolution) {
  const Run adaptive = bakeAgainstReference(name, 32, adaptiveLevels, -1);
  const Run uniform = bakeAgainstReference(name, uniformResolution, 0, 0);
  ::testing::Test::RecordProperty("adaptive_beams", std::to_string(adaptive.beams));
  ::testing::Test::RecordProperty("adaptive_relative_l1", std::to_string(adaptive.relL1));
  ::testing::Test::RecordProperty("uniform_beams", std::to_string(uniform.beams));
  ::testing::Test::RecordProperty("uniform_relative_l1", std::to_string(uniform.relL1));
  ASSERT_GT(adaptive.beams, 0u);
  // The premise: the uniform image really has the 5x budget.
  EXPECT_GE(double(uniform.beams), 5.0 * double(adaptive.beams))
      << name << ": uniform " << uniformResolution << " has " << uniform.beams << " beams, adaptive " << adaptive.beams;
  EXPECT_GT(uniform.relL1, adaptive.relL1)
      << name << ": uniform " << uniformResolution << " (" << uniform.beams << " beams) reaches relative L1 "
      << uniform.relL1 << ", below the adaptive bake's " << adaptive.relL1 << " with " << adaptive.beams
      << " beams: the adaptive light image is not 5x more efficient";
}

}  // namespace

TEST(AdaptiveVsUniform, GlassSphereFiveTimesFewerBeamsAtEqualError) { expectFiveTimesFewerBeams("glass_sphere", 5, 1700); }
TEST(AdaptiveVsUniform, RingFiveTimesFewerBeamsAtEqualError) { expectFiveTimesFewerBeams("ring", 4, 1300); }
