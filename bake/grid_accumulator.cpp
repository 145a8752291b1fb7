// Accumulation blocks and their conversion to OpenVDB grids; see grid_accumulator.h.
#include "grid_accumulator.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <limits>
#include <optional>
#include <vector>

namespace caustic::bake {

GridAccumulator::GridAccumulator(const openvdb::MaskGrid* band) {
  if (band) bandAcc_.emplace(band->getConstAccessor());
}

void GridAccumulator::addFrom(GridAccumulator& other) {
  for (auto& [origin, theirs] : other.blocks_) {
    auto [it, inserted] = blocks_.try_emplace(origin);
    if (inserted) {
      it->second = std::move(theirs);
      continue;
    }
    Block& a = *it->second;
    const Block& b = *theirs;
    for (auto o = b.on.beginOn(); o; ++o) {
      const uint32_t v = o.pos();
      a.on.setOn(v);
      a.fluence[v] += b.fluence[v];
      a.rgb[v] += b.rgb[v];
      a.flux[v] += b.flux[v];
    }
    if (!b.modelError.empty()) {
      if (a.modelError.empty()) a.modelError.assign(Block::kSize, 0.0f);
      for (auto o = b.modelErrorOn.beginOn(); o; ++o) {
        a.modelErrorOn.setOn(o.pos());
        a.modelError[o.pos()] += b.modelError[o.pos()];
      }
    }
  }
  other.blocks_.clear();
  other.last_ = nullptr;
  last_ = nullptr;
}

void GridAccumulator::addProlongated(const GridAccumulator& coarse, int factor, const openvdb::CoordBBox& fineBounds,
                                     const openvdb::MaskGrid* keep, const openvdb::MaskGrid* skip) {
  if (coarse.blocks_.empty() || factor < 1 || fineBounds.empty()) return;
  auto floorDiv = [factor](int i) { return i >= 0 ? i / factor : -((-i + factor - 1) / factor); };
  // The fine blocks that some coarse voxel's tent reaches (the fine voxels within factor - 1 of
  // factor * I), only those: a sparse coarse grid makes a sparse fine one.
  std::vector<openvdb::Coord> origins;
  for (const auto& [origin, block] : coarse.blocks_) {
    if (block->on.isOff()) continue;
    openvdb::CoordBBox reach(openvdb::Coord(origin.x() * factor - (factor - 1), origin.y() * factor - (factor - 1),
                                            origin.z() * factor - (factor - 1)),
                             openvdb::Coord((origin.x() + 7) * factor + (factor - 1), (origin.y() + 7) * factor + (factor - 1),
                                            (origin.z() + 7) * factor + (factor - 1)));
    reach.intersect(fineBounds);
    if (reach.empty()) continue;
    for (int x = reach.min().x() & ~7; x <= reach.max().x(); x += 8)
      for (int y = reach.min().y() & ~7; y <= reach.max().y(); y += 8)
        for (int z = reach.min().z() & ~7; z <= reach.max().z(); z += 8) origins.emplace_back(x, y, z);
  }
  std::sort(origins.begin(), origins.end());
  origins.erase(std::unique(origins.begin(), origins.end()), origins.end());
  // Every target block first (serially), then each filled by one task: no two tasks share a block.
  std::vector<std::pair<openvdb::Coord, Block*>> targets;
  for (const openvdb::Coord& origin : origins) {
    if (keep && !keep->tree().probeConstLeaf(origin) && !keep->tree().isValueOn(origin)) continue;
    if (skip && !skip->tree().probeConstLeaf(origin) && skip->tree().isValueOn(origin)) continue;  // a tile of it
    auto& block = blocks_[origin];
    if (!block) block = std::make_unique<Block>();
    targets.push_back({origin, block.get()});
  }
  last_ = nullptr;
  struct Sample {
    double fluence = 0.0;
    openvdb::Vec3d rgb{0.0}, flux{0.0};
  };
  tbb::parallel_for(size_t(0), targets.size(), [&](size_t t) {
    const openvdb::Coord origin = targets[t].first;
    Block& b = *targets[t].second;
    // The coarse voxels this block's stencils read, gathered once (zero where none is stored).
    const openvdb::Coord lo(floorDiv(origin.x()), floorDiv(origin.y()), floorDiv(origin.z()));
    const openvdb::Coord hi(floorDiv(origin.x() + 7) + 1, floorDiv(origin.y() + 7) + 1, floorDiv(origin.z() + 7) + 1);
    const openvdb::Coord dims = hi - lo + openvdb::Coord(1);
    std::vector<Sample> local(size_t(dims.x()) * size_t(dims.y()) * size_t(dims.z()));
    auto at = [&](int x, int y, int z) -> size_t {
      return (size_t(x - lo.x()) * size_t(dims.y()) + size_t(y - lo.y())) * size_t(dims.z()) + size_t(z - lo.z());
    };
    const Block* cached = nullptr;
    openvdb::Coord cachedOrigin(std::numeric_limits<int>::min());
    for (int x = lo.x(); x <= hi.x(); ++x)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int z = lo.z(); z <= hi.z(); ++z) {
          const openvdb::Coord c(x, y, z), cOrigin(x & ~7, y & ~7, z & ~7);
          if (cOrigin != cachedOrigin) {
            const auto it = coarse.blocks_.find(cOrigin);
            cached = it == coarse.blocks_.end() ? nullptr : it->second.get();
            cachedOrigin = cOrigin;
          }
          if (!cached) continue;
          const uint32_t o = offset(c);
          if (!cached->on.isOn(o)) continue;
          Sample& s = local[at(x, y, z)];
          s.fluence = cached->fluence[o];
          s.rgb = cached->rgb[o];
          s.flux = cached->flux[o];
        }
    std::optional<openvdb::MaskGrid::ConstAccessor> keepAcc, skipAcc;
    if (keep) keepAcc.emplace(keep->getConstAccessor());
    if (skip) skipAcc.emplace(skip->getConstAccessor());
    for (uint32_t o = 0; o < Block::kSize; ++o) {
      const openvdb::Coord ijk = origin + openvdb::Coord(int(o >> 6), int((o >> 3) & 7), int(o & 7));
      if (!fineBounds.isInside(ijk) || (keepAcc && !keepAcc->isValueOn(ijk)) || (skipAcc && skipAcc->isValueOn(ijk))) continue;
      int base[3];
      double wt[3][2];
      for (int a = 0; a < 3; ++a) {
        base[a] = floorDiv(ijk[a]);
        const double fr = double(ijk[a] - base[a] * factor) / double(factor);
        wt[a][0] = 1.0 - fr;
        wt[a][1] = fr;
      }
      Sample sum;
      for (int dx = 0; dx < 2; ++dx)
        for (int dy = 0; dy < 2; ++dy)
          for (int dz = 0; dz < 2; ++dz) {
            const double w = wt[0][dx] * wt[1][dy] * wt[2][dz];
            if (w == 0.0) continue;
            const Sample& s = local[at(base[0] + dx, base[1] + dy, base[2] + dz)];
            sum.fluence += w * s.fluence;
            sum.rgb += w * s.rgb;
            sum.flux += w * s.flux;
          }
      if (!(sum.fluence != 0.0) && sum.rgb == openvdb::Vec3d(0.0)) continue;
      b.on.setOn(o);
      b.fluence[o] += sum.fluence;
      b.rgb[o] += sum.rgb;
      b.flux[o] += sum.flux;
    }
  });
}

