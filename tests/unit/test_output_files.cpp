// Output files (issue 12; scene/atomic_write.h, bake/vdb_io.h): a failed write (a full disk, a
// file-size limit, a writer that throws) leaves the old file byte for byte and no temporary file;
// the target is touched only by commit(); the checked .vdb writer makes the same file as
// openvdb::io::File; grids holding an infinity or a NaN are refused before anything is written;
// output paths are checked before any work.
#include "bake/baker.h"
#include "bake/vdb_io.h"
#include "scene/atomic_write.h"
#include "scene/errors.h"
#include "expect_contains.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <string>

namespace caustic {
namespace {

namespace fs = std::filesystem;

class OutputFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    static int counter = 0;
    dir_ = fs::temp_directory_path() / ("caustic_output_files_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  static std::string read(const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
  }
  static void put(const std::string& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }
  std::set<std::string> entries() const {
    std::set<std::string> names;
    for (const auto& e : fs::directory_iterator(dir_)) names.insert(e.path().filename().string());
    return names;
  }
  fs::path dir_;
};

bake::BakeResult oneVoxel(float value, openvdb::Vec3f flux = openvdb::Vec3f(0.0f)) {
  openvdb::initialize();
  bake::BakeResult r;
  const auto transform = openvdb::math::Transform::createLinearTransform(0.1);
  r.fluence = openvdb::FloatGrid::create(0.0f);
  r.fluence->tree().setValue(openvdb::Coord(1, 2, 3), value);
  r.fluenceRgb = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
  r.fluenceRgb->tree().setValue(openvdb::Coord(1, 2, 3), openvdb::Vec3f(value));
  r.flux = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
  r.flux->tree().setValue(openvdb::Coord(-4, 0, 0), flux);
  for (openvdb::GridBase* g : {static_cast<openvdb::GridBase*>(r.fluence.get()),
                               static_cast<openvdb::GridBase*>(r.fluenceRgb.get()),
                               static_cast<openvdb::GridBase*>(r.flux.get())})
    g->setTransform(transform);
  r.fluence->setName("fluence");
  r.fluenceRgb->setName("fluence_rgb");
  r.flux->setName("flux");
  r.stats.voxelSize = 0.1;
  return r;
}

Scene namedScene() {
  Scene scene;
  scene.sourcePath = "scene.json";
  scene.bake.voxelSize = 0.1;
  return scene;
}

TEST_F(OutputFiles, NonFiniteGridsAreRefusedBeforeAnythingIsWritten) {
  const std::string old = path("old.vdb");
  put(old, "an old file");
  try {
    bake::writeCausticsVdb(oneVoxel(std::numeric_limits<float>::infinity()), namedScene(), old);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), "scene.json: the bake produced 1 non-finite (infinite or NaN) voxel value in the grid "
                              "'fluence' and 1 in 'fluence_rgb', the first at voxel (1, 2, 3), world position (0.1, 0.2, 0.3)");
    EXPECT_CONTAINS(e.what(), "lower the light intensities (/lights/*/intensity); nothing was written");
  }
  const float nan = std::numeric_limits<float>::quiet_NaN();
  try {
    bake::writeCausticsVdb(oneVoxel(1.0f, openvdb::Vec3f(0.0f, nan, 0.0f)), namedScene(), old);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), "1 non-finite (infinite or NaN) voxel value in the grid 'flux', the first at voxel (-4, 0, 0)");
  }
  EXPECT_EQ(read(old), "an old file");
  EXPECT_EQ(entries(), std::set<std::string>{"old.vdb"});

  // Finite grids replace the file, and read back.
  bake::writeCausticsVdb(oneVoxel(2.5f), namedScene(), old);
  const bake::BakeResult back = bake::readCausticsVdb(old);
  EXPECT_EQ(back.fluence->tree().getValue(openvdb::Coord(1, 2, 3)), 2.5f);
  EXPECT_EQ(entries(), std::set<std::string>{"old.vdb"});
}

