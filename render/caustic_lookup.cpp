// Reading a caustics .vdb and evaluating the caustic irradiance on a surface point by trilinear
// lookups of the flux vector and fluence grids (convention documented in caustic_lookup.h).
#include "render/caustic_lookup.h"

#include "scene/caustic_grids.h"
#include "scene/scene.h"
#include "scene/errors.h"
#include "scene/vdb_file_check.h"

#include <openvdb/io/File.h>
#include <openvdb/tools/Interpolation.h>
#include <tbb/task_group.h>

#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <sstream>
#include <mutex>
#include <utility>

namespace caustic::render {
namespace {

void initializeOpenVdbOnce() {
  static std::once_flag flag;
  std::call_once(flag, [] { openvdb::initialize(); });
}

// Reads grid `name` of type GridT from an open file; InputError naming the file otherwise.
template <typename GridT>
typename GridT::ConstPtr readTypedGrid(openvdb::io::File& file, const std::string& path,
                                       const char* name, const char* expectedType) {
  if (!file.hasGrid(name)) {
    throw InputError(FileLoc(path), std::string("no grid named '") + name + "' (expected a " + expectedType +
                     " grid; is this a caustics file written by caustic-bake?)");
  }
  openvdb::GridBase::Ptr base;
  try {
    base = file.readGrid(name);
  } catch (const std::exception& e) {  // OpenVDB errors, and bad_alloc from a corrupt size field
    throw InputError(FileLoc(path), std::string("cannot read grid '") + name + "': " + e.what());
  }
  auto typed = openvdb::gridPtrCast<GridT>(base);
  if (!typed) {
    throw InputError(FileLoc(path), std::string("grid '") + name + "' has type " + base->type() + ", expected " +
                     expectedType);
  }
  return typed;
}

// Rejects files written for a newer grid format than this program understands.
void checkFormatVersion(const openvdb::MetaMap& meta, const std::string& path) {
  long long version = -1;
  if (auto m32 = meta.getMetadata<openvdb::Int32Metadata>(grids::kMetaFormatVersion)) {
    version = m32->value();
  } else if (auto m64 = meta.getMetadata<openvdb::Int64Metadata>(grids::kMetaFormatVersion)) {
    version = m64->value();
  }
  if (version > grids::kGridFormatVersion) {
    throw InputError(FileLoc(path), "caustics grid format version " + std::to_string(version) +
                     " is newer than this program supports (" +
                     std::to_string(grids::kGridFormatVersion) + ")");
  }
}

// A grid's voxel size must be what caustic-bake can write: finite, uniform, at least
// kMinVoxelSize (docs/scene-format.md, bake.voxel_size). Anything else is a damaged file or a grid
// from elsewhere, and would make every lookup meaningless.
void checkVoxelSize(const openvdb::GridBase& grid, const std::string& path, double* common) {
  const openvdb::Vec3d h = grid.voxelSize();
  std::ostringstream got;
  got.precision(6);
  got << "(" << h.x() << ", " << h.y() << ", " << h.z() << ")";
  const bool finite = std::isfinite(h.x()) && std::isfinite(h.y()) && std::isfinite(h.z());
  const bool uniform = finite && std::abs(h.x() - h.y()) <= 1e-9 * h.x() && std::abs(h.x() - h.z()) <= 1e-9 * h.x();
  if (!grid.transform().isLinear() || !finite || !uniform || !(h.x() >= kMinVoxelSize)) {
    throw InputError(FileLoc(path), "grid '" + grid.getName() + "' has voxel size " + got.str() +
                     ": expected a linear transform with a finite, uniform voxel size >= 1.5e-05 (what caustic-bake "
                     "writes); the file is damaged or does not hold caustics grids");
  }
  if (*common > 0.0 && std::abs(h.x() - *common) > 1e-9 * *common) {
    std::ostringstream msg;
    msg.precision(10);
    msg << path << ": grid '" << grid.getName() << "' has voxel size " << h.x() << ", the other grids " << *common
        << ": the grids of a caustics file share one transform";
    throw InputError(msg.str());
  }
  *common = h.x();
}

bool finite3(const openvdb::Vec3f& v) {
  return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

}  // namespace

CausticLookup::CausticLookup(const std::string& path) : sourceName_(path) {
  initializeOpenVdbOnce();
  checkVdbFile(path, "caustics file");  // a FIFO, a truncated file: refused before OpenVDB reads it
  openvdb::io::File file(path);
  try {
    file.open(/*delayLoad=*/false);
  } catch (const std::exception& e) {
    throw InputError(FileLoc(path), "cannot open caustics file: " + oneLine(e.what()));
  }
  try {
    // Each grid is read through its own handle of the file, fluence_rgb on this thread and the
    // other two as tasks beside it: reading is decompression-bound (Blosc; measurements:
    // docs/design-measurements.md, "Parallel grid reading"). Errors are reported in the grids'
    // order.
    std::exception_ptr errors[2];
    auto readOther = [&](int slot, auto read) {
      try {
        openvdb::io::File other(path);
        try {
          other.open(/*delayLoad=*/false);
        } catch (const std::exception& e) {
          throw InputError(FileLoc(path), std::string("cannot open caustics file: ") + e.what());
        }
        read(other);
        other.close();
      } catch (...) {
        errors[slot] = std::current_exception();
      }
    };
    tbb::task_group readers;
    readers.run([&] {
      readOther(0, [&](openvdb::io::File& f) { fluence_ = readTypedGrid<openvdb::FloatGrid>(f, path, grids::kFluence, "float"); });
    });
    readers.run([&] {
      readOther(1, [&](openvdb::io::File& f) { flux_ = readTypedGrid<openvdb::Vec3fGrid>(f, path, grids::kFlux, "vec3s"); });
    });
    std::exception_ptr rgbError;
    try {
      if (auto meta = file.getMetadata()) {
        checkFormatVersion(*meta, path);
        fileMeta_ = *meta;
      }
    } catch (...) {
      readers.wait();
      throw;
    }
    try {
      fluenceRgb_ = readTypedGrid<openvdb::Vec3fGrid>(file, path, grids::kFluenceRgb, "vec3s");
    } catch (...) {
      rgbError = std::current_exception();
    }
    readers.wait();
    for (const std::exception_ptr& e : {errors[0], rgbError, errors[1]})
      if (e) std::rethrow_exception(e);
    double h = 0.0;
    for (const openvdb::GridBase* g : {static_cast<const openvdb::GridBase*>(fluence_.get()),
                                       static_cast<const openvdb::GridBase*>(fluenceRgb_.get()),
                                       static_cast<const openvdb::GridBase*>(flux_.get())})
      checkVoxelSize(*g, path, &h);
    if (auto m = fileMeta_.getMetadata<openvdb::DoubleMetadata>("caustic_voxel_size")) {
      if (!(std::abs(m->value() - h) <= 1e-9 * h)) {
        std::ostringstream msg;
        msg.precision(10);
        msg << path << ": the metadata caustic_voxel_size is " << m->value() << " but the grids' voxel size is " << h
            << ": the file is damaged";
        throw InputError(msg.str());
      }
    }
  } catch (...) {
    file.close();
    throw;
  }
  file.close();
  buildMarchTables();
}

CausticLookup::CausticLookup(openvdb::FloatGrid::ConstPtr fluence,
                             openvdb::Vec3fGrid::ConstPtr fluenceRgb,
                             openvdb::Vec3fGrid::ConstPtr flux, std::string sourceName)
    : fluence_(std::move(fluence)),
      fluenceRgb_(std::move(fluenceRgb)),
      flux_(std::move(flux)),
      sourceName_(std::move(sourceName)) {
  if (!fluence_ || !fluenceRgb_ || !flux_) {
    throw InputError(FileLoc(sourceName_), std::string("caustics grids missing (need '") + grids::kFluence +
                     "', '" + grids::kFluenceRgb + "' and '" + grids::kFlux + "')");
  }
  buildMarchTables();
}

void CausticLookup::buildMarchTables() {
  rgbLeaves_.build(*fluenceRgb_);
  fluxLeaves_.build(*flux_);
  if (fluenceRgb_->transform() == flux_->transform()) marchBlocks_.build(*fluenceRgb_, *flux_);
}

void CausticLookup::LeafTable::build(const openvdb::Vec3fGrid& grid) {
  using Leaf = openvdb::Vec3fGrid::TreeType::LeafNodeType;
  static_assert(Leaf::LOG2DIM == 3, "LeafTable::at divides voxel coordinates by 8");
  *this = LeafTable();
  openvdb::CoordBBox box;  // in leaf coordinates
  for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf) box.expand(leaf->origin() >> 3);
  if (box.empty()) return;
  const openvdb::Coord dim = box.dim();
  const double entries = double(dim.x()) * double(dim.y()) * double(dim.z());
  if (entries > double(kMaxEntries)) return;
  origin = box.min();
  nx = dim.x(), ny = dim.y(), nz = dim.z();
  leaves.assign(size_t(entries), nullptr);
  for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf) {
    const openvdb::Coord c = (leaf->origin() >> 3) - origin;
    leaves[(size_t(c.x()) * size_t(ny) + size_t(c.y())) * size_t(nz) + size_t(c.z())] = leaf->buffer().data();
  }
}

