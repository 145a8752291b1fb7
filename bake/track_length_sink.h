// The track-length tally (section_sink.h; DESIGN.md, the track-length identity): the sum over
// sections and segments of their power times their length inside the grid's world box, the power
// falling as exp(-sigma_t s) in media. The grid's integral must match it (BakeStats::
// trackLengthPowerWm); tests check that it does.
#pragma once
#include "section_sink.h"

namespace caustic::bake {

class TrackLengthSink final : public SectionSink {
 public:
  explicit TrackLengthSink(const Bounds& worldBox) : worldBox_(worldBox) {}

  void add(const Section& section) override;
  void add(const RaySegment& segment) override;
  std::unique_ptr<SectionSink> emptyCopy() const override { return std::make_unique<TrackLengthSink>(worldBox_); }
  void merge(SectionSink& task) override;

  double powerTimesLength() const { return sum_; }  // W m, band average

 private:
  Bounds worldBox_;
  double sum_ = 0.0;
};

}  // namespace caustic::bake
