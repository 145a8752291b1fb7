// A shard plan (issue 29, item 4: 4 shards plus the merge within 1.1x the one-machine CPU time).
// Every shard of a farm bake needs pass 1 of the light images (the quadtree of every light's
// adaptive light image, adaptive_light_image.h) to know its tiles, and pass 1 traces every light
// image's refinement rays: on glass_sphere about 12% of a whole bake, so 4 shards that each ran it
// cost 1.44x. `caustic-bake SCENE --write-shard-plan PLAN` runs pass 1 once and writes what it
// decided (LightImagePass1 per light, the levels chosen); `caustic-bake SCENE --shard K/N
// --shard-plan PLAN` rebuilds the same structure from it without tracing, so the shards' sums,
// and the merged file, are the same bit for bit as without a plan.
//
// The file (binary, little-endian): "CAUSTIC-SHARD-PLAN\n", the format version (uint32), the
// program's version, the scene's content hash (scene_hash.h) and a hash of every bake setting
// (strings: uint64 length, bytes); the light count and, per light, its maximum level and the level
// asked (int32), its beam bounds (6 doubles), its face count and per face its tile count and per
// tile the cells (count, then key uint64 and is-leaf uint8 each), the capped cells (count, keys)
// and the tolerance-capped count; then FNV-1a 64 of every byte before it. A plan of another scene,
// other settings or another program, a file cut short or altered, or cells that are not a
// refinement of the scene's light image are refused naming the file (InputError).
#pragma once
#include "adaptive_light_image.h"
#include "light_image_levels.h"

#include "scene/atomic_write.h"
#include "scene/scene.h"

#include <string>
#include <vector>

namespace caustic::bake {

struct ShardPlan {
  std::string path;  // the file it was read from (messages)
  LightImageLevels levels;
  std::vector<LightImagePass1> images;  // per light
};

// Writes `plan` of `scene` (its settings final) into the temporary file of `out` (not committed).
void writeShardPlan(const ShardPlan& plan, const Scene& scene, StagedOutput& out);

// Reads the plan at `path` for `scene` (settings final). Throws InputError naming the file.
ShardPlan readShardPlan(const std::string& path, const Scene& scene);

// A hash of every bake setting (incremental_bake.cpp compares them one by one).
uint64_t bakeSettingsHash(const BakeSettings& settings);

}  // namespace caustic::bake