// One ValueAccessor and trilinear sampler per grid. GridSampler keeps a pointer to its accessor,
// so the pair lives on the heap and the Sampler stays movable.
struct CausticLookup::Sampler::Accessors {
  using FloatAcc = openvdb::FloatGrid::ConstAccessor;
  using Vec3Acc = openvdb::Vec3fGrid::ConstAccessor;
  using Vec3Leaf = openvdb::Vec3fGrid::TreeType::LeafNodeType;
  const CausticLookup& lookup;
  FloatAcc fluenceAcc;
  Vec3Acc fluenceRgbAcc;
  Vec3Acc fluxAcc;
  openvdb::tools::GridSampler<FloatAcc, openvdb::tools::BoxSampler> fluence;
  openvdb::tools::GridSampler<Vec3Acc, openvdb::tools::BoxSampler> fluenceRgb;
  openvdb::tools::GridSampler<Vec3Acc, openvdb::tools::BoxSampler> flux;
  bool shared;  // fluence_rgb and flux share one transform (fluenceRgbAtIndex)

  // fluenceRgbAtIndex: a grid's leaf under the last stencil, by its origin (values null: no leaf
  // there, the accessor reads the stencil).
  struct LeafCache {
    openvdb::Coord origin{std::numeric_limits<int>::max()};
    const openvdb::Vec3f* values = nullptr;
  };
  LeafCache rgbLeaf, fluxLeaf;

