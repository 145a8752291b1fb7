// Writing and reading the caustics .vdb (docs/grid-format.md): grid names and classes, metadata,
// and the temporary-file-then-rename write so that a failed bake leaves no partial file.
#include "baker.h"

#include "scene/atomic_write.h"
#include "scene/caustic_grids.h"
#include "scene/errors.h"


namespace caustic::bake {
namespace {

void describeGrid(openvdb::GridBase& grid, const char* name, const char* description) {
  grid.setName(name);
  grid.setGridClass(openvdb::GRID_FOG_VOLUME);
  grid.insertMeta("units", openvdb::StringMetadata("W/m^2"));
  grid.insertMeta("description", openvdb::StringMetadata(description));
}

}  // namespace

void writeCausticsVdb(const BakeResult& result, const Scene& scene, const std::string& path) {
  openvdb::initialize();
  auto fluence = result.fluence->deepCopy();
  auto rgb = result.fluenceRgb->deepCopy();
  auto flux = result.flux->deepCopy();
  describeGrid(*fluence, grids::kFluence, "fluence rate: sum of beam flux densities, RGB band average");
  describeGrid(*rgb, grids::kFluenceRgb, "fluence rate per RGB band");
  rgb->setVectorType(openvdb::VEC_INVARIANT);
  describeGrid(*flux, grids::kFlux, "flux vector: sum of flux density times unit propagation direction");
  flux->setVectorType(openvdb::VEC_CONTRAVARIANT_RELATIVE);

  openvdb::MetaMap meta;
  const BakeSettings& b = scene.bake;
  meta.insertMeta(grids::kMetaUnits, openvdb::StringMetadata("length: scene units (m); fluence, flux: W/m^2"));
  meta.insertMeta(grids::kMetaVersion, openvdb::StringMetadata(CAUSTICS_VERSION));
  meta.insertMeta(grids::kMetaFormatVersion, openvdb::Int32Metadata(grids::kGridFormatVersion));
  meta.insertMeta("caustic_scene", openvdb::StringMetadata(scene.sourcePath));
  meta.insertMeta("caustic_voxel_size", openvdb::DoubleMetadata(b.voxelSize));
  meta.insertMeta("caustic_bounds_auto", openvdb::BoolMetadata(b.autoBounds));
  meta.insertMeta("caustic_bounds_min", openvdb::Vec3DMetadata(result.stats.gridBounds.min));
  meta.insertMeta("caustic_bounds_max", openvdb::Vec3DMetadata(result.stats.gridBounds.max));
  meta.insertMeta("caustic_light_image_resolution", openvdb::Int32Metadata(b.lightImageResolution));
  meta.insertMeta("caustic_light_image_max_level", openvdb::Int32Metadata(b.lightImageMaxLevel));
  meta.insertMeta("caustic_flux_cutoff", openvdb::DoubleMetadata(b.fluxCutoff));
  meta.insertMeta("caustic_edge_refine_levels", openvdb::Int32Metadata(b.edgeRefineLevels));
  meta.insertMeta("caustic_weak_branch_throughput", openvdb::DoubleMetadata(b.weakBranchThroughput));
  meta.insertMeta("caustic_max_specular_events", openvdb::Int32Metadata(b.maxSpecularEvents));
  meta.insertMeta("caustic_receiver_extension_voxels", openvdb::DoubleMetadata(b.receiverExtension));
  meta.insertMeta("caustic_narrow_band_voxels", openvdb::DoubleMetadata(b.narrowBandVoxels));
  meta.insertMeta("caustic_flux_model", openvdb::StringMetadata(
                                            b.fluxModel == FluxModel::Wavefront ? "wavefront" : "triangle-area"));
  meta.insertMeta("caustic_tolerance", openvdb::DoubleMetadata(b.tolerance));
  meta.insertMeta("caustic_voxel_filter", openvdb::StringMetadata("box"));

  writeAtomically(path, "caustics grids", [&](const std::string& temp) {
    openvdb::io::File file(temp);
    openvdb::GridPtrVec grids{fluence, rgb, flux};
    if (result.modelError) {
      openvdb::FloatGrid::Ptr error = result.modelError->deepCopy();
      describeGrid(*error, grids::kFluxModelError,
                   "flux model error estimate: |wavefront - triangle-area| flux density, summed over beams");
      grids.push_back(error);
    }
    file.write(grids, meta);
    file.close();
  });
}

BakeResult readCausticsVdb(const std::string& path) {
  openvdb::initialize();
  BakeResult result;
  try {
    openvdb::io::File file(path);
    file.open();
    auto fluence = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid(grids::kFluence));
    auto rgb = openvdb::gridPtrCast<openvdb::Vec3fGrid>(file.readGrid(grids::kFluenceRgb));
    auto flux = openvdb::gridPtrCast<openvdb::Vec3fGrid>(file.readGrid(grids::kFlux));
    file.close();
    if (!fluence || !rgb || !flux) throw InputError(path + ": a caustics grid has the wrong value type");
    result.fluence = fluence;
    result.fluenceRgb = rgb;
    result.flux = flux;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(path + ": cannot read caustics grids: " + e.what());
  }
  result.stats.voxelSize = result.fluence->voxelSize()[0];
  result.stats.activeVoxels = result.fluence->activeVoxelCount();
  return result;
}

}  // namespace caustic::bake
