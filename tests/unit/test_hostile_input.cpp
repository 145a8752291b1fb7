// Hostile input against the newer features (issue 31): density grid files that are cut short or
// empty, quadrature steps that would take forever, Sellmeier poles between the wavelengths the
// loader used to check, non-finite bake power, every input file recorded so that no output
// overwrites it.
#include "bake/bake_report.h"
#include "bake/spectral_response.h"
#include "scene/errors.h"
#include "scene/scene_json.h"
#include "scene/vdb_file_check.h"
#include "expect_contains.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>

namespace caustic {
namespace {

namespace fs = std::filesystem;

class HostileInput : public ::testing::Test {
 protected:
  void SetUp() override {
    openvdb::initialize();
    static int counter = 0;
    dir_ = fs::temp_directory_path() / ("caustic_hostile_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  // The message of the InputError parsing `text` as dir/scene.json throws ("" if none).
  std::string errorOf(const std::string& text) const {
    try {
      parseScene(text, path("scene.json"));
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  }
  // A density grid file: a 16^3 block of 0.5 (voxel size 0.05), or no active voxel.
  void writeDensity(const std::string& name, bool empty = false) const {
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setName("density");
    grid->setTransform(openvdb::math::Transform::createLinearTransform(0.05));
    if (!empty) grid->denseFill(openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(15)), 0.5f, true);
    openvdb::io::File(path(name)).write(openvdb::GridCPtrVec{grid});
  }
  fs::path dir_;
};

std::string fogScene(const std::string& density) {
  return R"({
  "version": 3,
  "lights": [{"name": "key", "position": [0.0, 0.0, 2.0], "intensity": 10.0}],
  "media": [{"name": "smoke", "sigma_s": 0.5, "density": )" + density + R"(}],
  "medium": "smoke",
  "materials": [{"name": "floor", "type": "diffuse", "albedo": [0.8, 0.8, 0.8]},
                {"name": "glass", "type": "dielectric", "dispersion": {"sellmeier": {"B": [1.03961212, 0.231792344, 1.01046945], "C": [0.00600069867, 0.0200179144, 103.560653]}}}],
  "shapes": [{"name": "floor", "type": "quad", "corner": [-2.0, -2.0, 0.0], "edge1": [4.0, 0.0, 0.0], "edge2": [0.0, 4.0, 0.0], "material": "floor"},
             {"name": "ball", "type": "sphere", "center": [0.0, 0.0, 1.0], "radius": 0.3, "material": "glass"}],
  "camera": {"eye": [0, -3, 1], "look_at": [0, 0, 1], "fov_y_degrees": 40, "width": 64, "height": 64},
  "bake": {"voxel_size": 0.05, "light_image_resolution": 16, "max_specular_events": 4}
})";
}

// Item 9: half of a density file used to take 24 s and 2 GB to be refused, with OpenVDB's message
// (a run of spaces, no file name); a grid with no active voxel gave "LinearSearchImpl does not
// supports empty grids". Both are refused at once, naming the file, the grid and the place.
TEST_F(HostileInput, TruncatedAndEmptyDensityFilesAreRefusedCheaply) {
  writeDensity("whole.vdb");
  EXPECT_EQ(errorOf(fogScene(R"({"file": "whole.vdb"})")), "");
  std::string bytes;
  {
    std::ifstream in(path("whole.vdb"), std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    bytes = s.str();
  }
  for (const std::size_t keep : {bytes.size() / 2, std::size_t(100), std::size_t(30), std::size_t(5)}) {
    std::ofstream(path("cut.vdb"), std::ios::binary) << bytes.substr(0, keep);
    const auto start = std::chrono::steady_clock::now();
    const std::string message = errorOf(fogScene(R"({"file": "cut.vdb"})"));
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_CONTAINS(message, path("scene.json") + ": /media/0/density/file: " + path("cut.vdb") + ": ");
    EXPECT_LT(seconds, 1.0) << keep << " bytes";
    EXPECT_EQ(message.find("  "), std::string::npos) << message;
    if (keep == bytes.size() / 2) {
      EXPECT_CONTAINS(message, "density grid file is truncated: grid 'density' ends at byte " + std::to_string(bytes.size()) +
                                   ", but the file has " + std::to_string(keep) + " bytes");
    }
  }
  writeDensity("empty.vdb", /*empty=*/true);
  EXPECT_CONTAINS(errorOf(fogScene(R"({"file": "empty.vdb"})")),
                  "/media/0/density/file: " + path("empty.vdb") + ": grid 'density' has no active voxel");
  // Not a regular file (a FIFO would block OpenVDB's open).
  ASSERT_EQ(::mkfifo(path("fifo.vdb").c_str(), 0600), 0);
  EXPECT_CONTAINS(errorOf(fogScene(R"({"file": "fifo.vdb"})")), path("fifo.vdb") + ": cannot open density grid file: is not a regular file");
}

// Item 10: a step of 1e-9 ran for minutes without progress. The grid is 0.8 * sqrt(3) = 1.386
// across: at most 1e5 steps means a step of at least 1.386e-5; the default (half a voxel) passes.
TEST_F(HostileInput, DensityStepsThatNeedTooManySamplesAreRefused) {
  writeDensity("whole.vdb");
  const std::string message = errorOf(fogScene(R"({"file": "whole.vdb", "step": 1e-9})"));
  EXPECT_CONTAINS(message, "/media/0/density/step: expected a step >= 1.38564e-05 (the density grid is 1.38564 across, and a "
                           "ray through it may take at most 100000 steps), got 1e-09");
  EXPECT_EQ(errorOf(fogScene(R"({"file": "whole.vdb", "step": 1.4e-5})")), "");
}

// A density scale of 1e300 was refused only after the bake, blaming the light intensities. The
// extinction the bake meets, sigma_t x density, is held to sigma_t's own range [0, 1e6] at load:
// here sigma_s 0.5 x density 0.5 x scale.
TEST_F(HostileInput, DensityScalesBeyondTheExtinctionRangeAreRefusedAtLoad) {
  writeDensity("whole.vdb");
  const std::string message = errorOf(fogScene(R"({"file": "whole.vdb", "scale": 1e300})"));
  EXPECT_CONTAINS(message, "/media/0/density/scale: expected a scale that keeps sigma_t x density in [0, 1e6]");
  EXPECT_CONTAINS(message, "2.5e+299");
  EXPECT_EQ(errorOf(fogScene(R"({"file": "whole.vdb", "scale": 4e6})")), "");  // 0.5 x 0.5 x 4e6 = 1e6: the edge
  EXPECT_NE(errorOf(fogScene(R"({"file": "whole.vdb", "scale": 4.1e6})")), "");
}

// Item 5: the index was checked every 5 nm, so a Sellmeier pole between the check points passed
// (the issue's B = [1.25, 1e-6, 0], C = [0, 0.191..., 0] puts it at 437.142857 nm) and the bake's
// beam power came out NaN with exit 0. Poles are found analytically; the bake's own wavelengths
// are checked; a non-finite power is refused.
TEST_F(HostileInput, DispersionPolesAndNonFinitePowerAreRefused) {
  writeDensity("whole.vdb");
  std::string text = fogScene(R"({"file": "whole.vdb"})");
  const std::string bk7 = R"("B": [1.03961212, 0.231792344, 1.01046945], "C": [0.00600069867, 0.0200179144, 103.560653])";
  const auto with = [&](const std::string& coefficients) {
    std::string t = text;
    return t.replace(t.find(bk7), bk7.size(), coefficients);
  };
  EXPECT_CONTAINS(errorOf(with(R"("B": [1.25, 1e-06, 0], "C": [0, 0.19109387755102042, 0])")),
                  "scene.json: /materials/1/dispersion/sellmeier/C/1: the Sellmeier term 2 (B = 1e-06) has a pole at "
                  "sqrt(C) = 437.142857 nm");
  // A pole just outside 360..830 nm still pushes the index out of [1, 10] at the range's end.
  EXPECT_CONTAINS(errorOf(with(R"("B": [1.0, 0.5, 0], "C": [0, 0.129, 0])")), "/materials/1/dispersion: the dispersion gives an index of");
  EXPECT_EQ(errorOf(text), "");

  // At the bake's samples: a model that is bad exactly at one of them (here through a scene built
  // by hand, where no loader checked it), named with the material's pointer and the wavelength.
  Scene scene = parseScene(text, path("s.json"));
  scene.materials[1].dispersion.sellmeierC = {0.0, 0.6 * 0.6, 0.0};  // a pole at 600 nm
  scene.materials[1].dispersion.sellmeierB = {1.25, 0.1, 0.0};
  scene.bake.wavelengthSamples = 6;  // 380, 460, 540, 620, 700, 780: the pole is between two
  EXPECT_NO_THROW(bake::checkDispersionAtSamples(scene));
  scene.bake.wavelengthSamples = 21;  // 380, 400, ..., 580, 600, ...: below 1 at 580 nm, infinite at 600 nm
  try {
    bake::checkDispersionAtSamples(scene);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), path("s.json") + ": /materials/1/dispersion: the dispersion gives an index of ");
    EXPECT_CONTAINS(e.what(), "an index of 0.908061821 at 580 nm, a wavelength the bake samples (21 samples over 380..780 nm)");
  }

