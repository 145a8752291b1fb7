// Rasterizing one light-beam section into box-filtered voxels (paper section 3, Fig. 5; the exact
// box filter of issue 11, described in section_raster.cpp and docs/grid-format.md).
//
// A section joins two consecutive nodes of a beam: start points A_i and end points B_i of its
// three supporting rays (i = 0..2). It covers the points between the plane through the A_i and
// the plane through the B_i inside the three rays, and carries the power I * dOmega * T, with the
// flux density of the triangle-area model, E = I dOmega T / dA (dA the cross-section's area), or
// of the wavefront model (the barycentric interpolation of the rays' wavefronts). Every voxel
// receives the exact average of E over its cube.
#pragma once
#include "grid_accumulator.h"
#include "index_space.h"

#include "scene/density_field.h"
#include "scene/scene.h"

#include <array>
#include <cstdint>

namespace caustic::bake {

struct SectionGeometry {
  std::array<Vec3, 3> start;      // A_i, world
  std::array<Vec3, 3> end;        // B_i, world
  std::array<Rgb, 3> throughput;  // T_i carried along the section
  // Wavefront flux model: each ray's signed flux factor E/I at A_i and the trace and determinant
  // of its wavefront curvature there (PathNode), and the light's intensity I (W/sr per band).
  std::array<double, 3> fluxFactor{}, curvatureTrace{}, curvatureDet{};
  Rgb intensity{0.0};
  // The extinction sigma_t (1/scene unit, per band) of the region the section runs through (0 in
  // clear air and glass): inside the section the throughput falls as exp(-sigma_t s), s the
  // distance from the section's start (paper 3.2: the rays' throughput at the start carries the
  // attenuation up to there).
  Rgb extinction{0.0};
  // A heterogeneous region: extinction is per unit density and each ray's optical depth from its
  // start is its table's D(s) (scene/density_field.h) instead of s; null when homogeneous.
  const std::array<OpticalDepthTable, 3>* depth = nullptr;
};

// How a smooth slab's flux density is computed (paper section 3):
//   TriangleArea: E = I dOmega T / dA, constant over each cross-section of the beam;
//   Wavefront:    E = I sum_i b_i T_i |fluxFactor_i(t_i)|, the barycentric interpolation of the
//                 wavefronts carried by the three rays, each propagated to the plane through P.
// Both are integrated over each voxel; focusing and sub-voxel sections stay finite.
// (caustic::FluxModel, scene.h.)

struct RasterGrid {
  double voxelSize = 0.0;         // h; voxel (i,j,k) is centred at (i,j,k) * h
  IndexSpace indexSpace() const { return IndexSpace(voxelSize); }
  openvdb::CoordBBox indexBounds; // voxels that may be written
  const openvdb::MaskGrid* band = nullptr;  // narrow band: slabs that miss it are skipped
  openvdb::CoordBBox bandBounds;            // the band's active voxels' bounding box (with band)
  // Voxels outside this mask are not deposited by the rasterizer itself (the accumulator does not
  // hold it): the receiver band, for the sections of clear regions (clear glass) in a scene whose
  // air scatters, where the accumulator stores everything (baker.cpp). Null: no such test.
  const openvdb::MaskGrid* voxelBand = nullptr;
  Bounds worldBox;                 // the world region the voxels of indexBounds cover
  FluxModel model = FluxModel::TriangleArea;
  // Also deposit |E_wavefront - E_triangle-area| per voxel (the a-posteriori error estimate) into
  // GridAccumulator::modelError.
  bool modelErrorGrid = false;
};

struct RasterCounters {
  uint64_t voxelSamples = 0;       // voxel deposits: (section, voxel) pairs with a share of the section
  uint64_t degenerateSections = 0; // non-finite rays (skipped), or a section in a heterogeneous region too wide to slice
                                   // (~87 degrees; section_raster.cpp): deposited along one beamlet
  uint64_t nonFiniteSamples = 0;   // samples rejected because E was not finite
};

// Whether a section is a fan, not a beam: its rays spread more than 30 degrees from their mean
// direction (and it is not in a heterogeneous region). rasterizeSection deposits a fan as its
// beamlets (section_raster.cpp, depositFanBeamlets); the track-length tally integrates them
// finer (track_length_sink.cpp).
bool sectionIsFan(const SectionGeometry& section);

// The beamlets of a section as rasterizeSection slices it: beamlet b is the line of the points
// sum_i b_i X_i(w), X_i(w) where ray i meets the slice plane w, between the caps (the planes
// through the A_i and through the B_i, or the slice planes at their mean where a ray does not
// cross one forwards). At the corners of a planar-capped section they are the rays A_i -> B_i; in
// between they are not the segments sum_i b_i A_i -> sum_i b_i B_i where the caps are oblique to
// the slices. The track-length tally follows them (track_length_sink.cpp), so that it measures
// what the rasterizer deposits where the grid's edge cuts a wide section.
class SlicedBeamlets {
 public:
  explicit SlicedBeamlets(const SectionGeometry& section);
  // False where rasterizeSection does not slice the section (a fan, a fallback beam, non-finite
  // rays): its beamlets are then the segments between the interpolated ends.
  bool sliced() const { return sliced_; }
  // Beamlet b's segment (world); from == to where the caps leave none of it.
  void segment(const Vec3& bary, Vec3& from, Vec3& to) const;

 private:
  struct Cap {
    bool planar = false;
    Vec3 normal{0.0};
    double offset = 0.0;  // planar: normal . X = offset; else the slice plane w = offset
  };
  double capW(const Cap& cap, const Vec3& p0, const Vec3& q) const;
  bool sliced_ = false;
  int axis_ = 2;
  double sign_ = 1.0;
  std::array<Vec3, 3> p0_, q_;  // ray i at w: p0_i + w q_i
  Cap start_, end_;
};

// Calls f(b0, b1, b2) at the centroids of the n^2 triangles of the regular n x n subdivision of the
// barycentric triangle (each carries 1/n^2 of its area): the fans' beamlets, deposited and tallied.
template <class F>
void forEachSubdivisionCentroid(int n, F&& f) {
  for (int a = 0; a < n; ++a)
    for (int b = 0; a + b < n; ++b)
      for (int up = 0; up < 2 && (up == 0 || a + b + 1 < n); ++up) {
        const double third = up ? 2.0 / 3.0 : 1.0 / 3.0;
        const double b0 = (a + third) / n, b1 = (b + third) / n;
        f(b0, b1, 1.0 - b0 - b1);
      }
}

// Deposits the box average of E and of E*d (d the section's mean direction) into every voxel
// the section meets.
// `intensityTimesSolidAngle` is I * dOmega per RGB band (W).
void rasterizeSection(const SectionGeometry& section, const Rgb& intensityTimesSolidAngle,
                      const RasterGrid& grid, GridAccumulator& out, RasterCounters& counters);

}  // namespace caustic::bake
