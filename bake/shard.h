// Shards of one bake (issue 29, item 4): `caustic-bake --shard K/N` traces and rasterizes only the
// K-th of N contiguous runs of the light-image tiles (every light's tiles in the bake's fixed
// order), and writes the exact sums of its tiles (exact_grid_sum.h) with everything the merge
// needs to finish the grids (shard_file.h). Every shard builds the light images' structure (pass 1)
// and the grid plan itself: they are the same on every machine, and the runs are balanced by the
// leaves of each tile, pass 1's measure of its cost. Because the sums are exact, caustic-merge's
// sum of the N shards is the one-machine bake bit for bit, for any N.
#pragma once
#include "exact_grid_sum.h"
#include "volume_sink.h"

#include <openvdb/openvdb.h>

#include <cstdint>
#include <string>
#include <vector>

namespace caustic::bake {

struct ShardSpec {
  int index = 1;  // 1 .. count
  int count = 1;
};

// Parses "K/N" (1 <= K <= N <= kMaxShards). Throws InputError naming `option`.
ShardSpec parseShardSpec(const std::string& text, const std::string& option);
inline constexpr int kMaxShards = 100000;

// The tasks [begin, end) of shard `spec` over tasks of these weights: shard K starts at the first
// task whose preceding weights reach (K - 1) / N of the total (each task weighs 1 more than given,
// so that tasks of no weight are spread too). Contiguous, disjoint, covering every task.
struct TaskRange {
  size_t begin = 0, end = 0;
};
TaskRange shardTaskRange(const std::vector<uint64_t>& weights, const ShardSpec& spec);

// What a shard's bake hands to its file instead of grids.
struct ShardSums {
  ShardSpec spec;
  TaskRange tasks;
  size_t taskCount = 0;  // of the whole bake
  ExactGridSum fine, weakMedia;
  VolumeFinish finish;  // its masks point into keep and skip
  openvdb::MaskGrid::Ptr keep, skip;
};

}  // namespace caustic::bake
