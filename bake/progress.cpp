#include "progress.h"

#include <cstdio>

namespace caustic::bake {

Progress::Progress(std::string label, uint64_t total, bool enabled)
    : label_(std::move(label)), total_(total), enabled_(enabled), start_(Clock::now()) {}

Progress::~Progress() {
  if (printedAny_) std::fprintf(stderr, "\r%s: 100%%                    \n", label_.c_str());
}

void Progress::advance(uint64_t n) {
  const uint64_t done = done_.fetch_add(n) + n;
  if (!enabled_) return;
  const int64_t ms = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - start_).count();
  if (ms < 1000 || ms - lastPrintMs_.load() < 250) return;
  bool expected = false;
  if (!printing_.compare_exchange_strong(expected, true)) return;
  lastPrintMs_ = ms;
  const double fraction = total_ ? double(done) / double(total_) : 1.0;
  const double eta = fraction > 0.0 ? ms * (1.0 - fraction) / fraction / 1000.0 : 0.0;
  std::fprintf(stderr, "\r%s: %5.1f%%  %.1fs elapsed, ~%.0fs left   ", label_.c_str(), 100.0 * fraction,
               ms / 1000.0, eta);
  std::fflush(stderr);
  printedAny_ = true;
  printing_ = false;
}

}  // namespace caustic::bake
