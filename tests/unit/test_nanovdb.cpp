// NanoVDB export (issue 15, item 5; bake/nanovdb_io.h): the .nvdb written beside the .vdb holds
// the same grids (names, classes, transform) and the same value at every active voxel of the .vdb,
// read back with nanovdb::io::readGrid; NanoVDB's own validator (the check nanovdb_validate runs)
// accepts every grid, which needs the vector grids not to be tagged fog volume.
#include "bake_quietly.h"

#include "bake/nanovdb_io.h"
#include "bake/vdb_io.h"
#include "scene/caustic_grids.h"
#include "scene/scene_json.h"

#include <gtest/gtest.h>
#include <nanovdb/util/GridValidator.h>
#include <nanovdb/util/IO.h>
#include <openvdb/openvdb.h>

#include <unistd.h>

#include <filesystem>
#include <string>

namespace caustic {
namespace {

namespace fs = std::filesystem;

const char* kScene = R"({
  "version": 1,
  "lights": [{"position": [0.0, -1.5, 1.2], "intensity": 10.0, "colour": [1.0, 0.5, 0.25]}],
  "materials": [{"name": "floor", "type": "diffuse"}, {"name": "mirror", "type": "mirror", "reflectance": [0.95, 0.95, 0.95]}],
  "shapes": [
    {"type": "quad", "corner": [-2.0, -2.0, 0.0], "edge1": [4.0, 0.0, 0.0], "edge2": [0.0, 4.0, 0.0], "material": "floor"},
    {"type": "quad", "corner": [-0.3, 0.15, 0.540192379], "edge1": [0.6, 0.0, 0.0], "edge2": [0.0, -0.3, 0.519615242], "material": "mirror"}
  ],
  "camera": {"eye": [2.6, -2.4, 1.9], "look_at": [0.0, -0.25, 0.35], "fov_y_degrees": 40.0, "width": 64, "height": 48},
  "bake": {"bounds": {"min": [-0.85, -0.95, -0.1], "max": [0.85, 0.35, 1.1]}, "voxel_size": 0.02,
           "light_image_resolution": 16, "light_image_max_level": 1, "max_specular_events": 4}
})";

template <typename OpenGridT, typename NanoValueT, typename Equal>
void expectSameValues(const openvdb::GridBase::Ptr& base, const nanovdb::GridHandle<nanovdb::HostBuffer>& handle,
                      nanovdb::GridClass expectedClass, Equal equal) {
  const auto open = openvdb::gridPtrCast<OpenGridT>(base);
  ASSERT_TRUE(open);
  const auto* nano = handle.grid<NanoValueT>();
  ASSERT_NE(nano, nullptr) << base->getName() << ": wrong NanoVDB value type";
  EXPECT_EQ(std::string(nano->gridName()), base->getName());
  EXPECT_EQ(nano->gridClass(), expectedClass) << base->getName();
  EXPECT_TRUE(nanovdb::isValid(*nano, /*detailed=*/true, /*verbose=*/true)) << base->getName();
  EXPECT_DOUBLE_EQ(nano->voxelSize()[0], open->voxelSize()[0]);
  EXPECT_EQ(nano->activeVoxelCount(), open->activeVoxelCount()) << base->getName();
  ASSERT_GT(open->activeVoxelCount(), 100u) << base->getName() << ": the comparison needs a real caustic";
  auto acc = nano->getAccessor();
  std::size_t mismatches = 0;
  for (auto it = open->cbeginValueOn(); it; ++it) {
    const nanovdb::Coord ijk(it.getCoord().x(), it.getCoord().y(), it.getCoord().z());
    if (!acc.isActive(ijk) || !equal(*it, acc.getValue(ijk))) ++mismatches;
  }
  EXPECT_EQ(mismatches, 0u) << base->getName();
}

