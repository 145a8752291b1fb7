#include "bake_run.h"

#include "bake_outputs.h"
#include "bake_lights.h"
#include "bake_report.h"
#include "bake_stages.h"
#include "baker.h"
#include "process_memory.h"
#include "progress.h"
#include "shard_plan.h"
#include "spectral_response.h"

#include "scene/errors.h"
#include "scene/scene_file.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>

namespace caustic::bake {
namespace {

// What a run prints when it succeeded: warnings always, the summary unless --quiet.
void report(const BakeCommandLine& command, const Scene& scene, const BakeResult& result,
            const std::vector<std::string>& written) {
  // An empty bake is not an error (a scene can be lit only directly), but it is never silent.
  if (const std::string why = result.shard ? std::string() : emptyGridReason(scene, result.stats); !why.empty())
    std::cerr << "caustic-bake: warning: " << command.scenePath << ": the grids are empty: " << why << "\n";
  for (const auto& m : result.lightmaps)
    if (const std::string why = lightmapWarning(m); !why.empty())
      std::cerr << "caustic-bake: warning: " << m.path << ": " << why << "\n";
  if (command.options.quiet) return;
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(command.outPath, ec);
  std::cerr << formatSummary(result.stats, ec ? 0 : bytes);
  if (const ShardSums* s = result.shard.get())
    std::cerr << "shard " << s->spec.index << " of " << s->spec.count << ": light-image tiles " << s->tasks.begin << " to "
              << s->tasks.end << " of " << s->taskCount << " (" << result.stats.activeVoxels
              << " voxels with sums); caustic-merge adds the " << s->spec.count << " shard files into the caustics file\n";
  for (const auto& m : result.lightmaps)
    std::cerr << "lightmap of " << m.receiver << ": " << m.powerW << " W on " << m.surfaceArea << " m^2\n";
  for (const std::string& path : written) std::cerr << "wrote " << path << "\n";
}

// A --write-shard-plan run: pass 1 of every light image, written as a shard plan (shard_plan.h).
void writeShardPlanOf(const BakeCommandLine& command, const Scene& scene) {
  const auto t0 = std::chrono::steady_clock::now();
  StagedOutput out(command.writeShardPlanPath, "shard plan");
  ShardPlan plan;
  uint64_t tiles = 0, leaves = 0;
  try {
    const auto threadLimit = limitThreads(command.options.threads);
    const RayTracer tracer(scene);
    const BakeLights lights(scene, tracer);
    const BakeOptions& o = command.options;
    Progress progress(o.progressLabel + ": light image", uint64_t(scene.lights.size()) * 6, o.progressShown(), o.progressFormat);
    const std::vector<AdaptiveLightImage> images =
        buildLightImages(scene, tracer, lights, &progress, &plan.levels, &plan.images);
    for (const AdaptiveLightImage& image : images) {
      tiles += image.tileCount();
      leaves += image.structure().leaves.size();
    }
  } catch (const WorkingSetError& e) {
    throw ResourceError(command.scenePath + ": " + e.what());
  }
  writeShardPlan(plan, scene, out);
  out.commit();
  if (command.options.quiet) return;
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(command.writeShardPlanPath, ec);
  std::fprintf(stderr, "shard plan: pass 1 of %zu light image%s in %.2f s: %llu tiles, %llu leaves, %.1f KiB\n",
               scene.lights.size(), scene.lights.size() == 1 ? "" : "s", seconds, static_cast<unsigned long long>(tiles),
               static_cast<unsigned long long>(leaves), ec ? 0.0 : double(bytes) / 1024.0);
  std::cerr << "wrote " << command.writeShardPlanPath << "\n";
}

}  // namespace

BakeResult bakeStill(std::shared_ptr<const Scene> scene, const BakeOptions& options) {
  const RayTracer tracer(*scene);
  return bakeCaustics(*scene, tracer, options);
}

void bakeAndWrite(const BakeCommandLine& command, const SceneFrame* frame, std::set<std::string>* printedWarnings,
                  const SceneBake& bake) {
  // Every output path is checked before any work, against the scene and settings files first and
  // then against every file the scene read (meshes, glTF buffers and images, density grids): a
  // bake never fails late on an output, nor writes over one of its inputs.
  std::vector<PlannedOutput> outputs = command.plannedOutputs();
  checkOutputPaths(outputs, {command.scenePath, command.overrides.settingsPath, command.shardPlanPath});
  auto loaded = std::make_shared<Scene>(loadSceneFile(command.scenePath, "caustic-bake", frame, printedWarnings));
  applyBakeOverrides(*loaded, command.overrides);
  checkOutputPaths(outputs, loaded->inputFiles);
  command.applyTo(*loaded);
  const std::shared_ptr<const Scene> scenePtr = loaded;
  const Scene& scene = *scenePtr;
  if (!command.writeShardPlanPath.empty()) {
    writeShardPlanOf(command, scene);
    return;
  }
  BakeOptions options = command.options;
  if (!command.shardPlanPath.empty()) options.shardPlan = std::make_shared<ShardPlan>(readShardPlan(command.shardPlanPath, scene));
  // Every output goes to a temporary file beside it; all are renamed into place together at the
  // end, so a failure (a full disk, a signal) leaves every existing file as it was.
  BakeOutputs staged(command, scene.lights.size(), outputs, scene.inputFiles);
  checkDispersionAtSamples(scene);  // the settings are final: the very wavelengths sampled

  BakeResult result;
  try {
    result = bake(scenePtr, options);
  } catch (const WorkingSetError& e) {
    throw ResourceError(command.scenePath + ": " + e.what());
  }
  checkFinitePower(scene, result.stats);  // a NaN power is an error, never a skip
  {
    // Only for programs (ProgressFormat::Json): the line format shows no stage for the writing.
    const BakeOptions& o = command.options;
    Progress progress(o.progressLabel + ": writing", 1, o.progressFormat == ProgressFormat::Json, o.progressFormat);
    staged.write(result, scene);
    staged.commit();
    progress.advance();
  }
  report(command, scene, result, staged.paths());
}

}  // namespace caustic::bake
