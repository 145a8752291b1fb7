// Bounded memory (issue 11, item 4): the light image is rasterized tile by tile
// (bake/adaptive_light_image.h, AdaptiveLightImage), so the peak resident memory of a bake is the
// process before it (libraries, scene, tracer), the grids it returns and a bounded working set,
// not every vertex's paths at once. Target: peak RSS at most the resident memory before the bake
// plus twice the in-memory grids plus 100 MB, on the default glass sphere (5 levels of refinement:
// ~190k vertex rays, whose paths held at once took ~730 MB before the tiles).
//
// Measured (2 threads, this test): 132 MB before the bake (the test binary's libraries, scene and
// tracer), peak 211 MB, 23.7 MB of grids: bound 279 MB. caustic-bake on the same scene peaked at
// 1.07 GB before the tiles, 204 MB after.
// Labelled slow (tests/CMakeLists.txt): a full default bake, and AddressSanitizer's shadow memory
// would count against the bound.
#include "bake/process_memory.h"
#include "bake_quietly.h"
#include "scene/scene_json.h"

#include <gtest/gtest.h>

using namespace caustic;

TEST(BoundedMemory, PeakIsTheGridsPlusABoundedWorkingSet) {
  const Scene scene = loadScene(std::string(CAUSTICS_DATA_DIR) + "/scenes/glass_sphere.json");
  const RayTracer tracer(scene);
  const uint64_t before = bake::residentBytes();
  bake::BakeOptions options;
  options.quiet = true;
  const bake::BakeResult result = bake::bakeCaustics(scene, tracer, options);
  const double bound = double(before) + 2.0 * double(result.stats.gridBytes) + 100e6;
  EXPECT_GT(result.stats.gridBytes, 0u);
  EXPECT_LE(double(result.stats.peakRssBytes), bound)
      << "peak RSS " << result.stats.peakRssBytes / 1e6 << " MB; before the bake " << before / 1e6 << " MB, grids "
      << result.stats.gridBytes / 1e6 << " MB";
  RecordProperty("peak_rss_mb", std::to_string(result.stats.peakRssBytes / 1e6));
  RecordProperty("grid_mb", std::to_string(result.stats.gridBytes / 1e6));
  RecordProperty("before_mb", std::to_string(before / 1e6));
}
