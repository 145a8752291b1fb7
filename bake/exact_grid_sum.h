// Exact sums of the tasks' accumulators (issue 29, item 4: shards whose merge is the one-machine
// bake bit for bit). A task (a light-image tile) still accumulates its deposits in double
// (grid_accumulator.h); its per-voxel totals are then rounded once to fixed point, a 128-bit
// integer count of 2^exponent W/m^2, and summed as integers. Integer addition is associative, so
// the sum of every tile does not depend on how the tiles are grouped: one machine adding them one
// after another, or N shards each adding theirs and caustic-merge adding the shards, give the same
// integers, and so the same floats in the grids.
//
// The unit (FixedPointScale::forFluxDensity) is fixed before any tracing from the scene alone: 2^-64
// of the lights' power spread over one voxel face, P / h^2. No voxel can exceed (1 + specular
// events) sqrt(3) P / h^2 (each generation of a path carries at most the emitted power P across a
// voxel at most sqrt(3) h deep), so sums stay far below the range of the integers (2^63 P / h^2);
// values keep the 24 bits of a float down to 2^-40 P / h^2 (and each tile's sum is within half a
// unit, 2^-65 P / h^2, of its double). Sums below P / (2 h^2), nearly all, fit in 64 bits: a shard
// file stores the low 64 bits of every sum and the high ones only where they are needed. An
// overflow is an error, never a wrap.
#pragma once
#include "grid_accumulator.h"

#include <openvdb/openvdb.h>

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

namespace caustic::bake {

using FixedPoint = __int128;

// Values are integers times 2^exponent.
struct FixedPointScale {
  int exponent = 0;
  // The unit of flux density sums for a bake whose lights emit `emittedPowerW` (band mean) on voxels
  // `voxelSize` wide (see above); a non-positive or non-finite power gives the unit of 1 W/m^2.
  static FixedPointScale forFluxDensity(double emittedPowerW, double voxelSize);
  FixedPoint toFixed(double value) const;  // nearest (ties to even); throws std::overflow_error
  double toDouble(FixedPoint value) const;
};

class ExactGridSum {
 public:
  explicit ExactGridSum(FixedPointScale scale = {}) : scale_(scale) {}
  ExactGridSum(ExactGridSum&&) noexcept = default;
  ExactGridSum& operator=(ExactGridSum&&) noexcept = default;

  // this += task, each voxel's double total rounded to fixed point; the task is left empty.
  void add(GridAccumulator& task);
  // this += other (same scale); other is left empty.
  void add(ExactGridSum& other);
  // this -= task, sums that were added before (add of a copy of them), exactly: an incremental
  // bake takes a tile's previous frame out (issue 29 item 2). A voxel that no task's sums hold any
  // more is no longer stored. Throws std::logic_error where the sums were never added (or the model
  // error channel is in use, which an incremental bake does not support).
  void subtract(const ExactGridSum& task);
  ExactGridSum clone() const;

  // The sums rounded to double, as an accumulator (its band: none; the values were stored only
  // where the tasks' bands let them); this is left empty.
  GridAccumulator toAccumulator();

  // The sums as OpenVDB Int64 grids, two per channel, named "<prefix>.<channel>.lo" (the low 64
  // bits of every sum, which is the sum where it fits in 64 bits: read as signed) and ".hi" (the
  // high 64 bits, only where it does not), for the channels rgb.x/y/z, flux.x/y/z and
  // model_error; the fixed-point exponent is in each grid's metadata "caustic_fixed_point_exponent".
  // This is left empty (each block is freed once its leaves are made: the sums and the grids are
  // not held twice).
  void moveIntoGrids(openvdb::GridPtrVec& out, const std::string& prefix);
  // Reads what appendGrids wrote (through `readGrid(name)`, which returns null for a missing grid)
  // and adds it to this. Throws std::runtime_error if a grid is missing or of the wrong type, or
  // if the scale differs.
  template <class ReadGrid>
  void addGrids(const std::string& prefix, ReadGrid&& readGrid);

  size_t blockCount() const { return blocks_.size(); }
  // The memory one block holds (its sums, task counts and masks, and its map entry), bytes.
  static size_t blockBytes();
  uint64_t activeVoxelCount() const;  // voxels holding sums (fluence_rgb, flux)
  const FixedPointScale& scale() const { return scale_; }

  // rgb (3), flux (3), model error; the fluence is the mean of the rgb sums (toAccumulator).
  static constexpr int kChannels = 7;
  static constexpr int kModelError = 6;
  static const std::array<const char*, kChannels>& channelNames();

 private:
  struct Block {
    using Channel = std::array<FixedPoint, GridAccumulator::kBlockSize>;
    openvdb::util::NodeMask<3> on, modelErrorOn;
    Channel v[kChannels - 1] = {};     // rgb, flux
    std::unique_ptr<Channel> modelError;  // allocated on its first use
    std::array<uint32_t, GridAccumulator::kBlockSize> tasks = {};  // per voxel: how many tasks' sums it holds
    FixedPoint* channel(int c) {
      if (c < kChannels - 1) return v[c].data();
      if (!modelError) modelError = std::make_unique<Channel>(Channel{});
      return modelError->data();
    }
  };
  Block& blockAt(const openvdb::Coord& origin);
  void addGridPair(int channel, const openvdb::Int64Grid& hi, const openvdb::Int64Grid& lo);

  FixedPointScale scale_;
  std::unordered_map<openvdb::Coord, std::unique_ptr<Block>, GridAccumulator::OriginHash> blocks_;
};

template <class ReadGrid>
void ExactGridSum::addGrids(const std::string& prefix, ReadGrid&& readGrid) {
  for (int c = 0; c < kChannels; ++c) {
    const std::string name = prefix + "." + channelNames()[size_t(c)];
    auto hi = openvdb::gridPtrCast<openvdb::Int64Grid>(readGrid(name + ".hi"));
    auto lo = openvdb::gridPtrCast<openvdb::Int64Grid>(readGrid(name + ".lo"));
    if (!hi || !lo) throw std::runtime_error("the grids " + name + ".hi and .lo are missing or not Int64 grids");
    const auto e = hi->template getMetadata<openvdb::Int32Metadata>("caustic_fixed_point_exponent");
    if (!e || e->value() != scale_.exponent)
      throw std::runtime_error("the grid " + name + ".hi has another fixed-point unit than the bake's");
    addGridPair(c, *hi, *lo);
  }
}

}  // namespace caustic::bake
