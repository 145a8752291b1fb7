// Per-thread accumulation grids. Each TBB worker scatters into its own grids without locks;
// the grids are summed at the end (pattern of OpenVDB points/PointTransfer.h).
#pragma once
#include "scene/vec.h"

#include <openvdb/openvdb.h>

#include <optional>

namespace caustic::bake {

struct GridAccumulator {
  openvdb::FloatGrid::Ptr fluence = openvdb::FloatGrid::create(0.0f);
  openvdb::Vec3fGrid::Ptr fluenceRgb = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
  openvdb::Vec3fGrid::Ptr flux = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
  openvdb::FloatGrid::Accessor fluenceAcc = fluence->getAccessor();
  openvdb::Vec3fGrid::Accessor rgbAcc = fluenceRgb->getAccessor();
  openvdb::Vec3fGrid::Accessor fluxAcc = flux->getAccessor();

  // The flux-model error estimate |E_wavefront - E_triangle-area| (W/m^2), summed over beams;
  // only written when the bake asks for it (RasterGrid::modelErrorGrid).
  openvdb::FloatGrid::Ptr modelError = openvdb::FloatGrid::create(0.0f);
  openvdb::FloatGrid::Accessor modelErrorAcc = modelError->getAccessor();

  // Voxels outside this mask are not stored (the narrow band around receivers); none if unset.
  std::optional<openvdb::MaskGrid::ConstAccessor> bandAcc;
  explicit GridAccumulator(const openvdb::MaskGrid* band = nullptr) {
    if (band) bandAcc.emplace(band->getConstAccessor());
  }

  void addModelError(const openvdb::Coord& ijk, double difference) {
    if (bandAcc && !bandAcc->isValueOn(ijk)) return;
    modelErrorAcc.modifyValue(ijk, [&](float& v) { v += float(difference); });
  }

  // Adds flux density E (per RGB band, W/m^2) travelling along unit direction d at voxel ijk.
  void add(const openvdb::Coord& ijk, const Rgb& e, const Vec3& d) {
    if (bandAcc && !bandAcc->isValueOn(ijk)) return;
    const double eMean = meanComponent(e);
    fluenceAcc.modifyValue(ijk, [&](float& v) { v += float(eMean); });
    rgbAcc.modifyValue(ijk, [&](openvdb::Vec3f& v) { v += openvdb::Vec3f(float(e.x()), float(e.y()), float(e.z())); });
    fluxAcc.modifyValue(ijk, [&](openvdb::Vec3f& v) {
      v += openvdb::Vec3f(float(eMean * d.x()), float(eMean * d.y()), float(eMean * d.z()));
    });
  }
};

}  // namespace caustic::bake
