// The lights as a bake traces them; see bake_lights.h.
#include "bake_lights.h"
#include "shard_plan.h"

#include "grid_plan.h"
#include "light_image_budget.h"
#include "light_image_levels.h"
#include "progress.h"

#include "scene/errors.h"

#include <cmath>

namespace caustic::bake {

BakeLights::BakeLights(const Scene& scene, const RayTracer& tracer) {
  const BakeSettings& settings = scene.bake;
  const Bounds world = sceneExtent(scene);
  trace_.maxSpecularEvents = settings.maxSpecularEvents;
  trace_.escapeDistance = 2.0 * std::max(1e-300, (world.max - world.min).length());
  // Dispersion: wavelength samples and each light's deposit maps, only where a dielectric
  // disperses (the others do no spectral work at all).
  if (sceneIsDispersive(scene)) {
    trace_.wavelengthsNm = wavelengthSamples(settings);
    trace_.wavelengthShares = wavelengthShares(trace_.wavelengthsNm);
    for (const Light& l : scene.lights) {
      spectral_.emplace_back(l, settings.wavelengthMinNm, settings.wavelengthMaxNm);
      shares_.push_back(wavelengthShares(trace_.wavelengthsNm, l));
    }
  }
  for (const Light& light : scene.lights) emitters_.emplace_back(scene, light, &tracer);
  for (size_t l = 0; l < shares_.size(); ++l) emitters_[l].setWavelengthShares(&shares_[l]);
}

double BakeLights::emittedPowerW() const {
  double sum = 0.0;
  for (const LightEmitter& e : emitters_) sum += e.emittedPowerW();
  return sum;
}

RefinementSettings refinementSettings(const BakeSettings& settings) {
  const double h = settings.voxelSize;
  RefinementSettings refine;
  refine.baseResolution = settings.lightImageResolution;
  refine.maxLevel = settings.lightImageMaxLevel;
  refine.maxAngleRadians = settings.refineAngleDegrees * M_PI / 180.0;
  refine.maxFluxRatio = settings.refineFluxRatio;
  refine.maxFluxVariation = settings.refineFluxVariation;
  refine.maxBeamWidth = settings.maxBeamWidthVoxels * h;
  refine.minBeamWidth = settings.minBeamWidthVoxels * h;
  refine.tolerance = settings.tolerance;
  refine.weakBranchThroughput = settings.weakBranchThroughput;
  refine.pathThroughput = settings.refinePathThroughput;
  refine.memoryLimitGiB = settings.memoryLimitGiB;
  return refine;
}

std::vector<AdaptiveLightImage> buildLightImages(const Scene& scene, const RayTracer& tracer, const BakeLights& lights,
                                                 Progress* progress, LightImageLevels* chosen,
                                                 std::vector<LightImagePass1>* record) {
  const RefinementSettings refine = refinementSettings(scene.bake);
  const double extension = scene.bake.receiverExtension * scene.bake.voxelSize;
  const LightImageLevels levels = chooseLightImageLevels(scene, tracer, lights, refine);  // before any tracing
  std::vector<AdaptiveLightImage> images;
  if (record) record->assign(lights.emitters().size(), LightImagePass1{});
  for (size_t l = 0; l < lights.emitters().size(); ++l) {
    RefinementSettings light = refine;
    light.maxLevel = levels.maxLevel[l];
    images.emplace_back(tracer, lights.emitters()[l], light, lights.trace(), extension, progress,
                        record ? &(*record)[l] : nullptr);
  }
  if (chosen) *chosen = levels;
  return images;
}

std::vector<AdaptiveLightImage> restoreLightImages(const Scene& scene, const RayTracer& tracer, const BakeLights& lights,
                                                   const ShardPlan& plan) {
  const RefinementSettings refine = refinementSettings(scene.bake);
  const double extension = scene.bake.receiverExtension * scene.bake.voxelSize;
  if (plan.images.size() != lights.emitters().size() || plan.levels.maxLevel.size() != lights.emitters().size())
    throw InputError(std::to_string(plan.images.size()) + " lights in the plan, the scene has " +
                     std::to_string(lights.emitters().size()));
  std::vector<AdaptiveLightImage> images;
  for (size_t l = 0; l < lights.emitters().size(); ++l) {
    RefinementSettings light = refine;
    light.maxLevel = plan.levels.maxLevel[l];
    // The finest lattice of any bake: resolution * 2^level <= 2^20 (scene_json.cpp).
    if (light.maxLevel < 0 || light.maxLevel > 20 || (int64_t(refine.baseResolution) << light.maxLevel) > (int64_t(1) << 20))
      throw InputError("light " + std::to_string(l) + ": level " + std::to_string(light.maxLevel) + " over a " +
                       std::to_string(refine.baseResolution) + "-cell light image is finer than 2^20 cells per edge");
    try {
      images.emplace_back(tracer, lights.emitters()[l], light, lights.trace(), extension, plan.images[l]);
    } catch (const InputError& e) {
      throw InputError("light " + std::to_string(l) + ", " + e.what());
    }
  }
  return images;
}

Bounds beamBounds(const std::vector<AdaptiveLightImage>& images) {
  Bounds beams = Bounds::none();
  for (const AdaptiveLightImage& image : images) beams.grow(image.beamBounds());
  return beams;
}

}  // namespace caustic::bake
