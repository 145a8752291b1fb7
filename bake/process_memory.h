// Peak resident memory of this process (VmHWM from /proc/self/status), in bytes; 0 if unknown.
#pragma once
#include <cstdint>

namespace caustic::bake {
uint64_t peakResidentBytes();
}
