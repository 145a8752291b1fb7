// Heterogeneous density (density_field.h).
#include "density_field.h"

#include "errors.h"
#include "vdb_file_check.h"

#include <openvdb/tools/Interpolation.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

namespace caustic {

DensityField::DensityField(openvdb::FloatGrid::Ptr grid, const Mat4& objectToWorld, double scale, std::string source)
    : grid_(std::move(grid)), worldToObject_(objectToWorld.inverse()), scale_(scale), source_(std::move(source)) {
  const openvdb::CoordBBox box = grid_->evalActiveVoxelBoundingBox();
  min_ = Vec3(1e300), max_ = Vec3(-1e300);
  if (!box.empty())
    for (int c = 0; c < 8; ++c) {
      const Vec3 idx(c & 1 ? box.max().x() + 0.5 : box.min().x() - 0.5, c & 2 ? box.max().y() + 0.5 : box.min().y() - 0.5,
                     c & 4 ? box.max().z() + 0.5 : box.min().z() - 0.5);
      const Vec3 world = objectToWorld.transform(grid_->transform().indexToWorld(idx));
      min_ = minComponent(min_, world), max_ = maxComponent(max_, world);
    }
  for (int a = 0; a < 3; ++a) {
    Vec3 e(0.0);
    e[a] = 1.0;
    const Vec3 step = objectToWorld.transform3x3(grid_->transform().indexToWorld(e) - grid_->transform().indexToWorld(Vec3(0.0)));
    voxelSize_ = std::max(voxelSize_, step.length());
  }
  float lo = 0.0f, hi = 0.0f;
  // FNV-1a over each voxel's coordinates and value bits, one 64-bit word at a time.
  uint64_t h = 0xcbf29ce484222325ull;
  const auto mix = [&h](uint64_t word) { h = (h ^ word) * 0x100000001b3ull; };
  for (auto it = grid_->cbeginValueOn(); it; ++it) {
    hi = std::max(hi, *it), lo = std::min(lo, *it);
    const openvdb::Coord c = it.getCoord();
    uint32_t bits = 0;
    const float value = *it == 0.0f ? 0.0f : *it;  // -0 and +0 are the same density
    std::memcpy(&bits, &value, 4);
    mix((uint64_t(uint32_t(c.x())) << 32) | uint32_t(c.y()));
    mix((uint64_t(uint32_t(c.z())) << 32) | bits);
  }
  uint64_t scaleBits = 0;
  std::memcpy(&scaleBits, &scale_, 8);
  mix(scaleBits);
  valuesHash_ = h;
  maxDensity_ = double(hi) * scale_;
  master_ = std::make_unique<Intersector>(*grid_);
}

double DensityField::density(const Vec3& world) const {
  const Vec3 idx = grid_->transform().worldToIndex(worldToObject_.transform(world));
  const auto acc = grid_->getConstAccessor();
  return std::max(0.0, double(openvdb::tools::BoxSampler::sample(acc, idx))) * scale_;
}

double DensityField::integral(const Vec3& origin, const Vec3& dir, double length, double step) const {
  if (!(length > 0.0) || !(step > 0.0)) return 0.0;
  // The ray in index space, parametrized by world distance: idx(t) = o + t d.
  const Vec3 o = grid_->transform().worldToIndex(worldToObject_.transform(origin));
  const Vec3 d = grid_->transform().worldToIndex(worldToObject_.transform(origin + dir)) - o;
  Intersector inter(*master_);
  const openvdb::math::Ray<double> ray(o, d, 0.0, length);
  if (!inter.setIndexRay(ray)) return 0.0;
  const auto acc = grid_->getConstAccessor();
  double sum = 0.0, t0 = 0.0, t1 = 0.0;
  while (inter.march(t0, t1)) {
    t0 = std::max(t0, 0.0), t1 = std::min(t1, length);
    if (!(t1 > t0)) continue;
    const int n = std::max(1, int(std::ceil((t1 - t0) / step)));
    const double dt = (t1 - t0) / n;
    for (int k = 0; k < n; ++k)
      sum += std::max(0.0, double(openvdb::tools::BoxSampler::sample(acc, o + d * (t0 + (k + 0.5) * dt)))) * dt;
  }
  return sum * scale_;
}

void DensityField::tabulate(const Vec3& origin, const Vec3& dir, double length, double step, OpticalDepthTable& out) const {
  out.cumulative.clear();
  out.start = 0.0;
  out.spacing = 1.0;
  // The part of the ray inside the bounds (slab test).
  double t0 = 0.0, t1 = length;
  for (int a = 0; a < 3; ++a) {
    if (dir[a] == 0.0) {
      if (origin[a] < min_[a] || origin[a] > max_[a]) return;
      continue;
    }
    double ta = (min_[a] - origin[a]) / dir[a], tb = (max_[a] - origin[a]) / dir[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta), t1 = std::min(t1, tb);
  }
  if (!(t1 > t0) || !(step > 0.0)) return;
  const int n = std::max(1, int(std::min(1e7, std::ceil((t1 - t0) / step))));
  out.start = t0;
  out.spacing = (t1 - t0) / n;
  out.cumulative.assign(size_t(n) + 1, 0.0);
  const Vec3 o = grid_->transform().worldToIndex(worldToObject_.transform(origin));
  const Vec3 d = grid_->transform().worldToIndex(worldToObject_.transform(origin + dir)) - o;
  const auto acc = grid_->getConstAccessor();
  for (int k = 0; k < n; ++k) {
    const double t = t0 + (k + 0.5) * out.spacing;
    const double rho = std::max(0.0, double(openvdb::tools::BoxSampler::sample(acc, o + d * t)));
    out.cumulative[size_t(k) + 1] = out.cumulative[size_t(k)] + rho * scale_ * out.spacing;
  }
}

openvdb::FloatGrid::Ptr readDensityGrid(const std::string& path, const std::string& gridName, const FileLoc& namedAt) {
  openvdb::initialize();
  checkVdbFile(path, "density grid file", namedAt);  // a FIFO, a truncated file: refused before OpenVDB reads it
  auto fail = [&](const std::string& message) { return InputError(namedAt, {}, FileLoc{path}, message); };
  try {
    openvdb::io::File file(path);
    file.open();
    if (!file.hasGrid(gridName)) {
      std::string names;
      for (auto it = file.beginName(); it != file.endName(); ++it) names += (names.empty() ? "" : ", ") + it.gridName();
      file.close();
      throw fail("no grid named '" + gridName + "' (the file has: " + (names.empty() ? "none" : names) + ")");
    }
    auto base = file.readGrid(gridName);
    file.close();
    auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
    if (!grid) throw fail("grid '" + gridName + "' is a " + base->valueType() + " grid, not a float grid");
    if (grid->activeVoxelCount() == 0)
      throw fail("grid '" + gridName + "' has no active voxel (an empty density grid holds no medium; "
                 "give it voxels, or leave out the medium's \"density\")");
    for (auto it = grid->cbeginValueOn(); it; ++it)
      if (!std::isfinite(*it) || *it < 0.0f)
        throw fail("grid '" + gridName + "' holds a negative or non-finite density at voxel (" +
                         std::to_string(it.getCoord().x()) + ", " + std::to_string(it.getCoord().y()) + ", " +
                         std::to_string(it.getCoord().z()) + ")");
    return grid;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {  // OpenVDB's exceptions (and std::bad_alloc) name no file: translated here
    throw fail("cannot read density grid '" + gridName + "': " + oneLine(e.what()));
  }
}

}  // namespace caustic
