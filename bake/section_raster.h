// Rasterizing one light-beam section into voxels (paper section 3, Fig. 5).
//
// A section joins two consecutive nodes of a beam: start points A_i and end points B_i of its
// three supporting rays (i = 0..2). For a voxel centre P the paper builds the plane through P
// oriented along the average direction n of the three rays, intersects the rays with it at X_i,
// and takes
//     E(P) = I * dOmega * T(P) / dA(P)        (triangle-area flux density, section 3)
// where dA is the area of triangle X_0 X_1 X_2, T(P) the barycentric interpolation of the
// rays' throughputs and dOmega the beam's solid angle at the light. P is inside the section when
// its barycentric coordinates in X_0 X_1 X_2 are non-negative and its interpolated ray parameter
// s = sum b_i s_i (s_i = |X_i - A_i| / |B_i - A_i|) lies in [0, 1); the half-open range keeps
// consecutive sections of one beam from counting a voxel twice. The propagation direction at P is
// the barycentric interpolation of the ray directions.
#pragma once
#include "grid_accumulator.h"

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
};

// How a smooth slab's flux density is computed (paper section 3):
//   TriangleArea: E = I dOmega T / dA, constant over each cross-section of the beam;
//   Wavefront:    E = I sum_i b_i T_i |fluxFactor_i(t_i)|, the barycentric interpolation of the
//                 wavefronts carried by the three rays, each propagated to the plane through P.
// Focusing, inverting and thin slabs use track-length beamlets in both (exact power).
// (caustic::FluxModel, scene.h.)

struct RasterGrid {
  double voxelSize = 0.0;         // h; voxel (i,j,k) is centred at (i,j,k) * h
  openvdb::CoordBBox indexBounds; // voxels that may be written
  const openvdb::MaskGrid* band = nullptr;  // narrow band: slabs that miss it are skipped
  Bounds worldBox;                 // the world region the voxels of indexBounds cover
  FluxModel model = FluxModel::TriangleArea;
  // Also deposit |E_wavefront - E_triangle-area| per voxel (the a-posteriori error estimate) into
  // GridAccumulator::modelError.
  bool modelErrorGrid = false;
};

struct RasterCounters {
  uint64_t voxelSamples = 0;       // voxel centres found inside sections
  uint64_t degenerateSections = 0; // rays more than ~87 degrees from the mean direction
  uint64_t nonFiniteSamples = 0;   // samples rejected because E was not finite
};

// Deposits E(P) and E(P)*d(P) at every voxel centre P inside the section.
// `intensityTimesSolidAngle` is I * dOmega per RGB band (W).
void rasterizeSection(const SectionGeometry& section, const Rgb& intensityTimesSolidAngle,
                      const RasterGrid& grid, GridAccumulator& out, RasterCounters& counters);

}  // namespace caustic::bake
