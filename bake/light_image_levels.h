// Each light's maximum light-image level (issue 30, item 1: defaults that are right; bake.quality,
// caustic-bake --quality). With bake.quality fixed, every light refines to
// bake.light_image_max_level, as the scene says. Otherwise a light's level is chosen from the voxel
// size: the least level L at which a finest cell of its light image (paper section 2.1, Fig. 4:
// base cells split L times) is at most qualityCellVoxels(quality) voxels wide where its rays meet
// the farthest specular shape they light,
//   point, spot:  width = d * 2 / (resolution * 2^L)  (the widest cells, at a cube face's centre,
//                 span 2 / resolution radians; d the distance from the light to the far side of
//                 the shape's bounding sphere),
//   directional:  width = side / (resolution * 2^L)   (side: the light image's rectangle, m),
// capped at kMaxQualityLevel and at resolution * 2^L <= 2^20. The refinement criteria still decide
// where a cell refines; the level only bounds how far. A width relative to the voxel size keeps the
// choice independent of the scene's units (the glTF voxel size is the scene's extent / 256).
// Finer cells than about a voxel where the beams leave the shapes are what caustics need: focusing
// glass narrows them further, and the criteria stop refining beams below a voxel at the receiver.
//
// Where the light-image estimate (light_image_budget.h) of the chosen levels exceeds
// bake.memory_limit_gib, the highest levels are lowered one at a time until it fits (the summary
// says so); a fixed level over the limit is refused as before.
#pragma once
#include "adaptive_light_image.h"
#include "bake_lights.h"

#include "scene/ray_tracer.h"
#include "scene/scene.h"

#include <vector>

namespace caustic::bake {

inline constexpr int kMaxQualityLevel = 7;

// The level a quality asks of one light (no budget; 0 for a light with no specular shape).
int qualityLevel(const Scene& scene, const LightEmitter& emitter, const BakeSettings& settings);

struct LightImageLevels {
  std::vector<int> maxLevel;  // per light, as used
  std::vector<int> asked;     // per light, before fitting the memory limit (= maxLevel when it fitted)
  bool lowered() const { return maxLevel != asked; }
  int highest() const;
};

// The levels of every light, fitted to the memory limit (quality) or checked against it (fixed:
// checkLightImagesFit, which throws ResourceError).
LightImageLevels chooseLightImageLevels(const Scene& scene, const RayTracer& tracer, const BakeLights& lights,
                                        const RefinementSettings& refine);

}  // namespace caustic::bake
