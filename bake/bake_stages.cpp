// The stages of a bake shared by the still and the incremental bake; see bake_stages.h.
#include "bake_stages.h"

#include "flux_cutoff.h"
#include "process_memory.h"

#include <tbb/parallel_reduce.h>

#include <algorithm>

namespace caustic::bake {

std::unique_ptr<tbb::global_control> limitThreads(int threads) {
  if (threads <= 0) return nullptr;
  return std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(threads));
}
namespace {

// The corners of a light-image triangle.
std::array<BeamCorner, 3> cornersOf(const LightImage& image, const LightImageTriangle& tri) {
  std::array<BeamCorner, 3> corners;
  for (int r = 0; r < 3; ++r) corners[r] = {image.vertices[tri.vertex[r]].coordinate, &image.vertices[tri.vertex[r]].paths};
  return corners;
}

}  // namespace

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

std::vector<Task> bakeTasks(const std::vector<AdaptiveLightImage>& images) {
  std::vector<Task> tasks;
  for (size_t l = 0; l < images.size(); ++l)
    for (size_t t = 0; t < images[l].tileCount(); ++t) tasks.push_back({l, t});
  return tasks;
}

TileContexts::TileContexts(const Scene& scene, const BakeLights& lights, const BakeOptions& options, double cutoff)
    : scene_(scene), lights_(lights), quadrature_(options.powerQuadrature), cutoff_(cutoff) {
  if (lights.dispersive())
    for (size_t l = 0; l < scene.lights.size(); ++l)
      dispersion_.push_back({lights.trace().wavelengthsNm, lights.spectral(l), scene.lights[l].intensity,
                             scene.bake.spreadWavelengths});
}

TriangleContext TileContexts::of(size_t light, const RayTracer& tracer, SectionSink& sink) const {
  const BakeSettings& settings = scene_.bake;
  return TriangleContext{tracer,
                         lights_.trace(),
                         lights_.emitters()[light],
                         int(light),
                         lights_.emitters()[light].emission(),
                         settings.voxelSize,
                         settings.receiverExtension * settings.voxelSize,
                         settings.edgeRefineLevels,
                         settings.boundaryBisections,
                         cutoff_,
                         sink,
                         dispersion_.empty() ? nullptr : &dispersion_[light],
                         quadrature_};
}

namespace {

// The bake's statistics from the tally, the sinks and the light images.
void recordStats(const BeamTally& tally, const VolumeSink& volume, const TrackLengthSink& trackLength,
                 const std::vector<AdaptiveLightImage>& images, BakeStats& stats) {
  stats.beams = tally.beams;
  stats.coarseBeams = tally.coarseBeams;
  stats.sections = tally.sections;
  stats.weakMediaSections = volume.weakMediaSections();
  stats.edgeRays = tally.edgeRays;
  stats.quadratureRays = tally.quadratureRays;
  stats.quadratureSubBeams = tally.subBeams;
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

BakeResult beginResult(const Scene& scene, const LightImageLevels& levels, const GridPlan& plan, const BakeLights& lights) {
  const BakeSettings& settings = scene.bake;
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
  return result;
}

void finishResult(BakeResult& result, const AccumulatedGrids& grids, const BakeOptions& options, const BeamTally& tally,
                  const VolumeSink& volume, const TrackLengthSink& trackLength,
                  const std::vector<AdaptiveLightImage>& images, double cutoff,
                  std::chrono::steady_clock::time_point start) {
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
  result.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.stats.peakRssBytes = peakResidentBytes();
}

}  // namespace caustic::bake
