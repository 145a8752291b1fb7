// What the beam stage produces and the sinks consume (issue 27, "sections and sinks"): a beam
// section ready to deposit (paper section 3, Fig. 5: the slab between two nodes of a beam's three
// supporting rays), or the segment of one incoherent ray (a leaf triangle's remainder, and every
// segment of the photon baseline). The producer (triangle_beams.cpp, bench/photon_tracer.cpp)
// knows nothing of the outputs; each output is a sink (section_sink.h).
#pragma once
#include "section_raster.h"

#include "scene/medium.h"
#include "scene/scene.h"

#include <array>
#include <cstdint>

namespace caustic::bake {

// Where a section that ends on a diffuse receiver meets it (the lightmaps' input, lightmap.h).
struct ReceiverFootprint {
  int shape = -1;                              // the receiver
  std::array<int32_t, 3> primitives{-1, -1, -1};  // the rays' triangles (LightPath::receiverPrimitive)
  std::array<Vec3, 3> hits;                    // the rays' hits, world
  std::array<Rgb, 3> arriving;                 // the rays' throughputs there (attenuated in media)
};

struct Section {
  // The three rays' geometry, throughputs and wavefronts, the emission (W/sr or W/m^2 per band),
  // and the attenuation inside the section (extinction, optical-depth tables of a heterogeneous
  // region).
  SectionGeometry geometry;
  Rgb iOmega{0.0};  // emission times the light-image triangle's measure: W per unit throughput, per band
  MediumProperties region;  // what the section runs through
  // The largest of the rays' throughputs at the start without the attenuation of media (band
  // mean): the weight of its branch (weak_media_grid.h).
  double branchThroughput = 0.0;
  bool endsOnReceiver = false;  // footprint is set
  ReceiverFootprint footprint;
};

// Power Phi travelling along one ray from `from` to `to` (world), deposited by exact track length
// (track_length.h).
struct RaySegment {
  Vec3 from, to;
  Rgb power{0.0};  // W per band at `from`
  MediumProperties region;
  const OpticalDepthTable* depth = nullptr;  // the density integral along it (heterogeneous regions)
  double branchThroughput = 0.0;             // as Section::branchThroughput
  bool endsOnReceiver = false;               // the ray's hit on a diffuse receiver is set
  int receiverShape = -1;
  int32_t receiverPrimitive = -1;
  Vec3 hit;
  Rgb arrivingPower{0.0};  // W per band at the hit (attenuated in media)
};

}  // namespace caustic::bake
