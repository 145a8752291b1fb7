// Shards and their merge (issue 29, item 4; bake/shard.h, bake/exact_grid_sum.h, bake/shard_file.h):
// the fixed-point sums do not depend on how the additions are grouped (shuffled, in a tree, through
// the file) and are the double sum to within its own rounding; the shards' tile ranges are
// contiguous, cover every tile once and are balanced; N = 1, 2, 3, 7 shards merged give the
// one-machine caustics file byte for byte on data/ scenes (point light, sun, spot and dispersion,
// fog with its coarse media grid and extinction grid) and on seeded random scenes (lights off every
// axis, tilted floors, glass resting on them); the merge refuses a shard missing or given twice, a
// shard of another scene or settings, a whole bake's file and a file cut short, with nothing written
// and an existing output left as it was; the command line refuses what a shard cannot write.
#include "temp_folder.h"

#include "bake/bake_command_line.h"
#include "bake/bake_run.h"
#include "bake/baker.h"
#include "bake/exact_grid_sum.h"
#include "bake/shard.h"
#include "bake/shard_file.h"

#include "scene/errors.h"
#include "expect_contains.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <sstream>
#include <string>
#include <unistd.h>

namespace caustic {
namespace {

namespace fs = std::filesystem;

using testing::fileBytes;
using testing::TempFolder;

void writeFile(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

// ---------------------------------------------------------------------------------------------
// Exact sums

// One task's accumulator of random deposits over a few blocks, with values over 40 decades and
// both signs in the flux channel (what a tile hands to the merge).
bake::GridAccumulator randomTask(std::mt19937_64& rng) {
  bake::GridAccumulator a;
  std::uniform_int_distribution<int> coord(-20, 20), decade(-30, 10);
  std::uniform_real_distribution<double> unit(0.0, 1.0), sign(-1.0, 1.0);
  for (int k = 0; k < 300; ++k) {
    const openvdb::Coord ijk(coord(rng), coord(rng), coord(rng));
    const double e = unit(rng) * std::pow(10.0, decade(rng));
    a.add(ijk, Rgb(e, 0.5 * e, 2.0 * e), normalized(Vec3(sign(rng), sign(rng), sign(rng) + 1e-3)));
  }
  return a;
}

std::vector<std::pair<openvdb::Coord, openvdb::Vec3f>> voxels(const bake::AccumulatedGrids& g) {
  std::vector<std::pair<openvdb::Coord, openvdb::Vec3f>> out;
  const auto rgb = g.fluenceRgb->getConstAccessor();
  const auto flux = g.flux->getConstAccessor();
  for (auto it = g.fluence->cbeginValueOn(); it; ++it) {
    out.push_back({it.getCoord(), openvdb::Vec3f(*it, 0.0f, 0.0f)});
    out.push_back({it.getCoord(), rgb.getValue(it.getCoord())});
    out.push_back({it.getCoord(), flux.getValue(it.getCoord())});
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  return out;
}

TEST(ExactGridSum, TheSumDoesNotDependOnTheGroupingOfTheTasks) {
  const bake::FixedPointScale scale = bake::FixedPointScale::forFluxDensity(10.0, 0.01);  // 2^-64 of 1e5 W/m^2
  const double unit = std::ldexp(1.0, scale.exponent);
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    // The same 24 tasks three times over (each made from the same seed).
    auto tasks = [&]() {
      std::mt19937_64 rng(seed);
      std::vector<bake::GridAccumulator> t(24);  // (an accumulator moves, and is not copied)
      for (auto& task : t) task = randomTask(rng);
      return t;
    };
    // In order, one after another (one machine).
    std::vector<bake::GridAccumulator> a = tasks();
    bake::ExactGridSum inOrder(scale);
    for (auto& t : a) inOrder.add(t);
    // Shuffled, in four groups summed on their own and then added (shards), through their grids
    // (the shard files' Int64 pairs).
    std::vector<bake::GridAccumulator> b = tasks();
    std::vector<size_t> order(b.size());
    for (size_t k = 0; k < order.size(); ++k) order[k] = k;
    std::shuffle(order.begin(), order.end(), std::mt19937_64(seed + 100));
    bake::ExactGridSum grouped(scale);
    for (int g = 0; g < 4; ++g) {
      bake::ExactGridSum group(scale);
      for (size_t k = size_t(g); k < order.size(); k += 4) group.add(b[order[k]]);
      openvdb::GridPtrVec grids;
      group.moveIntoGrids(grids, "fine");
      bake::ExactGridSum read(scale);
      read.addGrids("fine", [&](const std::string& name) -> openvdb::GridBase::Ptr {
        for (auto& grid : grids)
          if (grid->getName() == name) return grid;
        return nullptr;
      });
      grouped.add(read);
    }
    // Double sums in order, for the size of the rounding.
    std::vector<bake::GridAccumulator> c = tasks();
    bake::GridAccumulator doubles;
    for (auto& t : c) doubles.addFrom(t);

    const auto x = voxels(bake::finishVolumeGrids(std::move(inOrder), bake::ExactGridSum(scale), {}));
    const auto y = voxels(bake::finishVolumeGrids(std::move(grouped), bake::ExactGridSum(scale), {}));
    const auto z = voxels(doubles.toGrids(false));
    ASSERT_EQ(x.size(), y.size());
    ASSERT_EQ(x.size(), z.size());
    ASSERT_GT(x.size(), 3000u);
    size_t differ = 0;
    for (size_t k = 0; k < x.size(); ++k) {
      EXPECT_EQ(x[k].first, y[k].first);
      EXPECT_TRUE(x[k].second == y[k].second) << "seed " << seed << ": voxel " << x[k].first << " differs between groupings";
      // The float of the exact sum and of the double sum: within a float's rounding where the
      // values are far above the unit, and within half a unit per task below (the fixed point's
      // floor, 2^-65 of P / h^2: exact_grid_sum.h).
      for (int i = 0; i < 3; ++i) {
        const double u = x[k].second[i], v = z[k].second[i];
        if (u != v) ++differ;
        EXPECT_LE(std::abs(u - v), 2e-7 * std::abs(v) + 24 * 0.5 * unit) << "seed " << seed << " voxel " << x[k].first;
      }
    }
    EXPECT_GT(differ, 0u) << "the random values reach below the unit (the test checks the floor)";
  }
}

TEST(ExactGridSum, OverflowIsAnErrorNotAWrap) {
  const bake::FixedPointScale scale = bake::FixedPointScale::forFluxDensity(1.0, 1.0);
  EXPECT_EQ(scale.exponent, -64);
  EXPECT_EQ(scale.toDouble(scale.toFixed(0x1p20)), 0x1p20);
  EXPECT_EQ(scale.toDouble(scale.toFixed(-3.25)), -3.25);
  EXPECT_EQ(scale.toDouble(scale.toFixed(0x1p-66)), 0.0) << "below half a unit: zero";
  EXPECT_EQ(scale.toDouble(scale.toFixed(0x1p40 + 0x1p-64)), 0x1p40 + 0x1p-64) << "above 64 bits, to the last unit";
  EXPECT_THROW(scale.toFixed(0x1p56), std::overflow_error);
  EXPECT_THROW(scale.toFixed(std::nan("")), std::overflow_error);
  bake::ExactGridSum sum(scale);
  // 2^55 W/m^2 is 2^119 units: 255 of them fit below 2^127, the 256th does not.
  for (int k = 0; k < 300; ++k) {
    bake::GridAccumulator a;
    a.add(openvdb::Coord(0), Rgb(0x1p55), Vec3(0.0, 0.0, 1.0));
    if (k < 255) {
      sum.add(a);
    } else {
      EXPECT_THROW(sum.add(a), std::overflow_error);
      break;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Tile ranges

TEST(ShardTaskRange, ContiguousCoveringAndBalanced) {
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    const size_t n = std::uniform_int_distribution<size_t>(0, 300)(rng);
    std::vector<uint64_t> w(n);
    for (auto& x : w) x = std::uniform_int_distribution<uint64_t>(0, trial % 2 ? 1000 : 5)(rng);
    uint64_t total = 0, heaviest = 0;
    for (uint64_t x : w) {
      total += x + 1;
      heaviest = std::max(heaviest, x + 1);
    }
    for (int count : {1, 2, 3, 7, 50, 400}) {
      size_t expect = 0;
      for (int k = 1; k <= count; ++k) {
        const bake::TaskRange r = bake::shardTaskRange(w, {k, count});
        ASSERT_EQ(r.begin, expect) << "trial " << trial << " shard " << k << "/" << count;
        ASSERT_LE(r.begin, r.end);
        uint64_t weight = 0;
        for (size_t t = r.begin; t < r.end; ++t) weight += w[t] + 1;
        EXPECT_LE(double(weight), double(total) / count + double(heaviest)) << "trial " << trial << " shard " << k << "/" << count;
        expect = r.end;
      }
      EXPECT_EQ(expect, n) << "trial " << trial << ": every task in some shard";
    }
  }
}

TEST(ShardSpec, ParsesKOverNAndRefusesTheRest) {
  const bake::ShardSpec s = bake::parseShardSpec("3/7", "--shard");
  EXPECT_EQ(s.index, 3);
  EXPECT_EQ(s.count, 7);
  for (const char* bad : {"0/4", "5/4", "4", "a/b", "1/0", "-1/4", "1/4x", "/4", "1/1000000", ""})
    EXPECT_THROW(bake::parseShardSpec(bad, "--shard"), InputError) << bad;
  try {
    bake::parseShardSpec("5/4", "--shard");
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), "--shard '5/4': expected K/N");
  }
}

// ---------------------------------------------------------------------------------------------
// Merge = one machine

bake::BakeCommandLine bakeCommand(const std::string& scene, const std::string& settings, const std::string& out) {
  bake::BakeCommandLine c;
  c.scenePath = scene;
  c.overrides.settingsPath = settings;
  c.outPath = out;
  c.options.quiet = true;
  c.options.threads = 2;
  return c;
}

// Writes the shard plan of `scene` (--write-shard-plan) to `plan`.
void writePlan(const std::string& scene, const std::string& settings, const std::string& plan) {
  bake::BakeCommandLine c = bakeCommand(scene, settings, "");
  c.writeShardPlanPath = plan;
  c.validate();
  bake::bakeAndWrite(c);
}

// Bakes `scene` whole and in N shards for each N, merges, and expects the same bytes. With
// `planCounts`, those N bake their shards from a shard plan (shard_plan.h) instead of pass 1.
void expectShardsMergeToTheWholeBake(const TempFolder& dir, const std::string& scene, const std::string& settings,
                                     const std::string& what, std::vector<int> counts = {1, 2, 3, 7},
                                     const std::vector<int>& planCounts = {}) {
  bake::BakeCommandLine whole = bakeCommand(scene, settings, dir / "whole.vdb");
  whole.validate();
  bake::bakeAndWrite(whole);
  const std::string expected = fileBytes(dir / "whole.vdb");
  ASSERT_GT(bake::readCausticsVdb(dir / "whole.vdb").stats.activeVoxels, 50u) << what << ": the scene has a caustic";
  if (!planCounts.empty()) writePlan(scene, settings, dir / "plan.shardplan");
  counts.insert(counts.end(), planCounts.begin(), planCounts.end());
  for (size_t i = 0; i < counts.size(); ++i) {
    const int n = counts[i];
    const bool planned = i + planCounts.size() >= counts.size();
    std::vector<std::string> shards;
    for (int k = 1; k <= n; ++k) {
      bake::BakeCommandLine c = bakeCommand(scene, settings, dir / ("shard" + std::to_string(k) + ".vdb"));
      c.shardArg = std::to_string(k) + "/" + std::to_string(n);
      if (planned) c.shardPlanPath = dir / "plan.shardplan";
      c.validate();
      bake::bakeAndWrite(c);
      shards.push_back(c.outPath);
    }
    std::reverse(shards.begin(), shards.end());  // any order
    bake::mergeShards(shards, dir / "merged.vdb");
    EXPECT_TRUE(fileBytes(dir / "merged.vdb") == expected)
        << what << ": " << n << " shards" << (planned ? " from a shard plan" : "") << " merged differ from the whole bake";
    for (const auto& s : shards) fs::remove(s);
    fs::remove(dir / "merged.vdb");
  }
}

std::string coarseSettings(const TempFolder& dir, const std::string& extra = "") {
  const std::string path = dir / "settings.json";
  writeFile(path, R"({"voxel_size": 0.04, "light_image_resolution": 16, "light_image_max_level": 2, "edge_refine_levels": 1)" +
                      extra + "}");
  return path;
}

TEST(ShardMerge, EqualsTheWholeBakeOnDataScenes) {
  const TempFolder dir("caustic_shards");
  ASSERT_FALSE(dir.path().empty());
  const std::string data = std::string(CAUSTICS_DATA_DIR) + "/scenes/";
  expectShardsMergeToTheWholeBake(dir, data + "glass_sphere.json", coarseSettings(dir), "glass_sphere (point light)",
                                  {1, 2, 3, 7}, {1, 4});
  expectShardsMergeToTheWholeBake(dir, data + "pool_sun.json", coarseSettings(dir), "pool_sun (sun)", {2, 3}, {3});
  expectShardsMergeToTheWholeBake(dir, data + "prism.json", coarseSettings(dir), "prism (spot, dispersion)", {3}, {2});
  // Fog: the coarse media grid (finished after the merge) and the extinction grid.
  expectShardsMergeToTheWholeBake(dir, data + "glass_sphere_fog.json",
                                  coarseSettings(dir, R"(, "weak_media_coarsening": 2, "weak_branch_throughput": 0.05)"),
                                  "glass_sphere_fog (media)", {1, 3}, {3});
  // A light image refined to level 4 (T-vertices, balancing, leaves capped by the tolerance), from a
  // plan only.
  writeFile(dir / "refined.json",
            R"({"voxel_size": 0.04, "light_image_resolution": 16, "light_image_max_level": 4, "tolerance": 0.01})");
  expectShardsMergeToTheWholeBake(dir, data + "glass_sphere.json", dir / "refined.json", "glass_sphere refined to level 4",
                                  {}, {3});
}

// A seeded random scene: a tilted floor, a glass sphere resting on it or above it, a glass box
// rotated off every axis, a point or spot light off every axis, sometimes a sun.
std::string randomScene(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double tilt = 0.3 * u(rng), c = std::cos(tilt), s = std::sin(tilt);
  std::ostringstream j;
  j.precision(17);
  const double r = 0.25 + 0.1 * u(rng), cx = 0.4 * u(rng), cy = 0.4 * u(rng);
  const double cz = cx * std::tan(tilt) + r / c * (seed % 2 ? 1.0 : 1.6);  // resting on the floor (odd seeds)
  j << R"({"version": 1, "lights": [)";
  if (seed % 3 == 0)
    j << R"({"name": "spot", "type": "spot", "position": [)" << 0.8 * u(rng) << ", " << 0.8 * u(rng) << ", " << 2.5 + 0.5 * u(rng)
      << R"(], "direction": [)" << 0.2 * u(rng) << ", " << 0.2 * u(rng) << R"(, -1], "intensity": 30, "outer_cone_angle": 35})";
  else
    j << R"({"name": "key", "position": [)" << 1.2 * u(rng) << ", " << 1.2 * u(rng) << ", " << 2.5 + 0.5 * u(rng)
      << R"(], "intensity": 20})";
  if (seed % 4 == 1)
    j << R"(, {"name": "sun", "type": "directional", "direction": [)" << 0.4 * u(rng) << ", " << 0.4 * u(rng)
      << R"(, -1], "irradiance": 300})";
  j << R"(], "materials": [{"name": "floor", "type": "diffuse", "albedo": [0.8, 0.8, 0.8]},
            {"name": "glass", "type": "dielectric", "ior": )"
    << 1.45 + 0.1 * (u(rng) + 1.0) << R"(}],
      "shapes": [{"name": "floor", "type": "quad", "corner": [)"
    << -1.5 * c << ", -1.5, " << -1.5 * s << R"(], "edge1": [)" << 3.0 * c << ", 0, " << 3.0 * s
    << R"(], "edge2": [0, 3, 0], "material": "floor"},
                 {"name": "ball", "type": "sphere", "center": [)"
    << cx << ", " << cy << ", " << cz << R"(], "radius": )" << r << R"(, "material": "glass"},
                 {"name": "cube", "type": "box", "min": [-0.15, -0.15, -0.15], "max": [0.15, 0.15, 0.15], "material": "glass",
                  "transform": {"rotate": {"axis": [)"
    << u(rng) << ", " << u(rng) << ", " << 1.0 + u(rng) << R"(], "degrees": )" << 60 * u(rng) << R"(}, "translate": [)" << -cx
    << ", " << -cy << R"(, 0.9]}}],
      "camera": {"eye": [0, -3, 2], "look_at": [0, 0, 0.3], "up": [0, 0, 1], "fov_y_degrees": 40, "width": 64, "height": 48},
      "bake": {"voxel_size": 0.04, "light_image_resolution": 16, "light_image_max_level": 2, "max_specular_events": 6}})";
  return j.str();
}

TEST(ShardMerge, EqualsTheWholeBakeOnSeededRandomScenes) {
  const TempFolder dir("caustic_shards");
  ASSERT_FALSE(dir.path().empty());
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    const std::string scene = dir / ("random" + std::to_string(seed) + ".json");
    writeFile(scene, randomScene(seed));
    expectShardsMergeToTheWholeBake(dir, scene, "", "random scene " + std::to_string(seed), {2}, {7});
  }
}

// ---------------------------------------------------------------------------------------------
// Shard plans

std::string bakeError(bake::BakeCommandLine c) {
  try {
    c.validate();
    bake::bakeAndWrite(c);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// FNV-1a 64 over the bytes, as the plan's last 8 bytes hold it (shard_plan.h).
std::string withChecksum(std::string body) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : body) h = (h ^ c) * 0x100000001b3ull;
  body.append(reinterpret_cast<const char*>(&h), sizeof h);
  return body;
}

TEST(ShardPlan, RefusesAPlanOfAnotherSceneOrSettingsAndAnAlteredOneWritingNothing) {
  const TempFolder dir("caustic_shard_plan");
  ASSERT_FALSE(dir.path().empty());
  const std::string data = std::string(CAUSTICS_DATA_DIR) + "/scenes/";
  const std::string settings = coarseSettings(dir);
  writePlan(data + "glass_sphere.json", settings, dir / "sphere.plan");
  writePlan(data + "ring.json", settings, dir / "ring.plan");
  writeFile(dir / "settings2.json",
            R"({"voxel_size": 0.04, "light_image_resolution": 16, "light_image_max_level": 3, "edge_refine_levels": 1})");
  writePlan(data + "glass_sphere.json", dir / "settings2.json", dir / "finer.plan");
  const std::string bytes = fileBytes(dir / "sphere.plan");
  writeFile(dir / "cut.plan", bytes.substr(0, bytes.size() - 100));
  std::string flipped = bytes;
  flipped[flipped.size() / 2] ^= 0x10;
  writeFile(dir / "flipped.plan", flipped);
  // A checksum that matches, over cells that are not a refinement: the last cell's leaf flag
  // (the byte before the capped count and the tolerance-capped count of the last tile) cleared,
  // so a refined cell has no children.
  std::string body = bytes.substr(0, bytes.size() - 8);
  const size_t flag = body.size() - 8 - 8 - 1;
  ASSERT_EQ(body[flag], 1) << "the last tile's last cell is a leaf";
  body[flag] = 0;
  writeFile(dir / "forged.plan", withChecksum(body));
  writeFile(dir / "out.vdb", "an old file");

  const auto shardWith = [&](const std::string& plan) {
    bake::BakeCommandLine c = bakeCommand(data + "glass_sphere.json", settings, dir / "out.vdb");
    c.shardArg = "1/2";
    c.shardPlanPath = plan;
    return c;
  };
  EXPECT_EQ(bakeError(shardWith(dir / "sphere.plan")), "");
  writeFile(dir / "out.vdb", "an old file");
  EXPECT_CONTAINS(bakeError(shardWith(dir / "ring.plan")), "ring.plan: shard plan refused: made for another scene");
  EXPECT_CONTAINS(bakeError(shardWith(dir / "finer.plan")), "made for another set of bake settings");
  EXPECT_CONTAINS(bakeError(shardWith(dir / "cut.plan")), "cut.plan: shard plan refused: its checksum does not match");
  EXPECT_CONTAINS(bakeError(shardWith(dir / "flipped.plan")), "its checksum does not match its content");
  const std::string forged = bakeError(shardWith(dir / "forged.plan"));
  EXPECT_CONTAINS(forged, "forged.plan: shard plan refused: light 0, face ");
  EXPECT_CONTAINS(forged, "a refined cell lacks a child");
  EXPECT_CONTAINS(bakeError(shardWith(data + "glass_sphere.json")), "not a shard plan");
  EXPECT_CONTAINS(bakeError(shardWith(dir / "missing.plan")), "missing.plan");
  EXPECT_EQ(fileBytes(dir / "out.vdb"), "an old file") << "a refused plan leaves the output as it was";
  for (const auto& entry : fs::directory_iterator(dir.path()))
    EXPECT_NE(entry.path().filename().string()[0], '.') << "a temporary file was left behind: " << entry.path();
  // A plan may not be written over its scene, nor a shard over its plan.
  bake::BakeCommandLine over = bakeCommand(data + "glass_sphere.json", settings, "");
  over.writeShardPlanPath = dir / "settings.json";
  EXPECT_CONTAINS(bakeError(over), "settings.json");
  bake::BakeCommandLine onPlan = shardWith(dir / "sphere.plan");
  onPlan.outPath = dir / "sphere.plan";
  EXPECT_NE(bakeError(onPlan), "");
  EXPECT_TRUE(fileBytes(dir / "sphere.plan") == bytes);
}

// ---------------------------------------------------------------------------------------------
// Refusals

std::string mergeError(const std::vector<std::string>& shards, const std::string& out) {
  try {
    bake::mergeShards(shards, out);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(ShardMerge, RefusesWrongSetsOfShardsAndWritesNothing) {
  const TempFolder dir("caustic_shards");
  ASSERT_FALSE(dir.path().empty());
  const std::string data = std::string(CAUSTICS_DATA_DIR) + "/scenes/";
  const std::string settings = coarseSettings(dir);
  std::vector<std::string> shards;
  for (int k = 1; k <= 3; ++k) {
    bake::BakeCommandLine c = bakeCommand(data + "glass_sphere.json", settings, dir / ("s" + std::to_string(k) + ".vdb"));
    c.shardArg = std::to_string(k) + "/3";
    c.validate();
    bake::bakeAndWrite(c);
    shards.push_back(c.outPath);
  }
  // Another scene's shard 2, and the same scene's with other settings.
  bake::BakeCommandLine other = bakeCommand(data + "ring.json", settings, dir / "other2.vdb");
  other.shardArg = "2/3";
  other.validate();
  bake::bakeAndWrite(other);
  writeFile(dir / "settings2.json",
            R"({"voxel_size": 0.04, "light_image_resolution": 16, "light_image_max_level": 2, "edge_refine_levels": 2})");
  bake::BakeCommandLine coarser = bakeCommand(data + "glass_sphere.json", dir / "settings2.json", dir / "coarser2.vdb");
  coarser.shardArg = "2/3";
  coarser.validate();
  bake::bakeAndWrite(coarser);
  bake::BakeCommandLine whole = bakeCommand(data + "glass_sphere.json", settings, dir / "whole.vdb");
  whole.validate();
  bake::bakeAndWrite(whole);
  // A file cut short.
  const std::string bytes = fileBytes(shards[2]);
  writeFile(dir / "cut3.vdb", bytes.substr(0, bytes.size() / 2));

  writeFile(dir / "out.vdb", "an old file");
  const std::string out = dir / "out.vdb";
  EXPECT_CONTAINS(mergeError({shards[0], shards[2]}, out), "1 of the 3 shards is missing (shard 2;");
  EXPECT_CONTAINS(mergeError({shards[0], shards[1], shards[1], shards[2]}, out), "shard 2 of 3 is given twice");
  EXPECT_CONTAINS(mergeError({shards[0], dir / "other2.vdb", shards[2]}, out), "a shard of another bake than");
  EXPECT_CONTAINS(mergeError({shards[0], dir / "other2.vdb", shards[2]}, out), "differs");
  EXPECT_CONTAINS(mergeError({shards[0], dir / "coarser2.vdb", shards[2]}, out), "caustic_edge_refine_levels differs ('2' here, '1' there)");
  EXPECT_CONTAINS(mergeError({shards[0], shards[1], dir / "whole.vdb"}, out), "not a shard file of caustic-bake --shard");
  EXPECT_CONTAINS(mergeError({shards[0], shards[1], dir / "cut3.vdb"}, out), "cut3.vdb");
  EXPECT_CONTAINS(mergeError({shards[0], shards[1], dir / "cut3.vdb"}, out), "truncated");
  EXPECT_CONTAINS(mergeError({shards[0], shards[1], dir / "missing.vdb"}, out), "missing.vdb");
  EXPECT_EQ(fileBytes(out), "an old file") << "a refused merge leaves the output as it was";
  for (const auto& entry : fs::directory_iterator(dir.path()))
    EXPECT_NE(entry.path().filename().string()[0], '.') << "a temporary file was left behind: " << entry.path();
  // The same scene by another path (a farm node's mount): merged, with shard 1's path.
  fs::create_directory(dir / "mount");
  fs::copy_file(data + "glass_sphere.json", dir / "mount/glass_sphere.json");
  bake::BakeCommandLine copied = bakeCommand(dir / "mount/glass_sphere.json", settings, dir / "copy2.vdb");
  copied.shardArg = "2/3";
  copied.validate();
  bake::bakeAndWrite(copied);
  bake::mergeShards({dir / "copy2.vdb", shards[2], shards[0]}, dir / "via_copy.vdb");
  EXPECT_TRUE(fileBytes(dir / "via_copy.vdb") == fileBytes(dir / "whole.vdb"));
  // The output may not be one of the shards.
  EXPECT_THROW(bake::mergeShards(shards, shards[0]), std::exception);
  // And the right set merges over the old file.
  bake::mergeShards({shards[2], shards[0], shards[1]}, out);
  EXPECT_TRUE(fileBytes(out) == fileBytes(dir / "whole.vdb"));
}

TEST(ShardCommandLine, RefusesWhatAShardCannotWrite) {
  auto error = [](bake::BakeCommandLine c) -> std::string {
    try {
      c.validate();
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  };
  bake::BakeCommandLine c;
  c.scenePath = "scene.json";
  c.outPath = "shard.vdb";
  c.shardArg = "1/4";
  EXPECT_EQ(error(c), "");
  c.validate();
  ASSERT_TRUE(c.options.shard);
  EXPECT_EQ(c.options.shard->index, 1);
  EXPECT_EQ(c.options.shard->count, 4);
  bake::BakeCommandLine lightmap = c;
  lightmap.lightmapArgs = {"floor"};
  EXPECT_CONTAINS(error(lightmap), "--shard with --lightmap");
  bake::BakeCommandLine nano = c;
  nano.nanovdbPath = "x.nvdb";
  EXPECT_CONTAINS(error(nano), "--shard with --nanovdb");
  bake::BakeCommandLine bad = c;
  bad.shardArg = "4/3";
  EXPECT_CONTAINS(error(bad), "--shard '4/3'");
  bake::BakeCommandLine planWithoutShard;
  planWithoutShard.scenePath = "scene.json";
  planWithoutShard.outPath = "out.vdb";
  planWithoutShard.shardPlanPath = "p.plan";
  EXPECT_CONTAINS(error(planWithoutShard), "--shard-plan without --shard");
  bake::BakeCommandLine writePlanAndBake = planWithoutShard;
  writePlanAndBake.shardPlanPath.clear();
  writePlanAndBake.writeShardPlanPath = "p.plan";
  EXPECT_CONTAINS(error(writePlanAndBake), "--write-shard-plan with -o");
  writePlanAndBake.outPath.clear();
  EXPECT_EQ(error(writePlanAndBake), "");
  writePlanAndBake.shardArg = "1/2";
  EXPECT_CONTAINS(error(writePlanAndBake), "--write-shard-plan with --shard");
  bake::BakeCommandLine nothing;
  nothing.scenePath = "scene.json";
  EXPECT_CONTAINS(error(nothing), "--output is required");
}

}  // namespace
}  // namespace caustic
