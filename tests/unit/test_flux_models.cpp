// The two flux models of paper section 3 (bake.flux_model), their disagreement as an
// a-posteriori error estimate (caustic-bake --error-grid) and as a refinement criterion
// (bake.tolerance).
//  * Flat mirror: the wavefront model is exact (a flat mirror keeps the image source's spherical
//    wave) and so is the triangle area for a planar beam; the error estimate must be < 0.5% of
//    the fluence summed over the grid (measured: see RecordProperty).
//  * Ring (curved mesh mirror, smooth vertex normals): the estimate is larger there, since wide
//    beams from a curved mirror carry a flux gradient that the triangle area misses.
//  * Tolerance on the ring (wide beams allowed): a tolerance refines more cells than none, and a
//    loose tolerance is met while a strict one reports the cells capped at the maximum level.
#include "bake/baker.h"
#include "bake_quietly.h"
#include "scene/scene_json.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace caustic;

namespace {

using test::bakeQuietly;

Scene load(const std::string& name) { return loadScene(std::string(CAUSTICS_DATA_DIR) + "/scenes/" + name + ".json"); }

// Sum of the error grid over the sum of the fluence grid; asserts both finite and non-negative.
double relativeModelError(const bake::BakeResult& r) {
  EXPECT_TRUE(r.modelError);
  if (!r.modelError) return 1e300;
  double error = 0.0, fluence = 0.0;
  for (auto it = r.modelError->cbeginValueOn(); it; ++it) {
    EXPECT_TRUE(std::isfinite(*it) && *it >= 0.0f) << "error estimate " << *it << " at " << it.getCoord();
    error += *it;
  }
  for (auto it = r.fluence->cbeginValueOn(); it; ++it) fluence += *it;
  EXPECT_GT(fluence, 0.0);
  return error / fluence;
}

}  // namespace

TEST(FluxModels, ErrorEstimateIsSmallOnFlatMirrorAndLargerOnCurvedMirror) {
  const bake::BakeResult mirror = bakeQuietly(load("flat_mirror"), true);
  Scene ring = load("ring");
  ring.bake.maxBeamWidthVoxels = 64.0;
  const bake::BakeResult curved = bakeQuietly(ring, true);
  const double flat = relativeModelError(mirror), ringError = relativeModelError(curved);
  EXPECT_LT(flat, 0.005) << "flat mirror: both models are exact there";
  EXPECT_GT(ringError, flat) << "ring " << ringError << ", flat mirror " << flat;
  ::testing::Test::RecordProperty("flat_mirror_relative_estimate", std::to_string(flat));
  ::testing::Test::RecordProperty("ring_relative_estimate", std::to_string(ringError));
  // Without --error-grid no grid is made.
  EXPECT_FALSE(bakeQuietly(load("flat_mirror"), false).modelError);
}

TEST(FluxModels, ToleranceDrivesRefinementAndReportsWhetherItWasMet) {
  Scene ring = load("ring");
  ring.bake.maxBeamWidthVoxels = 64.0;
  ring.bake.refineFluxVariation = 0.0;  // only the tolerance refines beyond the geometric criteria
  ring.bake.lightImageMaxLevel = 3;
  const bake::BakeResult off = bakeQuietly(ring, false);
  ring.bake.tolerance = 0.03;
  const bake::BakeResult strict = bakeQuietly(ring, false);
  ring.bake.tolerance = 1e6;  // any two positive numbers agree within it
  const bake::BakeResult loose = bakeQuietly(ring, false);
  EXPECT_EQ(off.stats.toleranceCappedLeaves, 0u);
  EXPECT_GT(strict.stats.lightImageTriangles, off.stats.lightImageTriangles);
  EXPECT_GT(strict.stats.toleranceCappedLeaves, 0u) << "3% cannot be met at level 3 on the ring";
  EXPECT_EQ(loose.stats.toleranceCappedLeaves, 0u);
  EXPECT_EQ(loose.stats.lightImageTriangles, off.stats.lightImageTriangles);
  ::testing::Test::RecordProperty("triangles_off", std::to_string(off.stats.lightImageTriangles));
  ::testing::Test::RecordProperty("triangles_strict", std::to_string(strict.stats.lightImageTriangles));
}