  // The values of the leaf at `origin` (a leaf's first voxel): from the table where there is one,
  // else by the accessor; null where no leaf is stored there.
  static const openvdb::Vec3f* leafValues(const openvdb::Coord& origin, Vec3Acc& acc, const LeafTable& table) {
    if (!table.leaves.empty()) return table.at(origin);
    const Vec3Leaf* leaf = acc.probeConstLeaf(origin);
    return leaf ? leaf->buffer().data() : nullptr;
  }

  // The eight values of a Vec3f grid around ijk (the stencil [ijk, ijk + 1]), in BoxSampler's
  // data[i][j][k] order flattened (index 4i + 2j + k): from `cache`'s leaf when the stencil lies
  // inside one leaf (7 of 8 positions per axis), otherwise each corner from its own leaf (the
  // accessor only where no leaf is stored). Stored values,
  // active or not, as BoxSampler reads them.
  static void stencil(const openvdb::Coord& ijk, Vec3Acc& acc, const LeafTable& table, LeafCache& cache,
                      openvdb::Vec3f (&data)[8]) {
    constexpr int kMask = int(Vec3Leaf::DIM) - 1;  // 7
    if ((ijk.x() & kMask) != kMask && (ijk.y() & kMask) != kMask && (ijk.z() & kMask) != kMask) {
      const openvdb::Coord origin(ijk.x() & ~kMask, ijk.y() & ~kMask, ijk.z() & ~kMask);
      if (origin != cache.origin) {
        cache.origin = origin;
        cache.values = leafValues(origin, acc, table);
      }
      if (cache.values) {
        // Leaf offsets: x << 6 | y << 3 | z (LeafNode::coordToOffset).
        constexpr int dx = 1 << (2 * Vec3Leaf::LOG2DIM), dy = 1 << Vec3Leaf::LOG2DIM;
        const openvdb::Vec3f* v =
            cache.values + ((ijk.x() & kMask) * dx + (ijk.y() & kMask) * dy + (ijk.z() & kMask));
        data[0] = v[0];
        data[1] = v[1];
        data[2] = v[dy];
        data[3] = v[dy + 1];
        data[4] = v[dx];
        data[5] = v[dx + 1];
        data[6] = v[dx + dy];
        data[7] = v[dx + dy + 1];
        return;
      }
    }
    // Across leaves: each corner from its own leaf (consecutive corners mostly share one), the
    // accessor only for voxels outside every leaf (tiles, background).
    openvdb::Coord lastOrigin(std::numeric_limits<int>::max());
    const openvdb::Vec3f* lastValues = nullptr;
    for (int i = 0; i < 8; ++i) {
      const openvdb::Coord c = ijk.offsetBy(i >> 2, (i >> 1) & 1, i & 1);
      const openvdb::Coord origin(c.x() & ~kMask, c.y() & ~kMask, c.z() & ~kMask);
      if (origin != lastOrigin) {
        lastOrigin = origin;
        lastValues = leafValues(origin, acc, table);
      }
      data[i] = lastValues ? lastValues[Vec3Leaf::coordToOffset(c)] : acc.getValue(c);
    }
  }

