// Errors as data (issue 27, item 5): an InputError carries its place as a FileLoc value (file,
// JSON pointer or glTF path, line, column), formatted in one place (scene/errors.h); the readers
// throw it with the place filled in, and a file that a key names (a mesh, a density grid, a file
// refused by readInputFile) is placed at that key by the reader itself, not by a caller that
// catches and re-prefixes. Embree's errors, reported only through the device's error function,
// come out as ResourceErrors.
#include "scene/errors.h"
#include "scene/input_file.h"
#include "scene/mesh_obj.h"
#include "scene/ray_tracer.h"
#include "scene/scene_gltf.h"
#include "scene/scene_json.h"
#include "scene/voxel_index_range.h"

#include <embree3/rtcore.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

namespace caustic {
namespace {

namespace fs = std::filesystem;

TEST(FileLoc, FormatsEachKindOfPlace) {
  EXPECT_EQ(toString(FileLoc("scene.json", "/lights/0/intensity")), "scene.json: /lights/0/intensity");
  EXPECT_EQ(toString(FileLoc("bad.gltf", "/meshes/0/primitives/1/indices")), "bad.gltf: /meshes/0/primitives/1/indices");
  EXPECT_EQ(toString(FileLoc("scene.json", "", 3, 10)), "scene.json:3:10");
  EXPECT_EQ(toString(FileLoc("m.obj", "", 12)), "m.obj:12");
  EXPECT_EQ(toString(FileLoc("m.obj", "", 12, 3)), "m.obj:12:3");
  EXPECT_EQ(toString(FileLoc("", "", 12)), "line 12");
  EXPECT_EQ(toString(FileLoc("", "", 12, 3)), "line 12, column 3");
  EXPECT_EQ(toString(FileLoc("scene.json")), "scene.json");
  EXPECT_EQ(toString(FileLoc("", "--voxel-size")), "--voxel-size");
  EXPECT_EQ(toString(FileLoc()), "");
  EXPECT_TRUE(FileLoc().empty());
  EXPECT_FALSE(FileLoc("", "", 1).empty());
}

TEST(InputErrorValue, KeepsPlaceAndMessageApart) {
  const InputError e(FileLoc("scene.json", "/lights/0/intensity"), "expected a number >= 0, got -3");
  EXPECT_STREQ(e.what(), "scene.json: /lights/0/intensity: expected a number >= 0, got -3");
  EXPECT_EQ(e.loc().file, "scene.json");
  EXPECT_EQ(e.loc().pointer, "/lights/0/intensity");
  EXPECT_EQ(e.message(), "expected a number >= 0, got -3");
  EXPECT_TRUE(e.namedAt().empty());

  // A file a key names, with a heading that names the file: the place inside it drops the file.
  const InputError mesh(FileLoc("s.json", "/shapes/0/file"), "cannot read mesh 'm.obj' (resolved to /d/m.obj)",
                        FileLoc("/d/m.obj", "", 3), "bad coordinate");
  EXPECT_STREQ(mesh.what(), "s.json: /shapes/0/file: cannot read mesh 'm.obj' (resolved to /d/m.obj): line 3: bad coordinate");
  // Without a heading the file stays.
  const InputError grid(FileLoc("s.json", "/media/0/density/file"), "", FileLoc("/d/fog.vdb"), "no grid named 'density'");
  EXPECT_STREQ(grid.what(), "s.json: /media/0/density/file: /d/fog.vdb: no grid named 'density'");
  // A file named on the command line: its heading follows it.
  const InputError top(FileLoc(), "cannot open scene file", FileLoc("s.json"), "No such file or directory");
  EXPECT_STREQ(top.what(), "s.json: cannot open scene file: No such file or directory");
  // No place at all.
  EXPECT_STREQ(InputError("--exposure must be a finite number of stops").what(), "--exposure must be a finite number of stops");
}

TEST(InputErrorValue, SceneJsonErrorsCarryFileAndPointer) {
  try {
    parseScene(R"({"version": 1, "lights": [{"name": "key", "position": [0, 0, 5], "intensity": -3}]})", "scene.json");
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.loc().file, "scene.json");
    EXPECT_EQ(e.loc().pointer, "/lights/0/intensity");
    EXPECT_EQ(e.loc().line, 0);
    EXPECT_EQ(std::string(e.what()), "scene.json: /lights/0/intensity: " + e.message());
  }
  // Malformed JSON: the line and column.
  try {
    parseScene("{\n  \"version\": 1\n  \"lights\": []\n}", "bad.json");
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.loc().file, "bad.json");
    EXPECT_EQ(e.loc().pointer, "");
    EXPECT_EQ(e.loc().line, 3);
    EXPECT_EQ(e.loc().column, 10);
    EXPECT_EQ(e.message().rfind("malformed JSON: syntax error while parsing object", 0), 0u) << e.message();
    EXPECT_EQ(std::string(e.what()), "bad.json:3:10: " + e.message());
  }
}

