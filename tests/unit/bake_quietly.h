// Test helper: bake a scene with its own tracer, without progress output.
#pragma once
#include "bake/baker.h"

#include <string>

namespace caustic::test {

inline bake::BakeResult bakeQuietly(const Scene& scene, bool modelErrorGrid = false) {
  const RayTracer tracer(scene);
  bake::BakeOptions options;
  options.quiet = true;
  options.modelErrorGrid = modelErrorGrid;
  return bake::bakeCaustics(scene, tracer, options);
}

// The power (W per band) a bake's lightmap of `receiver` holds (exact for the beams,
// bake/lightmap.h), with the given depth of beam-power integration (0: the corners' mean).
inline Rgb lightmapPower(const Scene& scene, const std::string& receiver, int width,
                         int quadratureDepth = bake::ThroughputQuadratureSettings{}.maxDepth) {
  const RayTracer tracer(scene);
  bake::BakeOptions options;
  options.quiet = true;
  options.powerQuadrature.maxDepth = quadratureDepth;
  options.lightmaps.push_back({receiver, "unused.exr", width, width});
  const bake::BakeResult result = bake::bakeCaustics(scene, tracer, options);
  Rgb sum(0.0);
  for (const Rgb& p : result.lightmaps.at(0).power) sum += p;
  return sum;
}

}  // namespace caustic::test
