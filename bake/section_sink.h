// Sinks: the consumers of sections (issue 27; section.h). The beam stage hands every section and
// ray segment to one SectionSink; each output of a bake is a sink of its own (the fine and coarse
// volume grids: volume_sink.h; lightmaps: lightmap_sink.h; the track-length tally:
// track_length_sink.h), with its own accumulator. Work is split into tasks (light-image tiles,
// photon blocks): each task fills an empty copy of the sinks without locks, and the copies are
// merged into the bake's in a fixed order (tile order; a fixed tree for photon blocks), so the
// outputs are bit-identical for any thread count. This is the per-thread-accumulator-and-merge
// scheme of OpenVDB's points/PointTransfer.h. A new output is a new sink: the producer does not
// change.
#pragma once
#include "section.h"

#include <memory>
#include <vector>

namespace caustic::bake {

class SectionSink {
 public:
  virtual ~SectionSink() = default;
  virtual void add(const Section& section) = 0;
  virtual void add(const RaySegment& segment) = 0;
  // An empty sink of the same kind and targets, for one task.
  virtual std::unique_ptr<SectionSink> emptyCopy() const = 0;
  // Adds a task's sink (made by emptyCopy) into this one and leaves it empty; called in the fixed
  // merge order.
  virtual void merge(SectionSink& task) = 0;
};

// Several sinks fed the same sections, in order.
class SinkSet final : public SectionSink {
 public:
  SinkSet() = default;
  // Adds a sink; returns it for the caller to read its results after the merge.
  template <class Sink>
  Sink& add(std::unique_ptr<Sink> sink) {
    Sink& s = *sink;
    sinks_.push_back(std::move(sink));
    return s;
  }
  void add(const Section& section) override {
    for (auto& s : sinks_) s->add(section);
  }
  void add(const RaySegment& segment) override {
    for (auto& s : sinks_) s->add(segment);
  }
  std::unique_ptr<SectionSink> emptyCopy() const override {
    auto copy = std::make_unique<SinkSet>();
    for (const auto& s : sinks_) copy->sinks_.push_back(s->emptyCopy());
    return copy;
  }
  void merge(SectionSink& task) override {
    auto& other = static_cast<SinkSet&>(task);
    for (size_t i = 0; i < sinks_.size(); ++i) sinks_[i]->merge(*other.sinks_[i]);
  }

 private:
  std::vector<std::unique_ptr<SectionSink>> sinks_;
};

}  // namespace caustic::bake