TEST(InputErrorValue, GltfErrorsCarryFileAndPath) {
  try {
    parseGltfScene(R"({"asset": {"version": "2.0"}, "extensionsRequired": ["KHR_draco_mesh_compression"]})", "bad.gltf");
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.loc().file, "bad.gltf");
    EXPECT_EQ(e.loc().pointer, "/extensionsRequired/0");
    EXPECT_EQ(std::string(e.what()), "bad.gltf: /extensionsRequired/0: " + e.message());
  }
}

class FileErrors : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("caustic_errors_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
                                        "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p.string(), std::ios::binary) << text;
    return p;
  }
  std::string sceneWithMesh(const std::string& file) {
    return R"({"version": 1, "lights": [{"name": "key", "position": [0, 0, 5], "intensity": 100}],
      "materials": [{"name": "floor", "type": "diffuse", "albedo": [0.5, 0.5, 0.5]}],
      "shapes": [{"type": "mesh", "material": "floor", "file": ")" +
           file + R"("}], "bake": {"voxel_size": 0.05}})";
  }
  fs::path dir_;
};

// A bad OBJ line: placed at the scene's key and at the line in the OBJ file, both as values.
TEST_F(FileErrors, ObjLineErrorCarriesSceneKeyAndLine) {
  const fs::path obj = write("nan.obj", "v 0 0 0\nv 1 0 0\nv nan 0.5 0.5\nf 1 2 3\n");
  const std::string scenePath = (dir_ / "scene.json").string();
  const std::string resolved = fs::absolute(obj).lexically_normal().string();
  try {
    parseScene(sceneWithMesh("nan.obj"), scenePath);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.namedAt().file, scenePath);
    EXPECT_EQ(e.namedAt().pointer, "/shapes/0/file");
    EXPECT_EQ(e.heading(), "cannot read mesh 'nan.obj' (resolved to " + resolved + ")");
    EXPECT_EQ(e.loc().file, resolved);
    EXPECT_EQ(e.loc().line, 3);
    EXPECT_EQ(e.message(), "vertex position coordinate 'nan' is not a finite decimal number (such as 0.5 or -1.2e3)");
    EXPECT_EQ(std::string(e.what()), scenePath + ": /shapes/0/file: cannot read mesh 'nan.obj' (resolved to " + resolved +
                                         "): line 3: " + e.message());
  }
  // Loaded on its own, the error is placed at the file and line.
  try {
    loadObjMesh(obj.string());
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_TRUE(e.namedAt().empty());
    EXPECT_EQ(e.loc().line, 3);
    EXPECT_EQ(std::string(e.what()), obj.string() + ":3: " + e.message());
  }
}

