#include "progress.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>

namespace caustic::bake {

std::string progressLine(const std::string& label, uint64_t done, uint64_t total, double seconds) {
  char text[256];
  const bool fair = done >= kMinItemsForEstimate && total > 0 &&
                    double(done) >= kMinFractionForEstimate * double(total) && seconds >= kMinSecondsForEstimate;
  if (total < kMinItemsForEstimate) {
    // A few large items (the six faces of a light image): their costs differ by orders of
    // magnitude, so no estimate, only what is done and the time so far.
    std::snprintf(text, sizeof text, "%s: %llu of %llu done, %.1f s elapsed", label.c_str(),
                  static_cast<unsigned long long>(done), static_cast<unsigned long long>(total), seconds);
  } else if (!fair || done >= total) {
    std::snprintf(text, sizeof text, "%s: %5.1f%%  %.1f s elapsed", label.c_str(),
                  total ? 100.0 * double(done) / double(total) : 100.0, seconds);
  } else {
    const double fraction = double(done) / double(total);
    std::snprintf(text, sizeof text, "%s: %5.1f%%  %.1f s elapsed, ~%.0f s left at the rate so far", label.c_str(),
                  100.0 * fraction, seconds, seconds * (1.0 - fraction) / fraction);
  }
  return text;
}

std::string progressJson(const std::string& label, uint64_t done, uint64_t total, double seconds, bool finished) {
  nlohmann::json stage = {{"label", label}, {"done", done}, {"total", total}, {"seconds", std::round(seconds * 1000.0) / 1000.0}};
  if (finished) stage["finished"] = true;
  // Labels are the program's own text (file names in frame labels): invalid UTF-8 is replaced.
  return nlohmann::json{{"progress", stage}}.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

Progress::Progress(std::string label, uint64_t total, bool enabled, ProgressFormat format)
    : label_(std::move(label)), total_(total), enabled_(enabled), format_(format), start_(Clock::now()) {
  if (enabled_ && format_ == ProgressFormat::Json) {
    std::fprintf(stderr, "%s\n", progressJson(label_, 0, total_, 0.0, false).c_str());
    std::fflush(stderr);
  }
}

Progress::~Progress() {
  if (enabled_ && format_ == ProgressFormat::Json) {
    const double seconds = std::chrono::duration<double>(Clock::now() - start_).count();
    std::fprintf(stderr, "%s\n", progressJson(label_, done_.load(), total_, seconds, true).c_str());
    std::fflush(stderr);
    return;
  }
  if (!printedAny_) return;
  // "done" only when every item was reported (not when the work stopped early on an error).
  if (done_.load() >= total_) std::fprintf(stderr, "\r%s: done                                        \n", label_.c_str());
  else std::fprintf(stderr, "\n");
}

void Progress::advance(uint64_t n) {
  const uint64_t done = done_.fetch_add(n) + n;
  if (!enabled_) return;
  const int64_t ms = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - start_).count();
  const bool json = format_ == ProgressFormat::Json;
  if ((!json && ms < 1000) || ms - lastPrintMs_.load() < 250) return;
  bool expected = false;
  if (!printing_.compare_exchange_strong(expected, true)) return;
  lastPrintMs_ = ms;
  if (json) std::fprintf(stderr, "%s\n", progressJson(label_, done, total_, ms / 1000.0, false).c_str());
  else std::fprintf(stderr, "\r%s   ", progressLine(label_, done, total_, ms / 1000.0).c_str());
  std::fflush(stderr);
  printedAny_ = true;
  printing_ = false;
}

}  // namespace caustic::bake
