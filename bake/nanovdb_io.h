// Writing the caustics grids as a NanoVDB file (.nvdb), for GPU renderers and viewers that read
// NanoVDB (issue 15, item 5). The grids are those of the .vdb (vdb_io.h: names, classes), converted
// by NanoVDB's openToNanoVDB (NanoVDB of OpenVDB 10, Debian's libnanovdb-dev) with its default
// statistics and checksum, and written uncompressed through the checked temporary file of `out`
// (not committed), like the .vdb. NanoVDB grids carry a name and a class but no metadata map: the
// units, the scene description and the bake settings stay in the .vdb (docs/grid-format.md).
#pragma once
#include "scene/atomic_write.h"

#include <openvdb/openvdb.h>

namespace caustic::bake {

// `grids` hold FloatGrid and Vec3fGrid only. Throws OutputError naming the path.
void writeNanoVdb(StagedOutput& out, const openvdb::GridCPtrVec& grids);

}  // namespace caustic::bake
