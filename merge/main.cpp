// caustic-merge: adds the shard files of one bake (caustic-bake --shard K/N, bake/shard.h) into
// the caustics file the whole bake writes, byte for byte (bake/shard_file.h). Thin: the command
// line here, the merge in the bake library.
#include "bake/shard_file.h"

#include "scene/cli_main.h"

#include <CLI/CLI.hpp>

#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{
      "caustic-merge: add the N shard files of one bake (caustic-bake SCENE --shard K/N -o SHARD_K.vdb, K = 1..N) into the\n"
      "caustics file that baking SCENE on one machine writes, byte for byte. The shards may come from any machines and\n"
      "be given in any order; each of 1..N once, all of the same scene, settings and program. On any error nothing is\n"
      "written. See docs/grid-format.md, \"Shards\"."};
  std::vector<std::string> shards;
  std::string outPath;
  bool quiet = false;
  app.add_option("shards", shards, "the shard files (.vdb), each shard K of N once")->required()->type_name("SHARD.vdb");
  app.add_option("-o,--output", outPath, "the caustics file to write (.vdb)")->required();
  app.add_flag("-q,--quiet", quiet, "no summary");
  app.footer("Exit status: 0 on success, 1 for bad input (a file that is not a shard, a shard of another bake, a shard "
             "missing or given twice, a file cut short, output paths), 2 when the output cannot be written.");
  if (const int status = caustic::parseCommandLine(app, argc, argv, "caustic-merge"); status >= 0) return status;

  return caustic::runReportingErrors("caustic-merge", [&]() -> int {
    const caustic::bake::MergeSummary s = caustic::bake::mergeShards(shards, outPath);
    if (!quiet)
      std::cerr << "caustic-merge: " << s.shards << " shard" << (s.shards == 1 ? "" : "s") << " (" << s.beams << " beams, "
                << s.shardSeconds << " s of bake time in all), " << s.activeVoxels << " active voxels\nwrote " << outPath
                << "\n";
    return caustic::kExitOk;
  });
}
