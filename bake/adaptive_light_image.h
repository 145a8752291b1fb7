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
// tile every face with no cracks and no overlaps. Each vertex ray is traced once and shared by
// every triangle that meets at it.
#pragma once
#include "light_image.h"
#include "light_paths.h"
#include "progress.h"

#include "scene/ray_tracer.h"

#include <array>
#include <cstdint>
#include <vector>

namespace caustic::bake {

struct RefinementSettings {
  int baseResolution = 32;         // cells per face edge at level 0
  int maxLevel = 0;                // levels of refinement beyond the base (0: uniform)
  double maxAngleRadians = 0.035;  // direction disagreement after any event
  double maxFluxRatio = 0.1;       // flux density disagreement between a cell's two triangles
  double maxBeamWidth = 1e300;     // world units; node triangles wider than this are refined
  double minBeamWidth = 0.0;       // world units; beams no wider are not refined by direction or flux
  // Refine while the triangle-area and wavefront flux densities at a beam's receiver differ by
  // more than this fraction (paper section 3's a-posteriori estimate); 0: off.
  double tolerance = 0.0;
};

struct LightImageVertex {
  Vec3 direction;                 // unit, from the light
  std::vector<LightPath> paths;   // the traced supporting ray's specular paths
};

struct LightImageTriangle {
  std::array<uint32_t, 3> vertex;  // indices into LightImage::vertices
  int face = 0;
  int level = 0;
};

struct LightImageCell {
  int face = 0, level = 0, i = 0, j = 0;  // cell (i, j) of face at baseResolution * 2^level
  bool atMaxLevelIncoherent = false;      // still refinable but capped at maxLevel
};

struct LightImage {
  RefinementSettings settings;
  std::vector<LightImageVertex> vertices;
  std::vector<LightImageTriangle> triangles;  // in a fixed order (deterministic)
  std::vector<LightImageCell> leaves;
  std::vector<uint64_t> leavesPerLevel;
  uint64_t cappedLeaves = 0;  // leaves that still disagreed at the maximum level
  uint64_t toleranceCappedLeaves = 0;  // of those, leaves whose flux models disagreed beyond the tolerance
};

LightImage buildLightImage(const Scene& scene, const RayTracer& tracer, const Vec3& lightPosition,
                           const RefinementSettings& settings, const PathTraceSettings& traceSettings,
                           Progress* progress);

// Writes the six faces of the light image as one picture (a 3x2 atlas of faces, +x -x +y / -y +z
// -z): cells shaded by level, cell edges drawn, cells whose rays see no specular path dark.
// Throws OutputError.
void writeLightImagePicture(const LightImage& image, const std::string& path, int facePixels = 512);

}  // namespace caustic::bake
