// Incremental bakes of a frame sequence; see incremental_bake.h.
#include "incremental_bake.h"

#include "bake_stages.h"
#include "process_memory.h"

#include "scene/ray_footprint.h"
#include "scene/scene_hash.h"

#include <tbb/global_control.h>
#include <tbb/parallel_pipeline.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <optional>

namespace caustic::bake {
namespace {

bool sameBounds(const Bounds& a, const Bounds& b) {
  for (int k = 0; k < 3; ++k)
    if (!(a.min[k] == b.min[k] && a.max[k] == b.max[k])) return false;
  return true;
}

// Every bake setting, compared (a new setting must be added here: the size check fails first).
bool sameSettings(const BakeSettings& a, const BakeSettings& b) {
  static_assert(sizeof(BakeSettings) == 240, "a bake setting was added: compare it in sameSettings");
  return a.autoBounds == b.autoBounds && (a.autoBounds || sameBounds(a.bounds, b.bounds)) && a.voxelSize == b.voxelSize &&
         a.lightImageResolution == b.lightImageResolution && a.lightImageMaxLevel == b.lightImageMaxLevel &&
         a.quality == b.quality && a.refineAngleDegrees == b.refineAngleDegrees && a.refineFluxRatio == b.refineFluxRatio &&
         a.refineFluxVariation == b.refineFluxVariation && a.maxBeamWidthVoxels == b.maxBeamWidthVoxels &&
         a.minBeamWidthVoxels == b.minBeamWidthVoxels && a.edgeRefineLevels == b.edgeRefineLevels &&
         a.boundaryBisections == b.boundaryBisections && a.fluxCutoff == b.fluxCutoff && a.fluxModel == b.fluxModel &&
         a.tolerance == b.tolerance && a.weakBranchThroughput == b.weakBranchThroughput &&
         a.weakMediaCoarsening == b.weakMediaCoarsening && a.refinePathThroughput == b.refinePathThroughput &&
         a.maxSpecularEvents == b.maxSpecularEvents && a.wavelengthSamples == b.wavelengthSamples &&
         a.wavelengthMinNm == b.wavelengthMinNm && a.wavelengthMaxNm == b.wavelengthMaxNm &&
         a.spreadWavelengths == b.spreadWavelengths && a.receiverExtension == b.receiverExtension &&
         a.narrowBandVoxels == b.narrowBandVoxels && a.memoryLimitGiB == b.memoryLimitGiB &&
         a.storeDirectLightInMedia == b.storeDirectLightInMedia;
}

// The band's voxels, hashed (FNV-1a over the active coordinates in the tree's order).
uint64_t bandHash(const GridPlan& plan) {
  uint64_t h = 0xcbf29ce484222325ull;
  if (!plan.band) return h;
  for (auto it = plan.band->cbeginValueOn(); it; ++it) {
    const openvdb::CoordBBox box = it.getBoundingBox();
    for (const int32_t v : {box.min().x(), box.min().y(), box.min().z(), box.max().x(), box.max().y(), box.max().z()})
      for (int b = 0; b < 4; ++b) h = (h ^ ((uint32_t(v) >> (8 * b)) & 0xffu)) * 0x100000001b3ull;
  }
  return h;
}

// What a bake needs that this does not keep per tile (incremental_bake.h); empty when none.
std::string unsupported(const Scene& scene, const BakeOptions& options) {
  if (!scene.media.empty()) return "the scene has participating media";
  if (!options.lightmaps.empty()) return "lightmaps are baked";
  if (scene.bake.fluxCutoff > 0.0) return "the flux cutoff is on";
  if (options.modelErrorGrid) return "the model error grid is baked";
  if (options.shard) return "a shard is baked";
  return {};
}

// What a tile left the last time it was traced.
struct TileRecord {
  uint64_t structure = 0;         // AdaptiveLightImage::tileStructureHash
  std::vector<FootprintSegment> segments;  // its footprint (RayFootprint::segments)
  BeamTally tally;
  double trackLength = 0.0;       // its TrackLengthSink's sum
  // Its deposits' exact sums and counters, kept where the tile was traced by the last incremental
  // frame (motion is continuous: the next frame's tiles to trace are mostly these), so that
  // taking them out needs no tracing on the previous frame's scene; null elsewhere.
  std::shared_ptr<const ExactGridSum> sums;
  RasterCounters counters;
};

// How many blocks of tile sums a frame keeps for the next one (which then takes those tiles'
// deposits out without rasterizing them again on this frame's scene): kKeptSumsPerGridBlock
// times the blocks of the grid's own sums, and at most kKeptSumsShareOfLimit of
// bake.memory_limit_gib. The tiles a moving object touches are where the light image is refined,
// and their beams spread over much of the grid: on glass_bead_moving.gltf (tools/bench --size
// temporal) the ~40 tiles a frame traces hold 6x the grid's 2,178 blocks, so a budget of the
// grid's own size (before) kept 7 of them and rasterized the other 30-37 a second time, half of
// the frame's time.
constexpr size_t kKeptSumsPerGridBlock = 8;
constexpr double kKeptSumsShareOfLimit = 0.25;
size_t keptSumsBudget(size_t gridBlocks, double memoryLimitGiB) {
  size_t budget = kKeptSumsPerGridBlock * gridBlocks;
  // (Compared in double before the conversion: the scene may give any limit > 0, 1e300 included.)
  const double fit = kKeptSumsShareOfLimit * memoryLimitGiB * double(1ull << 30) / double(ExactGridSum::blockBytes());
  if (memoryLimitGiB > 0.0 && fit < double(budget)) budget = size_t(fit);
  return budget;
}

}  // namespace

struct IncrementalBaker::Frame {
  std::shared_ptr<const Scene> scene;
  std::unique_ptr<RayTracer> tracer;
  std::unique_ptr<BakeLights> lights;
  std::vector<AdaptiveLightImage> images;
  LightImageLevels levels;
  std::unique_ptr<GridPlan> plan;
  std::unique_ptr<TileContexts> contexts;
  std::vector<Task> tasks;
  std::vector<std::array<uint64_t, 2>> keys;  // per task: (light, AdaptiveLightImage::tileKey)
  std::vector<TileRecord> records;  // per task
  Bounds footprintBox;              // RayFootprint's clip box: the scene's extent, padded
  ExactGridSum sums;                // the fine grid's merged sums
  RasterCounters counters;
  FixedPointScale scale;
  uint64_t sceneHash = 0;           // sceneContentHashWithoutShapes
  std::vector<uint64_t> shapeHashes;
  uint64_t band = 0;
};

IncrementalBaker::IncrementalBaker() = default;
IncrementalBaker::~IncrementalBaker() = default;

namespace {

// Why `next` cannot reuse `prev` (empty: it can), and otherwise the boxes of what changed,
// before and after. Needs next's light images and plan.
std::string compare(const Scene& prevScene, const RayTracer& prevTracer, const Scene& next, const RayTracer& nextTracer,
                    uint64_t prevSceneHash, const std::vector<uint64_t>& prevShapeHashes,
                    std::vector<uint64_t>& nextShapeHashes, std::vector<Bounds>& changedBoxes, uint64_t& changedShapes) {
  if (sceneContentHashWithoutShapes(next) != prevSceneHash) return "the lights, materials or media changed";
  if (!sameSettings(prevScene.bake, next.bake)) return "the bake settings changed";
  if (prevTracer.sceneScale() != nextTracer.sceneScale()) return "the scene's extent changed";
  if (!sameBounds(sceneExtent(prevScene), sceneExtent(next))) return "the scene's extent changed";
  if (prevShapeHashes.size() != next.shapes.size()) return "the shapes changed";
  nextShapeHashes.resize(next.shapes.size());
  for (size_t i = 0; i < next.shapes.size(); ++i) nextShapeHashes[i] = shapeContentHash(next, i);
  for (size_t i = 0; i < next.shapes.size(); ++i) {
    if (nextShapeHashes[i] == prevShapeHashes[i]) continue;
    ++changedShapes;
    for (const Scene* s : {&prevScene, &next}) {
      const Shape& shape = s->shapes[i];
      if (s->materials[size_t(shape.material)].kind == MaterialKind::Diffuse)
        return "shape '" + shape.name + "', a diffuse receiver, changed";
      changedBoxes.push_back(worldBounds(shape));
    }
  }
  return {};
}

}  // namespace

BakeResult IncrementalBaker::bake(std::shared_ptr<const Scene> scenePtr, const BakeOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  const Scene& scene = *scenePtr;
  std::unique_ptr<Frame> prev = std::move(previous_);  // reset: a throw leaves no state behind
  if (const std::string why = unsupported(scene, options); !why.empty()) {
    const RayTracer tracer(scene);
    BakeResult result = bakeCaustics(scene, tracer, options);
    result.stats.frameReuse.fullReason = why;
    return result;
  }
  const auto threadLimit = limitThreads(options.threads);

  auto next = std::make_unique<Frame>();
  next->scene = scenePtr;
  next->tracer = std::make_unique<RayTracer>(scene);
  const RayTracer& tracer = *next->tracer;
  next->lights = std::make_unique<BakeLights>(scene, tracer);
  const BakeLights& lights = *next->lights;
  checkExplicitBoundsFit(scene);
  {
    Progress progress(options.progressLabel + ": light image", uint64_t(scene.lights.size()) * 6, options.progressShown(),
                      options.progressFormat);
    next->images = buildLightImages(scene, tracer, lights, &progress, &next->levels);
  }
  next->plan = std::make_unique<GridPlan>(planGrids(scene, tracer, beamBounds(next->images), {false, true}));
  const GridPlan& plan = *next->plan;
  BakeResult result = beginResult(scene, next->levels, plan, lights);
  next->tasks = bakeTasks(next->images);
  next->scale = FixedPointScale::forFluxDensity(lights.emittedPowerW(), scene.bake.voxelSize);
  next->contexts = std::make_unique<TileContexts>(scene, lights, options, 0.0);
  next->band = bandHash(plan);
  next->sceneHash = sceneContentHashWithoutShapes(scene);

  // What can be reused.
  std::string fullReason;
  std::vector<Bounds> changedBoxes;
  uint64_t changedShapes = 0;
  if (!prev) {
    fullReason = "the first frame";
  } else {
    fullReason = compare(*prev->scene, *prev->tracer, scene, tracer, prev->sceneHash, prev->shapeHashes,
                         next->shapeHashes, changedBoxes, changedShapes);
    if (fullReason.empty() && next->levels.maxLevel != prev->levels.maxLevel) fullReason = "the light images' levels changed";
    if (fullReason.empty() && next->images.size() != prev->images.size()) fullReason = "the lights changed";
    if (fullReason.empty() &&
        !(sameBounds(plan.bounds, prev->plan->bounds) && plan.fine.indexBounds == prev->plan->fine.indexBounds &&
          next->band == prev->band && !plan.weakMedia && !prev->plan->weakMedia))
      fullReason = "the grid plan changed";
    if (fullReason.empty() && next->scale.exponent != prev->scale.exponent) fullReason = "the lights' power changed";
  }
  const bool reuse = fullReason.empty();
  if (!reuse) {
    prev.reset();  // its memory is not needed for a full bake
    next->shapeHashes.resize(scene.shapes.size());
    for (size_t i = 0; i < scene.shapes.size(); ++i) next->shapeHashes[i] = shapeContentHash(scene, i);
  }
  // Segments are kept inside the scene's extent (nothing lies beyond it), padded; a moved shape is
  // tested grown by the margin (ray_footprint.h): the float rounding of the segments (6e-8 of the
  // coordinates) and the tracer's contact window past a hit (at most 1e-2 of them at grazing
  // incidence, scene/ray_tracer.cpp), with room to spare.
  const Bounds extent = sceneExtent(scene);
  const double reach = std::max({std::abs(extent.min.x()), std::abs(extent.min.y()), std::abs(extent.min.z()),
                                 std::abs(extent.max.x()), std::abs(extent.max.y()), std::abs(extent.max.z())});
  const double margin = 0.011 * reach + 1e-9;
  next->footprintBox = {extent.min - Vec3(2.0 * margin), extent.max + Vec3(2.0 * margin)};

  // The tiles to trace: each new tile whose footprint meets what changed, whose structure changed,
  // or that the previous frame did not have (a cell that sees a specular shape now), and each old
  // tile the new frame does not have (only to take its deposits out).
  const size_t n = next->tasks.size();
  next->records.resize(n);
  next->keys.resize(n);
  for (size_t t = 0; t < n; ++t) {
    const Task& task = next->tasks[t];
    next->keys[t] = {task[0], next->images[task[0]].tileKey(task[1])};
  }
  struct Work {
    std::optional<size_t> task, old;  // the new frame's task to trace, the previous frame's to take out
  };
  std::vector<Work> work;
  std::vector<char> oldMatched(reuse ? prev->tasks.size() : 0, 0);
  std::map<std::array<uint64_t, 2>, size_t> oldByKey;
  if (reuse)
    for (size_t t = 0; t < prev->tasks.size(); ++t) oldByKey.emplace(prev->keys[t], t);
  for (size_t t = 0; t < n; ++t) {
    const Task& task = next->tasks[t];
    next->records[t].structure = next->images[task[0]].tileStructureHash(task[1]);
    std::optional<size_t> old;
    if (reuse)
      if (const auto it = oldByKey.find(next->keys[t]); it != oldByKey.end()) {
        old = it->second;
        oldMatched[*old] = 1;
        const TileRecord& before = prev->records[*old];
        if (before.structure == next->records[t].structure && !segmentsMeet(before.segments, changedBoxes, margin)) {
          next->records[t] = std::move(prev->records[*old]);
          next->records[t].sums.reset();  // kept only for the tiles this frame traces
          continue;
        }
      }
    work.push_back({t, old});
  }
  for (size_t t = 0; t < oldMatched.size(); ++t)
    if (!oldMatched[t]) work.push_back({std::nullopt, t});
  size_t tracedTiles = 0;
  for (const Work& w : work) tracedTiles += w.task.has_value();

  VolumeSink volume(plan, next->scale);
  const size_t keepBlocks = reuse ? keptSumsBudget(prev->sums.blockCount(), scene.bake.memoryLimitGiB) : 0;  // (below)
  if (reuse) volume.startFrom(std::move(prev->sums), prev->counters);
  const size_t lightCount = scene.lights.size();

  // What one work item hands to the merge: the tile's previous sums to take out, its new ones to add.
  struct Traced {
    std::shared_ptr<const ExactGridSum> oldSums;
    RasterCounters oldCounters;
    std::unique_ptr<SinkSet> sinks;  // the new tile's deposits, when there is one
    VolumeSink* volume = nullptr;    // of them
    TileRecord* record = nullptr;
  };
  // The tiles' sums kept for the next frame, within keptSumsBudget (the rest is traced again on
  // this frame's scene when the next frame needs it out).
  size_t keptBlocks = 0;
  // A tile rasterized into sinks of its own (the full bake's emptyCopy of its SinkSet: the volume
  // and the track length); returns its volume sink.
  auto rasterize = [lightCount = scene.lights.size()](SinkSet& sinks, const AdaptiveLightImage& image, size_t tile,
                                                     const RayTracer& tracer, const TileContexts& contexts, size_t light,
                                                     const GridPlan& p, FixedPointScale scale, BeamTally& tally,
                                                     double& trackLengthSum) -> VolumeSink& {
    VolumeSink& volume = sinks.add(std::make_unique<VolumeSink>(p, scale));
    TrackLengthSink& trackLength = sinks.add(std::make_unique<TrackLengthSink>(p.fine.worldBox, nullptr));
    tally = BeamTally{};
    tally.incoherentPerLight.assign(lightCount, 0.0);
    rasterizeTile(image.tile(tile, tracer), contexts.of(light, tracer, sinks), tally);
    trackLengthSum = trackLength.powerTimesLength();
    return volume;
  };
  {
    Progress progress(options.progressLabel + ": rasterizing", work.size(), options.progressShown() && !plan.empty(),
                      options.progressFormat);
    const size_t threads = tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
    size_t at = 0;
    if (!plan.empty())
      tbb::parallel_pipeline(
          128 * std::max<size_t>(1, threads),
          tbb::make_filter<void, size_t>(tbb::filter_mode::serial_in_order,
                                         [&](tbb::flow_control& control) -> size_t {
                                           if (at == work.size()) control.stop();
                                           return at < work.size() ? at++ : 0;
                                         }) &
              tbb::make_filter<size_t, std::shared_ptr<Traced>>(
                  tbb::filter_mode::parallel,
                  [&](size_t w) {
                    checkWorkingSet(scene.bake.memoryLimitGiB, "rasterizing");
                    auto out = std::make_shared<Traced>();
                    if (const std::optional<size_t> o = work[w].old) {  // its previous deposits, to take out
                      TileRecord& before = prev->records[*o];
                      if (before.sums) {
                        out->oldSums = before.sums;
                        out->oldCounters = before.counters;
                      } else {  // traced again on the previous frame's scene
                        const Task& task = prev->tasks[*o];
                        BeamTally ignored;
                        double ignoredLength = 0.0;
                        SinkSet old;
                        VolumeSink& v = rasterize(old, prev->images[task[0]], task[1], *prev->tracer, *prev->contexts,
                                                  task[0], *prev->plan, prev->scale, ignored, ignoredLength);
                        out->oldCounters = v.counters();
                        out->oldSums = std::make_shared<const ExactGridSum>(VolumeSink::takeTaskSums(v));
                      }
                    }
                    if (!work[w].task) return out;
                    const size_t t = *work[w].task;
                    const Task& task = next->tasks[t];
                    TileRecord& record = next->records[t];
                    RayFootprint footprint(next->footprintBox);
                    const RayTracer watched(tracer, footprint);
                    out->sinks = std::make_unique<SinkSet>();
                    out->volume = &rasterize(*out->sinks, next->images[task[0]], task[1], watched, *next->contexts,
                                             task[0], plan, next->scale, record.tally, record.trackLength);
                    record.segments = footprint.segments();
                    out->record = &record;
                    return out;
                  }) &
              tbb::make_filter<std::shared_ptr<Traced>, void>(tbb::filter_mode::serial_out_of_order,
                                                              [&](std::shared_ptr<Traced> out) {
                                                                // Exact sums: the order does not matter.
                                                                if (out->oldSums) volume.unmergeSums(*out->oldSums, out->oldCounters);
                                                                if (out->volume && keptBlocks < keepBlocks) {
                                                                  // Kept for the next frame: rounded on their own first.
                                                                  const RasterCounters counters = out->volume->counters();
                                                                  auto sums = std::make_shared<ExactGridSum>(VolumeSink::takeTaskSums(*out->volume));
                                                                  keptBlocks += sums->blockCount();
                                                                  out->record->sums = sums;
                                                                  out->record->counters = counters;
                                                                  volume.mergeSums(sums->clone(), counters);
                                                                } else if (out->volume) {
                                                                  volume.merge(*out->volume);  // as the full bake merges
                                                                }
                                                                progress.advance(1);
                                                              }));
  }
  // The tallies in tile order, as the full bake merges them.
  BeamTally tally;
  tally.incoherentPerLight.assign(lightCount, 0.0);
  TrackLengthSink trackLength(plan.fine.worldBox, nullptr);
  for (const TileRecord& r : next->records) {
    tally.add(r.tally);
    trackLength.mergeTaskSum(r.trackLength);
  }
  prev.reset();
  next->counters = volume.counters();
  next->sums = volume.cloneMergedSums();
  const AccumulatedGrids grids = volume.finish();
  finishResult(result, grids, options, tally, volume, trackLength, next->images, 0.0, t0);
  FrameReuse& reuseStats = result.stats.frameReuse;
  reuseStats.tiles = n;
  reuseStats.tracedTiles = tracedTiles;
  reuseStats.changedShapes = changedShapes;
  reuseStats.fullReason = fullReason;
  previous_ = std::move(next);
  return result;
}

}  // namespace caustic::bake
