#include "process_memory.h"

#include "scene/errors.h"

#include <unistd.h>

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
  const uint64_t rss = residentBytes();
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
