// Error metrics between fluence grids (see grid_error.h).
#include "grid_error.h"

#include "scene/errors.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>

namespace caustic::bench {
namespace {

// Transforms agree when voxel size and origin agree to this relative tolerance.
constexpr double kTransformTolerance = 1e-9;

void checkSameTransform(const openvdb::FloatGrid& a, const openvdb::FloatGrid& b) {
  const openvdb::Vec3d ha = a.voxelSize(), hb = b.voxelSize();
  const openvdb::Vec3d oa = a.indexToWorld(openvdb::Vec3d(0.0)), ob = b.indexToWorld(openvdb::Vec3d(0.0));
  const double scale = std::max(ha[0], hb[0]);
  bool same = a.transform().isLinear() && b.transform().isLinear();
  for (int i = 0; i < 3 && same; ++i)
    same = std::abs(ha[i] - hb[i]) <= kTransformTolerance * scale &&
           std::abs(oa[i] - ob[i]) <= kTransformTolerance * scale;
  if (!same) {
    std::ostringstream msg;
    msg << "the grids have different transforms: voxel size " << ha << " origin " << oa << " vs voxel size " << hb
        << " origin " << ob << "; compare grids baked with the same bake.voxel_size";
    throw InputError(msg.str());
  }
}

}  // namespace

GridError compareFluence(const openvdb::FloatGrid& test, const openvdb::FloatGrid& reference,
                         const openvdb::MaskGrid* region) {
  checkSameTransform(test, reference);
  GridError e;
  double sumAbs = 0.0, sumSq = 0.0, refSq = 0.0, refAbs = 0.0;
  std::optional<openvdb::MaskGrid::ConstAccessor> regionAcc;
  if (region) regionAcc.emplace(region->getConstAccessor());
  auto inRegion = [&](const openvdb::Coord& ijk) { return !regionAcc || regionAcc->isValueOn(ijk); };
  auto add = [&](double a, double b) {
    const double d = a - b;
    sumAbs += std::abs(d);
    sumSq += d * d;
    refAbs += std::abs(b);
    refSq += b * b;
    e.testSum += a;
    e.referenceSum += b;
    e.maxAbsDiff = std::max(e.maxAbsDiff, std::abs(d));
    e.referenceMax = std::max(e.referenceMax, std::abs(b));
    ++e.voxels;
  };
  // Voxels active in the test grid (with the reference value, 0 where inactive there) ...
  auto refAcc = reference.getConstAccessor();
  for (auto it = test.cbeginValueOn(); it; ++it) {
    if (!it.isVoxelValue()) continue;  // caustics grids hold no active tiles
    const openvdb::Coord ijk = it.getCoord();
    if (!inRegion(ijk)) continue;
    float b = 0.0f;
    if (!refAcc.probeValue(ijk, b)) {
      b = 0.0f;
      ++e.testOnlyVoxels;
    }
    add(*it, b);
  }
  // ... then those active in the reference only.
  auto testAcc = test.getConstAccessor();
  for (auto it = reference.cbeginValueOn(); it; ++it) {
    if (!it.isVoxelValue()) continue;
    const openvdb::Coord ijk = it.getCoord();
    if (testAcc.isValueOn(ijk) || !inRegion(ijk)) continue;
    ++e.referenceOnlyVoxels;
    add(0.0, *it);
  }
  e.relL1 = refAbs > 0.0 ? sumAbs / refAbs : (sumAbs > 0.0 ? INFINITY : 0.0);
  e.relRmse = refSq > 0.0 ? std::sqrt(sumSq / refSq) : (sumSq > 0.0 ? INFINITY : 0.0);
  e.relMax = e.referenceMax > 0.0 ? e.maxAbsDiff / e.referenceMax : (e.maxAbsDiff > 0.0 ? INFINITY : 0.0);
  return e;
}

openvdb::FloatGrid::Ptr readFluenceGrid(const std::string& path) {
  openvdb::initialize();
  openvdb::GridBase::Ptr base;
  try {
    openvdb::io::File file(path);
    file.open();
    if (!file.hasGrid("fluence")) throw InputError(FileLoc(path), "no grid named 'fluence'");
    base = file.readGrid("fluence");
    file.close();
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(FileLoc(path), std::string("cannot read the fluence grid: ") + e.what());
  }
  auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
  if (!grid) throw InputError(FileLoc(path), "the grid 'fluence' is not a float grid");
  return grid;
}

}  // namespace caustic::bench
