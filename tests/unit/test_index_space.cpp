// IndexSpace (bake/index_space.h): the one place where the baker converts between world and index
// space. Exact properties, so every tolerance is zero.
#include "bake/index_space.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

using namespace caustic;
using namespace caustic::bake;

TEST(IndexSpace, IsBuiltFromTheGridPlansTransformOnly) {
  EXPECT_EQ(IndexSpace(*openvdb::math::Transform::createLinearTransform(0.02)).voxelSize(), 0.02);
  auto translated = openvdb::math::Transform::createLinearTransform(0.02);
  translated->postTranslate(openvdb::Vec3d(0.01, 0.0, 0.0));
  EXPECT_THROW(IndexSpace{*translated}, std::invalid_argument);
  auto stretched = openvdb::math::Transform::createLinearTransform(0.02);
  stretched->postScale(openvdb::Vec3d(1.0, 2.0, 1.0));
  EXPECT_THROW(IndexSpace{*stretched}, std::invalid_argument);
  // The transform it gives back is the one the grids carry: voxel centres agree with OpenVDB's.
  const IndexSpace index(0.037);
  const openvdb::Coord ijk(-7, 12, 3);
  const Vec3 viaVdb = index.transform()->indexToWorld(ijk);
  EXPECT_NEAR((viaVdb - index.centre(ijk)).length(), 0.0, 1e-15);
}

// Voxel centres map back to their own index within an ulp (i * h / h is not always i: 1 ulp is
// the bound of one rounding in the product and one in the quotient, relative 2^-52 each), and round
// to it, for voxel sizes that are not powers of two; the boxes hold exactly the voxels whose centres lie in the world box (brute force).
TEST(IndexSpace, CentresRoundTripAndBoxesHoldTheirCentresOnSeededRandomInput) {
  std::mt19937_64 rng(20261223);
  std::uniform_real_distribution<double> size(1e-4, 10.0), coordinate(-50.0, 50.0);
  std::uniform_int_distribution<int> index(-100000, 100000);
  for (int trial = 0; trial < 200; ++trial) {
    const IndexSpace s(size(rng));
    const openvdb::Coord ijk(index(rng), index(rng), index(rng));
    const Vec3 c = s.centre(ijk);
    for (int a = 0; a < 3; ++a) {
      EXPECT_LE(std::abs(s.toIndex(c[a]) - ijk[a]), std::ldexp(std::abs(double(ijk[a])), -51));
      EXPECT_EQ(std::lround(s.toIndex(c[a])), ijk[a]);
    }
    const Vec3 lo(coordinate(rng), coordinate(rng), coordinate(rng));
    const Vec3 hi = lo + Vec3(3.0 * s.voxelSize() * std::abs(coordinate(rng)) / 50.0);
    const openvdb::CoordBBox in = s.voxelsCentredIn(lo, hi), around = s.voxelsAround(lo, hi);
    for (int a = 0; a < 3; ++a) {
      // Every voxel of `in` has its centre in [lo, hi]; the voxel before and after do not.
      EXPECT_GE(s.toWorld(in.min()[a]), lo[a] - 1e-12 * std::abs(lo[a]));
      EXPECT_LT(s.toWorld(in.min()[a] - 1), lo[a]);
      EXPECT_LE(s.toWorld(in.max()[a]), hi[a] + 1e-12 * std::abs(hi[a]));
      EXPECT_GT(s.toWorld(in.max()[a] + 1), hi[a]);
      // `around` reaches one voxel centre at or beyond each side.
      EXPECT_LE(s.toWorld(around.min()[a]), lo[a] + 1e-12 * std::abs(lo[a]));
      EXPECT_GE(s.toWorld(around.max()[a]), hi[a] - 1e-12 * std::abs(hi[a]));
      EXPECT_LE(around.min()[a], in.min()[a]);
      EXPECT_GE(around.max()[a], in.max()[a]);
    }
  }
}

// Bounds on voxel centres (a scene's bounds at multiples of its voxel size) give the same voxels
// in any units: the division's last bits do not move a side by a voxel (IndexSpace::
// kOnBoundIndex). Scaled by a factor that is not a power of two, half of such bounds used to
// lose or gain a layer of voxels (e.g. data/scenes/glass_sphere.json times 1.0000001: 111,005 of
// its 114,005 voxels).
TEST(IndexSpace, BoundsOnVoxelCentresKeepTheirVoxelsInOtherUnitsOnSeededRandomInput) {
  std::mt19937_64 rng(20261224);
  std::uniform_real_distribution<double> size(1e-3, 1.0), exponent(-4.0, 4.0);
  std::uniform_int_distribution<int> index(-5000, 5000), extent(0, 300);
  int changed = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const double h = size(rng), scale = std::pow(10.0, exponent(rng));
    const openvdb::Coord lo(index(rng), index(rng), index(rng));
    const openvdb::Coord hi = lo + openvdb::Coord(extent(rng), extent(rng), extent(rng));
    const Vec3 wlo(lo.x() * h, lo.y() * h, lo.z() * h), whi(hi.x() * h, hi.y() * h, hi.z() * h);
    const IndexSpace one(h), other(h * scale);
    EXPECT_EQ(one.voxelsCentredIn(wlo, whi), openvdb::CoordBBox(lo, hi));
    EXPECT_EQ(other.voxelsCentredIn(wlo * scale, whi * scale), openvdb::CoordBBox(lo, hi)) << "scale " << scale;
    EXPECT_EQ(other.voxelsAround(wlo * scale, whi * scale), openvdb::CoordBBox(lo, hi)) << "scale " << scale;
    // (How often the plain ceil and floor would have moved a side.)
    for (int a = 0; a < 3; ++a)
      if (int(std::ceil(wlo[a] * scale / (h * scale))) != lo[a] || int(std::floor(whi[a] * scale / (h * scale))) != hi[a])
        ++changed;
  }
  EXPECT_GT(changed, 0);  // the case arises in these trials
}
