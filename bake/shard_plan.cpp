// Shard plans; see shard_plan.h.
#include "shard_plan.h"

#include "scene/errors.h"
#include "scene/input_file.h"
#include "scene/scene_hash.h"

#include <cstring>
#include <ostream>
#include <sstream>

namespace caustic::bake {
namespace {

constexpr char kMagic[] = "CAUSTIC-SHARD-PLAN\n";
constexpr uint32_t kFormat = 1;
// A plan holds 9 bytes per cell and 16 in memory: glass_sphere's is 3.0 MiB at 64 + 5 levels and
// 7.8 MiB at 64 + 6. 1 GiB (about 2 GiB parsed) is far above any light image the light-image budget
// admits (light_image_budget.h), and keeps a hostile file from taking more.
constexpr std::uintmax_t kMaxPlanBytes = std::uintmax_t(1) << 30;

struct Fnv {
  uint64_t h = 0xcbf29ce484222325ull;
  void bytes(const void* p, size_t n) {
    const auto* c = static_cast<const unsigned char*>(p);
    for (size_t k = 0; k < n; ++k) h = (h ^ c[k]) * 0x100000001b3ull;
  }
  template <class T>
  void value(const T& v) {
    bytes(&v, sizeof v);
  }
};

class Writer {
 public:
  explicit Writer(std::ostream& out) : out_(out) {}
  void bytes(const void* p, size_t n) {
    out_.write(static_cast<const char*>(p), std::streamsize(n));
    fnv_.bytes(p, n);
  }
  template <class T>
  void value(T v) {
    bytes(&v, sizeof v);
  }
  void text(const std::string& s) {
    value(uint64_t(s.size()));
    bytes(s.data(), s.size());
  }
  void checksum() {
    const uint64_t h = fnv_.h;
    out_.write(reinterpret_cast<const char*>(&h), sizeof h);
  }

 private:
  std::ostream& out_;
  Fnv fnv_;
};

// Reads the file's bytes in order; running past the end is an error (a file cut short).
class Reader {
 public:
  // Reads the first `size` bytes of `data` (the file without its checksum).
  Reader(const std::string& data, size_t size, std::string path) : data_(data), size_(size), path_(std::move(path)) {}
  [[noreturn]] void fail(const std::string& why) const {
    throw InputError(FileLoc(path_), "shard plan refused: " + why);
  }
  void bytes(void* p, size_t n) {
    if (n > size_ - pos_) fail("the file is cut short (" + std::to_string(size_) + " bytes)");
    std::memcpy(p, data_.data() + pos_, n);
    pos_ += n;
  }
  template <class T>
  T value() {
    T v;
    bytes(&v, sizeof v);
    return v;
  }
  // A count of items of at least `itemBytes` each: no more than the bytes left can hold.
  uint64_t count(size_t itemBytes) {
    const uint64_t n = value<uint64_t>();
    if (n > (size_ - pos_) / itemBytes) fail("the file is cut short (a count of " + std::to_string(n) + ")");
    return n;
  }
  std::string text() {
    const uint64_t n = count(1);
    std::string s(n, '\0');
    bytes(s.data(), n);
    return s;
  }
  size_t left() const { return size_ - pos_; }

