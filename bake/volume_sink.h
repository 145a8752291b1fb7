// The volume sink (section_sink.h): sections and ray segments rasterized into the bake's grids on
// the grid plan (grid_plan.h). Each is routed to one grid:
//  * weak sections and segments in scattering media (WeakMediaGrid::takes) to the coarse media
//    grid, interpolated onto the fine voxels when the bake finishes (weak_media_grid.h);
//  * inside clear glass in a fog filling the air, the fine grid restricted to the receiver band
//    (GridPlan::gridFor);
//  * everything else to the fine grid.
// Sections by the exact box filter (section_raster.h), segments by track length (track_length.h).
#pragma once
#include "grid_accumulator.h"
#include "grid_plan.h"
#include "section_sink.h"

namespace caustic::bake {

class VolumeSink final : public SectionSink {
 public:
  explicit VolumeSink(const GridPlan& plan);

  void add(const Section& section) override;
  void add(const RaySegment& segment) override;
  std::unique_ptr<SectionSink> emptyCopy() const override { return std::make_unique<VolumeSink>(plan_); }
  void merge(SectionSink& task) override;

  // The merged grids (the coarse media grid interpolated onto the fine voxels the plan keeps);
  // the sink is left empty. modelError only if the plan's grid deposits it.
  AccumulatedGrids finish();

  const RasterCounters& counters() const { return counters_; }
  uint64_t weakMediaSections() const { return weakMediaSections_; }

 private:
  const GridPlan& plan_;
  GridAccumulator fine_, weakMedia_;
  RasterCounters counters_;
  uint64_t weakMediaSections_ = 0;
};

}  // namespace caustic::bake