// A missing mesh: readInputFile places the refusal at the key that names the file.
TEST_F(FileErrors, MissingMeshIsPlacedAtTheKey) {
  const std::string scenePath = (dir_ / "scene.json").string();
  const std::string resolved = fs::absolute(dir_ / "missing.obj").lexically_normal().string();
  try {
    parseScene(sceneWithMesh("missing.obj"), scenePath);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.namedAt().file, scenePath);
    EXPECT_EQ(e.namedAt().pointer, "/shapes/0/file");
    EXPECT_EQ(e.heading(), "cannot open mesh 'missing.obj' (resolved to " + resolved + ")");
    EXPECT_EQ(e.loc().file, resolved);
    EXPECT_EQ(e.loc().line, 0);
    EXPECT_EQ(e.message(), "No such file or directory");
  }
  // A scene file named on the command line.
  try {
    loadScene((dir_ / "none.json").string());
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_TRUE(e.namedAt().empty());
    EXPECT_EQ(e.loc().file, (dir_ / "none.json").string());
    EXPECT_EQ(e.heading(), "cannot open scene file");
    EXPECT_EQ(std::string(e.what()), (dir_ / "none.json").string() + ": cannot open scene file: No such file or directory");
  }
  // readInputFile without a naming: the reason at the file.
  const fs::path small = write("small.txt", "0123456789");
  try {
    readInputFile(small.string(), 9, "test files");
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.loc().file, small.string());
    EXPECT_EQ(e.message(), "is 10 bytes, over the 9 bytes limit for test files");
  }
}

// A density grid file the scene names: placed at its key, and at the file.
TEST_F(FileErrors, DensityFileIsPlacedAtTheKeyAndTheFile) {
  const std::string scenePath = (dir_ / "scene.json").string();
  const std::string text = R"({"version": 3, "lights": [{"name": "key", "position": [0, 0, 5], "intensity": 100}],
    "materials": [{"name": "floor", "type": "diffuse", "albedo": [0.5, 0.5, 0.5]}],
    "media": [{"name": "smoke", "sigma_s": 0.5, "density": {"file": "none.vdb"}}],
    "shapes": [], "bake": {"voxel_size": 0.05}})";
  try {
    parseScene(text, scenePath);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.namedAt().file, scenePath);
    EXPECT_EQ(e.namedAt().pointer, "/media/0/density/file");
    EXPECT_EQ(e.loc().file, (dir_ / "none.vdb").lexically_normal().string());
    EXPECT_EQ(e.message().rfind("cannot open density grid file: ", 0), 0u) << e.message();
    EXPECT_EQ(std::string(e.what()), scenePath + ": /media/0/density/file: " + e.loc().file + ": " + e.message());
  }
}

TEST(VoxelIndexRange, OneCheckForEveryCaller) {
  const Bounds b{Vec3(-1.0, 0.0, 0.0), Vec3(2.0, 0.5, 0.0)};
  EXPECT_EQ(voxelIndexReach(b), 2.0);
  EXPECT_TRUE(voxelIndicesFit(b, 2.0 / kMaxVoxelIndex));
  EXPECT_FALSE(voxelIndicesFit(b, 1.9 / kMaxVoxelIndex));
  EXPECT_FALSE(voxelIndicesFit(b, std::nan("")));
  EXPECT_FALSE(voxelIndicesFit(b, 0.0));
}

// Embree reports an error only through the device's error function: an invalid argument on the
// device RayTracer uses becomes a ResourceError naming the step, Embree's code and its message.
TEST(EmbreeErrors, DeviceErrorsAreThrown) {
  EmbreeDevice device;
  EXPECT_NO_THROW(device.throwIfFailed("doing nothing"));
  RTCGeometry geometry = rtcNewGeometry(device.get(), RTCGeometryType(12345));  // no such geometry type
  EXPECT_EQ(geometry, nullptr);
  try {
    device.throwIfFailed("making a geometry");
    ADD_FAILURE() << "Embree's error was not reported";
  } catch (const ResourceError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("Embree failed while making a geometry: RTC_ERROR_", 0), 0u) << what;
  }
  // Another invalid call (an unknown device property) is reported too.
  rtcSetDeviceProperty(device.get(), RTCDeviceProperty(999999), 1);
  try {
    device.throwIfFailed("again");
    ADD_FAILURE() << "Embree's error was not kept";
  } catch (const ResourceError& e) {
    EXPECT_NE(std::string(e.what()).find(": RTC_ERROR_"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace caustic
