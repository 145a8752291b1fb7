// The stages of a bake that the still bake (baker.cpp) and the incremental bake of a frame
// sequence (incremental_bake.h) share: the tasks (one per light-image tile of every light), each
// tile's triangles handed to the sinks, the contexts they are rasterized in, the flux density
// cutoff, and the statistics of the result.
#pragma once
#include "baker.h"
#include "bake_lights.h"
#include "grid_plan.h"
#include "light_image_levels.h"
#include "track_length_sink.h"
#include "triangle_beams.h"
#include "volume_sink.h"

#include <tbb/global_control.h>

#include <array>
#include <chrono>
#include <memory>
#include <vector>

namespace caustic::bake {

// BakeOptions::threads as TBB's limit for as long as the result lives (null: 0, all cores).
std::unique_ptr<tbb::global_control> limitThreads(int threads);

using Task = std::array<size_t, 2>;  // (light, tile)

// Every light's tiles, lights in order, each light's tiles in its fixed order.
std::vector<Task> bakeTasks(const std::vector<AdaptiveLightImage>& images);

// Hands every triangle of one light-image tile (AdaptiveLightImage::tile) to the sinks, in order.
void rasterizeTile(const LightImage& tile, const TriangleContext& ctx, BeamTally& tally);

// The flux density cutoff (paper 5.2), relative to the scene's peak node flux density: one more
// pass over the tiles, only when the cutoff is on (0 otherwise).
double cutoffFluxDensity(const Scene& scene, const std::vector<AdaptiveLightImage>& images, const BakeLights& lights,
                         const std::vector<Task>& tasks);

// What every light's triangles are rasterized with (TriangleContext), but for the tracer and the
// sink, which are each task's.
class TileContexts {
 public:
  TileContexts(const Scene& scene, const BakeLights& lights, const BakeOptions& options, double cutoff);
  TileContexts(const TileContexts&) = delete;  // the dispersion contexts point into it
  TileContexts& operator=(const TileContexts&) = delete;
  TriangleContext of(size_t light, const RayTracer& tracer, SectionSink& sink) const;

 private:
  const Scene& scene_;
  const BakeLights& lights_;
  ThroughputQuadratureSettings quadrature_;
  double cutoff_ = 0.0;
  std::vector<DispersionContext> dispersion_;
};

// The statistics known before rasterizing (settings, levels, bounds, power) in a new result.
BakeResult beginResult(const Scene& scene, const LightImageLevels& levels, const GridPlan& plan, const BakeLights& lights);

// The grids and the rest of the statistics; `start` is when the bake began.
void finishResult(BakeResult& result, const AccumulatedGrids& grids, const BakeOptions& options, const BeamTally& tally,
                  const VolumeSink& volume, const TrackLengthSink& trackLength,
                  const std::vector<AdaptiveLightImage>& images, double cutoff,
                  std::chrono::steady_clock::time_point start);

}  // namespace caustic::bake
