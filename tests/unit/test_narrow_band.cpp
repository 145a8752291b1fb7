// Narrow band against full volume on a scene without media (glass sphere): at least 10x fewer
// active voxels, a faster bake, and the floor irradiance the renderer looks up unchanged within
// 0.5% (the band keeps every voxel a surface lookup reads).
#include "bake/baker.h"
#include "bake/receiver_band.h"
#include "render/caustic_lookup.h"
#include "scene/scene_json.h"

#include <gtest/gtest.h>

using namespace caustic;

namespace {

bake::BakeResult bakeWithBand(Scene scene, double bandVoxels) {
  scene.bake.narrowBandVoxels = bandVoxels;
  const RayTracer tracer(scene);
  bake::BakeOptions options;
  options.quiet = true;
  return bake::bakeCaustics(scene, tracer, options);
}

}  // namespace

TEST(NarrowBand, FewerVoxelsFasterSameFloorIrradiance) {
  Scene scene = loadScene(std::string(CAUSTICS_DATA_DIR) + "/scenes/glass_sphere.json");
  scene.bake.lightImageResolution = 128;  // modest: the comparison, not the caustic, is tested
  scene.bake.lightImageMaxLevel = 0;
  const auto full = bakeWithBand(scene, 0.0);
  const auto band = bakeWithBand(scene, 2.0);
  ASSERT_GT(band.stats.activeVoxels, 0u);
  const double ratio = double(full.stats.activeVoxels) / double(band.stats.activeVoxels);
  EXPECT_GE(ratio, 10.0) << "full " << full.stats.activeVoxels << " vs band " << band.stats.activeVoxels;
  EXPECT_LT(band.stats.seconds, full.stats.seconds);
  RecordProperty("voxel_ratio", std::to_string(ratio));
  RecordProperty("seconds_full", std::to_string(full.stats.seconds));
  RecordProperty("seconds_band", std::to_string(band.stats.seconds));

  const render::CausticLookup lookFull(full.fluence, full.fluenceRgb, full.flux, "full");
  const render::CausticLookup lookBand(band.fluence, band.fluenceRgb, band.flux, "band");
  render::CausticLookup::Sampler sFull(lookFull), sBand(lookBand);
  double sumDiff = 0.0, sumFull = 0.0;
  int lit = 0;
  for (int i = -100; i <= 100; ++i)
    for (int j = -100; j <= 100; ++j) {
      const Vec3 p(i * 0.01237, j * 0.01237, 0.0);  // floor at z = 0, off the voxel lattice
      const double eFull = meanComponent(sFull.irradiance(p, Vec3(0, 0, 1)));
      const double eBand = meanComponent(sBand.irradiance(p, Vec3(0, 0, 1)));
      sumDiff += std::abs(eBand - eFull);
      sumFull += eFull;
      lit += eFull > 0.0;
    }
  ASSERT_GT(lit, 1000) << "the caustic should cover the floor under the sphere";
  EXPECT_LT(sumDiff / sumFull, 0.005);
  RecordProperty("floor_relative_l1", std::to_string(sumDiff / sumFull));
}

// The band holds exactly the voxels within the distance of the floor quad (closed form: a slab
// |z| <= 2h over the quad, with rounded edges).
TEST(NarrowBand, MaskMatchesDistanceToFloor) {
  Scene scene = loadScene(std::string(CAUSTICS_DATA_DIR) + "/scenes/glass_sphere.json");
  const double h = 0.05;
  const openvdb::CoordBBox bounds(openvdb::Coord(-10), openvdb::Coord(10));
  const auto mask = bake::receiverBandMask(scene, h, 2.0, bounds);
  // The floor quad (4 x 4 m at z = 0) covers the whole 1 x 1 m box: layers z = -2..2 are in.
  EXPECT_EQ(mask->activeVoxelCount(), uint64_t(21 * 21 * 5));
  EXPECT_TRUE(mask->tree().isValueOn(openvdb::Coord(3, 4, 2)));
  EXPECT_FALSE(mask->tree().isValueOn(openvdb::Coord(3, 4, 3)));
}
