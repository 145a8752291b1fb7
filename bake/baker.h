// The baker's entry point: for every point light, build the light image, trace its vertex rays,
// form beams and rasterize their sections into sparse VDB grids (paper sections 2 and 3).
#pragma once
#include "light_image_picture.h"
#include "lightmap.h"
#include "progress.h"
#include "shard.h"
#include "shard_plan.h"
#include "throughput_quadrature.h"
#include "scene/ray_tracer.h"
#include "scene/scene.h"

#include <openvdb/openvdb.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace caustic::bake {

struct BakeOptions {
  bool quiet = false;   // no progress line on stderr
  int threads = 0;      // 0: all cores
  bool keepLightImagePictures = false;  // keep what --light-image shows (BakeResult::lightImagePictures)
  bool modelErrorGrid = false;    // also bake the flux-model error estimate (grids::kFluxModelError)
  std::vector<LightmapRequest> lightmaps;  // also compute these receivers' lightmaps (lightmap.h)
  // Beam power by integration (throughput_quadrature.h); maxDepth 0: the corners' mean, as the
  // baker did before issue 28.
  ThroughputQuadratureSettings powerQuadrature;
  // Bake only this shard of the light-image tiles (shard.h): BakeResult::shard holds its exact
  // sums, and the grids are empty. No lightmaps.
  std::optional<ShardSpec> shard;
  // Pass 1 of the light images from a shard plan (shard_plan.h) instead of tracing it; the same
  // bake bit for bit. Null: pass 1 is traced. The bake consumes its records (ShardPlan::images
  // are emptied once the light images are rebuilt, so a shard's peak memory does not hold them).
  std::shared_ptr<ShardPlan> shardPlan;
  // What the progress lines start with ("caustic-bake: frame 3/10 (12)" in a sequence).
  std::string progressLabel = "caustic-bake";
  // Json: the progress as JSON lines on stderr for programs (progress.h), printed with quiet too.
  ProgressFormat progressFormat = ProgressFormat::Line;
  bool progressShown() const { return !quiet || progressFormat == ProgressFormat::Json; }
};

// An incremental frame bake's reuse (incremental_bake.h); tiles 0 for a still bake.
struct FrameReuse {
  uint64_t tiles = 0;         // light-image tiles of the frame
  uint64_t tracedTiles = 0;   // of them, traced (all, in a full bake)
  uint64_t changedShapes = 0; // shapes that changed since the previous frame
  std::string fullReason;     // why the frame was baked in full (empty: it reused the previous one)
};

struct BakeStats {
  uint64_t vertexRays = 0;     // light-image vertices (lattice directions; their rays are traced while refining)
  uint64_t tileRays = 0;       // the vertex rays traced again per tile (adaptive_light_image.h, pass 2)
  uint64_t edgeRays = 0;       // extra rays of edge refinement (bake.edge_refine_levels)
  uint64_t quadratureRays = 0;  // rays integrating beam power where the throughput varies (throughput_quadrature.h)
  uint64_t quadratureSubBeams = 0;  // sections deposited as that quadrature's sub-beams
  uint64_t beams = 0;          // beams rasterized: one per object path and light-image triangle, where
                               // merged edge refinement and weak-branch fans count one for the triangle they cover
  uint64_t coarseBeams = 0;    // of those, weak-branch beams over coarse fans (bake.weak_branch_throughput)
  uint64_t sections = 0;       // beam sections rasterized
  uint64_t weakMediaSections = 0;  // of those, weak ones in scattering media on the coarse grid (bake.weak_media_coarsening)
  uint64_t faces = 0;          // cube faces that see a specular object (others are skipped)
  uint64_t voxelSamples = 0;   // voxel-centre evaluations inside sections
  uint64_t degenerateSections = 0;  // non-finite (skipped), or too wide to slice in a heterogeneous region (one beamlet)
  uint64_t nonFiniteSamples = 0;    // rejected samples whose E was NaN or Inf (never written)
  uint64_t activeVoxels = 0;
  uint64_t bandVoxels = 0;     // voxels of the narrow band around receivers (0: full volume)
  double emittedPowerW = 0.0;         // band-averaged power of the lights
  double specularPowerW = 0.0;        // power entering beams after their first specular event
  double trackLengthPowerWm = 0.0;    // sum over sections of Phi * (length inside the grid), W m
  double incoherentPowerW = 0.0;      // power of light-image triangles whose rays disagree on the path
  double lostPowerW = 0.0;            // of it, what is not deposited (boundary slivers); the rest goes along rays
  uint64_t cutBeams = 0;              // beams cut short by the flux density cutoff (bake.flux_cutoff)
  double cutPowerW = 0.0;             // their power
  double cutoffFluxDensity = 0.0;     // the cutoff, W/m^2 (flux_cutoff times the peak node flux density)
  std::vector<double> incoherentPowerPerLightW;  // the same, per light
  uint64_t lightImageTriangles = 0;   // triangles of the adaptive light images (leaf triangles)
  uint64_t coarseTriangles = 0;       // triangles of weak-branch coarse fans
  std::vector<uint64_t> leavesPerLevel;  // quadtree leaves per refinement level
  uint64_t cappedLeaves = 0;          // leaves whose rays still disagreed at the maximum level
  double tolerance = 0.0;             // bake.tolerance (0: off)
  uint64_t toleranceCappedLeaves = 0; // of those, leaves where the flux models still disagreed beyond bake.tolerance
  double seconds = 0.0;
  uint64_t peakRssBytes = 0;
  uint64_t gridBytes = 0;      // memory of the grids in the result (openvdb memUsage)
  Bounds gridBounds;
  double voxelSize = 0.0;
  int lightImageResolution = 0;  // bake.light_image_resolution (the base cells per face edge)
  int lightImageMaxLevel = 0;    // the highest light's maximum level (leavesPerLevel says which were reached)
  // bake.quality ("fixed": bake.light_image_max_level for every light), and per light the maximum
  // level used and the one asked for before fitting the memory limit (light_image_levels.h).
  std::string quality = "fixed";
  std::vector<int> lightMaxLevels, lightLevelsAsked;
  FrameReuse frameReuse;
};

struct BakeResult {
  openvdb::FloatGrid::Ptr fluence;     // grids::kFluence
  openvdb::Vec3fGrid::Ptr fluenceRgb;  // grids::kFluenceRgb
  openvdb::Vec3fGrid::Ptr flux;        // grids::kFlux
  openvdb::FloatGrid::Ptr modelError;  // grids::kFluxModelError; null unless BakeOptions::modelErrorGrid
  openvdb::FloatGrid::Ptr extinction;  // grids::kExtinction; null when the scene has no media (medium_volume.h)
  std::vector<Lightmap> lightmaps;     // one per BakeOptions::lightmaps, in order
  std::vector<LightImagePicture> lightImagePictures;  // one per light, if BakeOptions::keepLightImagePictures
  std::shared_ptr<ShardSums> shard;    // with BakeOptions::shard: its sums (the grids above are empty)
  BakeStats stats;
};

// Bakes every light of the scene. Throws ResourceError when the grid estimate exceeds the
// memory limit in scene.bake.
BakeResult bakeCaustics(const Scene& scene, const RayTracer& tracer, const BakeOptions& options);

// Writes the grids and metadata (units, voxel size, bake settings, program version) to `path`
// through a temporary file renamed into place: on failure nothing is left behind.
void writeCausticsVdb(const BakeResult& result, const Scene& scene, const std::string& path);

// Reads the grids back (used by tests and tools). Throws InputError naming the file.
BakeResult readCausticsVdb(const std::string& path);

}  // namespace caustic::bake
