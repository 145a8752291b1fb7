// The beams of one light-image triangle (paper section 2): each object path its three rays share,
// rasterized section by section (section_raster.h), with edge refinement where the rays disagree
// on the path (paper 5.2 and beyond it: boundary clipping, merged sections; triangle_beams.cpp)
// and weak-branch coarsening (PrefixSet, adaptive_light_image.h).
#pragma once
#include "adaptive_light_image.h"
#include "beam_geometry.h"
#include "section_raster.h"
#include "section_sink.h"
#include "spectral_response.h"
#include "throughput_quadrature.h"

#include "scene/medium.h"
#include "scene/ray_tracer.h"

#include <array>
#include <cstdint>
#include <vector>

namespace caustic::bake {

// Counts and power sums of rasterized beams, added over triangles and tiles.
struct BeamTally {
  uint64_t beams = 0, coarseBeams = 0, sections = 0, edgeRays = 0, cutBeams = 0;
  double cutPower = 0.0;  // power of beams cut by the flux density cutoff (W)
  double specularPower = 0.0, incoherentPower = 0.0;
  double lostPower = 0.0;  // of the incoherent power, the slivers' (not deposited, kSliver)
  std::vector<double> incoherentPerLight;
  uint64_t triangles = 0, coarseTriangles = 0, tileRays = 0;  // of the light-image tiles
  uint64_t quadratureRays = 0;  // rays of the throughput quadrature (throughput_quadrature.h)
  uint64_t subBeams = 0;        // sections deposited as the quadrature's sub-beams (there)

  void add(const BeamTally& o) {
    beams += o.beams;
    coarseBeams += o.coarseBeams;
    sections += o.sections;
    edgeRays += o.edgeRays;
    cutBeams += o.cutBeams;
    cutPower += o.cutPower;
    specularPower += o.specularPower;
    incoherentPower += o.incoherentPower;
    lostPower += o.lostPower;
    for (size_t l = 0; l < incoherentPerLight.size(); ++l) incoherentPerLight[l] += o.incoherentPerLight[l];
    triangles += o.triangles;
    coarseTriangles += o.coarseTriangles;
    tileRays += o.tileRays;
    quadratureRays += o.quadratureRays;
    subBeams += o.subBeams;
  }
};

// Which sections a light-image triangle rasterizes (weak-branch coarsening, PrefixSet in
// adaptive_light_image.h): a leaf triangle skips the branches its cell's ancestors claimed; a
// coarse-fan triangle rasterizes only the branches its cell claimed.
struct BranchFilter {
  const PrefixSet* branches = nullptr;
  bool coarse = false;
  // Coarse fans: the leaves' power over the fan's, per section (LightImage::branchScales).
  const std::vector<std::pair<std::vector<uint32_t>, Rgb>>* scales = nullptr;
  Rgb scale(const std::vector<uint32_t>& prefix) const {
    if (scales)
      for (const auto& e : *scales)
        if (e.first == prefix) return e.second;
    return Rgb(1.0);
  }
  bool rasterizes(const LightPath& p, size_t section) const {
    return !branches || inBranches(*branches, p.objectPath, section) == coarse;
  }
  // The triangle owns a path's beam where it rasterizes the path's last section.
  bool owns(const LightPath& p) const { return p.nodes.size() < 2 ? !coarse : rasterizes(p, p.nodes.size() - 2); }
};

// Dispersion (issue 14): the wavelength samples rays split into (PathTraceSettings) and the
// light's deposit maps (spectral_response.h). A spectral section deposits lightScale (the light's
// intensity or irradiance) times its map of the wavelengths it stands for, applied to its
// throughput, instead of the light's emission times it.
struct DispersionContext {
  const std::vector<double>& wavelengthsNm;
  const SpectralResponse& response;
  double lightScale = 0.0;
  bool spreadWavelengths = true;  // BakeSettings::spreadWavelengths
};

// What rasterizeTriangle needs besides the triangle: the light, the tracer for edge refinement,
// and where its sections go.
struct TriangleContext {
  const RayTracer& tracer;
  const PathTraceSettings& trace;
  const LightEmitter& emitter;
  int light = 0;
  Rgb intensity;  // emitter.emission(): W/sr, or W/m^2 for a directional light
  double voxelSize = 0.0;  // h (the spacing of dispersed sub-beams)
  double extension = 0.0;
  int edgeLevels = 0;  // subdivisions for triangles whose rays disagree (edge refinement)
  int boundaryBisections = 0;  // bisections of each edge for a boundary's crossing (clipAtBoundary)
  double cutoffFluxDensity = 0.0;  // W/m^2; sections past where the beam stays fainter are cut (0: off)
  SectionSink& sink;  // every section and incoherent ray segment (section_sink.h)
  const DispersionContext* dispersion = nullptr;  // null in scenes without dispersion
  // Beam power by integration over the leaf triangles (maxDepth 0: the corners' mean).
  ThroughputQuadratureSettings quadrature;
};

// Hands every beam section of light-image triangle v to ctx.sink: its coherent object paths, with
// up to `edgeLevels` levels of edge refinement where its rays disagree, and the incoherent rays
// of its leaves.
void rasterizeTriangle(const std::array<BeamCorner, 3>& v, const TriangleContext& ctx, int edgeLevels,
                       const BranchFilter& filter, BeamTally& tally);

}  // namespace caustic::bake
