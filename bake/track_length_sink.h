// The track-length tally (section_sink.h; DESIGN.md, the track-length identity): the sum over
// sections and segments of their power times their length inside the grid's world box, the power
// falling as exp(-sigma_t s) in media. The grid's integral must match it (BakeStats::
// trackLengthPowerWm); tests check that it does.
#pragma once
#include "section_sink.h"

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
  explicit TrackLengthSink(const Bounds& worldBox) : worldBox_(worldBox) {}

  void add(const Section& section) override;
  void add(const RaySegment& segment) override;
  std::unique_ptr<SectionSink> emptyCopy() const override { return std::make_unique<TrackLengthSink>(worldBox_); }
  void merge(SectionSink& task) override;

  double powerTimesLength() const { return sum_; }  // W m, band average

 private:
  static constexpr int kMaxClipDepth = 4;  // splits of a section cut between its rays by the box (1/16 of an edge)
  struct Beamlet {
    Vec3 bary;
    BoxClip clip;
    double powerLength = 0.0;  // W m inside the box
  };
  Beamlet beamlet(const SectionGeometry& g, const Rgb& iOmega, const Vec3& bary) const;
  double clippedBeamlets(const SectionGeometry& g, const Rgb& iOmega, const std::array<Beamlet, 3>& corners, double share,
                         int depth) const;
  Bounds worldBox_;
  double sum_ = 0.0;
};

}  // namespace caustic::bake
