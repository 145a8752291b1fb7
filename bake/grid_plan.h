// The grid plan: every decision about which voxels a bake may write, made once, in one place, for
// the baker and for the photon baseline (bench/photon_tracer.h), so that the benchmark's two
// estimators fill identical grid layouts (issue 27).
//
//  * Bounds: the scene's `bake.bounds`, or with automatic bounds the region the light reaches
//    (the nodes of the light images' paths, adaptive_light_image.h, plus every region that
//    scatters: medium_volume.h) padded by kAutoBoundsPadVoxels voxels.
//  * Index bounds: the voxel centres inside the bounds (grid_bounds.h), refused when the dense
//    grid could exceed bake.memory_limit_gib.
//  * Media (medium_volume.h, paper 3.2): where light scatters the grids hold the whole volume.
//  * The receiver band (receiver_band.h): without a medium filling the air only the voxels near
//    diffuse receivers (and inside bounded scattering regions) are stored. Where the air scatters,
//    the sections of clear regions (clear glass) store the receiver band only (clearGrid).
//  * The coarse media grid (weak_media_grid.h): weak sections in scattering media, on voxels
//    `bake.weak_media_coarsening` times larger.
//  * Each grid's openvdb::math::Transform: voxel (i, j, k) centred at (i, j, k) * h.
#pragma once
#include "grid_bounds.h"
#include "medium_volume.h"
#include "section_raster.h"
#include "weak_media_grid.h"

#include "scene/ray_tracer.h"
#include "scene/scene.h"

#include <openvdb/openvdb.h>

#include <optional>

namespace caustic::bake {

// Automatic bounds: the lit region grows by this many voxels on every side (flat or point bounds
// become a slab or a box of voxels).
constexpr double kAutoBoundsPadVoxels = 2.0;

struct GridPlanOptions {
  bool modelErrorGrid = false;  // also deposit the flux-model error (RasterGrid::modelErrorGrid)
  // Plan the coarse media grid where the scene asks for it (bake.weak_media_coarsening > 1). The
  // photon baseline does not: it is the unbiased reference the coarse grid is measured against.
  bool weakMedia = true;
};

struct GridPlan {
  double voxelSize = 0.0;  // h
  Bounds bounds;           // the world bounds the index bounds come from (BakeStats::gridBounds)
  // The fine grid every section is rasterized on unless routed elsewhere (gridFor). Empty index
  // bounds: nothing can be stored (an empty bake).
  RasterGrid fine;
  openvdb::math::Transform::Ptr transform;  // the fine grid's, and every output grid's
  IndexSpace indexSpace() const { return IndexSpace(*transform); }  // world <-> index through it
  MediumVoxels media;
  // The accumulator's band: voxels outside are not stored; null stores every voxel (a medium
  // filling the air, or bake.narrow_band_voxels 0).
  openvdb::MaskGrid::Ptr band;
  // Where the air scatters: the receiver band, and the grid of the sections in regions that do not
  // scatter (clear glass) restricted to it by the rasterizers. Null / empty otherwise.
  openvdb::MaskGrid::Ptr clearBand;
  std::optional<RasterGrid> clearGrid;
  // The coarse media grid (weak_media_grid.h) and its transform (voxel size factor * h).
  std::optional<WeakMediaGrid> weakMedia;
  openvdb::math::Transform::Ptr weakMediaTransform;

  bool empty() const { return fine.indexBounds.empty(); }
  // The grid a section or segment through `region` is deposited on (the fine grid, or its
  // receiver-band restriction inside clear glass in a fog).
  const RasterGrid& gridFor(const MediumProperties& region) const {
    return clearGrid && !region.scatters() ? *clearGrid : fine;
  }
};

// The scene's extent: its geometry, its point and spot lights (a directional light's rays start at
// the scene: light_emitter.h) and, unless automatic, bake.bounds. Rays escape at twice its size.
Bounds sceneExtent(const Scene& scene);

// Plans the grids of `scene` (its bake settings). `lit` is where the light goes (the light
// images' beam bounds: litBounds); it is used only with automatic bounds. Throws ResourceError,
// naming the scene file and /bake/bounds, when the grid cannot fit.
GridPlan planGrids(const Scene& scene, const RayTracer& tracer, const Bounds& lit, const GridPlanOptions& options);

// Explicit bounds are checked before any tracing (throws as planGrids would).
void checkExplicitBoundsFit(const Scene& scene);

}  // namespace caustic::bake
