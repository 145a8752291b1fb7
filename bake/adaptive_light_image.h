// The adaptive light image (paper section 2.1, Fig. 4, Fig. 10 centre): each cube face starts at
// a base resolution and a cell is refined while its corner rays disagree on
//   * the object path (the ordered shapes and events, including the branch at each dielectric),
//   * the direction after any event (angle above a threshold),
//   * the flux density (the two triangles of the cell differ beyond a ratio),
//   * the beam cross-section (a node triangle wider than a bound),
// the direction and flux-density criteria only while the beam is wider than a lower bound (about
// a voxel: finer detail cannot show in box-filtered voxels),
// or, with a tolerance, while the two flux models of paper section 3 (triangle area, and the
// interpolated wavefronts of the corner rays) disagree at the receiver by more than it,
// or while it overlaps a specular object smaller than the cell that none of its rays hit (so small
// objects are not missed). The quadtree is kept balanced (neighbours differ by at most one level)
// and each leaf is triangulated with its T-vertices as in Fig. 4, so the light-image triangles
// tile every face with no cracks and no overlaps. Each vertex ray is shared by every triangle of
// a tile that meets at it (the image is built and rasterized a base cell at a time:
// AdaptiveLightImage). Branches of the path trees too weak to need the leaves are
// rasterized over coarser cells (PrefixSet below).
#pragma once
#include "light_emitter.h"
#include "light_image.h"
#include "light_paths.h"
#include "progress.h"

#include "scene/ray_tracer.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

