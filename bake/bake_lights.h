// The lights as a bake traces them (paper 2.1): the trace settings of their rays, the emitters,
// dispersion's wavelength samples and deposit maps (issue 14), and the refinement settings of
// their adaptive light images, all from the scene's bake settings. Shared by the baker and the
// photon baseline (which asks the light images where the light goes, for the grid plan).
#pragma once
#include "adaptive_light_image.h"
#include "light_emitter.h"
#include "light_paths.h"
#include "progress.h"
#include "spectral_response.h"

#include "scene/ray_tracer.h"
#include "scene/scene.h"

#include <vector>

namespace caustic::bake {

class BakeLights {
 public:
  BakeLights(const Scene& scene, const RayTracer& tracer);
  BakeLights(const BakeLights&) = delete;  // the emitters point into it
  BakeLights& operator=(const BakeLights&) = delete;

  const PathTraceSettings& trace() const { return trace_; }
  const std::vector<LightEmitter>& emitters() const { return emitters_; }
  bool dispersive() const { return !spectral_.empty(); }
  // Light l's deposit maps (spectral_response.h); only where dispersive().
  const SpectralResponse& spectral(size_t l) const { return spectral_[l]; }
  double emittedPowerW() const;

 private:
  PathTraceSettings trace_;
  std::vector<SpectralResponse> spectral_;
  std::vector<std::vector<Rgb>> shares_;  // per light (EmittedRay::wavelengthShares)
  std::vector<LightEmitter> emitters_;
};

// The adaptive light image's refinement settings from the bake settings.
RefinementSettings refinementSettings(const BakeSettings& settings);

struct LightImageLevels;

// Pass 1 of every light's adaptive light image (its structure; adaptive_light_image.h), each to
// its maximum level (light_image_levels.h: bake.light_image_max_level, or from bake.quality),
// checked against the memory limit before any tracing. `progress` and `levels` (the levels
// chosen) may be null.
// With `record`, each light's pass-1 decisions are kept there too (a shard plan, shard_plan.h).
std::vector<AdaptiveLightImage> buildLightImages(const Scene& scene, const RayTracer& tracer, const BakeLights& lights,
                                                 Progress* progress, LightImageLevels* levels = nullptr,
                                                 std::vector<LightImagePass1>* record = nullptr);

struct ShardPlan;
// The same light images from a shard plan's records (no ray traced; shard_plan.h), at its levels.
// Throws InputError (naming the light; the caller adds the file) when a record does not fit.
std::vector<AdaptiveLightImage> restoreLightImages(const Scene& scene, const RayTracer& tracer, const BakeLights& lights,
                                                   const ShardPlan& plan);

// Where the light images' beams go (AdaptiveLightImage::beamBounds over every light).
Bounds beamBounds(const std::vector<AdaptiveLightImage>& images);

}  // namespace caustic::bake
