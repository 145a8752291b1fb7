// Flux density cutoff (paper 5.2, bake.flux_cutoff): beams are not rasterized past the point where
// they stay fainter than a fraction of the scene's peak node flux density, unless they reconverge.
// On the glass sphere (uniform 64, 8 events) with a cutoff of 1e-5 of the peak the faint
// inner-reflection branches are cut: fewer sections, the power of the cut beams reported, and the
// grid within 1% relative L1 of the uncut bake. Measured: 41362 -> 32810 sections, 3.2% of the
// beam power cut (mostly outside the narrow band), relative L1 0.09%. The peak is a node near the
// focus inside the glass, so the cutoff is steep: 1e-4 already cuts 11.6% of the power and moves
// the grid by 2.9% (the sphere's faint outer reflection).
#include "bake/baker.h"
#include "bake_quietly.h"
#include "bench/grid_error.h"
#include "scene/scene_json.h"

#include <gtest/gtest.h>

using namespace caustic;

namespace {

bake::BakeResult bakeGlassSphere(double cutoff) {
  Scene scene = loadScene(std::string(CAUSTICS_DATA_DIR) + "/scenes/glass_sphere.json");
  scene.bake.lightImageResolution = 64;
  scene.bake.lightImageMaxLevel = 0;
  scene.bake.fluxCutoff = cutoff;
  return test::bakeQuietly(scene);
}

}  // namespace

TEST(FluxCutoff, CutsFaintBeamsAndReportsTheirPower) {
  const bake::BakeResult full = bakeGlassSphere(0.0);
  const bake::BakeResult cut = bakeGlassSphere(1e-5);
  EXPECT_EQ(full.stats.cutBeams, 0u);
  EXPECT_EQ(full.stats.cutPowerW, 0.0);
  EXPECT_GT(cut.stats.cutoffFluxDensity, 0.0);
  EXPECT_GT(cut.stats.cutBeams, 0u);
  EXPECT_GT(cut.stats.cutPowerW, 0.0);
  EXPECT_LT(cut.stats.cutPowerW, cut.stats.specularPowerW);
  EXPECT_LT(cut.stats.sections, full.stats.sections);
  EXPECT_EQ(cut.stats.beams, full.stats.beams);  // beams are cut short, not dropped from the count
  const bench::GridError err = bench::compareFluence(*cut.fluence, *full.fluence);
  EXPECT_LT(err.relL1, 0.01) << "cut vs uncut: relative L1 " << err.relL1 << ", bias " << err.relBias();
  RecordProperty("sections_full", std::to_string(full.stats.sections));
  RecordProperty("sections_cut", std::to_string(cut.stats.sections));
  RecordProperty("cut_power_fraction", std::to_string(cut.stats.cutPowerW / cut.stats.specularPowerW));
  RecordProperty("relative_l1", std::to_string(err.relL1));
}
