// Weak-branch coarsening (bake/adaptive_light_image.h PrefixSet) keeps power and accuracy, with
// fewer beams (test_weak_branches.cpp checks that the fans tile the light image).
//
//  * Power is taken on the leaves whatever the coarsening: the beam power of the glass sphere is
//    the same with and without it (to rounding, 1e-9), and every leaf's budget holds
//    (test_stress.cpp checks that on random scenes).
//  * Accuracy: on the glass sphere at 32 + 4 levels, the relative L1 error against the stored
//    reference is at most 2% above the uncoarsened bake's (the weak branches carry a few per cent
//    of the power, so interpolating them on coarser cells barely shows), with at least 30% fewer
//    beams. Measured (with boundary clipping, 367c2da): 176,652 -> 82,540 beams (53% fewer),
//    1.7008% -> 1.7029% L1 (0.1% above; at 32 + 5 levels 686,624 -> 243,536 beams, 0.605% ->
//    0.626%).
// Two bakes at 32 + 4 levels: labelled slow (tests/CMakeLists.txt), so the sanitizer stage skips it.
#include "bake_quietly.h"
#include "bench/grid_error.h"
#include "glass_sphere_scene.h"

#include <gtest/gtest.h>

using namespace caustic;

TEST(WeakBranches, SamePowerFewerBeamsAndNoLossOfAccuracy) {
  const bake::BakeResult plain = test::bakeQuietly(test::glassSphere(4, 0.0));
  const bake::BakeResult coarse = test::bakeQuietly(test::glassSphere(4, 0.2));
  EXPECT_EQ(plain.stats.coarseBeams, 0u);
  EXPECT_GT(coarse.stats.coarseBeams, 0u);
  EXPECT_NEAR(coarse.stats.specularPowerW, plain.stats.specularPowerW, 1e-9 * plain.stats.specularPowerW);
  EXPECT_NEAR(coarse.stats.incoherentPowerW, plain.stats.incoherentPowerW, 1e-9 * plain.stats.specularPowerW);
  EXPECT_LE(double(coarse.stats.beams), 0.7 * double(plain.stats.beams))
      << coarse.stats.beams << " beams with weak-branch coarsening, " << plain.stats.beams << " without";

  const openvdb::FloatGrid::Ptr reference =
      bench::readFluenceGrid(std::string(CAUSTICS_TEST_DATA_DIR) + "/references/glass_sphere.vdb");
  const bench::GridError errPlain = bench::compareFluence(*plain.fluence, *reference);
  const bench::GridError errCoarse = bench::compareFluence(*coarse.fluence, *reference);
  EXPECT_LE(errCoarse.relL1, 1.02 * errPlain.relL1)
      << "relative L1 " << errCoarse.relL1 << " with weak-branch coarsening, " << errPlain.relL1 << " without";
  RecordProperty("beams_plain", std::to_string(plain.stats.beams));
  RecordProperty("beams_coarse", std::to_string(coarse.stats.beams));
  RecordProperty("relative_l1_plain", std::to_string(errPlain.relL1));
  RecordProperty("relative_l1_coarse", std::to_string(errCoarse.relL1));
}
