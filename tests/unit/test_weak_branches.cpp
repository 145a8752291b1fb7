// Weak-branch coarsening and merged edge refinement (bake/adaptive_light_image.h PrefixSet,
// bake/baker.cpp refineTriangle): fewer beams for the same light.
//
//  * Coarse fans tile their cells along the leaves' own edges: every outer edge of a fan is an
//    edge of a leaf triangle, or the same edge of exactly one fan of a neighbouring cell that
//    claims the same branches, so each branch still covers the light image with no cracks and no
//    overlaps (a T-vertex the fan skipped beside a leaf would leave a sliver between them).
//  * Power is taken on the leaves whatever the coarsening: the beam power of the glass sphere is
//    the same with and without it (to rounding, 1e-9), and every leaf's budget holds
//    (test_stress.cpp checks that on random scenes).
//  * Accuracy: on the glass sphere at 32 + 4 levels, the relative L1 error against the stored
//    reference is at most 2% above the uncoarsened bake's (the weak branches carry a few per cent
//    of the power, so interpolating them on coarser cells barely shows), with at least 30% fewer
//    beams. Measured (with boundary clipping, 367c2da): 176,652 -> 82,540 beams (53% fewer),
//    1.7008% -> 1.7029% L1 (0.1% above; at 32 + 5 levels 686,624 -> 243,536 beams, 0.605% ->
//    0.626%).
#include "bake/adaptive_light_image.h"
#include "bake/baker.h"
#include "bake_quietly.h"
#include "bench/grid_error.h"
#include "scene/scene_json.h"

#include <gtest/gtest.h>

#include <map>
#include <set>

using namespace caustic;

namespace {

Scene glassSphere(int maxLevel, double weakBranchThroughput) {
  Scene scene = loadScene(std::string(CAUSTICS_DATA_DIR) + "/scenes/glass_sphere.json");
  scene.bake.lightImageResolution = 32;
  scene.bake.lightImageMaxLevel = maxLevel;
  scene.bake.weakBranchThroughput = weakBranchThroughput;
  return scene;
}

}  // namespace

TEST(WeakBranches, CoarseFansFollowTheLeafEdges) {
  const Scene scene = glassSphere(3, 0.2);
  const RayTracer tracer(scene);
  bake::RefinementSettings refine;
  refine.baseResolution = scene.bake.lightImageResolution;
  refine.maxLevel = scene.bake.lightImageMaxLevel;
  refine.maxAngleRadians = scene.bake.refineAngleDegrees * M_PI / 180.0;
  refine.maxFluxRatio = scene.bake.refineFluxRatio;
  refine.maxBeamWidth = scene.bake.maxBeamWidthVoxels * scene.bake.voxelSize;
  refine.minBeamWidth = scene.bake.minBeamWidthVoxels * scene.bake.voxelSize;
  refine.weakBranchThroughput = scene.bake.weakBranchThroughput;
  bake::PathTraceSettings trace;
  const bake::LightImage image = bake::buildLightImage(scene, tracer, scene.lights[0].position, refine, trace, nullptr);
  ASSERT_GT(image.coarseTriangles, 0u);

  std::set<std::pair<uint32_t, uint32_t>> leafEdges;
  for (const auto& t : image.triangles)
    if (!t.coarse)
      for (int e = 0; e < 3; ++e)
        leafEdges.insert(std::minmax(t.vertex[e], t.vertex[(e + 1) % 3]));
  // Within one fan every edge from the centre is shared by two of its triangles; the outer edges
  // (vertex 1 -> 2) appear once, and must be leaf edges or shared with a fan of the same branches.
  std::map<int32_t, std::map<std::pair<uint32_t, uint32_t>, int>> fanEdges;
  std::map<std::pair<uint32_t, uint32_t>, std::vector<std::set<std::vector<uint32_t>>>> outerEdges;
  uint64_t coarse = 0, bareEdges = 0;
  for (const auto& t : image.triangles) {
    if (!t.coarse) continue;
    ++coarse;
    ASSERT_GE(t.branches, 0);
    ASSERT_LT(size_t(t.branches), image.branchSets.size());
    const auto& set = image.branchSets[size_t(t.branches)];
    EXPECT_FALSE(set.empty());
    outerEdges[std::minmax(t.vertex[1], t.vertex[2])].emplace_back(set.begin(), set.end());
    for (int e = 0; e < 3; ++e) ++fanEdges[t.branches][std::minmax(t.vertex[e], t.vertex[(e + 1) % 3])];
  }
  EXPECT_EQ(coarse, image.coarseTriangles);
  for (const auto& [edge, sets] : outerEdges) {
    if (leafEdges.count(edge)) continue;
    ++bareEdges;
    EXPECT_TRUE(sets.size() == 2 && sets[0] == sets[1])
        << "a fan edge between vertices " << edge.first << " and " << edge.second
        << " is neither a leaf edge nor shared by two fans of the same branches (" << sets.size() << " fans)";
  }
  EXPECT_GT(bareEdges, 0u) << "no fan edge between two fans of the same branches: the case is not exercised";
  for (const auto& [set, edges] : fanEdges)
    for (const auto& [edge, count] : edges) EXPECT_LE(count, 2) << "fan set " << set << " overlaps itself";
}

TEST(WeakBranches, SamePowerFewerBeamsAndNoLossOfAccuracy) {
  const bake::BakeResult plain = test::bakeQuietly(glassSphere(4, 0.0));
  const bake::BakeResult coarse = test::bakeQuietly(glassSphere(4, 0.2));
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
