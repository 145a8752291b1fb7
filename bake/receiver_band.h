// The narrow band around diffuse receivers (issue: "skip what a scene without media doesn't
// need"). Without participating media the only use of the grids is the lookup at a diffuse
// surface (paper section 3.2), which reads the voxels within one voxel of the surface; so only
// voxels whose centre lies within the band distance of a diffuse surface are rasterized and
// stored. Terminal sections extend past the receiver (paper Fig. 8), so the band holds the flux on
// both sides of the surface and a trilinear lookup there is unbiased.
#pragma once
#include "section_raster.h"
#include "scene/scene.h"

#include <openvdb/openvdb.h>

namespace caustic::bake {

// Voxels (index space of voxel size h, within indexBounds) whose centre is within
// bandVoxels * h of a diffuse surface. Triangle meshes are exact (closest point on triangle);
// analytic spheres and disks use the world-space distance to the transformed centre surface,
// exact for similarity transforms.
openvdb::MaskGrid::Ptr receiverBandMask(const Scene& scene, double h, double bandVoxels,
                                        const openvdb::CoordBBox& indexBounds);

// `grid` restricted to `band` by the rasterizers themselves (RasterGrid::band, bandBounds and
// voxelBand): for deposits the accumulator does not filter, such as clear glass in a fog filling
// the air (TriangleContext::clearRegionGrid). `band` must outlive the result.
RasterGrid voxelBandGrid(RasterGrid grid, const openvdb::MaskGrid& band);

// True if any voxel of `box` may lie in the band (tested per 8^3 leaf; conservative).
bool bandTouches(const openvdb::MaskGrid& band, const openvdb::CoordBBox& box);

}  // namespace caustic::bake
