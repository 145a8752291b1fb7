// Weak-branch coarsening and merged edge refinement (bake/adaptive_light_image.h PrefixSet,
// bake/baker.cpp refineTriangle): fewer beams for the same light.
//
//  * Coarse fans tile their cells along the leaves' own edges: every outer edge of a fan is an
//    edge of a leaf triangle, or the same edge of exactly one fan of a neighbouring cell that
//    claims the same branches, so each branch still covers the light image with no cracks and no
//    overlaps (a T-vertex the fan skipped beside a leaf would leave a sliver between them).
//  * Power and accuracy with and without it: test_weak_branches_accuracy.cpp (a slow test).
#include "bake/adaptive_light_image.h"
#include "glass_sphere_scene.h"

#include <gtest/gtest.h>

#include <map>
#include <set>

using namespace caustic;

TEST(WeakBranches, CoarseFansFollowTheLeafEdges) {
  const Scene scene = test::glassSphere(3, 0.2);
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