  explicit Accessors(const CausticLookup& l)
      : lookup(l),
        fluenceAcc(l.fluence().getConstAccessor()),
        fluenceRgbAcc(l.fluenceRgb().getConstAccessor()),
        fluxAcc(l.flux().getConstAccessor()),
        fluence(fluenceAcc, l.fluence().transform()),
        fluenceRgb(fluenceRgbAcc, l.fluenceRgb().transform()),
        flux(fluxAcc, l.flux().transform()),
        shared(l.fluenceRgb().transform() == l.flux().transform()) {}
};


CausticLookup::Sampler::Sampler(const CausticLookup& lookup)
    : acc_(std::make_unique<Accessors>(lookup)) {}
CausticLookup::Sampler::Sampler(Sampler&&) noexcept = default;
CausticLookup::Sampler& CausticLookup::Sampler::operator=(Sampler&&) noexcept = default;
CausticLookup::Sampler::~Sampler() = default;

double CausticLookup::Sampler::fluenceAt(const Vec3& pWorld) {
  const float v = acc_->fluence.wsSample(pWorld);
  if (!std::isfinite(v)) {
    ++nonFinite_;
    return 0.0;
  }
  return v;
}

Vec3 CausticLookup::Sampler::fluxAt(const Vec3& pWorld) {
  const openvdb::Vec3f v = acc_->flux.wsSample(pWorld);
  if (!finite3(v)) {
    ++nonFinite_;
    return Vec3(0.0);
  }
  return Vec3(v.x(), v.y(), v.z());
}

Rgb CausticLookup::Sampler::fluenceRgbAt(const Vec3& pWorld) {
  const openvdb::Vec3f v = acc_->fluenceRgb.wsSample(pWorld);
  if (!finite3(v)) {
    ++nonFinite_;
    return Rgb(0.0);
  }
  return rgbFromVec3(v);
}

bool CausticLookup::Sampler::sharedTransform() const { return acc_->shared; }

