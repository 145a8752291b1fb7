// Accumulation of flux density into voxels. Each task (a light-image tile in the baker, a block of
// photons in bench/photon_tracer.cpp) scatters into an accumulator of its own without locks; the
// accumulators are added with addFrom in a fixed order, so every voxel's sum is taken in the same
// order whatever the threads do, and the total becomes OpenVDB grids once, at the end (toGrids).
//
// An accumulator holds dense 8^3 blocks keyed by their origin, the layout of OpenVDB's leaf nodes
// (offset = 64 x + 8 y + z within the block), and nothing above them: a task that touches a few
// voxels costs a few blocks, not the internal nodes of four trees (with trees, the internal nodes
// a tile of a uniform light image allocated for even one leaf, and their page faults, were most
// of a uniform bake's system time; measurements: docs/design-measurements.md, "Block
// accumulator").
#pragma once
#include "scene/vec.h"

#include <openvdb/openvdb.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <unordered_map>
#include <vector>

namespace caustic::bake {

// The grids of a bake (names and units: docs/grid-format.md).
struct AccumulatedGrids {
  openvdb::FloatGrid::Ptr fluence;
  openvdb::Vec3fGrid::Ptr fluenceRgb;
  openvdb::Vec3fGrid::Ptr flux;
  openvdb::FloatGrid::Ptr modelError;
};

class GridAccumulator {
 public:
  // Voxels outside this mask are not stored (the narrow band around receivers); none if unset.
  explicit GridAccumulator(const openvdb::MaskGrid* band = nullptr);

  // Adds flux density E (per RGB band, W/m^2) travelling along unit direction d at voxel ijk.
  void add(const openvdb::Coord& ijk, const Rgb& e, const Vec3& d) {
    if (bandAcc_ && !bandAcc_->isValueOn(ijk)) return;
    Block& b = blockAt(ijk);
    const uint32_t o = offset(ijk);
    const double eMean = meanComponent(e);
    b.on.setOn(o);
    b.fluence[o] += eMean;
    b.rgb[o] += toVec3d(e);
    b.flux[o] += openvdb::Vec3d(eMean * d.x(), eMean * d.y(), eMean * d.z());
  }

  // The flux-model error estimate |E_wavefront - E_triangle-area| (W/m^2), summed over beams; only
  // written when the bake asks for it (RasterGrid::modelErrorGrid).
  void addModelError(const openvdb::Coord& ijk, double difference) {
    if (bandAcc_ && !bandAcc_->isValueOn(ijk)) return;
    Block& b = blockAt(ijk);
    const uint32_t o = offset(ijk);
    if (b.modelError.empty()) b.modelError.assign(Block::kSize, 0.0f);
    b.modelErrorOn.setOn(o);
    b.modelError[o] += float(difference);
  }

  // this += other voxel by voxel, other left empty: its blocks move here where this has none, and
  // are summed into this one's where it has (one addition per voxel).
  void addFrom(GridAccumulator& other);

  // this += the trilinear interpolation of `coarse`, an accumulator on voxels `factor` times
  // larger (coarse voxel I centred at fine voxel factor * I), at the centres of the fine voxels of
  // `fineBounds` that are in `keep` (all, when null) and not in `skip` (none, when null); coarse is
  // left unchanged. The tent weights of one coarse voxel at the fine centres sum to factor^3, so
  // the integral is kept where its fine voxels are stored (weak_media_grid.h).
  void addProlongated(const GridAccumulator& coarse, int factor, const openvdb::CoordBBox& fineBounds,
                      const openvdb::MaskGrid* keep, const openvdb::MaskGrid* skip);

  // The accumulated voxels as grids (the accumulator is left empty); modelError only if asked.
  AccumulatedGrids toGrids(bool modelError);

  size_t blockCount() const { return blocks_.size(); }

  static constexpr uint32_t kBlockSize = 512;  // voxels of a block (an 8^3 leaf)
  // Any voxel index OpenVDB takes (the scene loader allows |index| up to 2^30).
  struct OriginHash {
    size_t operator()(const openvdb::Coord& c) const {
      const uint64_t h = uint64_t(uint32_t(c.x())) * 0x9E3779B97F4A7C15ull ^ uint64_t(uint32_t(c.y())) * 0xC2B2AE3D27D4EB4Full ^
                         uint64_t(uint32_t(c.z())) * 0x165667B19E3779F9ull;
      return size_t(h ^ (h >> 29));
    }
  };

 private:
  friend class ExactGridSum;  // reads and writes blocks (exact_grid_sum.h)
  struct Block {
    static constexpr uint32_t kSize = kBlockSize;
    openvdb::util::NodeMask<3> on, modelErrorOn;
    // Sums in double (the grids are float): channels that receive equal deposits stay equal to
    // the last float bit however many deposits a voxel takes (white stays white at a focus), and
    // the order-fixed sums lose nothing to float rounding on the way (issue 31).
    double fluence[kSize] = {};
    openvdb::Vec3d rgb[kSize];
    openvdb::Vec3d flux[kSize];
    std::vector<float> modelError;  // allocated on its first use
    Block() {
      for (uint32_t k = 0; k < kSize; ++k) rgb[k] = flux[k] = openvdb::Vec3d(0.0);
    }
  };

  static uint32_t offset(const openvdb::Coord& ijk) {
    return (uint32_t(ijk.x() & 7) << 6) | (uint32_t(ijk.y() & 7) << 3) | uint32_t(ijk.z() & 7);
  }
  Block& blockAt(const openvdb::Coord& ijk) {
    const openvdb::Coord origin(ijk.x() & ~7, ijk.y() & ~7, ijk.z() & ~7);
    if (last_ && origin == lastOrigin_) return *last_;
    auto& block = blocks_[origin];
    if (!block) block = std::make_unique<Block>();
    lastOrigin_ = origin;
    last_ = block.get();
    return *last_;
  }

  std::unordered_map<openvdb::Coord, std::unique_ptr<Block>, OriginHash> blocks_;
  Block* last_ = nullptr;
  openvdb::Coord lastOrigin_;
  std::optional<openvdb::MaskGrid::ConstAccessor> bandAcc_;
};

}  // namespace caustic::bake