namespace caustic::bake {

struct RefinementSettings {
  int baseResolution = 32;         // cells per face edge at level 0
  int maxLevel = 0;                // levels of refinement beyond the base (0: uniform)
  double maxAngleRadians = 0.035;  // direction disagreement after any event
  double maxFluxRatio = 0.1;       // flux density disagreement between a cell's two triangles
  // Error-driven refinement (issue 11): a cell is refined while, for a path reaching a diffuse
  // receiver, T (its mean throughput at the corners) times the relative variation
  // (max - min) / (max + min) of the corners' flux densities there (the wavefront model's,
  // T_c |fluxFactor_c|) exceeds this. The triangle-area model puts one density across each
  // cross-section, so a beam over which the true density varies by +-v misplaces about v/2 of its
  // power: T v bounds the beam's share of the relative L1 error, weak paths may vary more.
  // Only while the beam is wider than minBeamWidth. 0: off.
  double maxFluxVariation = 0.0;
  double maxBeamWidth = 1e300;     // world units; node triangles wider than this are refined
  double minBeamWidth = 0.0;       // world units; beams no wider are not refined by direction or flux
  // Refine while the triangle-area and wavefront flux densities at a beam's receiver differ by
  // more than this fraction (paper section 3's a-posteriori estimate); 0: off.
  double tolerance = 0.0;
  // Weak branches (see PrefixSet): sections whose throughput is below this at every vertex of a
  // refined cell are rasterized once over that cell, not over each of its leaves; 0: off.
  double weakBranchThroughput = 0.0;
  // The object-path criterion refines a cell only for paths whose throughput at the receiver
  // reaches this at some corner (0: every path).
  double pathThroughput = 0.0;
  // bake.memory_limit_gib: the build stops (WorkingSetError, process_memory.h) when the resident
  // memory passes it, checked once per refinement level; 0: unchecked.
  double memoryLimitGiB = 0.0;
};

// Object-path prefixes: the codes of nodes 0..m of a path (LightPath::objectPath). A prefix names
// the branch of a ray's path tree that leaves node m, and every section of it: section k of a
// path (node k -> k+1) lies in the branch of prefix q when the path's codes 0..k start with q.
//
// Weak-branch coarsening (beyond paper 2.1, which refines one quadtree for all paths): a cell is
// refined until its strongest path is resolved, but an inner-reflection branch carrying a few per
// mille of the power does not need those leaves. Where a branch's throughput stays below
// RefinementSettings::weakBranchThroughput at every vertex of a refined (non-leaf) cell, and
// every vertex there has the same paths in it (so it is coherent over the whole cell), the cell
// claims the branch: its sections are rasterized over coarse triangles fanned from the cell's
// centre to every leaf vertex on its boundary, and the leaves inside skip them. The fans use the
// same boundary vertices as the leaves beside them, so each branch still tiles the light image
// with no cracks and no overlaps; only its interpolation is coarser.
using PrefixSet = std::vector<std::vector<uint32_t>>;

// True if section k of a path with these codes lies in a branch of the set.
inline bool inBranches(const PrefixSet& set, const std::vector<uint32_t>& codes, size_t k) {
  for (const auto& q : set)
    if (q.size() <= k + 1 && q.size() <= codes.size() && std::equal(q.begin(), q.end(), codes.begin())) return true;
  return false;
}

struct LightImageVertex {
  Vec3 coordinate;                // light-image coordinate (LightEmitter): a unit direction, or a point on a sun's plane
  std::vector<LightPath> paths;   // the traced supporting ray's specular paths
};

struct LightImageTriangle {
  std::array<uint32_t, 3> vertex;  // indices into LightImage::vertices
  int face = 0;
  int level = 0;
  // Weak branches (PrefixSet): with coarse false, the branches of LightImage::branchSets[branches]
  // are rasterized elsewhere and skipped here; with coarse true, the triangle belongs to a cell's
  // coarse fan and rasterizes only them. -1: no set (a plain leaf triangle).
  int32_t branches = -1;
  bool coarse = false;
};

struct LightImageCell {
  int face = 0, level = 0, i = 0, j = 0;  // cell (i, j) of face at baseResolution * 2^level
  bool atMaxLevelIncoherent = false;      // still refinable but capped at maxLevel
};

struct LightImage {
  RefinementSettings settings;
  std::vector<LightImageVertex> vertices;
  std::vector<LightImageTriangle> triangles;  // in a fixed order (deterministic)
  std::vector<PrefixSet> branchSets;          // see LightImageTriangle::branches
  // Per branch set of a coarse fan: for each section (prefix) of its branches, the power of that
  // section summed over the leaf triangles of the cell divided by the same sum over the fan, per
  // channel. The fan's sections are scaled by it, so a branch carries the power its leaves give it
  // and every leaf's power budget holds (see baker.cpp).
  std::vector<std::vector<std::pair<std::vector<uint32_t>, Rgb>>> branchScales;
  uint64_t coarseTriangles = 0;               // triangles of weak-branch fans
  std::vector<LightImageCell> leaves;
  std::vector<uint64_t> leavesPerLevel;
  uint64_t cappedLeaves = 0;  // leaves that still disagreed at the maximum level
  uint64_t toleranceCappedLeaves = 0;  // of those, leaves whose flux models disagreed beyond the tolerance
};

// The adaptive light image of one light, built in two passes so that the paths of every vertex
// are never held at once (issue 11, item 4: peak memory is the grids plus a bounded working set).
//
// Pass 1 (the constructor) builds the structure: the base cells of each face that see a specular
// object are refined a tile (below) at a time (a cell's criteria read only its own corner rays, so
// the quadtree is the same as refining every cell of a face level by level), with the rays of
// that tile traced and dropped when it is done; then the quadtree is balanced and the T-vertices
// of every leaf are placed, on the whole face at once, from the cells alone. What is kept: the
// quadtree, the lattice vertices, the leaves, and the bounds of every traced path's nodes.
//
// Pass 2 (tile) traces the vertices of one tile's leaf triangles again, triangulates its leaves
// with their T-vertices (paper Fig. 4) and claims its weak branches (PrefixSet), and hands them
// out as a self-contained LightImage: the baker rasterizes tiles as they come and frees them. A
// tile is a block of base cells at most 2^kTileLevels finest cells wide (one base cell at
// light_image_max_level >= kTileLevels) and at most 1/kMinTilesPerEdge of a face edge, so it holds
// at most (2^max(kTileLevels, max_level) + 1)^2 vertices.
// The rays on a tile's border are traced by both tiles beside it, identically (tracing is
// deterministic), so neighbouring tiles meet on the same rays. A coarse fan claims its branches
// within its tile: along the tile's border it keeps every lattice vertex, as beside leaf
// triangles, so the fans of two tiles never depend on each other.
// kTileLevels was 5 until issue 29 item 2: tiles 8 finest cells wide are what an incremental frame
// traces again (incremental_bake.h), and smaller ones balance the threads better. Measured
// (bake seconds, medians of 3, 2 cores): glass_sphere 6.48 -> 6.31, ring 1.18 -> 1.22, pool 0.45,
// prism 0.37 unchanged; glass_bead_moving at fixed bounds 2.74 -> 2.48, and its incremental frames
// 0.77 -> 0.55 of a full bake.
inline constexpr int kTileLevels = 3;
inline constexpr int kMinTilesPerEdge = 8;  // tiles per face edge, at least (where base cells allow)

// What pass 1 decided, enough to build the same structure again without tracing a ray (a shard
// plan, shard_plan.h: the shards of a farm bake read it instead of each running pass 1): per face
// of the light and per tile, the cells of its quadtree before balancing (cell key, is leaf;
// sorted) and the leaves capped at the maximum level, and the bounds of every traced path's nodes.
// The rays pass 1 traced are the corners of those cells.
struct LightImagePass1 {
  struct Tile {
    std::vector<std::pair<uint64_t, bool>> nodes;
    std::vector<uint64_t> capped;
    uint64_t toleranceCapped = 0;
  };
  struct Face {
    std::vector<Tile> tiles;
  };
  std::vector<Face> faces;
  Bounds beamBounds = Bounds::none();
};

class AdaptiveLightImage {
 public:
  // `receiverExtension`: the bounds of the nodes (beamBounds) grow along the rays behind a
  // diffuse receiver by this depth (world units, extensionAlongRay). With `record`, pass 1's
  // decisions are kept there too.
  AdaptiveLightImage(const RayTracer& tracer, const LightEmitter& emitter, const RefinementSettings& settings,
                     const PathTraceSettings& traceSettings, double receiverExtension, Progress* progress,
                     LightImagePass1* record = nullptr);
  // Pass 1 from its record (the same structure, no ray traced); throws InputError (naming the
  // face and tile) when the record is not a refinement of this light's image under these settings.
  AdaptiveLightImage(const RayTracer& tracer, const LightEmitter& emitter, const RefinementSettings& settings,
                     const PathTraceSettings& traceSettings, double receiverExtension, const LightImagePass1& pass1);
  ~AdaptiveLightImage();
  AdaptiveLightImage(AdaptiveLightImage&&) noexcept;
  AdaptiveLightImage& operator=(AdaptiveLightImage&&) noexcept;

