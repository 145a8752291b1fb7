// What caustic-bake's command line asks for, as one value: the options, the checks on them before
// any work, and how they change the scene's bake settings. main.cpp only wires them together.
#pragma once
#include "baker.h"
#include "frames.h"
#include "nanovdb_io.h"

#include "scene/atomic_write.h"
#include "scene/scene.h"
#include "scene/scene_file.h"

#include <optional>
#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace caustic::bake {

struct BakeCommandLine {
  std::string scenePath, outPath, statsPath, nanovdbPath;
  std::string picturePath;  // --light-image
  BakeOverrides overrides;  // --settings, --voxel-size
  BakeOptions options;      // --quiet, --threads, --error-grid; the lightmaps after validate()
  double tolerance = -1.0;  // < 0: the scene's
  std::string quality;      // empty: the scene's (bake.quality)
  std::string fluxModel;    // empty: the scene's
  bool storeDirectLight = false;
  int wavelengths = 0;  // 0: the scene's
  bool noWavelengthSpread = false;
  std::vector<std::string> lightmapArgs;  // NAME or NAME=FILE.exr
  int lightmapResolution = 512;
  std::string nanovdbCodec = "float", nanovdbCompression = "none";
  NanoVdbOptions nanovdb;  // after validate()
  std::string framesArg;   // --frames A-B[:STEP]
  double framesPerSecond = kDefaultFramesPerSecond;  // --fps
  std::optional<FrameRange> frames;  // after validate(), with --frames
  bool noIncremental = false;        // --no-incremental: every frame in full (incremental_bake.h)
  std::string shardArg;              // --shard K/N; options.shard after validate()
  std::string shardPlanPath;         // --shard-plan: pass 1 from this file (shard_plan.h)
  std::string writeShardPlanPath;    // --write-shard-plan: run pass 1 only and write it here

  // Declares every option on `app` (with its help text) bound to the members above.
  void addOptions(CLI::App& app);

  // Resolves the lightmap requests into options.lightmaps and checks each output's kind (.exr,
  // .png); with --frames, parses the range and checks that every output path has the frame token
  // (frames.h) and that the scene is a glTF file or a numbered sequence. Returns every output the
  // run will write (plannedOutputs()), for checkOutputPaths. Throws InputError.
  std::vector<PlannedOutput> validate();

  // Every output of one bake, after validate(): -o, --stats, --nanovdb, the lightmaps, the
  // light-image picture (as paths with the token under --frames).
  std::vector<PlannedOutput> plannedOutputs() const;

  // The command line of one frame of a sequence, after validate(): the scene path (a numbered
  // sequence) and every output path with the frame token replaced by `frame` (frames.h).
  BakeCommandLine atFrame(int frame) const;

  // The command line's settings over the scene's, called after applyBakeOverrides (--settings,
  // --voxel-size): scene's bake < settings file < these options.
  void applyTo(Scene& scene) const;
};

// The picture of light `l` when a scene has several lights: "NAME_light<l>.png".
std::string lightPicturePath(const std::string& path, size_t l);

}  // namespace caustic::bake
