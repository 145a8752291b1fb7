// Exact fixed-point sums of the tasks' accumulators; see exact_grid_sum.h.
#include "exact_grid_sum.h"

#include <cmath>
#include <stdexcept>

namespace caustic::bake {
namespace {

using UFixedPoint = unsigned __int128;

// The largest magnitude a value may have (in units): sums of up to 2^7 such values stay in range.
constexpr double kMaxUnits = 0x1p120;

void addChecked(FixedPoint& sum, FixedPoint value) {
  if (__builtin_add_overflow(sum, value, &sum))
    throw std::overflow_error("a voxel's flux density sum left the range of the exact (128-bit fixed-point) sums");
}

}  // namespace

FixedPointScale FixedPointScale::forFluxDensity(double emittedPowerW, double voxelSize) {
  double bound = emittedPowerW / (voxelSize * voxelSize);
  if (!(bound > 0.0) || !std::isfinite(bound)) bound = 1.0;
  return FixedPointScale{std::ilogb(bound) - 64};
}

// `units` is a value divided by the unit (a multiplication by a power of two: exact).
static inline FixedPoint unitsToFixed(double units) {
  if (!(std::fabs(units) < kMaxUnits))
    throw std::overflow_error("a flux density is outside the range of the exact (128-bit fixed-point) sums");
  // Below 2^62 units the value may have a fraction: rounded to the nearest integer (ties to even,
  // the default rounding mode). Above it, a double's 53 bits are an integer already.
  if (std::fabs(units) < 0x1p62) return FixedPoint(std::llrint(units));
  return FixedPoint(units);
}

FixedPoint FixedPointScale::toFixed(double value) const { return unitsToFixed(std::ldexp(value, -exponent)); }

double FixedPointScale::toDouble(FixedPoint value) const { return std::ldexp(double(value), exponent); }

const std::array<const char*, ExactGridSum::kChannels>& ExactGridSum::channelNames() {
  static const std::array<const char*, kChannels> names = {"rgb.x",  "rgb.y",  "rgb.z",      "flux.x",
                                                           "flux.y", "flux.z", "model_error"};
  return names;
}

ExactGridSum::Block& ExactGridSum::blockAt(const openvdb::Coord& origin) {
  auto& block = blocks_[origin];
  if (!block) block = std::make_unique<Block>();
  return *block;
}

void ExactGridSum::add(GridAccumulator& task) {
  const double toUnits = std::ldexp(1.0, -scale_.exponent);
  const auto fixed = [toUnits](double value) { return unitsToFixed(value * toUnits); };
  for (auto& [origin, theirs] : task.blocks_) {
    const GridAccumulator::Block& b = *theirs;
    if (b.on.isOff() && b.modelErrorOn.isOff()) continue;
    Block& a = blockAt(origin);
    for (auto o = b.on.beginOn(); o; ++o) {
      const uint32_t v = o.pos();
      a.on.setOn(v);
      ++a.tasks[v];
      for (int k = 0; k < 3; ++k) {
        addChecked(a.v[k][v], fixed(b.rgb[v][k]));
        addChecked(a.v[3 + k][v], fixed(b.flux[v][k]));
      }
    }
    if (!b.modelError.empty())
      for (auto o = b.modelErrorOn.beginOn(); o; ++o) {
        a.modelErrorOn.setOn(o.pos());
        addChecked(a.channel(kModelError)[o.pos()], fixed(double(b.modelError[o.pos()])));
      }
  }
  task.blocks_.clear();
  task.last_ = nullptr;
}

void ExactGridSum::subtract(const ExactGridSum& task) {
  if (task.scale_.exponent != scale_.exponent) throw std::logic_error("ExactGridSum::subtract: different fixed-point units");
  for (const auto& [origin, theirs] : task.blocks_) {
    const Block& b = *theirs;
    if (!b.modelErrorOn.isOff()) throw std::logic_error("ExactGridSum::subtract: sums with the model error channel");
    const auto it = blocks_.find(origin);
    if (it == blocks_.end()) throw std::logic_error("ExactGridSum::subtract: sums that were never added");
    Block& a = *it->second;
    for (auto o = b.on.beginOn(); o; ++o) {
      const uint32_t v = o.pos();
      if (!a.on.isOn(v) || a.tasks[v] < b.tasks[v]) throw std::logic_error("ExactGridSum::subtract: a voxel that was never added");
      for (int c = 0; c < kChannels - 1; ++c) addChecked(a.v[c][v], -b.v[c][v]);
      if ((a.tasks[v] -= b.tasks[v]) == 0) {
        for (int c = 0; c < kChannels - 1; ++c)
          if (a.v[c][v] != 0) throw std::logic_error("ExactGridSum::subtract: a voxel left with a sum and no task");
        a.on.setOff(v);
      }
    }
    if (a.on.isOff() && a.modelErrorOn.isOff()) blocks_.erase(it);
  }
}

ExactGridSum ExactGridSum::clone() const {
  ExactGridSum out(scale_);
  out.blocks_.reserve(blocks_.size());
  for (const auto& [origin, block] : blocks_) {
    auto b = std::make_unique<Block>();
    b->on = block->on;
    b->modelErrorOn = block->modelErrorOn;
    for (int c = 0; c < kChannels - 1; ++c) b->v[c] = block->v[c];
    if (block->modelError) b->modelError = std::make_unique<Block::Channel>(*block->modelError);
    b->tasks = block->tasks;
    out.blocks_.emplace(origin, std::move(b));
  }
  return out;
}

void ExactGridSum::add(ExactGridSum& other) {
  if (other.scale_.exponent != scale_.exponent) throw std::logic_error("ExactGridSum::add: different fixed-point units");
  for (auto& [origin, theirs] : other.blocks_) {
    auto [it, inserted] = blocks_.try_emplace(origin);
    if (inserted) {
      it->second = std::move(theirs);
      continue;
    }
    Block& a = *it->second;
    Block& b = *theirs;
    a.on |= b.on;
    a.modelErrorOn |= b.modelErrorOn;
    for (uint32_t v = 0; v < GridAccumulator::kBlockSize; ++v) a.tasks[v] += b.tasks[v];
    for (int c = 0; c < kChannels; ++c) {
      if (c == kModelError && !b.modelError) continue;
      FixedPoint* x = a.channel(c);
      const FixedPoint* y = b.channel(c);
      for (uint32_t v = 0; v < GridAccumulator::kBlockSize; ++v) addChecked(x[v], y[v]);
    }
  }
  other.blocks_.clear();
}

uint64_t ExactGridSum::activeVoxelCount() const {
  uint64_t n = 0;
  for (const auto& [origin, block] : blocks_) n += block->on.countOn();
  return n;
}

GridAccumulator ExactGridSum::toAccumulator() {
  GridAccumulator out;
  for (auto it = blocks_.begin(); it != blocks_.end(); it = blocks_.erase(it)) {  // each block freed once converted
    const openvdb::Coord origin = it->first;
    Block& a = *it->second;
    auto b = std::make_unique<GridAccumulator::Block>();
    b->on = a.on;
    for (auto o = a.on.beginOn(); o; ++o) {
      const uint32_t v = o.pos();
      // The fluence is the mean of the bands (grid-format.md), here of their exact sums: it is
      // not summed on its own, so it equals mean(fluence_rgb) to the last rounding however few
      // units a voxel holds.
      FixedPoint bands = 0;
      for (int k = 0; k < 3; ++k) {
        addChecked(bands, a.v[k][v]);
        b->rgb[v][k] = scale_.toDouble(a.v[k][v]);
        b->flux[v][k] = scale_.toDouble(a.v[3 + k][v]);
      }
      b->fluence[v] = scale_.toDouble(bands) / 3.0;
      // Each deposit's |flux| is at most its fluence; the sums keep that but for the rounding of
      // each component to a unit (2^-65 P / h^2 per tile), which can tip a voxel of a few units
      // over: such a flux is shortened to the fluence.
      const double length = b->flux[v].length();
      if (length > b->fluence[v]) b->flux[v] *= b->fluence[v] > 0.0 ? b->fluence[v] / length : 0.0;
    }
    if (!a.modelErrorOn.isOff()) {
      b->modelErrorOn = a.modelErrorOn;
      b->modelError.assign(GridAccumulator::kBlockSize, 0.0f);
      for (auto o = a.modelErrorOn.beginOn(); o; ++o) b->modelError[o.pos()] = float(scale_.toDouble(a.channel(kModelError)[o.pos()]));
    }
    out.blocks_.emplace(origin, std::move(b));
  }
  return out;
}

void ExactGridSum::moveIntoGrids(openvdb::GridPtrVec& out, const std::string& prefix) {
  std::array<openvdb::Int64Grid::Ptr, kChannels> hi, lo;
  for (int c = 0; c < kChannels; ++c) {
    hi[size_t(c)] = openvdb::Int64Grid::create(0);
    lo[size_t(c)] = openvdb::Int64Grid::create(0);
  }
  for (auto it = blocks_.begin(); it != blocks_.end(); it = blocks_.erase(it)) {  // each block freed once written
    Block& a = *it->second;
    for (int c = 0; c < kChannels; ++c) {
      const openvdb::util::NodeMask<3>& on = c == kModelError ? a.modelErrorOn : a.on;
      if (on.isOff()) continue;
      const FixedPoint* values = a.channel(c);
      auto* loLeaf = new openvdb::Int64Tree::LeafNodeType(it->first, 0, false);
      openvdb::Int64Tree::LeafNodeType* hiLeaf = nullptr;  // only where a sum does not fit in 64 bits
      for (auto o = on.beginOn(); o; ++o) {
        const FixedPoint v = values[o.pos()];
        const int64_t low = int64_t(uint64_t(UFixedPoint(v)));
        loLeaf->setValueOn(o.pos(), low);
        if (FixedPoint(low) == v) continue;
        if (!hiLeaf) hiLeaf = new openvdb::Int64Tree::LeafNodeType(it->first, 0, false);
        hiLeaf->setValueOn(o.pos(), int64_t(uint64_t(UFixedPoint(v) >> 64)));
      }
      lo[size_t(c)]->tree().addLeaf(loLeaf);
      if (hiLeaf) hi[size_t(c)]->tree().addLeaf(hiLeaf);
    }
  }
  for (int c = 0; c < kChannels; ++c) {
    const std::string name = prefix + "." + channelNames()[size_t(c)];
    hi[size_t(c)]->setName(name + ".hi");
    lo[size_t(c)]->setName(name + ".lo");
    hi[size_t(c)]->insertMeta("caustic_fixed_point_exponent", openvdb::Int32Metadata(scale_.exponent));
    out.push_back(hi[size_t(c)]);
    out.push_back(lo[size_t(c)]);
  }
}

void ExactGridSum::addGridPair(int channel, const openvdb::Int64Grid& hi, const openvdb::Int64Grid& lo) {
  const auto mismatch = [&]() {
    return std::runtime_error("the grid " + hi.getName() + " has voxels that its .lo grid does not have");
  };
  if (hi.tree().activeTileCount() != 0 || lo.tree().activeTileCount() != 0) throw mismatch();
  for (auto leaf = hi.tree().cbeginLeaf(); leaf; ++leaf) {  // every high word has its low word
    const auto* loLeaf = lo.tree().probeConstLeaf(leaf->origin());
    if (!leaf->getValueMask().isOff() && (!loLeaf || !((loLeaf->getValueMask() & leaf->getValueMask()) == leaf->getValueMask())))
      throw mismatch();
  }
  for (auto leaf = lo.tree().cbeginLeaf(); leaf; ++leaf) {
    if (leaf->getValueMask().isOff()) continue;
    const auto* hiLeaf = hi.tree().probeConstLeaf(leaf->origin());
    Block& a = blockAt(leaf->origin());
    FixedPoint* values = a.channel(channel);
    for (auto it = leaf->cbeginValueOn(); it; ++it) {
      const uint32_t v = uint32_t(it.pos());
      (channel == kModelError ? a.modelErrorOn : a.on).setOn(v);
      if (channel == 0) ++a.tasks[v];  // a shard's sum counts as one task
      FixedPoint value = FixedPoint(it.getValue());  // sign-extended: the sum fits in 64 bits
      if (hiLeaf && hiLeaf->isValueOn(v))
        value = FixedPoint((UFixedPoint(uint64_t(hiLeaf->getValue(v))) << 64) | UFixedPoint(uint64_t(it.getValue())));
      addChecked(values[v], value);
    }
  }
}

size_t ExactGridSum::blockBytes() {
  // The block, its unique_ptr and the hash map's node (key, pointer, next pointer, hash) and bucket.
  return sizeof(Block) + sizeof(openvdb::Coord) + 4 * sizeof(void*);
}

}  // namespace caustic::bake
