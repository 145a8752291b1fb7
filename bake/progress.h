// A progress line on stderr for long work: silent during the first second, then updated at most
// four times a second from whichever worker thread reports; thread-safe, lock-free.
#pragma once
#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>

namespace caustic::bake {

class Progress {
 public:
  Progress(std::string label, uint64_t total, bool enabled);
  ~Progress();  // ends the line if one was printed
  void advance(uint64_t n = 1);

 private:
  using Clock = std::chrono::steady_clock;
  std::string label_;
  uint64_t total_;
  bool enabled_;
  Clock::time_point start_;
  std::atomic<uint64_t> done_{0};
  std::atomic<int64_t> lastPrintMs_{-1000000};
  std::atomic<bool> printing_{false};
  std::atomic<bool> printedAny_{false};
};

}  // namespace caustic::bake
