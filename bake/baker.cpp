// Baking: light image -> supporting rays -> beams -> sections -> sinks (paper sections 2, 3).
//
// For every light, the adaptive light image (adaptive_light_image.h, paper 2.1) tiles the faces
// that see specular objects with triangles, one base cell (a tile) at a time; every object path
// shared by a triangle's three rays is one beam (paper section 2). Beams end on the
// first diffuse surface, and the terminal section is extended past it (paper Fig. 8) so a lookup
// at the surface is not biased by the voxels behind it: by receiver_extension_voxels measured
// along the receiver's normal (extensionAlongRay), so grazing beams fill the band behind it too.
// The beams of one light-image triangle, with edge refinement where its rays disagree on the path
// (paper section 5.2), are in triangle_beams.cpp; the flux density cutoff in flux_cutoff.cpp.
//
// This file runs the stages: the lights and their light images (bake_lights.h), the grid plan
// (grid_plan.h), the sinks of every output (section_sink.h), and the tiles, traced in parallel,
// each into an empty copy of the sinks, merged in tile order.
#include "baker.h"

#include "bake_stages.h"
#include "bake_lights.h"
#include "light_image_levels.h"
#include "flux_cutoff.h"
#include "grid_plan.h"
#include "light_image.h"
#include "light_image_picture.h"
#include "lightmap_sink.h"
#include "process_memory.h"
#include "progress.h"
#include "track_length_sink.h"
#include "triangle_beams.h"
#include "volume_sink.h"

#include "scene/errors.h"

#include <tbb/global_control.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <memory>
#include <optional>

