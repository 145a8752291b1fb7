#include "frame_sequence.h"

#include "bake_run.h"
#include "incremental_bake.h"

#include "scene/atomic_write.h"
#include "scene/errors.h"

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <map>

#include <sys/stat.h>

namespace caustic::bake {
namespace {

namespace fs = std::filesystem;

// The file a path names, for comparing paths of different frames (as checkOutputPaths does within
// one frame: "..", links).
std::string identity(const std::string& path) {
  std::error_code ec;
  const fs::path canonical = fs::weakly_canonical(fs::absolute(path, ec), ec);
  return ec ? fs::absolute(path).lexically_normal().string() : canonical.string();
}

std::string frameLabel(std::size_t index, std::size_t count, int frame) {
  return "frame " + std::to_string(index + 1) + "/" + std::to_string(count) + " (" + std::to_string(frame) + ")";
}

}  // namespace

void checkFrameSequencePaths(const BakeCommandLine& command) {
  const std::vector<int> numbers = command.frames->numbers();
  // Every output of every frame, by the file it names: two frames never write the same file, nor
  // one frame's output another frame's scene file.
  std::map<std::string, std::string> named;  // identity -> "OPTION of frame N" / "the scene of frame N"
  const bool sequence = hasFrameToken(command.scenePath);
  for (const int f : numbers) {
    const BakeCommandLine c = command.atFrame(f);
    const std::vector<PlannedOutput> outputs = c.plannedOutputs();
    checkOutputPaths(outputs, {c.scenePath, c.overrides.settingsPath, c.shardPlanPath});
    if (sequence) {
      struct stat st {};
      if (::stat(c.scenePath.c_str(), &st) != 0)
        throw InputError(FileLoc{c.scenePath}, "cannot open scene file of frame " + std::to_string(f) + " (SCENE '" +
                                                   command.scenePath + "'): " + std::strerror(errno));
      named.insert({identity(c.scenePath), "the scene of frame " + std::to_string(f)});
    }
  }
  for (const int f : numbers) {
    for (const PlannedOutput& o : command.atFrame(f).plannedOutputs()) {
      const std::string what = o.option + " of frame " + std::to_string(f);
      const auto [it, fresh] = named.insert({identity(o.path), what});
      if (!fresh)
        throw InputError(o.path + ": " + what + " and " + it->second +
                         " name the same file; give each frame its own path (one frame token ####)");
    }
  }
}

void bakeFrameSequence(const BakeCommandLine& command) {
  const auto start = std::chrono::steady_clock::now();
  checkFrameSequencePaths(command);
  const std::vector<int> numbers = command.frames->numbers();
  std::set<std::string> printedWarnings;  // a glTF's warnings, once for the whole sequence
  IncrementalBaker incremental;           // the previous frame, for the next (incremental_bake.h)
  const SceneBake bake = command.noIncremental || command.options.shard || !command.writeShardPlanPath.empty()
                             ? SceneBake(bakeStill)
                             : SceneBake([&incremental](std::shared_ptr<const Scene> scene, const BakeOptions& options) {
                                 return incremental.bake(std::move(scene), options);
                               });
  for (std::size_t i = 0; i < numbers.size(); ++i) {
    const int f = numbers[i];
    const SceneFrame frame = SceneFrame::at(f, command.framesPerSecond);
    BakeCommandLine c = command.atFrame(f);
    const std::string label = frameLabel(i, numbers.size(), f);
    c.options.progressLabel = "caustic-bake: " + label;
    if (!c.options.quiet) {
      char time[64];
      std::snprintf(time, sizeof time, "t = %.6g s", frame.timeSeconds);
      std::cerr << "caustic-bake: " << label << ", " << time << ": " << c.scenePath << " -> " << (c.writeShardPlanPath.empty() ? c.outPath : c.writeShardPlanPath) << "\n";
    }
    try {
      bakeAndWrite(c, &frame, &printedWarnings, bake);
    } catch (...) {
      // Said here, where the frames are known; main reports the error itself and picks the status.
      std::cerr << "caustic-bake: " << label << " failed: none of its outputs was written"
                << (i == 0   ? std::string(" (no frame was)")
                    : i == 1 ? "; frame " + std::to_string(numbers.front()) + " is written"
                             : "; frames " + std::to_string(numbers.front()) + " to " + std::to_string(numbers[i - 1]) +
                                   " are written")
                << "\n";
      throw;
    }
  }
  if (!command.options.quiet) {
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::fprintf(stderr, "caustic-bake: %zu frames (%d to %d) in %.1f s\n", numbers.size(), numbers.front(), numbers.back(),
                 seconds);
  }
}

}  // namespace caustic::bake
