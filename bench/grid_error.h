// Error metrics between two fluence grids (issue "Run time against error", part 3), computed over
// the union of the active voxels of both grids (a voxel active in one grid only counts with 0 in
// the other, the background of a caustics grid):
//     relative L1   = sum |a - b| / sum |b|         (fluence-weighted relative L1)
//     relative RMSE = sqrt(sum (a - b)^2 / sum b^2)
//     relative max  = max |a - b| / max |b|
// with a the test and b the reference value of a voxel. All voxels have the same volume, so the
// sums are volume integrals up to the factor h^3.
#pragma once
#include <openvdb/openvdb.h>

#include <cstdint>
#include <string>

namespace caustic::bench {

struct GridError {
  uint64_t voxels = 0;          // voxels compared (union of active voxels, within the region)
  uint64_t testOnlyVoxels = 0;  // active in the test grid only
  uint64_t referenceOnlyVoxels = 0;
  double relL1 = 0.0;
  double relRmse = 0.0;
  double relMax = 0.0;
  double testSum = 0.0;       // sum a (times h^3: the volume integral of the fluence, W m)
  double referenceSum = 0.0;  // sum b
  double maxAbsDiff = 0.0;    // max |a - b|, W/m^2
  double referenceMax = 0.0;  // max |b|, W/m^2
  double relBias() const { return referenceSum != 0.0 ? (testSum - referenceSum) / referenceSum : 0.0; }
};

// Compares `test` with `reference`. Both must have the same linear transform (voxel size and
// origin) within 1e-9 relative; throws InputError otherwise. When `region` is given only the
// voxels active in it are compared.
GridError compareFluence(const openvdb::FloatGrid& test, const openvdb::FloatGrid& reference,
                         const openvdb::MaskGrid* region = nullptr);

// Reads the float grid named "fluence" from a .vdb file (caustic-bake, caustic-photons or an
// analytic reference). Throws InputError naming the file.
openvdb::FloatGrid::Ptr readFluenceGrid(const std::string& path);

}  // namespace caustic::bench
