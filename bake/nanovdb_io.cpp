#include "nanovdb_io.h"

#include "scene/errors.h"

#include <nanovdb/util/IO.h>
#include <nanovdb/util/OpenToNanoVDB.h>

#include <string>
#include <vector>

namespace caustic::bake {

void writeNanoVdb(StagedOutput& out, const openvdb::GridCPtrVec& grids) {
  std::vector<nanovdb::GridHandle<nanovdb::HostBuffer>> handles;
  for (const auto& grid : grids) {
    if (auto f = openvdb::GridBase::constGrid<openvdb::FloatGrid>(grid)) {
      handles.push_back(nanovdb::openToNanoVDB(*f));
    } else if (auto v = openvdb::GridBase::constGrid<openvdb::Vec3fGrid>(grid)) {
      handles.push_back(nanovdb::openToNanoVDB(*v));
    } else {
      throw OutputError(out.path() + ": cannot write the grid '" + grid->getName() + "' as NanoVDB (type " +
                        grid->valueType() + ")");
    }
  }
  out.writeStream([&](std::ostream& os) { nanovdb::io::writeGrids(os, handles, nanovdb::io::Codec::NONE); });
}

}  // namespace caustic::bake
