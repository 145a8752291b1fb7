// The volume sink (section_sink.h): sections and ray segments rasterized into the bake's grids on
// the grid plan (grid_plan.h). Each is routed to one grid:
//  * weak sections and segments in scattering media (WeakMediaGrid::takes) to the coarse media
//    grid, interpolated onto the fine voxels when the bake finishes (weak_media_grid.h);
//  * inside clear glass in a fog filling the air, the fine grid restricted to the receiver band
//    (GridPlan::gridFor);
//  * everything else to the fine grid.
// Sections by the exact box filter (section_raster.h), segments by track length (track_length.h).
#pragma once
#include "exact_grid_sum.h"
#include "grid_accumulator.h"
#include "grid_plan.h"
#include "section_sink.h"

namespace caustic::bake {

// What turns the merged sums of a volume sink into grids: the bake's (VolumeSink::finish) and
// caustic-merge's, from the shards' files (shard_file.h).
struct VolumeFinish {
  int weakMediaFactor = 0;  // the coarse media grid's voxel size over the fine one's; 0: none
  openvdb::CoordBBox fineBounds;                 // GridPlan::fine.indexBounds
  const openvdb::MaskGrid* keep = nullptr;       // GridPlan::fine.band: the coarse grid goes only there (all: null)
  const openvdb::MaskGrid* skip = nullptr;       // GridPlan::media.holes: nor there (none: null)
  bool modelErrorGrid = false;
  openvdb::math::Transform::Ptr transform;       // every grid's
  static VolumeFinish of(const GridPlan& plan);
};

// The grids from the exact sums: the coarse media grid's sums interpolated onto the fine voxels
// `finish` keeps (GridAccumulator::addProlongated), then each sum rounded to float.
AccumulatedGrids finishVolumeGrids(ExactGridSum fine, ExactGridSum weakMedia, const VolumeFinish& finish);

class VolumeSink final : public SectionSink {
 public:
  // `scale`: the unit of the exact sums the tasks are merged into (exact_grid_sum.h).
  VolumeSink(const GridPlan& plan, FixedPointScale scale);

  void add(const Section& section) override;
  void add(const RaySegment& segment) override;
  std::unique_ptr<SectionSink> emptyCopy() const override { return std::make_unique<VolumeSink>(plan_, fineSum_.scale()); }
  void merge(SectionSink& task) override;

  // The merged grids (the coarse media grid interpolated onto the fine voxels the plan keeps);
  // the sink is left empty. modelError only if the plan's grid deposits it.
  AccumulatedGrids finish();
  // The merged sums themselves (a shard's partial grids: shard_file.h); the sink is left empty.
  ExactGridSum takeFineSum() {
    fineSum_.add(fine_);
    return std::move(fineSum_);
  }
  ExactGridSum takeWeakMediaSum() {
    weakMediaSum_.add(weakMedia_);
    return std::move(weakMediaSum_);
  }

  // An incremental bake (incremental_bake.h): the merged sums start from a previous frame's; a
  // task's deposits are rounded to exact sums of their own (as merge rounds them), which are added
  // and, at a later frame, taken out again exactly (no media); the sums are copied before finish.
  void startFrom(ExactGridSum merged, const RasterCounters& counters) {
    fineSum_ = std::move(merged);
    counters_ = counters;
  }
  static ExactGridSum takeTaskSums(VolumeSink& task);  // task's deposits are moved out
  void mergeSums(ExactGridSum taskSums, const RasterCounters& taskCounters);  // (a copy, or moved in)
  void unmergeSums(const ExactGridSum& taskSums, const RasterCounters& taskCounters);
  ExactGridSum cloneMergedSums() const { return fineSum_.clone(); }

  const RasterCounters& counters() const { return counters_; }
  uint64_t weakMediaSections() const { return weakMediaSections_; }

 private:
  const GridPlan& plan_;
  GridAccumulator fine_, weakMedia_;        // a task's deposits
  ExactGridSum fineSum_, weakMediaSum_;     // the tasks merged into the bake's sink
  RasterCounters counters_;
  uint64_t weakMediaSections_ = 0;
};

}  // namespace caustic::bake