AccumulatedGrids GridAccumulator::toGrids(bool modelError) {
  AccumulatedGrids g{openvdb::FloatGrid::create(0.0f), openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f)),
                     openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f)), openvdb::FloatGrid::create(0.0f)};
  for (auto it = blocks_.begin(); it != blocks_.end(); it = blocks_.erase(it)) {  // each block freed once converted
    const openvdb::Coord origin = it->first;
    const Block& b = *it->second;
    if (b.on.isOff()) continue;
    auto* fluence = new openvdb::FloatTree::LeafNodeType(origin, 0.0f, false);
    auto* rgb = new openvdb::Vec3fTree::LeafNodeType(origin, openvdb::Vec3f(0.0f), false);
    auto* flux = new openvdb::Vec3fTree::LeafNodeType(origin, openvdb::Vec3f(0.0f), false);
    for (auto o = b.on.beginOn(); o; ++o) {
      fluence->setValueOn(o.pos(), float(b.fluence[o.pos()]));
      rgb->setValueOn(o.pos(), openvdb::Vec3f(b.rgb[o.pos()]));
      flux->setValueOn(o.pos(), openvdb::Vec3f(b.flux[o.pos()]));
    }
    g.fluence->tree().addLeaf(fluence);
    g.fluenceRgb->tree().addLeaf(rgb);
    g.flux->tree().addLeaf(flux);
    if (modelError && !b.modelError.empty() && !b.modelErrorOn.isOff()) {
      auto* error = new openvdb::FloatTree::LeafNodeType(origin, 0.0f, false);
      for (auto o = b.modelErrorOn.beginOn(); o; ++o) error->setValueOn(o.pos(), b.modelError[o.pos()]);
      g.modelError->tree().addLeaf(error);
    }
  }
  blocks_.clear();
  last_ = nullptr;
  return g;
}

}  // namespace caustic::bake
