// The lightmap sink; see lightmap_sink.h.
#include "lightmap_sink.h"

namespace caustic::bake {

void LightmapSink::add(const Section& s) {
  if (!s.endsOnReceiver) return;
  // What arrives at the receiver: the terminal node's throughput (attenuated along the section in
  // media; the section's own start throughput elsewhere).
  const ReceiverFootprint& f = s.footprint;
  const Rgb t = (f.arriving[0] + f.arriving[1] + f.arriving[2]) / 3.0;
  splatFootprint(scene_, targets_, f.shape, f.primitives, f.hits, s.iOmega * t, splats_);
}

void LightmapSink::add(const RaySegment& r) {
  if (r.endsOnReceiver) splatPoint(scene_, targets_, r.receiverShape, r.receiverPrimitive, r.hit, r.arrivingPower, splats_);
}

void LightmapSink::merge(SectionSink& task) {
  auto& o = static_cast<LightmapSink&>(task);
  if (maps_) addSplats(o.splats_, *maps_);
  o.splats_.clear();
}

}  // namespace caustic::bake
