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

// The corners of a light-image triangle.
std::array<BeamCorner, 3> cornersOf(const LightImage& image, const LightImageTriangle& tri) {
  std::array<BeamCorner, 3> corners;
  for (int r = 0; r < 3; ++r) corners[r] = {image.vertices[tri.vertex[r]].coordinate, &image.vertices[tri.vertex[r]].paths};
  return corners;
}

// Hands every triangle of one light-image tile (AdaptiveLightImage::tile) to the sinks, in order.
void rasterizeTile(const LightImage& tile, const TriangleContext& ctx, BeamTally& tally) {
  for (const LightImageTriangle& tri : tile.triangles) {
    const BranchFilter filter{tri.branches >= 0 ? &tile.branchSets[size_t(tri.branches)] : nullptr, tri.coarse,
                              tri.coarse ? &tile.branchScales[size_t(tri.branches)] : nullptr};
    // A coarse fan's branches are coherent over its cell: nothing to edge-refine.
    rasterizeTriangle(cornersOf(tile, tri), ctx, tri.coarse ? 0 : ctx.edgeLevels, filter, tally);
  }
  tally.triangles += tile.triangles.size() - tile.coarseTriangles;
  tally.coarseTriangles += tile.coarseTriangles;
  tally.tileRays += tile.vertices.size();
}

using Task = std::array<size_t, 2>;  // (light, tile)

// The flux density cutoff (paper 5.2), relative to the scene's peak node flux density: one more
// pass over the tiles, only when the cutoff is on (0 otherwise).
double cutoffFluxDensity(const Scene& scene, const std::vector<AdaptiveLightImage>& images, const BakeLights& lights,
                         const std::vector<Task>& tasks) {
  if (!(scene.bake.fluxCutoff > 0.0)) return 0.0;
  const double peak = tbb::parallel_reduce(
      tbb::blocked_range<size_t>(0, tasks.size()), 0.0,
      [&](const tbb::blocked_range<size_t>& r, double m) {
        for (size_t t = r.begin(); t != r.end(); ++t) {
          const LightImage tile = images[tasks[t][0]].tile(tasks[t][1]);
          for (const LightImageTriangle& tri : tile.triangles)  // coarse fans hold weak branches only
            if (!tri.coarse) m = std::max(m, peakNodeFluxDensity(cornersOf(tile, tri), lights.emitters()[tasks[t][0]]));
        }
        return m;
      },
      [](double a, double b) { return std::max(a, b); });
  return scene.bake.fluxCutoff * peak;
}

// What one tile's rasterization hands to the ordered merge.
struct TileRaster {
  std::unique_ptr<SectionSink> sinks;
  BeamTally tally;
};

// Traces and rasterizes every tile into its own copy of `sinks`, in parallel, and merges them
// into `sinks` and `tally` in tile order, so the outputs are bit-identical for any thread count
// and at most `tokens` tiles are held at once.
void rasterizeTiles(const std::vector<AdaptiveLightImage>& images, const std::vector<Task>& tasks,
                    const std::function<TriangleContext(size_t light, SectionSink&)>& contextOf, double memoryLimitGiB,
                    SinkSet& sinks, BeamTally& tally, Progress& progress) {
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
                rasterizeTile(tile, contextOf(tasks[t][0], *raster->sinks), raster->tally);
                return raster;
              }) &
          tbb::make_filter<std::shared_ptr<TileRaster>, void>(tbb::filter_mode::serial_in_order,
                                                              [&](std::shared_ptr<TileRaster> raster) {
                                                                sinks.merge(*raster->sinks);
                                                                tally.add(raster->tally);
                                                                progress.advance(1);
                                                              }));
}