 private:
  const std::string& data_;
  size_t size_;
  std::string path_;
  size_t pos_ = 0;
};

std::string hex(uint64_t v) {
  char s[17];
  std::snprintf(s, sizeof s, "%016llx", static_cast<unsigned long long>(v));
  return s;
}

}  // namespace

uint64_t bakeSettingsHash(const BakeSettings& b) {
  static_assert(sizeof(BakeSettings) == 240, "a bake setting was added: hash it in bakeSettingsHash");
  Fnv f;
  f.value(b.autoBounds);
  if (!b.autoBounds)
    for (int k = 0; k < 3; ++k) {
      f.value(b.bounds.min[k]);
      f.value(b.bounds.max[k]);
    }
  for (const double v : {b.voxelSize, b.refineAngleDegrees, b.refineFluxRatio, b.refineFluxVariation, b.maxBeamWidthVoxels,
                         b.minBeamWidthVoxels, b.fluxCutoff, b.tolerance, b.weakBranchThroughput, b.refinePathThroughput,
                         b.wavelengthMinNm, b.wavelengthMaxNm, b.receiverExtension, b.narrowBandVoxels})
    f.value(v);
  for (const int v : {b.lightImageResolution, b.lightImageMaxLevel, int(b.quality), b.edgeRefineLevels, b.boundaryBisections,
                      int(b.fluxModel), b.weakMediaCoarsening, b.maxSpecularEvents, b.wavelengthSamples})
    f.value(v);
  f.value(b.spreadWavelengths);
  f.value(b.storeDirectLightInMedia);
  // memoryLimitGiB is left out: the levels it lowered are in the plan.
  return f.h;
}

void writeShardPlan(const ShardPlan& plan, const Scene& scene, StagedOutput& out) {
  out.writeStream([&](std::ostream& stream) {
    Writer w(stream);
    w.bytes(kMagic, sizeof kMagic - 1);
    w.value(kFormat);
    w.text(CAUSTICS_VERSION);
    w.text(sceneContentHash(scene));
    w.text(hex(bakeSettingsHash(scene.bake)));
    w.value(uint64_t(plan.images.size()));
    for (size_t l = 0; l < plan.images.size(); ++l) {
      w.value(int32_t(plan.levels.maxLevel.at(l)));
      w.value(int32_t(plan.levels.asked.at(l)));
      const LightImagePass1& image = plan.images[l];
      for (int k = 0; k < 3; ++k) w.value(image.beamBounds.min[k]);
      for (int k = 0; k < 3; ++k) w.value(image.beamBounds.max[k]);
      w.value(uint64_t(image.faces.size()));
      for (const LightImagePass1::Face& face : image.faces) {
        w.value(uint64_t(face.tiles.size()));
        for (const LightImagePass1::Tile& tile : face.tiles) {
          w.value(uint64_t(tile.nodes.size()));
          for (const auto& [key, leaf] : tile.nodes) {
            w.value(key);
            w.value(uint8_t(leaf ? 1 : 0));
          }
          w.value(uint64_t(tile.capped.size()));
          for (const uint64_t key : tile.capped) w.value(key);
          w.value(tile.toleranceCapped);
        }
      }
    }
    w.checksum();
  });
}

ShardPlan readShardPlan(const std::string& path, const Scene& scene) {
  const std::string data = readInputFile(path, kMaxPlanBytes, "shard plans", {FileLoc{}, "cannot open shard plan", "shard plan refused"});
  Reader r(data, data.size(), path);
  if (data.size() < sizeof kMagic - 1 + sizeof(uint64_t) || data.compare(0, sizeof kMagic - 1, kMagic) != 0)
    r.fail("not a shard plan (caustic-bake --write-shard-plan writes them)");
  uint64_t stored;
  std::memcpy(&stored, data.data() + data.size() - sizeof stored, sizeof stored);
  Fnv f;
  f.bytes(data.data(), data.size() - sizeof stored);
  if (f.h != stored) r.fail("its checksum does not match its content (the file was cut short or altered)");
  Reader b(data, data.size() - sizeof stored, path);
  char magic[sizeof kMagic - 1];
  b.bytes(magic, sizeof magic);
  if (const uint32_t format = b.value<uint32_t>(); format != kFormat)
    b.fail("format " + std::to_string(format) + ", this program reads format " + std::to_string(kFormat));
  const std::string version = b.text(), sceneHash = b.text(), settingsHash = b.text();
  const auto other = [&](const char* what, const std::string& plan, const std::string& here) {
    if (plan != here)
      b.fail(std::string("made for another ") + what + " (" + plan + "; this bake's is " + here +
             "): write the plan again with the same scene, settings and program as the shards");
  };
  other("program version", version, CAUSTICS_VERSION);
  other("scene", sceneHash, sceneContentHash(scene));
  other("set of bake settings", settingsHash, hex(bakeSettingsHash(scene.bake)));
  ShardPlan plan;
  plan.path = path;
  const uint64_t lights = b.count(1);
  if (lights != scene.lights.size())
    b.fail(std::to_string(lights) + " lights, the scene has " + std::to_string(scene.lights.size()));
  for (uint64_t l = 0; l < lights; ++l) {
    const int maxLevel = b.value<int32_t>(), asked = b.value<int32_t>();
    if (maxLevel < 0 || maxLevel > 20 || asked < maxLevel || asked > 20)
      b.fail("light " + std::to_string(l) + ": levels " + std::to_string(maxLevel) + " of " + std::to_string(asked));
    plan.levels.maxLevel.push_back(maxLevel);
    plan.levels.asked.push_back(asked);
    LightImagePass1& image = plan.images.emplace_back();
    for (int k = 0; k < 3; ++k) image.beamBounds.min[k] = b.value<double>();
    for (int k = 0; k < 3; ++k) image.beamBounds.max[k] = b.value<double>();
    const Bounds none = Bounds::none();
    const bool isNone = image.beamBounds.min == none.min && image.beamBounds.max == none.max;
    if (!isNone && !(isFinite(image.beamBounds.min) && isFinite(image.beamBounds.max) && image.beamBounds.hasPoints()))
      b.fail("light " + std::to_string(l) + ": its beam bounds are not finite");
    const uint64_t faces = b.count(8);
    if (faces > 6) b.fail("light " + std::to_string(l) + ": " + std::to_string(faces) + " faces");
    for (uint64_t fc = 0; fc < faces; ++fc) {
      LightImagePass1::Face& face = image.faces.emplace_back();
      face.tiles.resize(b.count(24));
      for (LightImagePass1::Tile& tile : face.tiles) {
        tile.nodes.resize(b.count(9));
        for (auto& [key, leaf] : tile.nodes) {
          key = b.value<uint64_t>();
          const uint8_t v = b.value<uint8_t>();
          if (v > 1) b.fail("light " + std::to_string(l) + ": a cell's leaf flag is " + std::to_string(v));
          leaf = v == 1;
        }
        tile.capped.resize(b.count(8));
        for (uint64_t& key : tile.capped) key = b.value<uint64_t>();
        tile.toleranceCapped = b.value<uint64_t>();
      }
    }
  }
  if (b.left() != 0) b.fail(std::to_string(b.left()) + " bytes after the last light");
  return plan;
}

}  // namespace caustic::bake
