// Padded, interleaved blocks of fluence_rgb and flux for the march through media (march_blocks.h).
#include "render/march_blocks.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace caustic::render {

void MarchBlocks::build(const openvdb::Vec3fGrid& rgb, const openvdb::Vec3fGrid& flux) {
  using Leaf = openvdb::Vec3fGrid::TreeType::LeafNodeType;
  static_assert(Leaf::LOG2DIM == 3, "MarchBlocks pads 8^3 leaves to 9^3 blocks");
  *this = MarchBlocks();
  std::vector<const Leaf*> leaves;
  openvdb::CoordBBox box;  // in leaf coordinates
  for (auto leaf = rgb.tree().cbeginLeaf(); leaf; ++leaf) {
    leaves.push_back(&*leaf);
    box.expand(leaf->origin() >> 3);
  }
  if (leaves.empty()) return;
  const openvdb::Coord dim = box.dim();
  const double entries = double(dim.x()) * double(dim.y()) * double(dim.z());
  if (entries > double(kMaxEntries) || double(leaves.size()) * double(kBlockFloats * sizeof(float)) > double(kMaxBytes))
    return;
  origin_ = box.min();
  nx_ = dim.x(), ny_ = dim.y(), nz_ = dim.z();
  index_.assign(size_t(entries), -1);
  for (size_t b = 0; b < leaves.size(); ++b) {
    const openvdb::Coord c = (leaves[b]->origin() >> 3) - origin_;
    index_[(size_t(c.x()) * size_t(ny_) + size_t(c.y())) * size_t(nz_) + size_t(c.z())] = int32_t(b);
  }
  values_ = HugePageArray<float>(leaves.size() * kBlockFloats);  // uninitialized: the loop below writes every float
  tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
    auto rgbAcc = rgb.getConstAccessor();
    auto fluxAcc = flux.getConstAccessor();
    for (size_t b = r.begin(); b != r.end(); ++b) {
      const Leaf& leaf = *leaves[b];
      const openvdb::Coord o = leaf.origin();
      // The values of the leaf and of its seven neighbours the apron reaches (+x, +y, +z and
      // their sums), index (x >> 3) << 2 | (y >> 3) << 1 | (z >> 3); null where no leaf is
      // stored (the accessor then reads the tile or background value).
      const openvdb::Vec3f* rgbLeaves[8];
      const openvdb::Vec3f* fluxLeaves[8];
      for (int n = 0; n < 8; ++n) {
        const openvdb::Coord c = o.offsetBy(n & 4 ? 8 : 0, n & 2 ? 8 : 0, n & 1 ? 8 : 0);
        const Leaf* rl = n == 0 ? &leaf : rgbAcc.probeConstLeaf(c);
        const Leaf* fl = fluxAcc.probeConstLeaf(c);
        rgbLeaves[n] = rl ? rl->buffer().data() : nullptr;
        fluxLeaves[n] = fl ? fl->buffer().data() : nullptr;
      }
      float* block = values_.data() + b * kBlockFloats;
      for (int x = 0; x < kDim; ++x)
        for (int y = 0; y < kDim; ++y)
          for (int z = 0; z < kDim; ++z) {
            const int n = (x >> 3) << 2 | (y >> 3) << 1 | (z >> 3);
            const int offset = (x & 7) << 6 | (y & 7) << 3 | (z & 7);  // LeafNode::coordToOffset
            // Stored values, active or not, as the accessors read them.
            const openvdb::Vec3f v = rgbLeaves[n] ? rgbLeaves[n][offset] : rgbAcc.getValue(o.offsetBy(x, y, z));
            const openvdb::Vec3f f = fluxLeaves[n] ? fluxLeaves[n][offset] : fluxAcc.getValue(o.offsetBy(x, y, z));
            float* p = block + x * kStrideX + y * kStrideY + z * kStrideZ;
            p[0] = v.x(), p[1] = v.y(), p[2] = v.z(), p[3] = f.x(), p[4] = f.y(), p[5] = f.z();
          }
    }
  });
}

}  // namespace caustic::render
