// The track-length tally (section_sink.h; DESIGN.md, the track-length identity): the sum over
// sections and segments of their power times their length inside the world box of the grid they
// are deposited on, the power falling as exp(-sigma_t s) in media: the fine grid's, or for the weak
// sections in media the coarse grid's (weak_media_grid.h), whose voxels reach up to a coarse voxel
// beyond the fine box and are interpolated into the fine voxels inside it. The grid's integral
// cannot exceed it (BakeStats::trackLengthPowerWm); tests check that it does not.
#pragma once
#include "section_sink.h"
#include "weak_media_grid.h"

#include <array>

namespace caustic::bake {

// How segment a -> b (t in [0, 1]) meets the box (slab clipping): the parameters [t0, t1] inside
// it (t1 <= t0 when it misses) and the box faces (2 axis + side) that set them, -1 where the
// segment's own end does.
struct BoxClip {
  double t0 = 0.0, t1 = 1.0;
  int face0 = -1, face1 = -1;
  bool misses() const { return !(t1 > t0); }
  // Both meet the box through the same faces (a segment that misses it is like none: the
  // beamlets between two that miss may still cross it).
  bool sameAs(const BoxClip& o) const { return !misses() && !o.misses() && face0 == o.face0 && face1 == o.face1; }
};

class TrackLengthSink final : public SectionSink {
 public:
  // `weakMedia`: the plan's coarse grid for weak sections in media, or null.
  TrackLengthSink(const Bounds& fineWorldBox, const WeakMediaGrid* weakMedia) : fineBox_(fineWorldBox), weakMedia_(weakMedia) {}

  void add(const Section& section) override;
  void add(const RaySegment& segment) override;
  std::unique_ptr<SectionSink> emptyCopy() const override { return std::make_unique<TrackLengthSink>(fineBox_, weakMedia_); }
  void merge(SectionSink& task) override;

  double powerTimesLength() const { return sum_; }  // W m, band average
  // merge() of a task whose powerTimesLength() was `taskSum` (an incremental bake replays its
  // tiles' sums in tile order: incremental_bake.h).
  void mergeTaskSum(double taskSum) { sum_ += taskSum; }

 private:
  static constexpr int kMaxClipDepth = 4;
  static constexpr int kFanInsideSubdivision = 24;  // a fan wholly inside the box: the deposit's 576 beamlets
  static constexpr int kFanTallySubdivision = 64;  // 4096 beamlets per fan (rare: coarse light images)  // splits of a section cut between its rays by the box (1/16 of an edge)
  struct Beamlet {
    Vec3 bary;
    BoxClip clip;
    double powerLength = 0.0;  // W m inside the box
    Rgb power{0.0};            // W per band: a third of the section's power at bary
  };
  // The world box of the grid a section or segment in `region` carrying `branchThroughput` goes to.
  const Bounds& boxFor(double branchThroughput, const MediumProperties& region) const;
  Beamlet beamlet(const SectionGeometry& g, const SlicedBeamlets& sliced, const Rgb& iOmega, const Vec3& bary,
                  const Bounds& box) const;
  double clippedBeamlets(const SectionGeometry& g, const SlicedBeamlets& sliced, const Rgb& iOmega,
                         const std::array<Beamlet, 3>& corners, double share, int depth, const Bounds& box) const;
  Bounds fineBox_;
  const WeakMediaGrid* weakMedia_ = nullptr;
  double sum_ = 0.0;
};

}  // namespace caustic::bake
