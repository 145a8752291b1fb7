// Writing the caustics grids as a NanoVDB file (.nvdb), for GPU renderers and viewers that read
// NanoVDB (issue 15, item 5). The grids are those of the .vdb (vdb_io.h: names, classes), converted
// by NanoVDB's OpenToNanoVDB (NanoVDB of OpenVDB 10, Debian's libnanovdb-dev) with its default
// statistics and checksum, and written through the checked temporary file of `out` (not
// committed), like the .vdb. NanoVDB grids carry a name and a class but no metadata map: the
// units, the scene description and the bake settings stay in the .vdb (docs/grid-format.md).
//
// Issue 30: the float grids may be quantized (NanoVDB's Fp16 or FpN; NanoVDB 10 has no quantized
// vector type, so fluence_rgb and flux stay float) and the file may be compressed (NanoVDB's ZIP
// or BLOSC codec, which every NanoVDB reader built with that codec decodes). Measured sizes per
// option: docs/grid-format.md, "NanoVDB".
#pragma once
#include "scene/atomic_write.h"

#include <openvdb/openvdb.h>

#include <string>

namespace caustic::bake {

enum class NanoVdbValues {
  Float,  // 32-bit float, the .vdb's values exactly
  Fp16,   // float grids as 16-bit codes between each leaf's minimum and maximum
  FpN,    // float grids at the fewest bits per leaf that keep every voxel within kFpNPeakFraction of the grid's peak
};
enum class NanoVdbCompression { None, Zip, Blosc };

// FpN's error bound per voxel, as a fraction of the grid's largest |value|.
inline constexpr double kFpNPeakFraction = 1e-3;

struct NanoVdbOptions {
  NanoVdbValues values = NanoVdbValues::Float;
  NanoVdbCompression compression = NanoVdbCompression::None;
};

// Parses the command line's names (--nanovdb-codec: "float", "fp16", "fpN"; --nanovdb-compression:
// "none", "zip", "blosc"). Throws InputError naming the option.
NanoVdbValues nanoVdbValuesNamed(const std::string& name);
NanoVdbCompression nanoVdbCompressionNamed(const std::string& name);

// `grids` hold FloatGrid and Vec3fGrid only. Throws OutputError naming the path.
void writeNanoVdb(StagedOutput& out, const openvdb::GridCPtrVec& grids, const NanoVdbOptions& options = {});

}  // namespace caustic::bake
