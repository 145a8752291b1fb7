// A progress line on stderr for long work: silent during the first second, then updated at most
// four times a second from whichever worker thread reports; thread-safe, lock-free. The line
// shows the time elapsed, and a remaining time only where the work done so far is a fair sample
// of what is left (progressLine).
//
// ProgressFormat::Json is the same for programs (the Blender add-on's bake button,
// tools/blender/caustic_vdb.py; caustic-bake --progress-format json): one JSON object per line,
//   {"progress": {"label": "caustic-bake: rasterizing", "done": 12, "total": 40, "seconds": 1.25}}
// at the start of each stage, at most four times a second while it runs, and at its end (then
// "finished": true, with "done" < "total" where the work stopped early on an error).
#pragma once
#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>

namespace caustic::bake {

// A remaining time is shown only after this many items and this fraction of them are done, and
// this many seconds have passed; with fewer items in all (the six faces of a light image, whose
// costs differ by orders of magnitude) only the count done and the elapsed time are shown.
inline constexpr uint64_t kMinItemsForEstimate = 32;
inline constexpr double kMinFractionForEstimate = 0.1;
inline constexpr double kMinSecondsForEstimate = 2.0;

// The text of the progress line after `done` of `total` items and `seconds`.
std::string progressLine(const std::string& label, uint64_t done, uint64_t total, double seconds);

enum class ProgressFormat { Line, Json };

// The JSON line of a stage (ProgressFormat::Json), without the newline.
std::string progressJson(const std::string& label, uint64_t done, uint64_t total, double seconds, bool finished);

class Progress {
 public:
  Progress(std::string label, uint64_t total, bool enabled, ProgressFormat format = ProgressFormat::Line);
  ~Progress();  // ends the line if one was printed ("done" only when every item was reported)
  void advance(uint64_t n = 1);

 private:
  using Clock = std::chrono::steady_clock;
  std::string label_;
  uint64_t total_;
  bool enabled_;
  ProgressFormat format_;
  Clock::time_point start_;
  std::atomic<uint64_t> done_{0};
  std::atomic<int64_t> lastPrintMs_{-1000000};
  std::atomic<bool> printing_{false};
  std::atomic<bool> printedAny_{false};
};

}  // namespace caustic::bake
