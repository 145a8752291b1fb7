// The memory a light image can need, estimated before it is built (issue 12, item 9), so that
// settings the machine cannot satisfy (such as light_image_resolution 4096 with
// light_image_max_level 8; measurements: docs/design-measurements.md, "Light image memory
// estimate") are refused up front with the estimate, like the grid estimate of grid_bounds.h.
//
// The bound on the cells. A cell of the adaptive light image (adaptive_light_image.h) is refined
// only when one of its corner rays has a specular path, or when a specular shape's cone meets it
// (small objects): in both cases its closed cone of directions meets the cone, from the light, of a
// specular shape's bounding sphere (light_image.h, specularCones). So the cells evaluated at level
// l + 1 are at most 4 times the level-l cells that meet such a cone, and those lie inside the cone
// widened by the angular diameter of a level-l cell (3 diameters, for the cells balancing adds
// around them), each covering at least the solid angle of the smallest cell the widened cone can
// meet (side^2 cos^3 of its largest angle from the face's axis, at a face corner at most). The
// level-0 cells are the specular mask (specularCellMask), and no level holds more than 4 times the
// cells of the one before. A sphere's cells with paths lie in the cone of the sphere itself, the
// bounding cone of specularCones (a sphere around its world box, sqrt(3) times wider) only matters
// for the small-object criterion, on cells wider than it. The vertices: the 4 corners of each
// level-0 cell, and kVerticesPerCell per finer cell (where the refined cells fill a region their
// corners are shared and a cell adds one vertex; four siblings alone have 9/4, and a leaf beside
// finer ones one more, its centre).
//
// The bytes. The light image is built in two passes (AdaptiveLightImage): what is kept is the
// structure (per lattice vertex its direction and key, kBytesPerStructureVertex; per cell the
// quadtree node and the leaf record, kBytesPerCell); the paths are held only for the base cells
// being refined or the tiles being rasterized, one per thread, each at most
// (2^max(max_level, kTileLevels) + 1)^2 vertices. A vertex
// with paths holds the specular paths its ray found (light_paths.h: per path the object path
// codes and the nodes), which depend on the scene: they are measured on a few probe rays
// (kProbeRaysPerCone toward each specular shape, traced as the light image traces its vertices),
// counting the heap blocks as glibc's allocator sizes them.
//
// The result is an upper bound on the cells (every cell that can meet a specular object refined
// to light_image_max_level) times those bytes: above what a bake needs where the refinement
// criteria stop early (tests/unit/test_memory_limits.cpp checks it against built light images),
// and no guarantee either (the probe rays are a sample), which is why the running bake is also
// held to the limit (process_memory.h, checkWorkingSet).
#pragma once
#include "adaptive_light_image.h"
#include "light_paths.h"

#include "scene/ray_tracer.h"
#include "scene/scene.h"

#include <cstdint>
#include <string>

namespace caustic::bake {

inline constexpr int kProbeRaysPerCone = 256;
inline constexpr double kVerticesPerBaseCell = 4.0;  // corners of a level-0 cell
inline constexpr double kVerticesPerCell = 2.0;      // per cell below level 0 (see above)
// Per structure vertex: its direction and empty path list (48), its key in the sorted lattice (8),
// twice for the vectors' growth, and the keys traced while refining (16); rounded up.
inline constexpr double kBytesPerStructureVertex = 128.0;
// Per vertex with paths (a tile's): the lookup entry, unordered_map node (32) and bucket (8), and
// its lattice key (8).
inline constexpr double kBytesPerVertexIndex = 48.0;
// Per cell: the quadtree map node and bucket (40), the leaf record (20), and, in the tile being
// rasterized, its triangle range map entry (40) and up to four light-image triangles (4 x 36);
// rounded up.
inline constexpr double kBytesPerCell = 256.0;

struct LightImageEstimate {
  double cells = 0.0;          // upper bound on the quadtree cells of all lights' images
  double vertices = 0.0;       // upper bound on the vertex rays
  double bytesPerVertex = 0.0; // measured mean over the probe rays that found a specular path
  double workingVertices = 0.0;  // vertices with paths at once: threads x min(vertices, one tile's)
  int probeRays = 0;
  double bytes() const {
    return vertices * kBytesPerStructureVertex + cells * kBytesPerCell + workingVertices * bytesPerVertex;
  }
};

// The bound on the cells and vertices of the light image of one light (no tracing).
LightImageEstimate lightImageCellBound(const Scene& scene, const Vec3& lightPosition, const RefinementSettings& settings);

// The estimate over every light of the scene, with the bytes per vertex measured on probe rays;
// `threads`: base cells refined or rasterized at once (0: TBB's current limit).
LightImageEstimate estimateLightImages(const Scene& scene, const RayTracer& tracer, const RefinementSettings& settings,
                                       const PathTraceSettings& traceSettings, int threads = 0);

// Heap bytes one vertex with these paths holds (as allocated), including the vertex itself.
double vertexBytes(const LightImageVertex& vertex);

// Throws ResourceError naming the scene, the settings to change and the estimate in GiB when the
// estimate exceeds limitGiB (bake.memory_limit_gib).
void checkLightImagesFit(const Scene& scene, const RayTracer& tracer, const RefinementSettings& settings,
                         const PathTraceSettings& traceSettings, double limitGiB);

}  // namespace caustic::bake
