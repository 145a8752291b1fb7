// Where the scene's media are, in the bake's voxels (issue 13; paper section 3.2: in media the
// beams light every point they cross, not only the surfaces they end on).
//  * Inside a region that scatters light (Scene::sceneMedium, or a dielectric's Shape::medium with
//    sigma_s > 0) the grids must hold the fluence over the region's whole volume: those voxels
//    join the narrow band around receivers, and a medium filling the air switches the band off.
//  * The extinction grid: sigma_t (band mean, 1/scene unit) of every voxel in a medium or in
//    absorbing glass, so that an external tool renders the same medium the bake used.
#pragma once
#include "scene/ray_tracer.h"
#include "scene/scene.h"

#include <openvdb/openvdb.h>

namespace caustic::bake {

struct MediumVoxels {
  bool airScatters = false;  // the medium filling the air scatters: store the full volume
  // Voxels touched by shape-bounded scattering regions (their insides, dilated by one voxel so
  // that every voxel a region overlaps is kept); null when there are none.
  openvdb::MaskGrid::Ptr scattering;
  // Where the air scatters: the voxels whose centre lies inside a dielectric whose own region does
  // not scatter (clear or absorbing glass, a hole in the fog), less the outermost layer of them
  // (so the voxels a hole's surface crosses are not in it); null otherwise or when there is none.
  openvdb::MaskGrid::Ptr holes;
  // sigma_t per voxel centre (band mean), active where some medium or absorbing glass is; null
  // when the scene has neither.
  openvdb::FloatGrid::Ptr extinction;
};

// World bounds of the regions that scatter: the air's (`air`, the scene's extent) when a medium
// filling it scatters, and those dielectric shapes' bounds. Bounds::none() when nothing scatters.
Bounds scatteringRegionBounds(const Scene& scene, const Bounds& air);

// The media of the scene on the voxels of indexBounds (voxel size h). Each closed dielectric
// shape is voxelized by casting one ray per column of voxels along +z and pairing its crossings
// (a voxel is inside when its centre lies between an entry and the next exit).
MediumVoxels mediumVoxels(const Scene& scene, const RayTracer& tracer, double h, const openvdb::CoordBBox& indexBounds);

}  // namespace caustic::bake