TEST_F(OutputFiles, CheckedVdbWriterMakesTheFileOpenVdbMakes) {
  const bake::BakeResult r = oneVoxel(7.0f, openvdb::Vec3f(1, 2, 3));
  openvdb::MetaMap meta;
  meta.insertMeta("caustic_test", openvdb::StringMetadata("yes"));
  const openvdb::GridCPtrVec grids{r.fluence, r.fluenceRgb, r.flux};
  bake::writeVdbFile(path("checked.vdb"), "test grids", grids, meta);
  openvdb::io::File(path("openvdb.vdb")).write(grids, meta);
  EXPECT_EQ(fs::file_size(path("checked.vdb")), fs::file_size(path("openvdb.vdb")));
  // Equal but for the random file UUID (36 characters of the header).
  const std::string a = read(path("checked.vdb")), b = read(path("openvdb.vdb"));
  ASSERT_EQ(a.size(), b.size());
  std::size_t differing = 0;
  for (std::size_t i = 0; i < a.size(); ++i) differing += a[i] != b[i];
  EXPECT_LE(differing, 36u);

  openvdb::io::File file(path("checked.vdb"));
  file.open();
  EXPECT_EQ((*file.getMetadata())["caustic_test"]->str(), "yes");
  const auto flux = openvdb::gridPtrCast<openvdb::Vec3fGrid>(file.readGrid(r.flux->getName()));
  file.close();
  ASSERT_TRUE(flux);
  EXPECT_EQ(flux->tree().getValue(openvdb::Coord(-4, 0, 0)), openvdb::Vec3f(1, 2, 3));
}

TEST_F(OutputFiles, TheTargetIsTouchedOnlyByCommit) {
  const std::string old = path("out.json");
  put(old, "old");
  {
    StagedOutput staged(old, "test output");
    staged.writeStream([](std::ostream& out) { out << "new"; });
    EXPECT_EQ(read(old), "old");
    EXPECT_EQ(read(staged.temporaryPath()), "new");
    EXPECT_EQ(fs::path(staged.temporaryPath()).parent_path(), dir_);
    EXPECT_EQ(fs::path(staged.temporaryPath()).extension(), ".json");
  }  // not committed: the temporary file goes, the target stays
  EXPECT_EQ(read(old), "old");
  EXPECT_EQ(entries(), std::set<std::string>{"out.json"});

  StagedOutput a(old, "test output"), b(path("side.txt"), "side output");
  a.writeStream([](std::ostream& out) { out << "new"; });
  b.writeFile([](const std::string& temp) { std::ofstream(temp) << "side"; });
  commitAll({&a, &b});
  EXPECT_EQ(read(old), "new");
  EXPECT_EQ(read(path("side.txt")), "side");
  EXPECT_EQ(entries(), (std::set<std::string>{"out.json", "side.txt"}));

  // A writer that throws, or a file writer that writes nothing: the old file stays, no temporary file.
  try {
    writeStreamAtomically(old, "test output", [](std::ostream& out) {
      out << "partial";
      throw std::runtime_error("the writer gave up");
    });
    ADD_FAILURE() << "no OutputError";
  } catch (const OutputError& e) {
    EXPECT_CONTAINS(e.what(), old + ": cannot write test output: the writer gave up");
  }
  EXPECT_THROW(writeAtomically(old, "test output", [](const std::string&) {}), OutputError);
  EXPECT_EQ(read(old), "new");
  EXPECT_EQ(entries(), (std::set<std::string>{"out.json", "side.txt"}));
}

