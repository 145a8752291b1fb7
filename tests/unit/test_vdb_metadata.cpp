// The caustics file's metadata names what an external tool needs to render the same scene: here,
// absorbing glass's per-band coefficients (issue 31: the extinction grid holds only their band
// mean), against the closed form sigma_a = -ln(attenuation colour) / attenuation distance.
#include "bake/vdb_io.h"

#include "scene/scene_json.h"

#include <gtest/gtest.h>

#include <cmath>

namespace caustic {
namespace {

TEST(VdbMetadata, AbsorbingGlassCoefficientsPerBand) {
  const Scene scene = loadScene(std::string(CAUSTICS_DATA_DIR) + "/scenes/glass_sphere_absorbing.json");
  const openvdb::MetaMap meta = bake::causticsMetadata(bake::BakeResult{}, scene);
  ASSERT_TRUE(meta.metaValue<int32_t>("caustic_absorbing_glass_count") == 1);
  EXPECT_EQ(meta.metaValue<std::string>("caustic_absorbing_glass0_material"), "glass");
  EXPECT_FALSE(meta.metaValue<std::string>("caustic_absorbing_glass0_shapes").empty());
  // glass_sphere_absorbing.json: attenuation colour (0.85, 0.55, 0.2) over 0.6 m.
  const openvdb::Vec3d sigma = meta.metaValue<openvdb::Vec3d>("caustic_absorbing_glass0_sigma_a");
  const double colour[3] = {0.85, 0.55, 0.2};
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(sigma[c], -std::log(colour[c]) / 0.6, 1e-12) << "band " << c;
}

TEST(VdbMetadata, ClearGlassWritesNoAbsorbingGlassKeys) {
  const Scene scene = loadScene(std::string(CAUSTICS_DATA_DIR) + "/scenes/glass_sphere.json");
  const openvdb::MetaMap meta = bake::causticsMetadata(bake::BakeResult{}, scene);
  EXPECT_FALSE(meta["caustic_absorbing_glass_count"]);
  EXPECT_FALSE(meta["caustic_absorbing_glass0_sigma_a"]);
}

}  // namespace
}  // namespace caustic
