// The march's padded blocks (render/march_blocks.h) read back the grids' own values:
// CausticLookup::Sampler::fluenceRgbAtIndex (blocks where the stencil's base voxel has a leaf,
// the leaf tables and accessors elsewhere) against the world-space trilinear samplers
// fluenceRgbAt and fluxAt (OpenVDB's BoxSampler), on seeded random sparse grids: clusters of
// voxels with gaps between them (missing leaves, stencils across leaf boundaries and into empty
// neighbours), inactive voxels holding values, a constant tile and negative coordinates.
// Tolerance 1e-6 of the largest value: the two evaluate the same eight stored values, BoxSampler
// by nested lerps in float, the lookup by the expanded weights in double; a wrong apron value
// would be off by the order of the values themselves.
#include "render/caustic_lookup.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <random>

namespace caustic::render {
namespace {

TEST(MarchBlocks, IndexLookupsEqualTheWorldSamplers) {
  openvdb::initialize();
  for (uint64_t seed : {1u, 2u, 3u}) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const double h = 0.05;
    const auto xform = openvdb::math::Transform::createLinearTransform(h);
    auto rgb = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
    auto flux = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
    auto fluence = openvdb::FloatGrid::create(0.0f);
    for (auto g : {static_cast<openvdb::GridBase*>(rgb.get()), static_cast<openvdb::GridBase*>(flux.get()),
                   static_cast<openvdb::GridBase*>(fluence.get())})
      g->setTransform(xform->copy());
    auto rgbAcc = rgb->getAccessor();
    auto fluxAcc = flux->getAccessor();
    // Clusters of voxels around random centres in [-40, 40]^3, some values stored inactive.
    for (int cluster = 0; cluster < 12; ++cluster) {
      const openvdb::Coord c(int(80 * u(rng)) - 40, int(80 * u(rng)) - 40, int(80 * u(rng)) - 40);
      const int r = 2 + int(10 * u(rng));
      for (int i = 0; i < 40 * r * r; ++i) {
        const openvdb::Coord ijk = c.offsetBy(int(2 * r * u(rng)) - r, int(2 * r * u(rng)) - r, int(2 * r * u(rng)) - r);
        const openvdb::Vec3f v(float(u(rng)), float(u(rng)), float(u(rng)));
        const openvdb::Vec3f f(float(u(rng) - 0.5), float(u(rng) - 0.5), float(u(rng) - 0.5));
        if (u(rng) < 0.9) {
          rgbAcc.setValueOn(ijk, v);
          if (u(rng) < 0.95) fluxAcc.setValueOn(ijk, f);  // some flux voxels missing
        } else {
          rgbAcc.setValueOff(ijk, v);  // stored but inactive: read as stored
          fluxAcc.setValueOff(ijk, f);
        }
      }
    }
    // A constant tile of 16^3 voxels in both grids (no leaf there, values from the accessor).
    const openvdb::CoordBBox tile(openvdb::Coord(48, 0, 0), openvdb::Coord(63, 15, 15));
    rgb->tree().fill(tile, openvdb::Vec3f(0.25f, 0.5f, 0.75f), true);
    flux->tree().fill(tile, openvdb::Vec3f(0.1f, -0.2f, 0.3f), true);
    const CausticLookup lookup(fluence, rgb, flux, "random grids");
    CausticLookup::Sampler sampler = lookup.sampler();
    ASSERT_TRUE(sampler.sharedTransform());
    int compared = 0, nonZero = 0, failures = 0;
    double worst = 0.0;
    for (int i = 0; i < 200000; ++i) {
      const openvdb::Vec3d pIndex(-52.0 + 120.0 * u(rng), -52.0 + 120.0 * u(rng), -52.0 + 120.0 * u(rng));
      const openvdb::Vec3d world = xform->indexToWorld(pIndex);
      Vec3 fluxIndex;
      const Rgb a = sampler.fluenceRgbAtIndex(Vec3(pIndex.x(), pIndex.y(), pIndex.z()), &fluxIndex);
      const Rgb b = sampler.fluenceRgbAt(Vec3(world.x(), world.y(), world.z()));
      const Vec3 fb = sampler.fluxAt(Vec3(world.x(), world.y(), world.z()));
      for (int ch = 0; ch < 3; ++ch) {
        const double e = std::max(std::abs(a[ch] - b[ch]), std::abs(fluxIndex[ch] - fb[ch]));
        worst = std::max(worst, e);
        if (e > 1e-6 && ++failures <= 10)
          ADD_FAILURE() << "seed " << seed << " at index " << pIndex << ": fluence_rgb " << a[ch] << " vs " << b[ch]
                        << ", flux " << fluxIndex[ch] << " vs " << fb[ch] << " (channel " << ch << ")";
      }
      nonZero += a != Rgb(0.0);
      ++compared;
    }
    EXPECT_EQ(failures, 0) << "seed " << seed;
    EXPECT_GT(nonZero, 2000) << "seed " << seed << ": points with a value";
    std::printf("seed %llu: %d points (%d with a value), worst difference %.2e\n", (unsigned long long)seed, compared,
                nonZero, worst);
  }
}

}  // namespace
}  // namespace caustic::render