// A file-size limit makes writes fail with EFBIG, as a full disk fails them with ENOSPC: the error
// names the path and the reason, and the old file stays.
TEST_F(OutputFiles, AFailedWriteKeepsTheOldFile) {
  const std::string old = path("big.vdb");
  put(old, "old grids");
  rememberTemporaryFile("");  // installs the handlers: SIGXFSZ is ignored, the write sees EFBIG
  rlimit saved{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &saved), 0);
  rlimit limited = saved;
  limited.rlim_cur = 4096;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &limited), 0);
  std::string message;
  try {
    writeStreamAtomically(old, "caustics grids", [](std::ostream& out) {
      const std::string block(1 << 16, 'x');
      for (int i = 0; i < 16; ++i) out.write(block.data(), std::streamsize(block.size()));
    });
  } catch (const OutputError& e) {
    message = e.what();
  }
  // A .vdb through the checked writer, too.
  std::string vdbMessage;
  try {
    bake::BakeResult big = oneVoxel(1.0f);
    auto acc = big.fluence->getAccessor();
    uint32_t state = 12345;  // incompressible values, so that the file is well past the limit
    for (int i = 0; i < 32; ++i)
      for (int j = 0; j < 32; ++j)
        for (int k = 0; k < 32; ++k) {
          state = state * 1664525u + 1013904223u;
          acc.setValue(openvdb::Coord(i, j, k), float(state >> 8));
        }
    bake::writeCausticsVdb(big, namedScene(), old);
  } catch (const OutputError& e) {
    vdbMessage = e.what();
  }
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &saved), 0);
  EXPECT_CONTAINS(message, old + ": cannot write caustics grids: " + std::strerror(EFBIG));
  EXPECT_CONTAINS(vdbMessage, old + ": cannot write caustics grids: " + std::strerror(EFBIG));
  EXPECT_EQ(read(old), "old grids");
  EXPECT_EQ(entries(), std::set<std::string>{"big.vdb"});
}

