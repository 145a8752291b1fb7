// Incremental frame bakes (issue 29 item 2; bake/incremental_bake.h, scene/ray_footprint.h):
// a ray footprint meets every small box along its segments and not one beside them; exact sums
// undo an added task exactly, active voxels included; and on seeded random animations (a tilted
// floor, a static glass sphere and a glass box rotated off every axis under lights off every axis,
// with a glass bead and a small mirror cube moving and turning between frames) every frame of an
// incremental sequence equals the full bake of that frame bit for bit, grids and statistics,
// while tracing fewer tiles where little moved and none where nothing did.
#include "bake/baker.h"
#include "bake/exact_grid_sum.h"
#include "bake/incremental_bake.h"

#include "scene/ray_footprint.h"
#include "scene/ray_tracer.h"
#include "scene/scene_json.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <cmath>
#include <random>
#include <sstream>
#include <string>

namespace caustic {
namespace {

TEST(RayFootprint, KeepsEachQuerysSegmentAndFindsTheBoxesItMeets) {
  const Bounds box{Vec3(-1.0, -2.0, 0.0), Vec3(3.0, 1.0, 0.5)};
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-3.0, 4.0), unit(0.0, 1.0);
  size_t met = 0, missed = 0;
  for (int k = 0; k < 500; ++k) {
    const Vec3 origin(u(rng), u(rng), u(rng));
    const Vec3 direction = normalized(Vec3(u(rng), u(rng), k % 7 == 0 ? 0.0 : u(rng)));  // some parallel to a slab
    const double t1 = k % 3 == 0 ? 1e30 : std::abs(u(rng)) * 2.0;
    RayFootprint footprint(box);
    footprint.mark(origin, direction, 0.0, t1);
    const std::vector<FootprintSegment> segments = footprint.segments();
    // Points along the query's segment inside the box, 1/1000 of its length apart, and a small box
    // about each: the footprint meets it. The same box moved off the segment by 3 margins: not.
    const double end = std::min(t1, 20.0);
    for (double t = 0.0; t <= end; t += end / 1000.0) {
      const Vec3 p = origin + direction * t;
      bool inside = true;
      for (int a = 0; a < 3; ++a) inside = inside && p[a] > box.min[a] && p[a] < box.max[a];
      if (!inside) continue;
      ASSERT_EQ(segments.size(), 1u) << "ray " << k << " crosses the box";
      const double r = 1e-3 * unit(rng);
      const Bounds near{p - Vec3(r), p + Vec3(r)};
      ASSERT_TRUE(segmentsMeet(segments, {near}, 1e-6)) << "ray " << k << ": the box at t = " << t << " is missed";
      ++met;
      // Off the segment along a direction perpendicular to it.
      Vec3 side = direction.cross(Vec3(0.3, -0.5, 0.8));
      if (side.length() < 1e-3) side = direction.cross(Vec3(1.0, 0.0, 0.0));
      const Vec3 q = p + normalized(side) * (r * 1.8 + 3e-2);
      if (!segmentsMeet(segments, {Bounds{q - Vec3(r), q + Vec3(r)}}, 1e-2)) ++missed;
    }
  }
  EXPECT_GT(met, 3000u);
  EXPECT_GT(missed, met / 2) << "a box beside the segment, beyond the margin, is not met (most of them: near the "
                                "box's faces the perpendicular offset can fall back onto the clipped segment)";
}

TEST(ExactGridSum, SubtractUndoesAnAddExactly) {
  const bake::FixedPointScale scale = bake::FixedPointScale::forFluxDensity(10.0, 0.01);
  std::mt19937_64 rng(3);
  std::uniform_int_distribution<int> coord(-12, 12);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto task = [&](uint64_t seed) {
    std::mt19937_64 r(seed);
    bake::GridAccumulator a;
    for (int k = 0; k < 400; ++k) {
      const double e = unit(r) * std::pow(10.0, -20.0 * unit(r));
      a.add(openvdb::Coord(coord(r), coord(r), coord(r)), Rgb(e, 0.3 * e, 2.0 * e), normalized(Vec3(1.0, unit(r), -unit(r))));
    }
    return a;
  };
  // B and C added, against A, B and C added and A subtracted again.
  bake::ExactGridSum expected(scale), undone(scale);
  for (uint64_t s : {2, 3}) {
    bake::GridAccumulator t = task(s);
    expected.add(t);
  }
  for (uint64_t s : {1, 2, 3}) {
    bake::GridAccumulator t = task(s);
    undone.add(t);
  }
  bake::GridAccumulator a = task(1);
  bake::ExactGridSum aSums(scale);
  aSums.add(a);
  undone.subtract(aSums);
  EXPECT_EQ(expected.activeVoxelCount(), undone.activeVoxelCount()) << "a voxel only task A held is no longer stored";
  const auto x = bake::finishVolumeGrids(std::move(expected), bake::ExactGridSum(scale), {});
  const auto y = bake::finishVolumeGrids(std::move(undone), bake::ExactGridSum(scale), {});
  ASSERT_EQ(x.fluence->activeVoxelCount(), y.fluence->activeVoxelCount());
  for (auto it = x.fluenceRgb->cbeginValueOn(); it; ++it)
    ASSERT_TRUE(*it == y.fluenceRgb->tree().getValue(it.getCoord())) << "voxel " << it.getCoord();
  // Subtracting what was never added is a logic error, not a silent change.
  bake::ExactGridSum empty(scale);
  bake::GridAccumulator stray = task(9);
  bake::ExactGridSum straySums(scale);
  straySums.add(stray);
  EXPECT_THROW(empty.subtract(straySums), std::logic_error);
}

// Frame `f` of seeded random animation `seed` (see the file comment). `moveBead` false: the bead
// and the cube stay where frame 0 has them (a frame where nothing moved).
std::string animatedScene(uint64_t seed, int f, bool receiverMoves = false) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double tilt = 0.25 * u(rng), c = std::cos(tilt), s = std::sin(tilt);
  const double r = 0.3 + 0.05 * u(rng), cx = -0.35 + 0.1 * u(rng), cy = 0.2 * u(rng);
  const double cz = cx * std::tan(tilt) + r / c * (seed % 2 ? 1.0 : 1.5);  // resting on the floor (odd seeds)
  const Vec3 light(1.0 * u(rng), 1.0 * u(rng), 2.6 + 0.4 * u(rng));
  const Vec3 beadStart(0.55 + 0.1 * u(rng), 0.3 * u(rng), 0.35 + 0.1 * u(rng));
  const Vec3 beadStep(0.06 * u(rng), 0.06 * u(rng), 0.03 * u(rng));
  const Vec3 axis(u(rng), u(rng), 1.0 + u(rng));
  const double spin = 25.0 * u(rng);
  const Vec3 bead = beadStart + beadStep * double(f);
  std::ostringstream j;
  j.precision(17);
  j << R"({"version": 1, "lights": [{"name": "key", "position": [)" << light.x() << ", " << light.y() << ", " << light.z()
    << R"(], "intensity": 20})";
  if (seed % 3 == 0)
    j << R"(, {"name": "spot", "type": "spot", "position": [)" << -light.x() << ", " << light.y() << ", 2.8], "
      << R"("direction": [)" << 0.2 * u(rng) << ", " << 0.2 * u(rng) << R"(, -1], "intensity": 30, "outer_cone_angle": 40})";
  j << R"(], "materials": [{"name": "floor", "type": "diffuse", "albedo": [0.8, 0.8, 0.8]},
            {"name": "glass", "type": "dielectric", "ior": 1.5}, {"name": "chrome", "type": "mirror", "reflectance": [0.9, 0.9, 0.9]}],
      "shapes": [{"name": "floor", "type": "quad", "corner": [)"
    << -1.5 * c << ", -1.5, " << -1.5 * s + (receiverMoves ? 0.02 * f : 0.0) << R"(], "edge1": [)" << 3.0 * c << ", 0, "
    << 3.0 * s << R"(], "edge2": [0, 3, 0], "material": "floor"},
                 {"name": "ball", "type": "sphere", "center": [)"
    << cx << ", " << cy << ", " << cz << R"(], "radius": )" << r << R"(, "material": "glass"},
                 {"name": "cube", "type": "box", "min": [-0.12, -0.12, -0.12], "max": [0.12, 0.12, 0.12], "material": "glass",
                  "transform": {"rotate": {"axis": [)"
    << axis.x() << ", " << axis.y() << ", " << axis.z() << R"(], "degrees": )" << 40 * u(rng) << R"(}, "translate": [0.1, -0.5, 0.9]}},
                 {"name": "bead", "type": "sphere", "center": [)"
    << bead.x() << ", " << bead.y() << ", " << bead.z() << R"(], "radius": 0.08, "material": "glass"},
                 {"name": "chip", "type": "box", "min": [-0.05, -0.05, -0.05], "max": [0.05, 0.05, 0.05], "material": "chrome",
                  "transform": {"rotate": {"axis": [)"
    << axis.y() << ", " << axis.z() << ", " << axis.x() << R"(], "degrees": )" << 30.0 + spin * f << R"(}, "translate": [)"
    << bead.x() - 0.1 << ", " << bead.y() + 0.5 << ", " << 0.6 - bead.z() * 0.2 << R"(]}}],
      "camera": {"eye": [0, -3, 2], "look_at": [0, 0, 0.3], "up": [0, 0, 1], "fov_y_degrees": 40, "width": 64, "height": 48},
      "bake": {"voxel_size": 0.04, "light_image_resolution": 16, "light_image_max_level": 2, "max_specular_events": 6,
               "bounds": {"min": [-1.6, -1.6, -0.6], "max": [1.6, 1.6, 1.6]}}})";
  return j.str();
}

bake::BakeOptions quietOptions() {
  bake::BakeOptions o;
  o.quiet = true;
  o.threads = 2;
  return o;
}

// Every active voxel of every grid, and the statistics the bake sums, equal.
void expectSameBake(const bake::BakeResult& full, const bake::BakeResult& incremental, const std::string& what) {
  ASSERT_TRUE(full.fluence && incremental.fluence);
  EXPECT_EQ(full.fluence->activeVoxelCount(), incremental.fluence->activeVoxelCount()) << what;
  size_t differ = 0;
  auto compare = [&](const auto& a, const auto& b) {
    EXPECT_EQ(a->activeVoxelCount(), b->activeVoxelCount()) << what;
    const auto acc = b->getConstAccessor();
    for (auto it = a->cbeginValueOn(); it; ++it)
      if (!acc.isValueOn(it.getCoord()) || !(acc.getValue(it.getCoord()) == *it)) ++differ;
  };
  compare(full.fluence, incremental.fluence);
  compare(full.fluenceRgb, incremental.fluenceRgb);
  compare(full.flux, incremental.flux);
  EXPECT_EQ(differ, 0u) << what << ": voxels differ from the full bake";
  const bake::BakeStats &a = full.stats, &b = incremental.stats;
  EXPECT_EQ(a.beams, b.beams) << what;
  EXPECT_EQ(a.sections, b.sections) << what;
  EXPECT_EQ(a.voxelSamples, b.voxelSamples) << what;
  EXPECT_EQ(a.tileRays, b.tileRays) << what;
  EXPECT_EQ(a.edgeRays, b.edgeRays) << what;
  EXPECT_EQ(a.quadratureRays, b.quadratureRays) << what;
  EXPECT_EQ(a.specularPowerW, b.specularPowerW) << what;
  EXPECT_EQ(a.incoherentPowerW, b.incoherentPowerW) << what;
  EXPECT_EQ(a.trackLengthPowerWm, b.trackLengthPowerWm) << what;
  EXPECT_EQ(a.activeVoxels, b.activeVoxels) << what;
}

TEST(IncrementalBake, EveryFrameEqualsItsFullBakeOnSeededRandomAnimations) {
  uint64_t reusedSomewhere = 0, tracedSomewhere = 0, tiles = 0, traced = 0;
  // Seed 2: the sphere above the floor; seed 3: resting on it, with a spot light too (two seeds keep
  // the sanitizer stage within its minutes: 20 s here, 200 s under ASan for four).
  for (uint64_t seed : {2, 3}) {
    bake::IncrementalBaker incremental;
    // Frames 0, 1, 2, then frame 2 again (nothing moved), then 3.
    for (int f : {0, 1, 2, 2, 3}) {
      const std::string what = "seed " + std::to_string(seed) + ", frame " + std::to_string(f);
      auto scene = std::make_shared<const Scene>(parseScene(animatedScene(seed, f), what));
      const RayTracer tracer(*scene);
      const bake::BakeResult full = bake::bakeCaustics(*scene, tracer, quietOptions());
      const bake::BakeResult inc = incremental.bake(scene, quietOptions());
      ASSERT_GT(full.stats.activeVoxels, 100u) << what << ": the scene has a caustic";
      expectSameBake(full, inc, what);
      const bake::FrameReuse& r = inc.stats.frameReuse;
      ASSERT_GT(r.tiles, 0u) << what;
      if (f == 0) {
        EXPECT_EQ(r.fullReason, "the first frame") << what;
        continue;
      }
      EXPECT_EQ(r.fullReason, "") << what << ": the previous frame could be reused";
      if (r.changedShapes == 0) {
        EXPECT_EQ(r.tracedTiles, 0u) << what << ": nothing moved, nothing is traced";
      } else {
        EXPECT_EQ(r.changedShapes, 2u) << what;
        tiles += r.tiles;
        traced += r.tracedTiles;
        reusedSomewhere += r.tracedTiles < r.tiles;
        tracedSomewhere += r.tracedTiles > 0;
      }
    }
  }
  EXPECT_GT(reusedSomewhere, 0u) << "some frames reuse tiles (the test checks the reuse)";
  EXPECT_GT(tracedSomewhere, 0u) << "some frames trace tiles again (the test checks the subtraction)";
  RecordProperty("traced_tiles", std::to_string(traced) + " of " + std::to_string(tiles));
  std::cout << "incremental frames traced " << traced << " of " << tiles << " tiles\n";
}

TEST(IncrementalBake, AReceiverThatMovesIsBakedInFull) {
  bake::IncrementalBaker incremental;
  for (int f : {0, 1}) {
    auto scene = std::make_shared<const Scene>(parseScene(animatedScene(5, f, true), "receiver"));
    const RayTracer tracer(*scene);
    const bake::BakeResult full = bake::bakeCaustics(*scene, tracer, quietOptions());
    const bake::BakeResult inc = incremental.bake(scene, quietOptions());
    expectSameBake(full, inc, "frame " + std::to_string(f));
    if (f == 1) {
      EXPECT_NE(inc.stats.frameReuse.fullReason.find("diffuse receiver"), std::string::npos) << inc.stats.frameReuse.fullReason;
      EXPECT_EQ(inc.stats.frameReuse.tracedTiles, inc.stats.frameReuse.tiles);
    }
  }
}

}  // namespace
}  // namespace caustic
