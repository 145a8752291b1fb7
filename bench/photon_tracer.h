// The photon baseline of the run-time-against-error benchmark (issue "Run time against error",
// part 2): what a user would otherwise do to fill the same grids. Photons leave each point light,
// follow the same perfect reflections and refractions as the baker's supporting rays (same Embree
// scene, same optics code), and deposit their power along their whole specular path into the same
// box-filtered voxels by track length (bake/track_length.h, the routine the baker uses for thin
// beams). Same grid, same voxels, same narrow band; only the estimator differs.
//
// Emission (Jensen's projection maps): like the baker, which skips light-image cells that cannot
// see a specular object, photons are emitted only into the cones, seen from the light, of the
// specular shapes' bounding spheres (exact for analytic spheres and disks, box centre and farthest
// vertex for meshes). The union of the cones of a light is sampled by solid angle with a 2D Sobol
// sequence (Owen-scrambled, Burley 2020) in the cone's (cos theta, phi) parametrization; the first
// coordinate also picks the cone, in proportion to its solid angle. A photon carries
// I_rgb * Omega_total / (N * m) where Omega_total is the summed solid angle of the light's cones
// and m the number of cones containing its direction (m = 1 without overlap), so the estimator is
// unbiased over the union. Lights share the photons in proportion to I * Omega_total.
//
// Dielectrics: Russian roulette, reflect with the Fresnel probability R and refract otherwise, the
// photon's weight unchanged (the expected power of each branch is R and 1 - R, as the baker's
// split); the variate is a hash of (seed, photon, event). Mirrors scale the weight by their
// reflectance. Directions and Fresnel use the baker's optics (scene/optics.h reflectShaded and
// splitAtDielectric with geometric and shading normals). The number of specular events is capped at
// scene.bake.maxSpecularEvents as in the baker (the photon stops at the specular hit).
//
// Deposition, as the baker's beams: nothing on the segment from the light to the first specular
// hit (direct light is the renderer's job); every later segment is deposited; the terminal segment
// ends at the first diffuse hit extended by receiverExtension voxels past it (paper Fig. 8);
// escaping photons run to the edge of the grid. With a narrow band, segments are clipped to the
// band's bounding box before their voxel walk (nothing outside it is stored).
//
// Determinism: photons are cut into a power-of-two number of blocks that depends on the photon
// count only (block j takes the photons whose index is j modulo the block count: one stripe of the
// cone's cos theta, so blocks cover separate rings of the caustic); each block accumulates into its
// own grids in photon order, and the blocks are merged in a fixed tree
// (tbb::parallel_deterministic_reduce, simple_partitioner) by moving or summing leaf nodes. The
// result is bit-identical for a given seed whatever the thread count.
#pragma once
#include "bake/baker.h"
#include "bake/grid_plan.h"
#include "bake/section_raster.h"
#include "scene/ray_tracer.h"
#include "scene/scene.h"

#include <cstdint>
#include <optional>

namespace caustic::bench {

struct PhotonOptions {
  uint64_t photonCount = 1000000;  // photons over all lights (at most kMaxPhotons)
  uint64_t seed = 1;               // scrambles the Sobol points and drives the Russian roulette
  int threads = 0;                 // 0: all cores
};

// Sobol points are generated from a 32-bit index.
inline constexpr uint64_t kMaxPhotons = uint64_t(1) << 32;

struct PhotonStats {
  uint64_t photons = 0;          // photons emitted toward specular objects
  uint64_t specularPhotons = 0;  // photons whose first hit is specular (the others carry direct light)
  uint64_t segments = 0;         // track-length segments deposited
  uint64_t blocks = 0;           // fixed work blocks (merge units)
  double emittedSolidAngleSr = 0.0;  // summed cone solid angle over lights
};

// The grid of the photon baseline and of the analytic references: the baker's grid plan
// (bake/grid_plan.h), so that both estimators fill the same voxels on the same transform. With
// automatic bounds the lit region is asked of the light images' first pass, as the baker does
// (bake_lights.h); with explicit bounds nothing is traced. No coarse media grid: the photons are
// the unbiased reference it is measured against. Throws ResourceError when the dense grid could
// exceed bake.memory_limit_gib.
bake::GridPlan benchGridPlan(const Scene& scene, const RayTracer& tracer);

// Traces `options.photonCount` photons (see above) into grids laid out as the baker's: voxel size
// scene.bake.voxelSize, index bounds from scene.bake.bounds (automatic bounds: the scene geometry
// padded by the receiver extension and two voxels), the narrow band of bake/receiver_band.h when
// scene.bake.narrowBandVoxels > 0. Fills BakeResult::stats as far as it applies (vertexRays holds
// the photon count, beams 0). Throws ResourceError when the grid cannot fit the memory limit and
// InputError for an invalid photon count.
bake::BakeResult bakePhotons(const Scene& scene, const RayTracer& tracer, const PhotonOptions& options,
                             PhotonStats* photonStats = nullptr);

// Convenience form named by the issue.
inline bake::BakeResult bakePhotons(const Scene& scene, const RayTracer& tracer, uint64_t photonCount,
                                    uint64_t seed, int threads) {
  PhotonOptions options;
  options.photonCount = photonCount;
  options.seed = seed;
  options.threads = threads;
  return bakePhotons(scene, tracer, options);
}

}  // namespace caustic::bench
