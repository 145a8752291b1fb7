// The volume sink; see volume_sink.h.
#include "volume_sink.h"

#include "track_length.h"

namespace caustic::bake {

VolumeSink::VolumeSink(const GridPlan& plan) : plan_(plan), fine_(plan.band.get()) {}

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
  fine_.addFrom(o.fine_);
  weakMedia_.addFrom(o.weakMedia_);
  counters_.voxelSamples += o.counters_.voxelSamples;
  counters_.degenerateSections += o.counters_.degenerateSections;
  counters_.nonFiniteSamples += o.counters_.nonFiniteSamples;
  weakMediaSections_ += o.weakMediaSections_;
  o.counters_ = {};
  o.weakMediaSections_ = 0;
}

AccumulatedGrids VolumeSink::finish() {
  // The weak sections in media, interpolated onto the voxels the grids keep (the band, if any),
  // not into the clear glass in a fog (whose own sections store only the receiver band there).
  if (plan_.weakMedia)
    fine_.addProlongated(weakMedia_, plan_.weakMedia->factor, plan_.fine.indexBounds, plan_.fine.band, plan_.media.holes.get());
  AccumulatedGrids grids = fine_.toGrids(plan_.fine.modelErrorGrid);
  for (openvdb::GridBase::Ptr g : {openvdb::GridBase::Ptr(grids.fluence), openvdb::GridBase::Ptr(grids.fluenceRgb),
                                   openvdb::GridBase::Ptr(grids.flux), openvdb::GridBase::Ptr(grids.modelError)})
    if (g) g->setTransform(plan_.transform);
  return grids;
}

}  // namespace caustic::bake
