// Baking: light image -> supporting rays -> beams -> rasterized sections (paper sections 2, 3).
//
// For every light, the adaptive light image (adaptive_light_image.h, paper 2.1) tiles the faces
// that see specular objects with triangles, one base cell (a tile) at a time; every object path
// shared by a triangle's three rays is one beam (paper section 2). Beams end on the
// first diffuse surface, and the terminal section is extended past it (paper Fig. 8) so a lookup
// at the surface is not biased by the voxels behind it: by receiver_extension_voxels measured
// along the receiver's normal (extensionAlongRay), so grazing beams fill the band behind it too.
// The beams of one light-image triangle, with edge refinement where its rays disagree on the path
// (paper section 5.2), are in triangle_beams.cpp; the flux density cutoff in flux_cutoff.cpp.
// This file runs the stages: light images, grid bounds and band, tiles rasterized in parallel and
// merged in order.
#include "baker.h"

#include "adaptive_light_image.h"
#include "flux_cutoff.h"
#include "grid_bounds.h"
#include "light_image_budget.h"
#include "light_image.h"
#include "light_paths.h"
#include "medium_volume.h"
#include "process_memory.h"
#include "receiver_band.h"
#include "progress.h"
#include "triangle_beams.h"

#include "scene/errors.h"

#include <tbb/global_control.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <chrono>
#include <cmath>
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

// Rasterizes every triangle of one light-image tile (AdaptiveLightImage::tile), in order.
void rasterizeTile(const LightImage& tile, const TriangleContext& ctx, GridAccumulator& acc, BeamTally& tally) {
  for (const LightImageTriangle& tri : tile.triangles) {
    const BranchFilter filter{tri.branches >= 0 ? &tile.branchSets[size_t(tri.branches)] : nullptr, tri.coarse,
                              tri.coarse ? &tile.branchScales[size_t(tri.branches)] : nullptr};
    // A coarse fan's branches are coherent over its cell: nothing to edge-refine.
    rasterizeTriangle(cornersOf(tile, tri), ctx, tri.coarse ? 0 : ctx.edgeLevels, filter, acc, tally);
  }
  tally.triangles += tile.triangles.size() - tile.coarseTriangles;
  tally.coarseTriangles += tile.coarseTriangles;
  tally.tileRays += tile.vertices.size();
}

// What one tile's rasterization hands to the ordered merge.
struct TileRaster {
  GridAccumulator acc;
  GridAccumulator weakMediaAcc;  // the weak sections in scattering media (weak_media_grid.h)
  BeamTally tally;
  LightmapSplats splats;  // the footprints on lightmap receivers (lightmap.h)
  TileRaster(const openvdb::MaskGrid* band, size_t lights) : acc(band) { tally.incoherentPerLight.assign(lights, 0.0); }
};

}  // namespace

