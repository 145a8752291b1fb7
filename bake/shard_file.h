// A shard's file and the merge of shards (issue 29, item 4; shard.h).
//
// A shard file is a .vdb (docs/grid-format.md, "Shards") holding:
//  * the file metadata of the finished caustics file (causticsMetadata: scene, hash, settings,
//    bounds, levels), plus keys "caustic_merge_*" that every shard of one bake shares (the shard
//    count, the tile count, the fixed-point unit, the coarse media grid's factor, the fine index
//    bounds, whether the model-error grid is baked) and keys "caustic_shard_*" of this shard alone
//    (its number, its tile range, its voxels, beams and seconds);
//  * the exact sums of its tiles: Int64 grids "fine.<channel>.hi/.lo" and "weak_media.<channel>.hi/.lo"
//    (exact_grid_sum.h), in the fine grid's transform;
//  * what finishing the grids reads besides the sums: the band ("merge.keep") and the holes
//    ("merge.skip") masks, and the extinction grid ("merge.extinction") where the scene has media.
//
// mergeShards checks that the files are shards 1..N of one bake, each once (every key but
// "caustic_shard_*" equal), adds their sums (exact, so in any order), finishes the grids as the
// bake does (VolumeSink::finish) and writes the caustics file with the shared metadata: the file a
// one-machine bake writes, byte for byte.
#pragma once
#include "baker.h"

#include "scene/atomic_write.h"
#include "scene/scene.h"

#include <string>
#include <vector>

namespace caustic::bake {

// The shard file of a bake made with BakeOptions::shard, into the temporary file of `out` (not
// committed). The sums move into the file's grids: result.shard's sums are left empty.
void writeShardVdb(const BakeResult& result, const Scene& scene, StagedOutput& out);

struct MergeSummary {
  int shards = 0;
  uint64_t activeVoxels = 0;
  uint64_t beams = 0;           // summed over the shards
  double shardSeconds = 0.0;    // the shards' bake times, summed
};

// Merges the shard files into `outPath` (through a temporary file: on any error nothing is
// written). Throws InputError naming the file and what is wrong: not a shard, another bake's shard
// (naming the first key that differs), a shard missing or given twice, a file cut short.
MergeSummary mergeShards(const std::vector<std::string>& shardPaths, const std::string& outPath);

}  // namespace caustic::bake
