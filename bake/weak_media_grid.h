// Weak sections in scattering media on a coarser grid (issue 13; beyond the paper, which
// rasterizes every section on one grid).
//
// Inside a medium that scatters every section is rasterized over its whole volume (section_raster.h),
// and the faint inner-reflection branches of a glass object fill that volume as densely as the
// strong beams do: in glass_sphere_fog.json the sphere's second and later inner reflections take
// a large share of the voxel samples and of the bake for a tiny share of the fluence
// (measurements: docs/design-measurements.md, "Weak sections on a coarser grid"). Their flux is
// smooth (each such branch has been spread by three or more curved interfaces), so those sections
// go to a grid `factor` times coarser, with the same exact rasterizer, and the coarse voxels are
// added to the fine ones by trilinear interpolation at the fine voxels' centres (GridAccumulator::
// addProlongated). The tent weights of one coarse voxel sampled at the fine centres sum to
// factor^3 fine voxels' worth, so the power is kept exactly where the fine voxels around it are
// stored; at the grid's and a bounded medium's edge the part of a tent outside is not stored.
#pragma once
#include "grid_accumulator.h"
#include "section_raster.h"

#include "scene/medium.h"

namespace caustic::bake {

// A branch is weak in a medium that scatters when its rays carry less than this fraction of the
// light's power (without the medium's attenuation). Two things follow from it:
//  * the light image coarsens such a branch over coarse fans only below this throughput (and below
//    RefinementSettings::weakBranchThroughput; adaptive_light_image.cpp). In a clear scene a weak
//    branch reaches receivers, where little of it shows; in fog it lights the whole volume it
//    crosses and is seen there in full: glass_sphere_fog.json's reflection off the sphere (R ~ 4%)
//    holds a sizeable share of the fog's fluence. Coarse fans for every branch below 0.2 give the
//    fog a much larger error; none in the fog gives barely less error than this threshold, for a
//    longer bake;
//  * its sections go to the coarse grid below (WeakMediaGrid::takes). A threshold that takes the
//    sphere's outer reflection too (0.05) leaves a large error above the sphere: that reflection
//    is sharp where it leaves the glass (measurements: docs/design-measurements.md, "Weak branch
//    throughput in media").
constexpr double kMediaWeakBranchThroughput = 0.01;

struct WeakMediaGrid {
  int factor = 1;           // coarse voxel size / fine voxel size
  double throughput = 0.0;  // sections whose three rays all carry less than this (band mean)
  RasterGrid grid;          // the coarse grid (no band: only sections in scattering regions come here)

  // Whether a section in `region` whose rays carry at most `branchThroughput` of the light's
  // power (without the attenuation of media: criterionThroughput, light_paths.h) goes to the
  // coarse grid. Attenuation does not count: far from a light in thick fog every beam is faint,
  // and there it is all the light there is. (The band mean of the largest ray; the light image's
  // fan rule weighs the largest band instead: the same for a grey branch.)
  bool takes(double branchThroughput, const MediumProperties& region) const {
    return region.scatters() && branchThroughput < throughput;
  }
};

// The coarse grid over `fine`'s voxels: voxel size factor * h, covering fine.indexBounds.
WeakMediaGrid weakMediaGrid(const RasterGrid& fine, int factor, double throughput);

}  // namespace caustic::bake
