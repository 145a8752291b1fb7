// The accumulation blocks (bake/grid_accumulator.h): voxel sums and their grids, across blocks,
// merges and the whole index range the scene loader allows (|index| up to 2^30, far from the
// origin: a georeferenced scene), so a tile's deposits land where the OpenVDB trees put them.
#include "bake/grid_accumulator.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

using namespace caustic;

TEST(GridAccumulator, SumsVoxelsAcrossMergesAndTheWholeIndexRange) {
  openvdb::initialize();
  const openvdb::Coord far(1 << 29, -(1 << 29) - 3, 1000000007 % (1 << 30));
  const openvdb::Coord cells[] = {{0, 0, 0}, {7, 7, 7}, {8, 0, 0}, {-1, -1, -1}, far, far.offsetBy(1, 0, 0)};
  bake::GridAccumulator a, b;
  const Vec3 up(0.0, 0.0, 1.0);
  for (const auto& c : cells) a.add(c, Rgb(1.0, 2.0, 3.0), up);  // mean 2
  for (const auto& c : cells) b.add(c, Rgb(3.0, 3.0, 3.0), up);  // mean 3
  b.add({100, 100, 100}, Rgb(1.0), up);                          // only in b
  b.addModelError({0, 0, 0}, 0.5);
  a.addFrom(b);
  EXPECT_EQ(b.blockCount(), 0u);
  const bake::AccumulatedGrids g = a.toGrids(true);
  EXPECT_EQ(g.fluence->activeVoxelCount(), 7u);
  const auto fluence = g.fluence->getConstAccessor();
  const auto rgb = g.fluenceRgb->getConstAccessor();
  const auto flux = g.flux->getConstAccessor();
  for (const auto& c : cells) {
    EXPECT_FLOAT_EQ(fluence.getValue(c), 5.0f) << c;
    EXPECT_TRUE(fluence.isValueOn(c)) << c;
    EXPECT_EQ(rgb.getValue(c), openvdb::Vec3f(4.0f, 5.0f, 6.0f)) << c;
    EXPECT_EQ(flux.getValue(c), openvdb::Vec3f(0.0f, 0.0f, 5.0f)) << c;
  }
  EXPECT_FLOAT_EQ(fluence.getValue({100, 100, 100}), 1.0f);
  EXPECT_FALSE(fluence.isValueOn({1, 0, 0}));
  EXPECT_FLOAT_EQ(g.modelError->getConstAccessor().getValue({0, 0, 0}), 0.5f);
  EXPECT_EQ(g.modelError->activeVoxelCount(), 1u);
}

TEST(GridAccumulator, KeepsOnlyTheBand) {
  openvdb::initialize();
  openvdb::MaskGrid::Ptr band = openvdb::MaskGrid::create();
  band->tree().setValueOn({2, 2, 2});
  bake::GridAccumulator a(band.get());
  a.add({2, 2, 2}, Rgb(1.0), Vec3(1.0, 0.0, 0.0));
  a.add({3, 2, 2}, Rgb(1.0), Vec3(1.0, 0.0, 0.0));
  const bake::AccumulatedGrids g = a.toGrids(false);
  EXPECT_EQ(g.fluence->activeVoxelCount(), 1u);
  EXPECT_EQ(g.flux->getConstAccessor().getValue({2, 2, 2}), openvdb::Vec3f(1.0f, 0.0f, 0.0f));
}
