// Rendering a whole image: eye rays through every pixel of the scene camera, shaded by
// SurfaceShader, in parallel over 16x16 tiles. Deterministic: each pixel's jitter comes from a
// fixed seed and its coordinates, so the image does not depend on thread count or scheduling.
#pragma once
#include "render/caustic_lookup.h"
#include "render/image_output.h"
#include "render/volume_scattering.h"
#include "scene/ray_tracer.h"
#include "scene/scene.h"

#include <cstdint>

namespace caustic::render {

struct RenderOptions {
  bool direct = true;        // direct light from the point lights
  bool caustics = true;      // baked caustics (needs a CausticLookup)
  // Participating media (render/volume_scattering.h): attenuation along eye and shadow rays and
  // single scattering of the direct light (when `direct`) and of the baked light (when
  // `caustics`). Off: rendered as if the scene had no media (absorbing glass still absorbs).
  bool media = true;
  int samplesPerPixel = 0;   // 0: the scene's render.samplesPerPixel
  int threads = 0;           // 0: all cores
  bool quiet = false;        // no progress line on stderr
  // When the march through media skips the intersector (VolumeOptions::denseLeafFraction).
  double denseLeafFraction = VolumeOptions{}.denseLeafFraction;
  // Issue 32: the grids carry the direct light inside bounded media (the bake's
  // store_direct_light_in_media), so shadow rays stop at index-matched boundaries and the
  // renderer adds no direct light through them. renderImage also sets it from the lookup's file
  // metadata caustic_direct_light_stored (scene/caustic_grids.h) when it renders the caustics.
  bool directLightStored = false;
  // Throws InputError for negative samples or threads.
  void validate() const;
};

struct RenderStats {
  int width = 0;
  int height = 0;
  int samplesPerPixel = 0;
  uint64_t samples = 0;
  uint64_t nonFiniteSamples = 0;   // NaN/Inf radiance replaced by 0 (shader + caustic lookups)
  uint64_t depthLimitedPaths = 0;  // specular branches cut at render.maxEyeDepth
  double seconds = 0.0;
};

inline constexpr int kTileSize = 16;
inline constexpr uint64_t kPixelSeed = 0x9E3779B97F4A7C15ull;  // fixed: images are reproducible

// The image point of sample `index` of `count` in pixel (x, y): the pixel centre when count is
// 1, otherwise stratified jitter on a k x k grid (k = floor(sqrt(count))) and uniform jitter for
// the samples left over, from a generator seeded by (kPixelSeed, x, y).
struct SamplePoint {
  double x, y;
};
void pixelSamples(int x, int y, int count, SamplePoint* out);

// Renders the scene camera's view (scene.camera gives the size). `lookup` may be null only when
// options.caustics is false (std::invalid_argument otherwise). Never writes NaN/Inf.
Image renderImage(const Scene& scene, const RayTracer& tracer, const CausticLookup* lookup,
                  const RenderOptions& options, RenderStats* stats = nullptr);

}  // namespace caustic::render
