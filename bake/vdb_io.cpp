// Writing and reading the caustics .vdb (docs/grid-format.md): grid names and classes, metadata,
// and the checked temporary-file-then-rename write (vdb_io.h) so that a failed bake leaves no
// partial file and never replaces a good one.
#include "vdb_io.h"

#include "scene/caustic_grids.h"
#include "scene/errors.h"
#include "scene/scene_hash.h"

#include <openvdb/io/Archive.h>

#include <boost/uuid/name_generator_sha1.hpp>
#include <boost/uuid/string_generator.hpp>
#include <boost/uuid/uuid_io.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <sstream>

namespace caustic::bake {
namespace {

// Scalar grids are fog volumes (a density-like quantity every consumer can render); vector grids
// are GRID_UNKNOWN: OpenVDB's classes are level set, fog volume and staggered, none fits, and
// NanoVDB's validator rejects a Vec3 grid tagged fog volume (issue 15).
void describeGrid(openvdb::GridBase& grid, const char* name, const char* description, const char* units = "W/m^2") {
  grid.setName(name);
  grid.setGridClass(grid.isType<openvdb::FloatGrid>() ? openvdb::GRID_FOG_VOLUME : openvdb::GRID_UNKNOWN);
  grid.insertMeta("units", openvdb::StringMetadata(units));
  grid.insertMeta("description", openvdb::StringMetadata(description));
}

// openvdb::io::File::write opens its own std::ofstream and never looks at its state after
// writing, so a full disk gives a truncated file and no error. Archive::write, which it calls with
// that stream, is protected: this gives it our checked stream instead, with the same arguments
// (seekable: grid offsets written, as File does), so the bytes are those of File::write.
class CheckedVdbWriter : public openvdb::io::Archive {
 public:
  void writeTo(std::ostream& os, const openvdb::GridCPtrVec& grids, const openvdb::MetaMap& meta) const {
    Archive::write(os, grids, /*seekable=*/true, meta);
  }
};

// The first voxel (active or not, tile or leaf) of `grid` whose value is not finite, and how many.
template <typename GridT, typename IsFinite>
uint64_t countNonFinite(const GridT& grid, IsFinite isFinite, openvdb::Coord* first) {
  uint64_t count = 0;
  if (!isFinite(grid.background())) {
    ++count;
    *first = openvdb::Coord();
  }
  for (auto it = grid.cbeginValueAll(); it; ++it) {
    if (isFinite(*it)) continue;
    if (count == 0) *first = it.getCoord();
    count += it.isVoxelValue() ? 1 : it.getVoxelCount();
  }
  return count;
}

// The file header as OpenVDB 10's Archive::writeHeader writes it: magic number (8 bytes), file
// format version and library major and minor versions (4 each), the grid-offsets flag (1), then
// the file UUID as 36 characters, random on every write.
constexpr size_t kUuidOffset = 8 + 4 + 4 + 4 + 1;
constexpr size_t kUuidChars = 36;

bool looksLikeUuid(const std::string& bytes, size_t at) {
  if (bytes.size() < at + kUuidChars) return false;
  for (size_t i = 0; i < kUuidChars; ++i) {
    const char c = bytes[at + i];
    const bool dash = i == 8 || i == 13 || i == 18 || i == 23;
    if (dash ? c != '-' : !std::isxdigit(static_cast<unsigned char>(c))) return false;
  }
  return true;
}

// caustic_light_count, then per light i: caustic_light<i>_type ("point", "spot" or
// "directional"), _name, _colour, and _intensity (per RGB band, intensity times colour: W/sr for
// point and spot lights, W/m^2 for directional ones); _position (world, scene units) for point and
// spot lights; _direction (unit, where the light goes) for spot and directional lights;
// _inner_cone_angle and _outer_cone_angle (degrees) for spot lights.
void insertLightMetadata(openvdb::MetaMap& meta, const Scene& scene) {
  meta.insertMeta("caustic_light_count", openvdb::Int32Metadata(int(scene.lights.size())));
  for (size_t i = 0; i < scene.lights.size(); ++i) {
    const Light& l = scene.lights[i];
    const std::string key = "caustic_light" + std::to_string(i) + "_";
    const char* type = l.type == LightType::Spot ? "spot" : l.isDirectional() ? "directional" : "point";
    meta.insertMeta(key + "type", openvdb::StringMetadata(type));
    meta.insertMeta(key + "name", openvdb::StringMetadata(l.name));
    if (!l.isDirectional()) meta.insertMeta(key + "position", openvdb::Vec3DMetadata(l.position));
    if (l.type != LightType::Point) meta.insertMeta(key + "direction", openvdb::Vec3DMetadata(l.direction));
    if (l.type == LightType::Spot) {
      meta.insertMeta(key + "inner_cone_angle", openvdb::DoubleMetadata(l.innerConeRadians * 180.0 / M_PI));
      meta.insertMeta(key + "outer_cone_angle", openvdb::DoubleMetadata(l.outerConeRadians * 180.0 / M_PI));
      meta.insertMeta(key + "cone_width_floor", openvdb::DoubleMetadata(l.coneWidthFloor));
    }
    meta.insertMeta(key + "intensity", openvdb::Vec3DMetadata(toVec3d(l.intensityRgb())));
    meta.insertMeta(key + "colour", openvdb::Vec3DMetadata(toVec3d(l.colour)));
  }
}

}  // namespace

openvdb::MetaMap causticsMetadata(const BakeResult& result, const Scene& scene) {
  openvdb::MetaMap meta;
  const BakeSettings& b = scene.bake;
  meta.insertMeta(grids::kMetaUnits, openvdb::StringMetadata("length: scene units (m); fluence, flux: W/m^2; light intensity: W/sr (directional lights: W/m^2); light position: scene units"));
  // The same, one key per quantity, for tools that read units (UCUM-style symbols).
  meta.insertMeta("caustic_unit_length", openvdb::StringMetadata("m"));
  meta.insertMeta("caustic_unit_fluence", openvdb::StringMetadata("W/m2"));
  meta.insertMeta("caustic_unit_flux", openvdb::StringMetadata("W/m2"));
  meta.insertMeta("caustic_unit_light_intensity", openvdb::StringMetadata("W/sr"));
  meta.insertMeta("caustic_unit_light_irradiance", openvdb::StringMetadata("W/m2"));
  meta.insertMeta(grids::kMetaVersion, openvdb::StringMetadata(CAUSTICS_VERSION));
  meta.insertMeta(grids::kMetaFormatVersion, openvdb::Int32Metadata(grids::kGridFormatVersion));
  meta.insertMeta("caustic_scene", openvdb::StringMetadata(scene.sourcePath));
  meta.insertMeta("caustic_scene_file", openvdb::StringMetadata(std::filesystem::path(scene.sourcePath).filename().string()));
  // The grids are always +Z up; where the scene file was not (glTF), how it was converted.
  meta.insertMeta("caustic_up_axis", openvdb::StringMetadata("z"));
  meta.insertMeta("caustic_source_up_axis", openvdb::StringMetadata(scene.sourceUpAxis));
  if (!scene.axisConversion.empty())
    meta.insertMeta("caustic_axis_conversion", openvdb::StringMetadata(scene.axisConversion));
  meta.insertMeta("caustic_bake_settings", openvdb::StringMetadata(scene.bakeSettingsFromScene ? "scene" : "derived or command line"));
  if (scene.frame) {  // one frame of a sequence (caustic-bake --frames)
    meta.insertMeta(grids::kMetaFrame, openvdb::Int32Metadata(scene.frame->number));
    meta.insertMeta(grids::kMetaFrameTime, openvdb::DoubleMetadata(scene.frame->timeSeconds));
    meta.insertMeta(grids::kMetaFrameRate, openvdb::DoubleMetadata(scene.frame->framesPerSecond));
  }
  insertLightMetadata(meta, scene);
  meta.insertMeta("caustic_scene_hash", openvdb::StringMetadata(sceneContentHash(scene)));
  meta.insertMeta("caustic_voxel_size", openvdb::DoubleMetadata(b.voxelSize));
  meta.insertMeta("caustic_bounds_auto", openvdb::BoolMetadata(b.autoBounds));
  meta.insertMeta("caustic_bounds_min", openvdb::Vec3DMetadata(result.stats.gridBounds.min));
  meta.insertMeta("caustic_bounds_max", openvdb::Vec3DMetadata(result.stats.gridBounds.max));
  meta.insertMeta("caustic_light_image_resolution", openvdb::Int32Metadata(b.lightImageResolution));
  // The highest light's maximum level (bake.quality: per light, caustic_light_image_max_levels).
  meta.insertMeta("caustic_light_image_max_level", openvdb::Int32Metadata(result.stats.lightImageMaxLevel));
  meta.insertMeta("caustic_quality", openvdb::StringMetadata(result.stats.quality));
  {
    std::string levels;
    for (size_t l = 0; l < result.stats.lightMaxLevels.size(); ++l)
      levels += (l ? " " : "") + std::to_string(result.stats.lightMaxLevels[l]);
    meta.insertMeta("caustic_light_image_max_levels", openvdb::StringMetadata(levels));
  }
  meta.insertMeta("caustic_flux_cutoff", openvdb::DoubleMetadata(b.fluxCutoff));
  meta.insertMeta("caustic_edge_refine_levels", openvdb::Int32Metadata(b.edgeRefineLevels));
  meta.insertMeta("caustic_boundary_bisections", openvdb::Int32Metadata(b.boundaryBisections));
  meta.insertMeta("caustic_refine_path_throughput", openvdb::DoubleMetadata(b.refinePathThroughput));
  meta.insertMeta("caustic_refine_flux_variation", openvdb::DoubleMetadata(b.refineFluxVariation));
  meta.insertMeta("caustic_weak_branch_throughput", openvdb::DoubleMetadata(b.weakBranchThroughput));
  meta.insertMeta("caustic_weak_media_coarsening", openvdb::Int32Metadata(b.weakMediaCoarsening));
  meta.insertMeta("caustic_max_specular_events", openvdb::Int32Metadata(b.maxSpecularEvents));
  meta.insertMeta("caustic_receiver_extension_voxels", openvdb::DoubleMetadata(b.receiverExtension));
  meta.insertMeta("caustic_narrow_band_voxels", openvdb::DoubleMetadata(b.narrowBandVoxels));
  meta.insertMeta("caustic_flux_model", openvdb::StringMetadata(
                                            b.fluxModel == FluxModel::Wavefront ? "wavefront" : b.fluxModel == FluxModel::Auto ? "auto" : "triangle-area"));
  meta.insertMeta("caustic_tolerance", openvdb::DoubleMetadata(b.tolerance));
  meta.insertMeta("caustic_voxel_filter", openvdb::StringMetadata("box"));
  // Issue 32: whether the grids carry the light that has only crossed index-matched boundaries
  // (bake.store_direct_light_in_media); renderers add that direct light themselves when false.
  meta.insertMeta(grids::kMetaDirectLightStored, openvdb::BoolMetadata(b.storeDirectLightInMedia));
  // Participating media (format version 2): caustic_medium_count, then per medium i its name,
  // sigma_a and sigma_s (per RGB band, 1/scene unit), g, and where it is ("air" or the shape).
  if (!scene.media.empty()) {
    meta.insertMeta("caustic_medium_count", openvdb::Int32Metadata(int(scene.media.size())));
    for (size_t i = 0; i < scene.media.size(); ++i) {
      const Medium& m = scene.media[i];
      const std::string key = "caustic_medium" + std::to_string(i) + "_";
      meta.insertMeta(key + "name", openvdb::StringMetadata(m.name));
      meta.insertMeta(key + "sigma_a", openvdb::Vec3DMetadata(toVec3d(m.absorption)));
      meta.insertMeta(key + "sigma_s", openvdb::Vec3DMetadata(toVec3d(m.scattering)));
      meta.insertMeta(key + "g", openvdb::DoubleMetadata(m.g));
      std::string where;
      if (scene.sceneMedium == int(i)) where = "air";
      for (const Shape& sh : scene.shapes)
        if (sh.medium == int(i)) where += (where.empty() ? "" : ", ") + sh.name;
      meta.insertMeta(key + "fills", openvdb::StringMetadata(where));
    }
  }
  // Absorbing glass (issue 31: the extinction grid holds only the band mean): per absorbing
  // dielectric material i its name, sigma_a per RGB band (1/scene unit) and the shapes made of it.
  int absorbing = 0;
  for (size_t m = 0; m < scene.materials.size(); ++m) {
    const Material& mat = scene.materials[m];
    if (!mat.absorbs()) continue;
    const std::string key = "caustic_absorbing_glass" + std::to_string(absorbing++) + "_";
    meta.insertMeta(key + "material", openvdb::StringMetadata(mat.name));
    meta.insertMeta(key + "sigma_a", openvdb::Vec3DMetadata(toVec3d(mat.absorption())));
    std::string shapes;
    for (const Shape& sh : scene.shapes)
      if (sh.material == int(m)) shapes += (shapes.empty() ? "" : ", ") + sh.name;
    meta.insertMeta(key + "shapes", openvdb::StringMetadata(shapes));
  }
  if (absorbing > 0) meta.insertMeta("caustic_absorbing_glass_count", openvdb::Int32Metadata(absorbing));

  return meta;
}

std::string contentUuid(const std::string& fileBytes) {
  // A fixed namespace for name-based (version 5, SHA-1) UUIDs of caustics files.
  static const boost::uuids::uuid kNamespace = boost::uuids::string_generator()("5b0f1c3e-8d2a-4c67-9e41-7a3d2f6b8c90");
  boost::uuids::name_generator_sha1 generate(kNamespace);
  std::string content = fileBytes.substr(0, std::min(kUuidOffset, fileBytes.size()));
  if (fileBytes.size() > kUuidOffset + kUuidChars) content.append(fileBytes, kUuidOffset + kUuidChars, std::string::npos);
  return boost::uuids::to_string(generate(content.data(), content.size()));
}

void writeVdb(StagedOutput& out, const openvdb::GridCPtrVec& grids, const openvdb::MetaMap& meta) {
  openvdb::initialize();
  // Serialized in memory first (the compressed file, smaller than the grids it comes from), so
  // that OpenVDB's random UUID can be replaced by one derived from everything else in the file:
  // the same scene and settings give the same bytes, on any run and thread count.
  std::ostringstream buffer(std::ios::binary);
  CheckedVdbWriter().writeTo(buffer, grids, meta);
  if (!buffer) throw OutputError(out.path() + ": cannot serialize the grids in memory");
  std::string bytes = buffer.str();
  if (looksLikeUuid(bytes, kUuidOffset)) bytes.replace(kUuidOffset, kUuidChars, contentUuid(bytes));
  out.writeStream([&](std::ostream& os) { os.write(bytes.data(), std::streamsize(bytes.size())); });
}

void writeVdbFile(const std::string& path, const std::string& what, const openvdb::GridCPtrVec& grids,
                  const openvdb::MetaMap& meta) {
  StagedOutput out(path, what);
  writeVdb(out, grids, meta);
  out.commit();
}

void checkFiniteGrids(const BakeResult& result, const std::string& where) {
  const auto finiteFloat = [](float v) { return std::isfinite(v); };
  const auto finiteVec = [](const openvdb::Vec3f& v) {
    return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
  };
  struct Report {
    const char* name;
    uint64_t count;
    openvdb::Coord first;
    double voxelSize;
  };
  std::vector<Report> bad;
  auto check = [&](const auto& grid, const char* name, const auto& isFinite) {
    if (!grid) return;
    openvdb::Coord first;
    const uint64_t n = countNonFinite(*grid, isFinite, &first);
    if (n) bad.push_back({name, n, first, grid->voxelSize()[0]});
  };
  check(result.fluence, grids::kFluence, finiteFloat);
  check(result.fluenceRgb, grids::kFluenceRgb, finiteVec);
  check(result.flux, grids::kFlux, finiteVec);
  check(result.modelError, grids::kFluxModelError, finiteFloat);
  check(result.extinction, grids::kExtinction, finiteFloat);
  if (bad.empty()) return;
  std::ostringstream msg;
  msg.precision(6);
  const Report& r = bad.front();
  msg << where << ": the bake produced " << r.count << " non-finite (infinite or NaN) voxel value" << (r.count == 1 ? "" : "s")
      << " in the grid '" << r.name << "'";
  for (size_t i = 1; i < bad.size(); ++i) msg << (i + 1 == bad.size() ? " and " : ", ") << bad[i].count << " in '" << bad[i].name << "'";
  msg << ", the first at voxel (" << r.first.x() << ", " << r.first.y() << ", " << r.first.z() << "), world position ("
      << r.first.x() * r.voxelSize << ", " << r.first.y() * r.voxelSize << ", " << r.first.z() * r.voxelSize
      << "): the fluence there exceeds the range of a 32-bit float (about 3.4e38 W/m^2); lower the light intensities "
         "(/lights/*/intensity); nothing was written";
  throw InputError(msg.str());
}

void writeCausticsVdb(const BakeResult& result, const Scene& scene, const std::string& path) {
  StagedOutput out(path, "caustics grids");
  writeCausticsVdb(result, scene, out);
  out.commit();
}

openvdb::GridCPtrVec describedCausticGrids(const BakeResult& result) {
  openvdb::initialize();
  auto fluence = result.fluence->deepCopy();
  auto rgb = result.fluenceRgb->deepCopy();
  auto flux = result.flux->deepCopy();
  describeGrid(*fluence, grids::kFluence, "fluence rate: sum of beam flux densities, RGB band average");
  describeGrid(*rgb, grids::kFluenceRgb, "fluence rate per RGB band");
  rgb->setVectorType(openvdb::VEC_INVARIANT);
  describeGrid(*flux, grids::kFlux, "flux vector: sum of flux density times unit propagation direction");
  flux->setVectorType(openvdb::VEC_CONTRAVARIANT_RELATIVE);
  openvdb::GridCPtrVec grids{fluence, rgb, flux};
  if (result.modelError) {
    openvdb::FloatGrid::Ptr error = result.modelError->deepCopy();
    describeGrid(*error, grids::kFluxModelError,
                 "flux model error estimate: |wavefront - triangle-area| flux density, summed over beams");
    grids.push_back(error);
  }
  if (result.extinction) {
    openvdb::FloatGrid::Ptr extinction = result.extinction->deepCopy();
    describeGrid(*extinction, grids::kExtinction,
                 "extinction coefficient sigma_t the bake used (RGB band mean); per-band sigma_a, sigma_s and g in the "
                 "file's caustic_medium<i>_* metadata",
                 "1/m");
    grids.push_back(extinction);
  }
  return grids;
}

void writeCausticsVdb(const BakeResult& result, const Scene& scene, StagedOutput& out) {
  checkFiniteGrids(result, scene.sourcePath.empty() ? std::string("the scene") : scene.sourcePath);
  writeVdb(out, describedCausticGrids(result), causticsMetadata(result, scene));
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
    if (file.hasGrid(grids::kExtinction))
      result.extinction = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid(grids::kExtinction));
    file.close();
    if (!fluence || !rgb || !flux) throw InputError(FileLoc(path), "a caustics grid has the wrong value type");
    result.fluence = fluence;
    result.fluenceRgb = rgb;
    result.flux = flux;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(FileLoc(path), std::string("cannot read caustics grids: ") + e.what());
  }
  result.stats.voxelSize = result.fluence->voxelSize()[0];
  result.stats.activeVoxels = result.fluence->activeVoxelCount();
  return result;
}

}  // namespace caustic::bake