Rgb CausticLookup::Sampler::fluenceRgbAtIndex(const Vec3& pIndex, Vec3* flux) {
  const double fx = std::floor(pIndex.x()), fy = std::floor(pIndex.y()), fz = std::floor(pIndex.z());
  const openvdb::Coord ijk{int(fx), int(fy), int(fz)};
  // Trilinear weights, shared by both grids (BoxSampler's interpolation, its nested lerps
  // expanded: the same value up to rounding).
  const double u = pIndex.x() - fx, v = pIndex.y() - fy, w = pIndex.z() - fz;
  double weight[8];
  for (int i = 0; i < 8; ++i)
    weight[i] = (i & 4 ? u : 1.0 - u) * (i & 2 ? v : 1.0 - v) * (i & 1 ? w : 1.0 - w);
  auto interpolate = [&](const openvdb::Vec3f (&data)[8]) {
    double x = 0.0, y = 0.0, z = 0.0;
    for (int i = 0; i < 8; ++i) {
      x += weight[i] * data[i].x();
      y += weight[i] * data[i].y();
      z += weight[i] * data[i].z();
    }
    return Vec3(x, y, z);
  };
  Rgb rgb;
  if (const float* v = acc_->lookup.marchBlocks_.at(ijk)) {
    // The stencil from the leaf's block (march_blocks.h): the same eight stored values in the
    // same order, so the same sums.
    // Two channels per vector operation (the six channels of a corner are contiguous); each
    // channel still sums its corners in order 0..7 in double, so the sums are bit for bit those
    // of one channel at a time (the scalar code, a large part of a fog render, was not vectorized
    // by GCC; measurements: docs/design-measurements.md, "Block stencil two channels at a time").
    typedef float Float2 __attribute__((vector_size(8)));
    typedef double Double2 __attribute__((vector_size(16)));
    Double2 acc[3] = {{0.0, 0.0}, {0.0, 0.0}, {0.0, 0.0}};
    for (int i = 0; i < 8; ++i) {
      const float* c = v + ((i >> 2) * MarchBlocks::kStrideX + ((i >> 1) & 1) * MarchBlocks::kStrideY +
                            (i & 1) * MarchBlocks::kStrideZ);
      const Double2 w = {weight[i], weight[i]};
      for (int pair = 0; pair < 3; ++pair) {
        Float2 f;
        std::memcpy(&f, c + 2 * pair, sizeof f);
        acc[pair] += w * __builtin_convertvector(f, Double2);
      }
    }
    rgb = Rgb(acc[0][0], acc[0][1], acc[1][0]);
    if (flux) *flux = Vec3(acc[1][1], acc[2][0], acc[2][1]);
  } else {
    openvdb::Vec3f data[8];
    Accessors::stencil(ijk, acc_->fluenceRgbAcc, acc_->lookup.rgbLeaves_, acc_->rgbLeaf, data);
    rgb = rgbFromVec3(interpolate(data));
    if (flux) {
      Accessors::stencil(ijk, acc_->fluxAcc, acc_->lookup.fluxLeaves_, acc_->fluxLeaf, data);
      *flux = interpolate(data);
    }
  }
  if (flux && !isFinite(*flux)) {
    ++nonFinite_;
    *flux = Vec3(0.0);
  }
  if (!isFinite(rgb)) {
    ++nonFinite_;
    return Rgb(0.0);
  }
  return rgb;
}

Rgb CausticLookup::Sampler::irradiance(const Vec3& pWorld, const Vec3& nWorld) {
  const double eScalar = -fluxAt(pWorld).dot(nWorld);
  if (!(eScalar > 0.0)) return Rgb(0.0);  // light from behind, none, or NaN normal
  const double phi = fluenceAt(pWorld);
  if (!(phi > kMinFluence)) return Rgb(0.0);
  const Rgb phiRgb = fluenceRgbAt(pWorld);
  const double scale = eScalar / phi;
  Rgb e = bandwiseMax(0.0, phiRgb * scale);
  if (!isFinite(e)) {  // overflow of a huge focus value divided by a tiny fluence
    ++nonFinite_;
    return Rgb(0.0);
  }
  return e;
}

}  // namespace caustic::render
