// Incremental bakes of a frame sequence (issue 29 item 2; the seed paper's section 5.1: where an
// animated object moves, re-trace only the part of the light image it touches).
//
// A frame is baked in full once; every tile's rays then leave a footprint: the segment of each of
// its ray queries, from origin to hit (scene/ray_footprint.h). At the next frame the shapes that
// changed (moved, deformed, or changed material) are found by their content hashes, and a tile is
// traced again only if
//   * a segment of its footprint meets a changed shape's bounds, before or after the change, grown
//     by a margin (then one of its queries may answer differently; where none meets them, every
//     query answers as before, so the tile's deposits are the same to the last bit), or
//   * its structure from pass 1 changed (AdaptiveLightImage::tileStructureHash: pass 1 is run
//     again on the whole light image, as a full bake does).
// The grid's exact fixed-point sums (exact_grid_sum.h) make the rest exact: a traced tile's
// deposits of the previous frame are subtracted from the previous frame's sums (integers: an exact
// undoing) and the new ones added. The previous deposits are the tile's own sums where the last
// incremental frame traced it (kept for the tiles it traced: motion is continuous, so the next
// frame traces mostly the same ones), and otherwise the tile traced again on the previous frame's
// scene. The
// statistics' floating-point tallies are summed again in tile order from every tile's stored
// tally, as the full bake sums them. So the grids, and the statistics but the times, are the full
// bake's of that frame bit for bit (tests/unit/incremental_bake_test.cpp).
//
// A frame is baked in full, with the reason in BakeStats::frameReuse, when there is no previous
// frame or it cannot be reused: the lights, materials, media or bake settings changed, a changed
// shape is a diffuse receiver (the receiver band and lightmaps depend on receivers), the grid
// plan or the light images' levels differ, or the bake needs what this does not keep per tile (participating media, lightmaps, the flux
// cutoff, the model error grid, shards).
//
// Memory: the previous frame's scene, tracer and light images, the exact sums of the grids (as a
// still bake holds them before its grids are made), per tile its footprint (24 bytes a ray
// segment) and tally, and the sums of the tiles the last frame traced (at most 8 times the grid's
// sums, and at most a quarter of bake.memory_limit_gib: incremental_bake.cpp, keptSumsBudget).
// Nothing grows from frame to frame.
#pragma once
#include "baker.h"

#include <memory>

namespace caustic::bake {

class IncrementalBaker {
 public:
  IncrementalBaker();
  ~IncrementalBaker();
  IncrementalBaker(const IncrementalBaker&) = delete;
  IncrementalBaker& operator=(const IncrementalBaker&) = delete;

  // Bakes the next frame, `scene` (kept, with the tracer built for it here, for the frame after).
  // The result equals bakeCaustics(*scene, RayTracer(*scene), options) but for the times and
  // BakeStats::frameReuse. Throws what bakeCaustics throws; after a throw the next frame is baked
  // in full.
  BakeResult bake(std::shared_ptr<const Scene> scene, const BakeOptions& options);

 private:
  struct Frame;
  std::unique_ptr<Frame> previous_;
};

}  // namespace caustic::bake
