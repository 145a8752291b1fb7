// The volume sink; see volume_sink.h.
#include "volume_sink.h"

#include <stdexcept>

#include "track_length.h"

namespace caustic::bake {
namespace {

// sum += sign * task, counter by counter (unsigned: a subtraction undoes an earlier addition).
void addCounters(RasterCounters& sum, const RasterCounters& task, int sign) {
  const auto step = [sign](uint64_t& a, uint64_t b) { a = sign > 0 ? a + b : a - b; };
  step(sum.voxelSamples, task.voxelSamples);
  step(sum.degenerateSections, task.degenerateSections);
  step(sum.nonFiniteSamples, task.nonFiniteSamples);
}

}  // namespace

VolumeFinish VolumeFinish::of(const GridPlan& plan) {
  VolumeFinish f;
  if (plan.weakMedia) f.weakMediaFactor = plan.weakMedia->factor;
  f.fineBounds = plan.fine.indexBounds;
  f.keep = plan.fine.band;
  f.skip = plan.media.holes.get();
  f.modelErrorGrid = plan.fine.modelErrorGrid;
  f.transform = plan.transform;
  return f;
}

AccumulatedGrids finishVolumeGrids(ExactGridSum fine, ExactGridSum weakMedia, const VolumeFinish& finish) {
  GridAccumulator grid = fine.toAccumulator();
  // The weak sections in media, interpolated onto the voxels the grids keep (the band, if any),
  // not into the clear glass in a fog (whose own sections store only the receiver band there).
  if (finish.weakMediaFactor > 0) {
    GridAccumulator coarse = weakMedia.toAccumulator();
    grid.addProlongated(coarse, finish.weakMediaFactor, finish.fineBounds, finish.keep, finish.skip);
  }
  AccumulatedGrids grids = grid.toGrids(finish.modelErrorGrid);
  for (openvdb::GridBase::Ptr g : {openvdb::GridBase::Ptr(grids.fluence), openvdb::GridBase::Ptr(grids.fluenceRgb),
                                   openvdb::GridBase::Ptr(grids.flux), openvdb::GridBase::Ptr(grids.modelError)})
    if (g && finish.transform) g->setTransform(finish.transform);
  return grids;
}

VolumeSink::VolumeSink(const GridPlan& plan, FixedPointScale scale)
    : plan_(plan), fine_(plan.band.get()), fineSum_(scale), weakMediaSum_(scale) {}

void VolumeSink::add(const Section& s) {
  if (plan_.weakMedia && plan_.weakMedia->takes(s.branchThroughput, s.region)) {
    rasterizeSection(s.geometry, s.iOmega, plan_.weakMedia->grid, weakMedia_, counters_);
    ++weakMediaSections_;
  } else {
    rasterizeSection(s.geometry, s.iOmega, plan_.gridFor(s.region), fine_, counters_);
  }
}

void VolumeSink::add(const RaySegment& r) {
  const bool weak = plan_.weakMedia && plan_.weakMedia->takes(r.branchThroughput, r.region);
  depositTrackLength(r.from, r.to, r.power, weak ? plan_.weakMedia->grid : plan_.gridFor(r.region), weak ? weakMedia_ : fine_,
                     counters_, r.region.extinction(), r.depth);
}

void VolumeSink::merge(SectionSink& task) {
  auto& o = static_cast<VolumeSink&>(task);
  fineSum_.add(o.fine_);
  weakMediaSum_.add(o.weakMedia_);
  fineSum_.add(o.fineSum_);  // a sink that has merged others (the photon baseline's tree of blocks)
  weakMediaSum_.add(o.weakMediaSum_);
  addCounters(counters_, o.counters_, +1);
  weakMediaSections_ += o.weakMediaSections_;
  o.counters_ = {};
  o.weakMediaSections_ = 0;
}

ExactGridSum VolumeSink::takeTaskSums(VolumeSink& task) {
  if (task.weakMediaSections_ != 0) throw std::logic_error("VolumeSink::takeTaskSums: a task with weak media sections");
  ExactGridSum sums(task.fineSum_.scale());
  sums.add(task.fine_);
  return sums;
}

void VolumeSink::mergeSums(ExactGridSum taskSums, const RasterCounters& taskCounters) {
  fineSum_.add(taskSums);
  addCounters(counters_, taskCounters, +1);
}

void VolumeSink::unmergeSums(const ExactGridSum& taskSums, const RasterCounters& taskCounters) {
  fineSum_.subtract(taskSums);
  addCounters(counters_, taskCounters, -1);
}

AccumulatedGrids VolumeSink::finish() {
  fineSum_.add(fine_);  // its own deposits, if it has any (a photon block; the bake's sink has none)
  weakMediaSum_.add(weakMedia_);
  return finishVolumeGrids(std::move(fineSum_), std::move(weakMediaSum_), VolumeFinish::of(plan_));
}

}  // namespace caustic::bake
