#include "process_memory.h"

#include "scene/errors.h"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

namespace caustic::bake {

uint64_t peakResidentBytes() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmHWM:", 0) == 0) {
      std::istringstream fields(line.substr(6));
      uint64_t kib = 0;
      fields >> kib;
      return kib * 1024;
    }
  }
  return 0;
}

uint64_t residentBytes() {
  // /proc/self/statm: size resident shared text lib data dt, in pages.
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  if (!f) return 0;
  unsigned long long size = 0, resident = 0;
  const int read = std::fscanf(f, "%llu %llu", &size, &resident);
  std::fclose(f);
  if (read != 2) return 0;
  const long page = ::sysconf(_SC_PAGESIZE);
  return uint64_t(resident) * uint64_t(page > 0 ? page : 4096);
}

void checkWorkingSet(double limitGiB, const char* stage) {
  if (!(limitGiB > 0.0)) return;
  // Callers check once per base cell or tile (up to millions in a uniform light image): within
  // kCheckInterval of the last reading, and while it was below half the limit, the file is not
  // read again (one read per base cell was most of a uniform 1300-cell bake's system time).
  constexpr int64_t kCheckIntervalNs = 10'000'000;
  static std::atomic<int64_t> lastNs{0};
  static std::atomic<uint64_t> lastRss{0};
  const int64_t now = std::chrono::duration_cast<std::chrono::nanoseconds>(
                          std::chrono::steady_clock::now().time_since_epoch()).count();
  if (now - lastNs.load(std::memory_order_relaxed) < kCheckIntervalNs &&
      double(lastRss.load(std::memory_order_relaxed)) < 0.5 * limitGiB * 1073741824.0)
    return;
  const uint64_t rss = residentBytes();
  lastRss.store(rss, std::memory_order_relaxed);
  lastNs.store(now, std::memory_order_relaxed);
  const double gib = double(rss) / 1073741824.0;
  if (gib <= limitGiB) return;
  char text[512];
  std::snprintf(text, sizeof text,
                "the working set (resident memory) reached %.3g GiB while %s, over the limit of %.3g GiB "
                "(bake.memory_limit_gib); the bake was stopped and nothing was written: raise "
                "bake.memory_limit_gib, or lower bake.light_image_max_level, bake.light_image_resolution or "
                "the grid size (bake.voxel_size, bake.bounds)",
                gib, stage, limitGiB);
  throw WorkingSetError(text);
}

}  // namespace caustic::bake
