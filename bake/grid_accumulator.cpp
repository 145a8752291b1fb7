// Accumulation blocks and their conversion to OpenVDB grids; see grid_accumulator.h.
#include "grid_accumulator.h"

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

AccumulatedGrids GridAccumulator::toGrids(bool modelError) {
  AccumulatedGrids g{openvdb::FloatGrid::create(0.0f), openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f)),
                     openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f)), openvdb::FloatGrid::create(0.0f)};
  for (auto& [origin, block] : blocks_) {
    const Block& b = *block;
    if (b.on.isOff()) continue;
    auto* fluence = new openvdb::FloatTree::LeafNodeType(origin, 0.0f, false);
    auto* rgb = new openvdb::Vec3fTree::LeafNodeType(origin, openvdb::Vec3f(0.0f), false);
    auto* flux = new openvdb::Vec3fTree::LeafNodeType(origin, openvdb::Vec3f(0.0f), false);
    for (auto o = b.on.beginOn(); o; ++o) {
      fluence->setValueOn(o.pos(), b.fluence[o.pos()]);
      rgb->setValueOn(o.pos(), b.rgb[o.pos()]);
      flux->setValueOn(o.pos(), b.flux[o.pos()]);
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