  size_t tileCount() const;
  // The leaves of tile k (pass 1): the measure of its cost that shards are balanced by (shard.h).
  uint64_t tileLeaves(size_t k) const;
  // Tile k (0 <= k < tileCount(), in a fixed order): its vertices with their traced paths, its
  // leaf triangles and coarse fans. Thread-safe; leaves, leavesPerLevel and the capped counts are
  // left empty (they describe the whole image: structure()).
  LightImage tile(size_t k) const;
  // The same, its rays traced by `tracer` (a view of the tracer this image was built with that
  // records the tile's footprint, scene/ray_footprint.h; an incremental bake, issue 29 item 2).
  LightImage tile(size_t k, const RayTracer& tracer) const;
  // A hash of what pass 2 builds tile k from (its leaves and their triangles' lattice vertices):
  // equal hashes in two frames mean the tile traces the same rays.
  uint64_t tileStructureHash(size_t k) const;
  // Which tile k is, the same in every frame: its face and first base cell (the tiles a face has
  // change when the cells that see specular objects do).
  uint64_t tileKey(size_t k) const;
  // The whole image without paths: vertex coordinates (one per lattice vertex), leaves, leaves per
  // level and capped counts; no triangles.
  const LightImage& structure() const;
  // Every tile in one LightImage, vertices shared between tiles merged (tests, small scenes).
  LightImage whole() const;
  // Bounds of every node of every traced path (escape nodes excluded), grown behind receivers.
  const Bounds& beamBounds() const;

 private:
  struct Faces;
  std::unique_ptr<Faces> faces_;
};

// AdaptiveLightImage(...).whole() of a point light at lightPosition: the paths of every vertex at once.
LightImage buildLightImage(const Scene& scene, const RayTracer& tracer, const Vec3& lightPosition,
                           const RefinementSettings& settings, const PathTraceSettings& traceSettings,
                           Progress* progress);


}  // namespace caustic::bake