  bake::BakeStats stats;
  stats.emittedPowerW = 10.0;
  stats.specularPowerW = 4.0;
  EXPECT_NO_THROW(bake::checkFinitePower(scene, stats));
  stats.specularPowerW = std::numeric_limits<double>::quiet_NaN();
  try {
    bake::checkFinitePower(scene, stats);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), path("s.json") + ": the bake's beam power is nan (10 W emitted)");
    EXPECT_CONTAINS(e.what(), "nothing was written");
  }
}

// Item 1: the loader records every file it read, so that main can refuse an output on any of them.
TEST_F(HostileInput, TheSceneRecordsEveryInputFile) {
  writeDensity("whole.vdb");
  std::ofstream(path("m.obj")) << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  std::string text = fogScene(R"({"file": "whole.vdb"})");
  const std::string ball = R"({"name": "ball", "type": "sphere", "center": [0.0, 0.0, 1.0], "radius": 0.3, "material": "glass"})";
  text.replace(text.find(ball), ball.size(), R"({"name": "tri", "type": "mesh", "file": "m.obj", "material": "floor"})");
  const Scene scene = parseScene(text, path("scene.json"));
  ASSERT_EQ(scene.inputFiles.size(), 3u);
  EXPECT_EQ(scene.inputFiles[0], path("scene.json"));
  EXPECT_EQ(fs::canonical(scene.inputFiles[1]), fs::canonical(path("whole.vdb")));
  EXPECT_EQ(fs::canonical(scene.inputFiles[2]), fs::canonical(path("m.obj")));
}

}  // namespace
}  // namespace caustic
