// Exact track-length deposition into box-filtered voxels (DESIGN.md track-length identity):
// power Phi travelling along a segment adds Phi * (length inside the voxel) / h^3 to each voxel
// it crosses (Amanatides-Woo traversal). Shared by the beamlets of thin beam sections and by the
// photon baseline, so both estimators write the same voxels the same way.
#pragma once
#include "grid_accumulator.h"
#include "section_raster.h"

namespace caustic::bake {

// Deposits power `power` (W per RGB band) along the world segment p0 -> p1 into the voxels of
// `grid` it crosses (voxel i spans [(i - 1/2) h, (i + 1/2) h]); the part outside the grid's
// index bounds is dropped. With an extinction sigma_t (1/scene unit per band; media, absorbing
// glass) the power falls as exp(-sigma_t s) along the segment, s the distance from p0, and each
// voxel receives the exact integral of it over its piece of the segment.
// In a heterogeneous region `depth` tabulates the density integral D(s) from p0 and the power
// falls as exp(-sigma_t D(s)) (D linear inside each voxel's piece).
void depositTrackLength(const Vec3& p0, const Vec3& p1, const Rgb& power, const RasterGrid& grid,
                        GridAccumulator& out, RasterCounters& counters, const Rgb& extinction = Rgb(0.0),
                        const OpticalDepthTable* depth = nullptr);

// int exp(-sigma s) ds over s in [s0, s1], per band (s1 - s0 where sigma is 0); with `depth`,
// int exp(-sigma D(s)) ds with D linear between its values at s0 and s1.
Rgb attenuatedLength(const Rgb& extinction, double s0, double s1, const OpticalDepthTable* depth = nullptr);

}  // namespace caustic::bake