// The bake's statistics from the tally, the sinks and the light images.
void recordStats(const BeamTally& tally, const VolumeSink& volume, const TrackLengthSink& trackLength,
                 const std::vector<AdaptiveLightImage>& images, BakeStats& stats) {
  stats.beams = tally.beams;
  stats.coarseBeams = tally.coarseBeams;
  stats.sections = tally.sections;
  stats.weakMediaSections = volume.weakMediaSections();
  stats.edgeRays = tally.edgeRays;
  stats.quadratureRays = tally.quadratureRays;
  stats.cutBeams = tally.cutBeams;
  stats.cutPowerW = tally.cutPower;
  stats.voxelSamples = volume.counters().voxelSamples;
  stats.degenerateSections = volume.counters().degenerateSections;
  stats.nonFiniteSamples = volume.counters().nonFiniteSamples;
  stats.specularPowerW = tally.specularPower;
  stats.incoherentPowerW = tally.incoherentPower;
  stats.lostPowerW = tally.lostPower;
  stats.trackLengthPowerWm = trackLength.powerTimesLength();
  stats.lightImageTriangles = tally.triangles;
  stats.coarseTriangles = tally.coarseTriangles;
  stats.tileRays = tally.tileRays;
  stats.incoherentPowerPerLightW = tally.incoherentPerLight;
  for (const AdaptiveLightImage& light : images) {
    const LightImage& image = light.structure();
    stats.vertexRays += image.vertices.size();
    stats.cappedLeaves += image.cappedLeaves;
    stats.toleranceCappedLeaves += image.toleranceCappedLeaves;
    if (stats.leavesPerLevel.size() < image.leavesPerLevel.size()) stats.leavesPerLevel.resize(image.leavesPerLevel.size(), 0);
    for (size_t k = 0; k < image.leavesPerLevel.size(); ++k) stats.leavesPerLevel[k] += image.leavesPerLevel[k];
  }
}

}  // namespace

BakeResult bakeCaustics(const Scene& scene, const RayTracer& tracer, const BakeOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  std::unique_ptr<tbb::global_control> threadLimit;
  if (options.threads > 0)
    threadLimit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                        size_t(options.threads));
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
    images = buildLightImages(scene, tracer, lights, &progress, &levels);
  }

  // 2. The grid plan: bounds, media, band, coarse media grid, transforms.
  const GridPlan plan = planGrids(scene, tracer, beamBounds(images), {options.modelErrorGrid, true});
  BakeResult result;
  result.stats.voxelSize = settings.voxelSize;
  result.stats.lightImageResolution = settings.lightImageResolution;
  result.stats.lightImageMaxLevel = levels.highest();
  result.stats.quality = qualityName(settings.quality);
  result.stats.lightMaxLevels = levels.maxLevel;
  result.stats.lightLevelsAsked = levels.asked;
  result.stats.tolerance = settings.tolerance;
  result.stats.gridBounds = plan.bounds;
  result.stats.emittedPowerW = lights.emittedPowerW();
  if (plan.band) result.stats.bandVoxels = plan.band->activeVoxelCount();
  result.extinction = plan.media.extinction;

  // 3. The sinks of every output, and the tiles of every light image handed to them.
  std::vector<Task> tasks;
  for (size_t l = 0; l < images.size(); ++l)
    for (size_t t = 0; t < images[l].tileCount(); ++t) tasks.push_back({l, t});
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
  std::vector<DispersionContext> dispersion;
  if (lights.dispersive())
    for (size_t l = 0; l < scene.lights.size(); ++l)
      dispersion.push_back({lights.trace().wavelengthsNm, lights.spectral(l), scene.lights[l].intensity, settings.spreadWavelengths});
  auto contextOf = [&](size_t light, SectionSink& sink) {
    return TriangleContext{tracer,
                           lights.trace(),
                           lights.emitters()[light],
                           int(light),
                           lights.emitters()[light].emission(),
                           settings.voxelSize,
                           settings.receiverExtension * settings.voxelSize,
                           settings.edgeRefineLevels,
                           settings.boundaryBisections,
                           cutoff,
                           sink,
                           dispersion.empty() ? nullptr : &dispersion[light],
                           options.powerQuadrature};
  };
  BeamTally tally;
  tally.incoherentPerLight.assign(scene.lights.size(), 0.0);
  {
    Progress progress(options.progressLabel + ": rasterizing", rasterTasks.size(), options.progressShown() && !plan.empty(),
                      options.progressFormat);
    if (!plan.empty()) rasterizeTiles(images, rasterTasks, contextOf, settings.memoryLimitGiB, sinks, tally, progress);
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
  result.fluence = grids.fluence;
  result.fluenceRgb = grids.fluenceRgb;
  result.flux = grids.flux;
  if (options.modelErrorGrid) result.modelError = grids.modelError;
  result.stats.cutoffFluxDensity = cutoff;
  recordStats(tally, volume, trackLength, images, result.stats);
  if (options.keepLightImagePictures)
    for (const AdaptiveLightImage& image : images) result.lightImagePictures.push_back(pictureOf(image.structure()));

  if (!result.shard) result.stats.activeVoxels = result.fluence->activeVoxelCount();
  result.stats.gridBytes = result.fluence->memUsage() + result.fluenceRgb->memUsage() + result.flux->memUsage() +
                           (result.modelError ? result.modelError->memUsage() : 0);
  result.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  result.stats.peakRssBytes = peakResidentBytes();
  return result;
}

}  // namespace caustic::bake
