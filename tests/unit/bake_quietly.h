// Test helper: bake a scene with its own tracer, without progress output.
#pragma once
#include "bake/baker.h"

namespace caustic::test {

inline bake::BakeResult bakeQuietly(const Scene& scene, bool modelErrorGrid = false) {
  const RayTracer tracer(scene);
  bake::BakeOptions options;
  options.quiet = true;
  options.modelErrorGrid = modelErrorGrid;
  return bake::bakeCaustics(scene, tracer, options);
}

}  // namespace caustic::test