namespace caustic::bake {
namespace {

// What one tile's rasterization hands to the ordered merge.
struct TileRaster {
  std::unique_ptr<SectionSink> sinks;
  BeamTally tally;
};

// Traces and rasterizes every tile into its own copy of `sinks`, in parallel, and merges them
// into `sinks` and `tally` in tile order, so the outputs are bit-identical for any thread count
// and at most `tokens` tiles are held at once.
void rasterizeTiles(const std::vector<AdaptiveLightImage>& images, const std::vector<Task>& tasks,
                    const TileContexts& contexts, const RayTracer& tracer, double memoryLimitGiB, SinkSet& sinks,
                    BeamTally& tally, Progress& progress) {
  const size_t threads = tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
  // Tiles finished out of order wait for the merge; with few tokens one slow tile stalls the other
  // threads (docs/design-measurements.md, "Tile pipeline tokens").
  const size_t tokens = 128 * std::max<size_t>(1, threads);
  const size_t lights = tally.incoherentPerLight.size();
  size_t next = 0;
  tbb::parallel_pipeline(
      tokens,
      tbb::make_filter<void, size_t>(tbb::filter_mode::serial_in_order,
                                     [&](tbb::flow_control& control) -> size_t {
                                       if (next == tasks.size()) control.stop();
                                       return next++;
                                     }) &
          tbb::make_filter<size_t, std::shared_ptr<TileRaster>>(
              tbb::filter_mode::parallel,
              [&](size_t t) {
                checkWorkingSet(memoryLimitGiB, "rasterizing");
                auto raster = std::make_shared<TileRaster>();
                raster->sinks = sinks.emptyCopy();
                raster->tally.incoherentPerLight.assign(lights, 0.0);
                const LightImage tile = images[tasks[t][0]].tile(tasks[t][1]);
                rasterizeTile(tile, contexts.of(tasks[t][0], tracer, *raster->sinks), raster->tally);
                return raster;
              }) &
          tbb::make_filter<std::shared_ptr<TileRaster>, void>(tbb::filter_mode::serial_in_order,
                                                              [&](std::shared_ptr<TileRaster> raster) {
                                                                sinks.merge(*raster->sinks);
                                                                tally.add(raster->tally);
                                                                progress.advance(1);
                                                              }));
}

}  // namespace

BakeResult bakeCaustics(const Scene& scene, const RayTracer& tracer, const BakeOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto threadLimit = limitThreads(options.threads);
  const BakeSettings& settings = scene.bake;
  const BakeLights lights(scene, tracer);
  // Lightmaps: their receivers are resolved before any tracing (a wrong name fails at once);
  // explicit bounds are checked likewise.
  const LightmapTargets lightmapTargets(scene, options.lightmaps);
  checkExplicitBoundsFit(scene);

  // 1. Pass 1 of every light's adaptive light image: its structure (the paths come per tile).
  std::vector<AdaptiveLightImage> images;
  LightImageLevels levels;
  {
    Progress progress(options.progressLabel + ": light image", uint64_t(scene.lights.size()) * 6, options.progressShown(),
                      options.progressFormat);
    if (options.shardPlan) {
      try {
        images = restoreLightImages(scene, tracer, lights, *options.shardPlan);
      } catch (const InputError& e) {
        throw InputError(FileLoc(options.shardPlan->path), std::string("shard plan refused: ") + e.what());
      }
      levels = options.shardPlan->levels;
      progress.advance(uint64_t(scene.lights.size()) * 6);
      std::vector<LightImagePass1>().swap(options.shardPlan->images);  // consumed (baker.h)
    } else {
      images = buildLightImages(scene, tracer, lights, &progress, &levels);
    }
  }

  // 2. The grid plan: bounds, media, band, coarse media grid, transforms.
  const GridPlan plan = planGrids(scene, tracer, beamBounds(images), {options.modelErrorGrid, true});
  BakeResult result = beginResult(scene, levels, plan, lights);

  // 3. The sinks of every output, and the tiles of every light image handed to them.
  const std::vector<Task> tasks = bakeTasks(images);
  // A shard rasterizes its run of the tiles (shard.h); the rest of the bake is the same.
  std::optional<TaskRange> shardRange;
  std::vector<Task> shardTasks;
  if (options.shard) {
    if (!options.lightmaps.empty()) throw std::logic_error("bakeCaustics: a shard bakes no lightmaps");
    std::vector<uint64_t> weights;
    for (const Task& task : tasks) weights.push_back(images[task[0]].tileLeaves(task[1]));
    shardRange = shardTaskRange(weights, *options.shard);
    shardTasks.assign(tasks.begin() + std::ptrdiff_t(shardRange->begin), tasks.begin() + std::ptrdiff_t(shardRange->end));
  }
  const std::vector<Task>& rasterTasks = shardRange ? shardTasks : tasks;
  SinkSet sinks;
  VolumeSink& volume =
      sinks.add(std::make_unique<VolumeSink>(plan, FixedPointScale::forFluxDensity(lights.emittedPowerW(), settings.voxelSize)));
  result.lightmaps = makeLightmaps(scene, lightmapTargets);
  if (!lightmapTargets.empty()) sinks.add(std::make_unique<LightmapSink>(scene, lightmapTargets, &result.lightmaps));
  TrackLengthSink& trackLength =
      sinks.add(std::make_unique<TrackLengthSink>(plan.fine.worldBox, plan.weakMedia ? &*plan.weakMedia : nullptr));

  const double cutoff = cutoffFluxDensity(scene, images, lights, tasks);
  const TileContexts contexts(scene, lights, options, cutoff);
  BeamTally tally;
  tally.incoherentPerLight.assign(scene.lights.size(), 0.0);
  {
    Progress progress(options.progressLabel + ": rasterizing", rasterTasks.size(), options.progressShown() && !plan.empty(),
                      options.progressFormat);
    if (!plan.empty()) rasterizeTiles(images, rasterTasks, contexts, tracer, settings.memoryLimitGiB, sinks, tally, progress);
  }
  finishLightmaps(scene, lightmapTargets, result.lightmaps);
  AccumulatedGrids grids;
  if (shardRange) {
    auto shard = std::make_shared<ShardSums>();
    shard->spec = *options.shard;
    shard->tasks = *shardRange;
    shard->taskCount = tasks.size();
    shard->fine = volume.takeFineSum();
    shard->weakMedia = volume.takeWeakMediaSum();
    shard->keep = plan.band;
    shard->skip = plan.media.holes;
    shard->finish = VolumeFinish::of(plan);
    result.stats.activeVoxels = shard->fine.activeVoxelCount();
    result.shard = shard;
    grids = finishVolumeGrids(ExactGridSum(), ExactGridSum(), shard->finish);  // empty grids
  } else {
    grids = volume.finish();
  }
  finishResult(result, grids, options, tally, volume, trackLength, images, cutoff, t0);
  return result;
}

}  // namespace caustic::bake