BakeResult bakeCaustics(const Scene& scene, const RayTracer& tracer, const BakeOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  std::unique_ptr<tbb::global_control> threadLimit;
  if (options.threads > 0)
    threadLimit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                        size_t(options.threads));
  const BakeSettings& settings = scene.bake;
  const double h = settings.voxelSize;
  const double extension = settings.receiverExtension * h;

  Bounds world = Bounds::none();
  world.grow(scene.geometryBounds());
  for (const Light& l : scene.lights)
    if (!l.isDirectional()) world.grow(l.position);  // a directional light's rays start at the scene (light_emitter.h)
  if (!settings.autoBounds) world.grow(settings.bounds);
  PathTraceSettings traceSettings;
  traceSettings.maxSpecularEvents = settings.maxSpecularEvents;
  traceSettings.escapeDistance = 2.0 * std::max(1e-300, (world.max - world.min).length());
  // Dispersion (issue 14): wavelength samples and each light's deposit maps, only where a
  // dielectric disperses (the others do no spectral work at all).
  std::vector<SpectralResponse> spectral;
  std::vector<std::vector<Rgb>> lightShares;  // per light (EmittedRay::wavelengthShares)
  if (sceneIsDispersive(scene)) {
    traceSettings.wavelengthsNm = wavelengthSamples(settings);
    traceSettings.wavelengthShares = wavelengthShares(traceSettings.wavelengthsNm);
    for (const Light& l : scene.lights) {
      spectral.emplace_back(l, settings.wavelengthMinNm, settings.wavelengthMaxNm);
      lightShares.push_back(wavelengthShares(traceSettings.wavelengthsNm, l));
    }
  }

  // Lightmaps: their receivers are resolved before any tracing (a wrong name fails at once).
  const LightmapTargets lightmapTargets(scene, options.lightmaps);
  // Explicit bounds are checked before any work is done.
  if (!settings.autoBounds) indexBoundsThatFit(settings.bounds, h, settings.memoryLimitGiB, scene.sourcePath + ": /bake/bounds");

  // 1. The adaptive light image of every light (its structure; the rays are traced again per tile).
  RefinementSettings refine;
  refine.baseResolution = settings.lightImageResolution;
  refine.maxLevel = settings.lightImageMaxLevel;
  refine.maxAngleRadians = settings.refineAngleDegrees * M_PI / 180.0;
  refine.maxFluxRatio = settings.refineFluxRatio;
  refine.maxFluxVariation = settings.refineFluxVariation;
  refine.maxBeamWidth = settings.maxBeamWidthVoxels * h;
  refine.minBeamWidth = settings.minBeamWidthVoxels * h;
  refine.tolerance = settings.tolerance;
  refine.weakBranchThroughput = settings.weakBranchThroughput;
  refine.pathThroughput = settings.refinePathThroughput;
  refine.memoryLimitGiB = settings.memoryLimitGiB;
  checkLightImagesFit(scene, tracer, refine, traceSettings, settings.memoryLimitGiB);  // before any tracing
  // Pass 1 of every light's image: its structure (adaptive_light_image.h); the paths come per
  // tile in step 3.
  std::vector<LightEmitter> emitters;
  for (const Light& light : scene.lights) emitters.emplace_back(scene, light, &tracer);
  for (size_t l = 0; l < lightShares.size(); ++l) emitters[l].setWavelengthShares(&lightShares[l]);
  std::vector<AdaptiveLightImage> images;
  {
    Progress progress("caustic-bake: light image", uint64_t(scene.lights.size()) * 6, !options.quiet);
    for (const LightEmitter& emitter : emitters)
      images.emplace_back(tracer, emitter, refine, traceSettings, extension, &progress);
  }

  // 2. Grid bounds, and refusal of grids that cannot fit.
  Bounds beams = Bounds::none();
  for (const AdaptiveLightImage& image : images) beams.grow(image.beamBounds());
  // Beams light the whole volume of a scattering medium (medium_volume.h): the grid covers it.
  beams.grow(scatteringRegionBounds(scene, world));
  Bounds bounds = settings.autoBounds ? beams : settings.bounds;
  if (settings.autoBounds)  // flat or point bounds become a slab or box of voxels
    bounds = bounds.hasPoints() ? Bounds{bounds.min - Vec3(2.0 * h), bounds.max + Vec3(2.0 * h)} : Bounds{};
  BakeResult result;
  result.stats.voxelSize = h;
  result.stats.tolerance = settings.tolerance;
  result.stats.gridBounds = bounds;
  RasterGrid grid;
  grid.voxelSize = h;
  grid.model = settings.fluxModel;
  grid.modelErrorGrid = options.modelErrorGrid;
  if (!bounds.empty()) {
    grid.indexBounds = indexBoundsThatFit(bounds, h, settings.memoryLimitGiB,
                                          scene.sourcePath + (settings.autoBounds ? ": /bake/bounds (auto)" : ": /bake/bounds"));
    grid.worldBox = voxelCoverage(grid.indexBounds, h);
  }

  // 3. Rasterize the beams of every tile of every light image: tiles are traced and rasterized in
  // parallel, each into grids of its own, and merged into the result in tile order, so the grids
  // are bit-identical for any thread count and at most `tokens` tiles are held at once.
  std::vector<std::array<size_t, 2>> tasks;  // (light, tile)
  for (size_t l = 0; l < images.size(); ++l)
    for (size_t t = 0; t < images[l].tileCount(); ++t) tasks.push_back({l, t});
  for (const LightEmitter& e : emitters) result.stats.emittedPowerW += e.emittedPowerW();

  // Participating media (medium_volume.h): inside scattering regions the whole volume is stored,
  // and the extinction the bake used goes into a grid of its own.
  MediumVoxels media;
  if (!grid.indexBounds.empty()) media = mediumVoxels(scene, tracer, h, grid.indexBounds);
  result.extinction = media.extinction;
  // Narrow band: without participating media only the voxels around diffuse receivers are used;
  // a scattering medium's voxels join it, and one filling the air needs the full volume.
  openvdb::MaskGrid::Ptr band;
  if (settings.narrowBandVoxels > 0.0 && !grid.indexBounds.empty() && !media.airScatters) {
    band = receiverBandMask(scene, h, settings.narrowBandVoxels, grid.indexBounds);
    if (media.scattering) band->tree().topologyUnion(media.scattering->tree());
    grid.band = band.get();
    grid.bandBounds = band->evalActiveVoxelBoundingBox();
    result.stats.bandVoxels = band->activeVoxelCount();
  }
  // Where the air scatters, the sections inside clear glass (regions that do not scatter) need
  // only what they need in a scene without media: the receiver band. Inside the glass sphere of
  // glass_sphere_fog.json they were 22% of the bake's time (perf), all of it stored where nothing
  // reads it (no surface and no medium to scatter inside clear glass).
  openvdb::MaskGrid::Ptr clearBand;
  RasterGrid clearGrid;
  if (settings.narrowBandVoxels > 0.0 && !grid.indexBounds.empty() && media.airScatters) {
    clearBand = receiverBandMask(scene, h, settings.narrowBandVoxels, grid.indexBounds);
    clearGrid = voxelBandGrid(grid, *clearBand);
  }
  // Weak sections in scattering media on a coarser grid (weak_media_grid.h).
  std::optional<WeakMediaGrid> weakMedia;
  if (settings.weakMediaCoarsening > 1 && !grid.indexBounds.empty() && (media.airScatters || media.scattering))
    weakMedia = weakMediaGrid(grid, settings.weakMediaCoarsening, kMediaWeakBranchThroughput);
  auto contextOf = [&](size_t light, double cutoff, LightmapSplats* splats, GridAccumulator* weakAcc) {
    TriangleContext ctx{tracer, traceSettings, emitters[light], int(light),
                        emitters[light].emission(), grid, extension, settings.edgeRefineLevels,
                        settings.boundaryBisections, cutoff};
    if (clearBand) ctx.clearRegionGrid = &clearGrid;
    if (weakMedia && weakAcc) ctx.weakMedia = &*weakMedia, ctx.weakMediaAcc = weakAcc;
    if (!lightmapTargets.empty()) ctx.lightmaps = &lightmapTargets, ctx.splats = splats;
    if (!spectral.empty()) {
      ctx.wavelengthsNm = &traceSettings.wavelengthsNm;
      ctx.spectral = &spectral[light];
      ctx.lightScale = scene.lights[light].intensity;
      ctx.spreadWavelengths = settings.spreadWavelengths;
    }
    return ctx;
  };
  // Flux density cutoff (paper 5.2), relative to the scene's peak node flux density: one more
  // pass over the tiles, only when the cutoff is on.
  double cutoffFluxDensity = 0.0;
  if (settings.fluxCutoff > 0.0) {
    const double peak = tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, tasks.size()), 0.0,
        [&](const tbb::blocked_range<size_t>& r, double m) {
          for (size_t t = r.begin(); t != r.end(); ++t) {
            const LightImage tile = images[tasks[t][0]].tile(tasks[t][1]);
            for (const LightImageTriangle& tri : tile.triangles)  // coarse fans hold weak branches only
              if (!tri.coarse)
                m = std::max(m, peakNodeFluxDensity(cornersOf(tile, tri), emitters[tasks[t][0]]));
          }
          return m;
        },
        [](double a, double b) { return std::max(a, b); });
    cutoffFluxDensity = settings.fluxCutoff * peak;
  }
  result.lightmaps = makeLightmaps(scene, lightmapTargets);
  Progress progress("caustic-bake: rasterizing", tasks.size(), !options.quiet && !grid.indexBounds.empty());
  TileRaster total(grid.band, scene.lights.size());
  if (!grid.indexBounds.empty()) {
    const size_t threads = tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
    // Tiles finished out of order wait for the merge; with few tokens one slow tile stalls the
    // other threads (measured on glass_sphere, 812 tiles, 2 threads: 8 tokens 12.2 s, 64 tokens
    // 9.7 s, 256 tokens 8.0 s, unlimited 7.9 s, at the same 241-292 MB).
    const size_t tokens = 128 * std::max<size_t>(1, threads);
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
                  checkWorkingSet(settings.memoryLimitGiB, "rasterizing");
                  auto raster = std::make_shared<TileRaster>(grid.band, scene.lights.size());
                  const LightImage tile = images[tasks[t][0]].tile(tasks[t][1]);
                  rasterizeTile(tile, contextOf(tasks[t][0], cutoffFluxDensity, &raster->splats, &raster->weakMediaAcc), raster->acc,
                                raster->tally);
                  return raster;
                }) &
            tbb::make_filter<std::shared_ptr<TileRaster>, void>(tbb::filter_mode::serial_in_order,
                                                                [&](std::shared_ptr<TileRaster> raster) {
                                                                  total.acc.addFrom(raster->acc);
                                                                  total.weakMediaAcc.addFrom(raster->weakMediaAcc);
                                                                  addSplats(raster->splats, result.lightmaps);
                                                                  total.tally.add(raster->tally);
                                                                  progress.advance(1);
                                                                }));
  }
  const BeamTally& tally = total.tally;
  finishLightmaps(scene, lightmapTargets, result.lightmaps);
  // The weak sections in media, interpolated onto the voxels the grids keep (the band, if any), not
  // into the clear glass in a fog (whose own sections store only the receiver band there).
  if (weakMedia) total.acc.addProlongated(total.weakMediaAcc, weakMedia->factor, grid.indexBounds, grid.band, media.holes.get());
  AccumulatedGrids grids = total.acc.toGrids(options.modelErrorGrid);
  result.fluence = grids.fluence;
  result.fluenceRgb = grids.fluenceRgb;
  result.flux = grids.flux;
  if (options.modelErrorGrid) result.modelError = grids.modelError;
  result.stats.beams = tally.beams;
  result.stats.coarseBeams = tally.coarseBeams;
  result.stats.sections = tally.sections;
  result.stats.weakMediaSections = tally.weakMediaSections;
  result.stats.edgeRays = tally.edgeRays;
  result.stats.cutBeams = tally.cutBeams;
  result.stats.cutPowerW = tally.cutPower;
  result.stats.cutoffFluxDensity = cutoffFluxDensity;
  result.stats.voxelSamples = tally.raster.voxelSamples;
  result.stats.degenerateSections = tally.raster.degenerateSections;
  result.stats.nonFiniteSamples = tally.raster.nonFiniteSamples;
  result.stats.specularPowerW = tally.specularPower;
  result.stats.incoherentPowerW = tally.incoherentPower;
  result.stats.lostPowerW = tally.lostPower;
  result.stats.trackLengthPowerWm = tally.trackLengthPower;
  result.stats.lightImageTriangles = tally.triangles;
  result.stats.coarseTriangles = tally.coarseTriangles;
  result.stats.tileRays = tally.tileRays;
  for (const AdaptiveLightImage& light : images) {
    const LightImage& image = light.structure();
    result.stats.vertexRays += image.vertices.size();
    result.stats.cappedLeaves += image.cappedLeaves;
    result.stats.toleranceCappedLeaves += image.toleranceCappedLeaves;
    if (result.stats.leavesPerLevel.size() < image.leavesPerLevel.size())
      result.stats.leavesPerLevel.resize(image.leavesPerLevel.size(), 0);
    for (size_t k = 0; k < image.leavesPerLevel.size(); ++k) result.stats.leavesPerLevel[k] += image.leavesPerLevel[k];
  }
  result.stats.incoherentPowerPerLightW = tally.incoherentPerLight;
  if (!options.lightImagePicture.empty())
    for (size_t l = 0; l < images.size(); ++l) {
      std::string path = options.lightImagePicture;
      if (images.size() > 1) {
        const auto dot = path.rfind('.');
        path = path.substr(0, dot) + "_light" + std::to_string(l) + (dot == std::string::npos ? "" : path.substr(dot));
      }
      writeLightImagePicture(images[l].structure(), path);
    }

  const auto transform = openvdb::math::Transform::createLinearTransform(h);
  result.fluence->setTransform(transform);
  result.fluenceRgb->setTransform(transform);
  result.flux->setTransform(transform);
  if (result.modelError) result.modelError->setTransform(transform);
  if (result.extinction) result.extinction->setTransform(transform);
  result.stats.activeVoxels = result.fluence->activeVoxelCount();
  result.stats.gridBytes = result.fluence->memUsage() + result.fluenceRgb->memUsage() + result.flux->memUsage() +
                           (result.modelError ? result.modelError->memUsage() : 0);
  result.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  result.stats.peakRssBytes = peakResidentBytes();
  return result;
}

}  // namespace caustic::bake
