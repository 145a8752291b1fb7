// The process's resident memory, and the bake's memory limit enforced while it runs (issue 12,
// item 9: bake.memory_limit_gib is also an upper bound on the working set, not only on the
// estimates made before the work starts).
#pragma once
#include "scene/errors.h"

#include <cstdint>

namespace caustic::bake {

// Peak resident memory of this process (VmHWM from /proc/self/status), in bytes; 0 if unknown.
uint64_t peakResidentBytes();

// Current resident memory (the second field of /proc/self/statm, in pages), in bytes; 0 if unknown.
uint64_t residentBytes();

// The working set passed the limit while running; caustic-bake adds the scene file to the message.
class WorkingSetError : public ResourceError {
 public:
  using ResourceError::ResourceError;
};

// Throws WorkingSetError naming `stage` ("building the light image", "rasterizing"), the resident
// memory and the limit when the resident memory exceeds limitGiB; limitGiB <= 0: no check. Cheap
// (one read of /proc/self/statm, at most every 10 ms while below half the limit): call it between
// units of work, not per ray.
void checkWorkingSet(double limitGiB, const char* stage);

}  // namespace caustic::bake
