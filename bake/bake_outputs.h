// Every file one caustic-bake run writes: staged beside its target while the run works, each
// checked once written (images read back), then committed together, so every output is replaced
// or none is (scene/atomic_write.h).
#pragma once
#include "bake_command_line.h"
#include "baker.h"
#include "nanovdb_io.h"

#include "scene/atomic_write.h"

#include <memory>
#include <string>
#include <vector>

namespace caustic::bake {

class BakeOutputs {
 public:
  // Stages each output the command line names. With several lights, --light-image becomes one
  // picture per light ("NAME_light<l>.png"): those paths are appended to `planned` and checked
  // with checkOutputPaths against `inputs`.
  BakeOutputs(const BakeCommandLine& command, size_t lights, std::vector<PlannedOutput>& planned,
              const std::vector<std::string>& inputs);

  // Writes every temporary file: the grids (checked finite), the NanoVDB file, the statistics,
  // the lightmaps and the light-image pictures (both read back). Throws OutputError naming the
  // user's path.
  void write(const BakeResult& result, const Scene& scene);

  // Renames every output into place, all or none.
  void commit();

  // Every file the run writes, in the order of the summary: the .vdb, the statistics, the NanoVDB
  // file, the lightmaps, the light-image pictures.
  std::vector<std::string> paths() const;

 private:
  StagedOutput vdb_;
  NanoVdbOptions nanovdbOptions_;
  std::unique_ptr<StagedOutput> stats_, nanovdb_;
  std::vector<std::unique_ptr<StagedOutput>> lightmaps_, pictures_;
};

}  // namespace caustic::bake
