// Reading a caustics .vdb and evaluating the caustic irradiance on a surface point by trilinear
// lookups of the flux vector and fluence grids (convention documented in caustic_lookup.h).
#include "render/caustic_lookup.h"

#include "scene/caustic_grids.h"
#include "scene/scene.h"
#include "scene/errors.h"

#include <openvdb/io/File.h>
#include <openvdb/tools/Interpolation.h>

#include <cmath>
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
    throw InputError(path + ": no grid named '" + name + "' (expected a " + expectedType +
                     " grid; is this a caustics file written by caustic-bake?)");
  }
  openvdb::GridBase::Ptr base;
  try {
    base = file.readGrid(name);
  } catch (const std::exception& e) {  // OpenVDB errors, and bad_alloc from a corrupt size field
    throw InputError(path + ": cannot read grid '" + name + "': " + e.what());
  }
  auto typed = openvdb::gridPtrCast<GridT>(base);
  if (!typed) {
    throw InputError(path + ": grid '" + name + "' has type " + base->type() + ", expected " +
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
    throw InputError(path + ": caustics grid format version " + std::to_string(version) +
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
    throw InputError(path + ": grid '" + grid.getName() + "' has voxel size " + got.str() +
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
  openvdb::io::File file(path);
  try {
    file.open(/*delayLoad=*/false);
  } catch (const std::exception& e) {
    throw InputError(path + ": cannot open caustics file: " + e.what());
  }
  try {
    if (auto meta = file.getMetadata()) {
      checkFormatVersion(*meta, path);
      fileMeta_ = *meta;
    }
    fluence_ = readTypedGrid<openvdb::FloatGrid>(file, path, grids::kFluence, "float");
    fluenceRgb_ = readTypedGrid<openvdb::Vec3fGrid>(file, path, grids::kFluenceRgb, "vec3s");
    flux_ = readTypedGrid<openvdb::Vec3fGrid>(file, path, grids::kFlux, "vec3s");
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
}

CausticLookup::CausticLookup(openvdb::FloatGrid::ConstPtr fluence,
                             openvdb::Vec3fGrid::ConstPtr fluenceRgb,
                             openvdb::Vec3fGrid::ConstPtr flux, std::string sourceName)
    : fluence_(std::move(fluence)),
      fluenceRgb_(std::move(fluenceRgb)),
      flux_(std::move(flux)),
      sourceName_(std::move(sourceName)) {
  if (!fluence_ || !fluenceRgb_ || !flux_) {
    throw InputError(sourceName_ + ": caustics grids missing (need '" + grids::kFluence +
                     "', '" + grids::kFluenceRgb + "' and '" + grids::kFlux + "')");
  }
}

// One ValueAccessor and trilinear sampler per grid. GridSampler keeps a pointer to its accessor,
// so the pair lives on the heap and the Sampler stays movable.
struct CausticLookup::Sampler::Accessors {
  using FloatAcc = openvdb::FloatGrid::ConstAccessor;
  using Vec3Acc = openvdb::Vec3fGrid::ConstAccessor;
  FloatAcc fluenceAcc;
  Vec3Acc fluenceRgbAcc;
  Vec3Acc fluxAcc;
  openvdb::tools::GridSampler<FloatAcc, openvdb::tools::BoxSampler> fluence;
  openvdb::tools::GridSampler<Vec3Acc, openvdb::tools::BoxSampler> fluenceRgb;
  openvdb::tools::GridSampler<Vec3Acc, openvdb::tools::BoxSampler> flux;

  explicit Accessors(const CausticLookup& l)
      : fluenceAcc(l.fluence().getConstAccessor()),
        fluenceRgbAcc(l.fluenceRgb().getConstAccessor()),
        fluxAcc(l.flux().getConstAccessor()),
        fluence(fluenceAcc, l.fluence().transform()),
        fluenceRgb(fluenceRgbAcc, l.fluenceRgb().transform()),
        flux(fluxAcc, l.flux().transform()) {}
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
  return Rgb(v.x(), v.y(), v.z());
}

Rgb CausticLookup::Sampler::irradiance(const Vec3& pWorld, const Vec3& nWorld) {
  const double eScalar = -fluxAt(pWorld).dot(nWorld);
  if (!(eScalar > 0.0)) return Rgb(0.0);  // light from behind, none, or NaN normal
  const double phi = fluenceAt(pWorld);
  if (!(phi > kMinFluence)) return Rgb(0.0);
  const Rgb phiRgb = fluenceRgbAt(pWorld);
  const double scale = eScalar / phi;
  Rgb e(std::max(0.0, phiRgb.x() * scale), std::max(0.0, phiRgb.y() * scale),
        std::max(0.0, phiRgb.z() * scale));
  if (!isFinite(e)) {  // overflow of a huge focus value divided by a tiny fluence
    ++nonFinite_;
    return Rgb(0.0);
  }
  return e;
}

}  // namespace caustic::render
