// The baked grids laid out for the march through media (render/volume_scattering.cpp,
// CausticLookup::Sampler::fluenceRgbAtIndex): for every leaf node of fluence_rgb, one block of
// 9 x 9 x 9 voxels, the leaf's 8^3 and the next voxel along each axis, each voxel holding its
// fluence_rgb and flux values side by side (6 floats).
//
// Why: a march through fog steps into another leaf almost every lookup, and each trilinear lookup
// reads a 2x2x2 stencil from two grids. From the leaves themselves that is 8 to 16 cache lines,
// and for one stencil in three (those on a leaf's last voxel along some axis) a search of the
// neighbouring leaves, which was the hottest part of a fog render in the profile (measurements:
// docs/design-measurements.md, "March blocks"). From a block every stencil whose base voxel lies
// in the leaf is inside the block, and a pair of corners along z is 48 contiguous bytes.
//
// The values are the grids' stored values, active or not, exactly as a ValueAccessor (and so
// BoxSampler) reads them, so a lookup from a block is the same number as from the grids.
// Memory: 17.5 KiB per leaf (about 1.5 times the two grids' leaves); not built (empty) beyond
// kMaxBytes or when the leaves' bounding box would need more than kMaxEntries table entries.
#pragma once
#include "scene/huge_page_buffer.h"

#include <openvdb/openvdb.h>

#include <cstdint>
#include <vector>

namespace caustic::render {

class MarchBlocks {
 public:
  static constexpr int kDim = 9;                   // voxels per block edge: a leaf's 8 and the next
  static constexpr int kChannels = 6;              // fluence_rgb (3), then flux (3)
  static constexpr int kStrideZ = kChannels;       // floats between voxels (z, y, x) of a block
  static constexpr int kStrideY = kDim * kStrideZ;
  static constexpr int kStrideX = kDim * kStrideY;
  static constexpr size_t kBlockFloats = size_t(kDim) * kDim * kDim * kChannels;
  static constexpr size_t kMaxBytes = size_t(1) << 30;
  static constexpr size_t kMaxEntries = size_t(1) << 22;

  // Builds the blocks of every leaf of `rgb` (in parallel); `flux` must share its transform.
  void build(const openvdb::Vec3fGrid& rgb, const openvdb::Vec3fGrid& flux);
  bool empty() const { return values_.empty(); }
  size_t bytes() const { return values_.size() * sizeof(float) + index_.size() * sizeof(int32_t); }

  // The first float of voxel ijk's block position, when the leaf holding ijk has a block: the
  // stencil [ijk, ijk + 1] is then at offsets 0, kStrideZ, kStrideY, kStrideX and their sums.
  // Null otherwise.
  const float* at(const openvdb::Coord& ijk) const {
    const int x = (ijk.x() >> 3) - origin_.x(), y = (ijk.y() >> 3) - origin_.y(), z = (ijk.z() >> 3) - origin_.z();
    if (unsigned(x) >= unsigned(nx_) || unsigned(y) >= unsigned(ny_) || unsigned(z) >= unsigned(nz_)) return nullptr;
    const int32_t block = index_[(size_t(x) * size_t(ny_) + size_t(y)) * size_t(nz_) + size_t(z)];
    if (block < 0) return nullptr;
    return values_.data() + size_t(block) * kBlockFloats +
           size_t((ijk.x() & 7) * kStrideX + (ijk.y() & 7) * kStrideY + (ijk.z() & 7) * kStrideZ);
  }

 private:
  openvdb::Coord origin_;  // leaf coordinates (voxel >> 3) of entry 0
  int nx_ = 0, ny_ = 0, nz_ = 0;
  std::vector<int32_t> index_;  // block of each leaf position, -1 where fluence_rgb has no leaf
  // Every float is written by build(), so the storage is left uninitialized (zero-filling it on
  // one thread was a sizeable part of a fog render), in huge pages where the kernel gives them
  // (the first touch of 4 KiB pages costs a fault each: scene/huge_page_buffer.h) (measurements:
  // docs/design-measurements.md, "March block storage").
  HugePageArray<float> values_;
};

}  // namespace caustic::render
