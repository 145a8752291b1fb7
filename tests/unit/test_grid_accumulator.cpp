// The accumulation blocks (bake/grid_accumulator.h): voxel sums and their grids, across blocks,
// merges and the whole index range the scene loader allows (|index| up to 2^30, far from the
// origin: a georeferenced scene), so a tile's deposits land where the OpenVDB trees put them.
#include "bake/grid_accumulator.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <random>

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

// GridAccumulator::addProlongated (the weak sections of media on a coarser grid,
// bake/weak_media_grid.h): for factors 2, 3 and 4, random coarse values on voxels around the
// origin (negative indices included, where the division by the factor must round down).
//  * Power: the fine voxels' sum is factor^3 times the coarse sum (the tent weights of a coarse
//    voxel at the fine centres sum to factor^3), to 1e-5 (float sums of ~10^4 terms).
//  * A coarse field linear in the index is reproduced exactly at every fine voxel whose stencil
//    lies inside it (trilinear interpolation is exact for linear fields), to 1e-5 relative.
//  * The flux vector and the RGB fluence are interpolated with the same weights.
//  * keep and skip: no fine voxel outside `keep` or inside `skip` is written, and what is written
//    is what the unmasked prolongation writes there.
//  * Sparse stays sparse: two coarse voxels 2000 coarse voxels apart make at most 2 (factor + 2)^3
//    fine blocks (the reach of their coarse blocks), not the ~250 x 3 x 3 of the box between them.
TEST(GridAccumulator, ProlongationKeepsPowerAndReproducesLinearFields) {
  openvdb::initialize();
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const openvdb::CoordBBox coarseBox({-5, -3, -4}, {4, 6, 3});
  for (int factor : {2, 3, 4}) {
    bake::GridAccumulator random, linear;
    double randomSum = 0.0;
    auto linearValue = [](double x, double y, double z) { return 10.0 + 0.5 * x - 0.25 * y + 0.125 * z; };
    for (auto it = coarseBox.begin(); it; ++it) {
      const openvdb::Coord c = *it;
      const double v = u(rng);
      random.add(c, Rgb(v, 2.0 * v, 3.0 * v), normalized(Vec3(1.0, 2.0, 2.0)));
      randomSum += 2.0 * v;  // the mean of the RGB bands
      linear.add(c, Rgb(linearValue(c.x(), c.y(), c.z())), Vec3(0.0, 0.0, 1.0));
    }
    const openvdb::CoordBBox everything({-100, -100, -100}, {100, 100, 100});
    bake::GridAccumulator fine;
    fine.addProlongated(random, factor, everything, nullptr, nullptr);
    const bake::AccumulatedGrids g = fine.toGrids(false);
    double fineSum = 0.0;
    for (auto it = g.fluence->cbeginValueOn(); it; ++it) fineSum += *it;
    EXPECT_NEAR(fineSum / (randomSum * factor * factor * factor), 1.0, 1e-5) << "factor " << factor;
    const auto rgb = g.fluenceRgb->getConstAccessor();
    const auto flux = g.flux->getConstAccessor();
    for (auto it = g.fluence->cbeginValueOn(); it; ++it) {
      const openvdb::Vec3f c = rgb.getValue(it.getCoord()), f = flux.getValue(it.getCoord());
      EXPECT_NEAR(c.x(), 0.5 * *it, 1e-5 * *it);
      EXPECT_NEAR(c.z(), 1.5 * *it, 1e-5 * *it);
      EXPECT_NEAR(f.y(), 2.0 / 3.0 * *it, 1e-5 * *it);
    }

    bake::GridAccumulator fineLinear;
    fineLinear.addProlongated(linear, factor, everything, nullptr, nullptr);
    const bake::AccumulatedGrids l = fineLinear.toGrids(false);
    const auto lin = l.fluence->getConstAccessor();
    int checked = 0;
    for (int x = coarseBox.min().x() * factor; x <= coarseBox.max().x() * factor; ++x)
      for (int y = coarseBox.min().y() * factor; y <= coarseBox.max().y() * factor; ++y)
        for (int z = coarseBox.min().z() * factor; z <= coarseBox.max().z() * factor; ++z) {
          const double expected = linearValue(double(x) / factor, double(y) / factor, double(z) / factor);
          ASSERT_NEAR(lin.getValue({x, y, z}), expected, 1e-5 * expected) << "factor " << factor << " at " << x << " " << y << " " << z;
          ++checked;
        }
    EXPECT_GT(checked, 1000);

    // Masks: keep the half x < 0, skip a box inside it.
    auto keep = openvdb::MaskGrid::create(false);
    keep->tree().fill(openvdb::CoordBBox({-100, -100, -100}, {-1, 100, 100}), true);
    auto skip = openvdb::MaskGrid::create(false);
    skip->tree().fill(openvdb::CoordBBox({-6, -2, -2}, {-3, 2, 2}), true);
    bake::GridAccumulator masked, again;
    masked.addProlongated(random, factor, everything, keep.get(), skip.get());
    again.addProlongated(random, factor, everything, nullptr, nullptr);
    const bake::AccumulatedGrids m = masked.toGrids(false), all = again.toGrids(false);
    const auto allAcc = all.fluence->getConstAccessor();
    size_t written = 0;
    for (auto it = m.fluence->cbeginValueOn(); it; ++it) {
      const openvdb::Coord c = it.getCoord();
      EXPECT_LT(c.x(), 0) << c;
      EXPECT_FALSE(skip->tree().isValueOn(c)) << c;
      EXPECT_EQ(*it, allAcc.getValue(c)) << c;
      ++written;
    }
    EXPECT_GT(written, 100u);

    bake::GridAccumulator twoVoxels, sparse;
    twoVoxels.add({-1000, 0, 0}, Rgb(1.0), Vec3(0.0, 0.0, 1.0));
    twoVoxels.add({1000, 0, 0}, Rgb(1.0), Vec3(0.0, 0.0, 1.0));
    sparse.addProlongated(twoVoxels, factor, openvdb::CoordBBox({-10000, -100, -100}, {10000, 100, 100}), nullptr, nullptr);
    EXPECT_LE(sparse.blockCount(), size_t(2 * (factor + 2) * (factor + 2) * (factor + 2))) << "factor " << factor;
    const bake::AccumulatedGrids two = sparse.toGrids(false);
    double twoSum = 0.0;
    for (auto it = two.fluence->cbeginValueOn(); it; ++it) twoSum += *it;
    EXPECT_NEAR(twoSum, 2.0 * factor * factor * factor, 1e-4) << "factor " << factor;
  }
}
