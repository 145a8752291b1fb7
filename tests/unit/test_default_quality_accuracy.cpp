// The glTF default (bake.quality "default", issue 30 item 1) on a scene exported by Blender 3.4
// (data/scenes/blender/blender_glass_sphere.gltf, tools/make_blender_scenes.py: a glass sphere
// resting on its floor, a point light off its axis), against the same scene at quality "final".
// Measured (2 threads): the old default, a uniform 64 light image, 26.4% rel. L1 against a finer
// reference (64 x 2^6 + edge 4), "default" 2.3% in 2.6 s, "final" 0.49% in 9.1 s; so "final" stands
// in for the reference here, its own error a fifth of the bound below. Bounds: default within 3.5%
// of final (measured 2.2%), the uniform light image more than 15% off (so the test sees the change),
// draft between them.
#include "bench/grid_error.h"
#include "bake_quietly.h"

#include "scene/scene_gltf.h"

#include <gtest/gtest.h>

#include <string>

namespace caustic {
namespace {

bake::BakeResult bakeAt(Scene scene, LightImageQuality quality) {
  scene.bake.quality = quality;
  return test::bakeQuietly(scene);
}

TEST(DefaultQuality, BlenderGlassSphereDefaultIsWithinAFewPercentOfFinal) {
  const Scene scene = loadGltfScene(std::string(CAUSTICS_DATA_DIR) + "/scenes/blender/blender_glass_sphere.gltf");
  ASSERT_EQ(scene.bake.quality, LightImageQuality::Default);
  const bake::BakeResult fine = bakeAt(scene, LightImageQuality::Final);
  const bake::BakeResult byDefault = bakeAt(scene, LightImageQuality::Default);
  const bake::BakeResult draft = bakeAt(scene, LightImageQuality::Draft);
  const bake::BakeResult uniform = bakeAt(scene, LightImageQuality::Fixed);  // level 0: the old default
  const double eDefault = bench::compareFluence(*byDefault.fluence, *fine.fluence).relL1;
  const double eDraft = bench::compareFluence(*draft.fluence, *fine.fluence).relL1;
  const double eUniform = bench::compareFluence(*uniform.fluence, *fine.fluence).relL1;
  std::printf("rel. L1 against quality final: uniform %.4f, draft %.4f, default %.4f; beams %llu, %llu, %llu, %llu\n",
              eUniform, eDraft, eDefault, (unsigned long long)uniform.stats.beams, (unsigned long long)draft.stats.beams,
              (unsigned long long)byDefault.stats.beams, (unsigned long long)fine.stats.beams);
  EXPECT_LT(eDefault, 0.035);
  EXPECT_LT(eDraft, 0.08);
  EXPECT_GT(eDraft, eDefault);
  EXPECT_GT(eUniform, 0.15);
  EXPECT_LT(byDefault.stats.beams, fine.stats.beams);
}

}  // namespace
}  // namespace caustic
