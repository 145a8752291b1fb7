#include "nanovdb_io.h"

#include "scene/errors.h"

#include <nanovdb/util/IO.h>
#include <nanovdb/util/OpenToNanoVDB.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace caustic::bake {
namespace {

nanovdb::GridHandle<nanovdb::HostBuffer> floatGridToNano(const openvdb::FloatGrid& grid, NanoVdbValues values) {
  switch (values) {
    case NanoVdbValues::Float:
      return nanovdb::openToNanoVDB(grid);
    case NanoVdbValues::Fp16:
      return nanovdb::openToNanoVDB<nanovdb::HostBuffer, openvdb::FloatTree, nanovdb::Fp16>(grid);
    case NanoVdbValues::FpN: {
      float peak = 0.0f;
      for (auto it = grid.cbeginValueOn(); it; ++it) peak = std::max(peak, std::abs(*it));
      nanovdb::OpenToNanoVDB<float, nanovdb::FpN, nanovdb::AbsDiff> convert;
      convert.oracle() = nanovdb::AbsDiff(float(kFpNPeakFraction * peak));
      return convert(grid);
    }
  }
  return nanovdb::openToNanoVDB(grid);
}

nanovdb::io::Codec codecOf(NanoVdbCompression c) {
  return c == NanoVdbCompression::Zip     ? nanovdb::io::Codec::ZIP
         : c == NanoVdbCompression::Blosc ? nanovdb::io::Codec::BLOSC
                                          : nanovdb::io::Codec::NONE;
}

}  // namespace

NanoVdbValues nanoVdbValuesNamed(const std::string& name) {
  if (name == "float") return NanoVdbValues::Float;
  if (name == "fp16") return NanoVdbValues::Fp16;
  if (name == "fpN") return NanoVdbValues::FpN;
  throw InputError("--nanovdb-codec: expected float, fp16 or fpN, got '" + name + "'");
}

NanoVdbCompression nanoVdbCompressionNamed(const std::string& name) {
  if (name == "none") return NanoVdbCompression::None;
  if (name == "zip") return NanoVdbCompression::Zip;
  if (name == "blosc") return NanoVdbCompression::Blosc;
  throw InputError("--nanovdb-compression: expected none, zip or blosc, got '" + name + "'");
}

void writeNanoVdb(StagedOutput& out, const openvdb::GridCPtrVec& grids, const NanoVdbOptions& options) {
  std::vector<nanovdb::GridHandle<nanovdb::HostBuffer>> handles;
  for (const auto& grid : grids) {
    if (auto f = openvdb::GridBase::constGrid<openvdb::FloatGrid>(grid)) {
      handles.push_back(floatGridToNano(*f, options.values));
    } else if (auto v = openvdb::GridBase::constGrid<openvdb::Vec3fGrid>(grid)) {
      handles.push_back(nanovdb::openToNanoVDB(*v));
    } else {
      throw OutputError(out.path() + ": cannot write the grid '" + grid->getName() + "' as NanoVDB (type " +
                        grid->valueType() + ")");
    }
  }
  const nanovdb::io::Codec codec = codecOf(options.compression);
  out.writeStream([&](std::ostream& os) { nanovdb::io::writeGrids(os, handles, codec); });
}

}  // namespace caustic::bake
