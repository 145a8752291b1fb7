// Each light's maximum light-image level; see light_image_levels.h.
#include "light_image_levels.h"

#include "light_image_budget.h"

#include <algorithm>
#include <cmath>

namespace caustic::bake {

int qualityLevel(const Scene& scene, const LightEmitter& emitter, const BakeSettings& settings) {
  const double cellVoxels = qualityCellVoxels(settings.quality);
  if (!(cellVoxels > 0.0) || emitter.faceCount() == 0) return 0;
  // The width of a base cell (level 0) where the rays meet the farthest specular shape.
  double baseWidth = 0.0;
  if (emitter.directional()) {
    baseWidth = emitter.rectangle().edgeU.length() / settings.lightImageResolution;
  } else {
    double farthest = 0.0;
    for (size_t s = 0; s < scene.shapes.size(); ++s) {
      if (!startsBeams(scene, int(s))) continue;
      const Bounds box = worldBounds(scene.shapes[s]);
      const double radius = 0.5 * (box.max - box.min).length();
      farthest = std::max(farthest, ((box.min + box.max) * 0.5 - emitter.light().position).length() + radius);
    }
    baseWidth = farthest * 2.0 / settings.lightImageResolution;
  }
  const double target = cellVoxels * settings.voxelSize;
  if (!(baseWidth > target)) return 0;
  int level = int(std::ceil(std::log2(baseWidth / target) - 1e-9));
  level = std::clamp(level, 0, kMaxQualityLevel);
  while (level > 0 && (int64_t(settings.lightImageResolution) << level) > (int64_t(1) << 20)) --level;
  return level;
}

int LightImageLevels::highest() const {
  return maxLevel.empty() ? 0 : *std::max_element(maxLevel.begin(), maxLevel.end());
}

LightImageLevels chooseLightImageLevels(const Scene& scene, const RayTracer& tracer, const BakeLights& lights,
                                        const RefinementSettings& refine) {
  const BakeSettings& settings = scene.bake;
  LightImageLevels levels;
  for (const LightEmitter& emitter : lights.emitters())
    levels.asked.push_back(settings.quality == LightImageQuality::Fixed ? settings.lightImageMaxLevel
                                                                        : qualityLevel(scene, emitter, settings));
  levels.maxLevel = levels.asked;
  RefinementSettings bound = refine;
  if (settings.quality != LightImageQuality::Fixed) {
    // The estimate is an upper bound for every light at the highest level; lower the highest
    // lights until it fits (at level 0 checkLightImagesFit below refuses what still does not).
    for (;;) {
      const int top = levels.highest();
      bound.maxLevel = top;
      if (top == 0 || estimateLightImages(scene, tracer, bound, lights.trace()).bytes() / 1073741824.0 <= settings.memoryLimitGiB)
        break;
      for (int& l : levels.maxLevel)
        if (l == top) --l;
    }
  }
  bound.maxLevel = levels.highest();
  checkLightImagesFit(scene, tracer, bound, lights.trace(), settings.memoryLimitGiB);  // before any tracing
  return levels;
}

}  // namespace caustic::bake