TEST_F(OutputFiles, OutputPathsAreCheckedBeforeAnyWork) {
  const std::string a = path("a.vdb"), b = path("b.json");
  put(a, "a");
  EXPECT_NO_THROW(checkOutputPaths({{"-o", a}, {"--stats", b}}, {path("scene.json")}));
  auto messageOf = [](const std::vector<PlannedOutput>& outputs, const std::vector<std::string>& inputs = {}) {
    try {
      checkOutputPaths(outputs, inputs);
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_CONTAINS(messageOf({{"-o", a}, {"--stats", a}}), a + ": -o and --stats name the same file");
  EXPECT_THROW(checkOutputPaths({{"-o", a}, {"--stats", a}}), InputError);
  EXPECT_CONTAINS(messageOf({{"-o", a}, {"--stats", (dir_ / "." / "a.vdb").string()}}), "name the same file");
  fs::create_hard_link(a, path("hard.vdb"));
  EXPECT_CONTAINS(messageOf({{"-o", a}, {"--stats", path("hard.vdb")}}), "-o and --stats name the same file");
  fs::create_symlink(a, path("soft.vdb"));
  EXPECT_CONTAINS(messageOf({{"-o", path("soft.vdb")}, {"--stats", a}}), "-o and --stats name the same file");
  EXPECT_CONTAINS(messageOf({{"-o", a}}, {path("hard.vdb")}), a + ": -o would overwrite the input file");
  EXPECT_CONTAINS(messageOf({{"-o", path("nodir/x.vdb")}}), "x.vdb: cannot write: folder '" + path("nodir") + "' does not exist");
  EXPECT_THROW(checkOutputPaths({{"-o", path("nodir/x.vdb")}}), OutputError);
  EXPECT_CONTAINS(messageOf({{"-o", dir_.string()}}), ": cannot write: a folder of that name exists");
  EXPECT_CONTAINS(messageOf({{"-o", path("a.vdb/x")}}), "is not a folder");
  EXPECT_CONTAINS(messageOf({{"-o", ""}}), "-o: the output path is empty");
  EXPECT_CONTAINS(messageOf({{"--stats", "/dev/null"}}), "/dev/null: cannot write: it exists and is not a regular file");
  // A symbolic link is kept: the write replaces its target.
  EXPECT_EQ(outputTarget(path("soft.vdb")), fs::canonical(a).string());
  writeStreamAtomically(path("soft.vdb"), "test", [](std::ostream& out) { out << "through the link"; });
  EXPECT_TRUE(fs::is_symlink(path("soft.vdb")));
  EXPECT_EQ(read(a), "through the link");
}

// Issue 31, item 2: the outputs of a run are renamed into place all or none. A destination that
// became a folder while the run wrote its temporary files is found before the first rename: the
// old main output stays byte for byte, and neither a temporary nor a backup file is left.
TEST_F(OutputFiles, EveryOutputIsReplacedOrNone) {
  const std::string vdb = path("out.vdb"), lightmap = path("lm.exr");
  put(vdb, "old grids");
  {
    StagedOutput a(vdb, "caustics grids"), b(lightmap, "lightmap of floor");
    a.writeStream([](std::ostream& out) { out << "new grids"; });
    b.writeStream([](std::ostream& out) { out << "new lightmap"; });
    fs::create_directory(lightmap);  // while the bake ran
    std::string message;
    try {
      commitAll({&a, &b});
    } catch (const OutputError& e) {
      message = e.what();
    }
    EXPECT_CONTAINS(message, lightmap + ": cannot write lightmap of floor: a folder of that name exists");
    EXPECT_EQ(read(vdb), "old grids");
  }
  EXPECT_EQ(entries(), (std::set<std::string>{"out.vdb", "lm.exr"}));
  fs::remove(lightmap);

  // All succeed: both replaced, the old file's hidden backup removed.
  StagedOutput a(vdb, "caustics grids"), b(lightmap, "lightmap of floor");
  a.writeStream([](std::ostream& out) { out << "new grids"; });
  b.writeStream([](std::ostream& out) { out << "new lightmap"; });
  commitAll({&a, &b});
  EXPECT_EQ(read(vdb), "new grids");
  EXPECT_EQ(read(lightmap), "new lightmap");
  EXPECT_EQ(entries(), (std::set<std::string>{"out.vdb", "lm.exr"}));
}

// Issue 31, item 2, the rollback itself: a destination that changes after the checks (here: the
// second output's path becomes a folder once the first output has been renamed into place) makes
// the second rename fail, and the first output is put back as it was: its old file where it had
// one, no file where it had none; no backup or temporary file is left, and the error says so.
TEST_F(OutputFiles, AFailedRenamePutsBackTheOutputsRenamedBeforeIt) {
  const std::string vdb = path("out.vdb"), fresh = path("new.nvdb"), lightmap = path("lm.exr");
  put(vdb, "old grids");
  {
    StagedOutput a(vdb, "caustics grids"), n(fresh, "NanoVDB grids"), b(lightmap, "lightmap of floor");
    a.writeStream([](std::ostream& out) { out << "new grids"; });
    n.writeStream([](std::ostream& out) { out << "new nano"; });
    b.writeStream([](std::ostream& out) { out << "new lightmap"; });
    std::vector<std::string> seen;
    std::string message;
    try {
      commitAll({&a, &n, &b}, [&](size_t index) {
        if (index == 2) {
          seen.push_back(read(vdb));
          seen.push_back(read(fresh));
          fs::create_directory(lightmap);  // between the checks and its rename
        }
      });
    } catch (const OutputError& e) {
      message = e.what();
    }
    // The first two were renamed into place before the failure ...
    EXPECT_EQ(seen, (std::vector<std::string>{"new grids", "new nano"}));
    EXPECT_CONTAINS(message, lightmap);
    EXPECT_CONTAINS(message, "the outputs replaced before it were put back as they were");
    // ... and put back: the old file, and no file where there was none.
    EXPECT_EQ(read(vdb), "old grids");
    EXPECT_FALSE(fs::exists(fresh));
  }
  EXPECT_EQ(entries(), (std::set<std::string>{"out.vdb", "lm.exr"}));
}

// The README: "An output path that is a symbolic link keeps the link and replaces its target", also
// when the target does not exist yet (a dangling link used to be replaced by a file).
TEST_F(OutputFiles, ADanglingSymbolicLinkIsKeptAndItsTargetWritten) {
  fs::create_directory(path("real"));
  fs::create_symlink("real/grids.nvdb", path("link.nvdb"));
  EXPECT_EQ(outputTarget(path("link.nvdb")), path("real/grids.nvdb"));
  EXPECT_NO_THROW(checkOutputPaths({{"--nanovdb", path("link.nvdb")}}));
  writeStreamAtomically(path("link.nvdb"), "NanoVDB grids", [](std::ostream& out) { out << "nano"; });
  EXPECT_TRUE(fs::is_symlink(path("link.nvdb")));
  EXPECT_EQ(read(path("real/grids.nvdb")), "nano");
  EXPECT_EQ(read(path("link.nvdb")), "nano");
}

}  // namespace
}  // namespace caustic