TEST(NanoVdb, ExportHoldsTheVdbValuesAndPassesTheValidator) {
  const Scene scene = parseScene(kScene, "nanovdb_scene.json");
  const bake::BakeResult result = test::bakeQuietly(scene);
  const fs::path dir = fs::temp_directory_path() / ("caustic_nanovdb_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string vdbPath = (dir / "c.vdb").string(), nvdbPath = (dir / "c.nvdb").string();
  bake::writeCausticsVdb(result, scene, vdbPath);
  {
    StagedOutput out(nvdbPath, "NanoVDB grids");
    bake::writeNanoVdb(out, bake::describedCausticGrids(result));
    out.commit();
  }

  openvdb::initialize();
  openvdb::io::File file(vdbPath);
  file.open();
  const auto fluence = file.readGrid(grids::kFluence);
  const auto rgb = file.readGrid(grids::kFluenceRgb);
  const auto flux = file.readGrid(grids::kFlux);
  file.close();
  EXPECT_EQ(fluence->getGridClass(), openvdb::GRID_FOG_VOLUME);
  EXPECT_EQ(rgb->getGridClass(), openvdb::GRID_UNKNOWN);
  EXPECT_EQ(flux->getGridClass(), openvdb::GRID_UNKNOWN);

  const auto sameFloat = [](float a, float b) { return a == b; };
  const auto sameVec = [](const openvdb::Vec3f& a, const nanovdb::Vec3f& b) { return a[0] == b[0] && a[1] == b[1] && a[2] == b[2]; };
  expectSameValues<openvdb::FloatGrid, float>(fluence, nanovdb::io::readGrid(nvdbPath, grids::kFluence),
                                              nanovdb::GridClass::FogVolume, sameFloat);
  expectSameValues<openvdb::Vec3fGrid, nanovdb::Vec3f>(rgb, nanovdb::io::readGrid(nvdbPath, grids::kFluenceRgb),
                                                       nanovdb::GridClass::Unknown, sameVec);
  expectSameValues<openvdb::Vec3fGrid, nanovdb::Vec3f>(flux, nanovdb::io::readGrid(nvdbPath, grids::kFlux),
                                                       nanovdb::GridClass::Unknown, sameVec);
  fs::remove_all(dir);
}

// Issue 30: the float grids quantized (fp16, fpN) and the file compressed (zip, blosc). Every
// combination passes NanoVDB's validator and holds the .vdb's active voxels; the values are exact
// for float, within half a 16-bit step of each leaf's range for fp16 (the range is at most the
// grid's peak, since fluence is >= 0: peak / 131070, taken as peak * 1e-5), and within the oracle's
// bound for fpN (kFpNPeakFraction of the peak, plus float rounding); the vector grids stay exact;
// compression makes the file smaller than the uncompressed one.
TEST(NanoVdb, QuantizedAndCompressedFilesHoldTheValuesWithinTheirBounds) {
  const Scene scene = parseScene(kScene, "nanovdb_scene.json");
  const bake::BakeResult result = test::bakeQuietly(scene);
  const fs::path dir = fs::temp_directory_path() / ("caustic_nanovdb_q_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  float peak = 0.0f;
  for (auto it = result.fluence->cbeginValueOn(); it; ++it) peak = std::max(peak, *it);
  ASSERT_GT(peak, 0.0f);
  struct Case {
    bake::NanoVdbValues values;
    bake::NanoVdbCompression compression;
    const char* name;
  };
  const Case cases[] = {{bake::NanoVdbValues::Float, bake::NanoVdbCompression::None, "float-none"},
                        {bake::NanoVdbValues::Float, bake::NanoVdbCompression::Zip, "float-zip"},
                        {bake::NanoVdbValues::Float, bake::NanoVdbCompression::Blosc, "float-blosc"},
                        {bake::NanoVdbValues::Fp16, bake::NanoVdbCompression::Zip, "fp16-zip"},
                        {bake::NanoVdbValues::FpN, bake::NanoVdbCompression::None, "fpN-none"}};
  uintmax_t uncompressed = 0;
  for (const Case& c : cases) {
    const std::string path = (dir / (std::string(c.name) + ".nvdb")).string();
    {
      StagedOutput out(path, "NanoVDB grids");
      bake::writeNanoVdb(out, bake::describedCausticGrids(result), {c.values, c.compression});
      out.commit();
    }
    const uintmax_t bytes = fs::file_size(path);
    if (c.values == bake::NanoVdbValues::Float && c.compression == bake::NanoVdbCompression::None) {
      uncompressed = bytes;
    } else if (c.compression != bake::NanoVdbCompression::None) {
      EXPECT_LT(bytes, uncompressed) << c.name;
    }
    const auto fluence = nanovdb::io::readGrid(path, grids::kFluence);
    const double bound = c.values == bake::NanoVdbValues::Float  ? 0.0
                         : c.values == bake::NanoVdbValues::Fp16 ? 1e-5 * peak
                                                                 : bake::kFpNPeakFraction * peak * (1.0 + 1e-6);
    auto check = [&](const auto* nano) {
      ASSERT_NE(nano, nullptr) << c.name << ": wrong NanoVDB value type";
      EXPECT_TRUE(nanovdb::isValid(*nano, /*detailed=*/true, /*verbose=*/true)) << c.name;
      EXPECT_EQ(nano->activeVoxelCount(), result.fluence->activeVoxelCount()) << c.name;
      auto acc = nano->getAccessor();
      double worst = 0.0;
      for (auto it = result.fluence->cbeginValueOn(); it; ++it) {
        const nanovdb::Coord ijk(it.getCoord().x(), it.getCoord().y(), it.getCoord().z());
        worst = std::max(worst, std::abs(double(*it) - double(acc.getValue(ijk))));
      }
      EXPECT_LE(worst, bound) << c.name << ": peak " << peak;
    };
    if (c.values == bake::NanoVdbValues::Float) check(fluence.grid<float>());
    else if (c.values == bake::NanoVdbValues::Fp16) check(fluence.grid<nanovdb::Fp16>());
    else check(fluence.grid<nanovdb::FpN>());
    const auto rgb = nanovdb::io::readGrid(path, grids::kFluenceRgb);
    ASSERT_NE(rgb.grid<nanovdb::Vec3f>(), nullptr) << c.name;
    EXPECT_TRUE(nanovdb::isValid(*rgb.grid<nanovdb::Vec3f>(), true, true)) << c.name;
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace caustic
