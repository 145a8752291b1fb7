// A heterogeneous medium's density (issue 13; Briere and Poulin Fig. 11 left: "non-uniform smoke
// with sampled attenuation"): a float grid read from an OpenVDB file, e.g. smoke exported from a
// DCC tool, placed in the scene by the grid's own transform followed by the medium's transform.
// The medium's sigma_a and sigma_s are per unit density: sigma(x) = sigma * density(x).
//
// Sampling uses OpenVDB's trilinear BoxSampler; integrals along rays skip empty space with
// OpenVDB's VolumeRayIntersector (active leaves and tiles only) and integrate the density inside
// by the midpoint rule with a fixed step. Error of the rule: at most step^2 / 24 times the
// length times max |d^2 density / ds^2| (zero for a density linear along the ray, as trilinear
// interpolation is inside each voxel; the kinks at voxel faces add at most step^2 / 8 times the
// jump of the slope per face crossed).
#pragma once
#include "errors.h"
#include "vec.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/RayIntersector.h>

#include <memory>
#include <string>
#include <vector>

namespace caustic {

// The cumulative density integral D(s) = int_0^s density along a ray (world distance s), tabulated
// at a uniform spacing over the part of the ray inside the field's bounds (constant outside), and
// interpolated linearly: the attenuation exp(-sigma D(s)) anywhere along a supporting ray or a
// photon's track (the paper's "sampled attenuation", Fig. 11 left, with a settable step).
struct OpticalDepthTable {
  double start = 0.0, spacing = 1.0;  // s of the first entry and between entries
  std::vector<double> cumulative;     // D at start + k spacing; D(s <= start) = 0
  double at(double s) const {
    if (cumulative.empty() || !(s > start)) return 0.0;
    const double x = (s - start) / spacing;
    const size_t k = size_t(x);
    if (k + 1 >= cumulative.size()) return cumulative.back();
    const double f = x - double(k);
    return cumulative[k] + f * (cumulative[k + 1] - cumulative[k]);
  }
};

class DensityField {
 public:
  // `grid` in its own index-to-object transform; `objectToWorld` places it (row-vector
  // convention, as Shape::objectToWorld); `scale` multiplies every value.
  DensityField(openvdb::FloatGrid::Ptr grid, const Mat4& objectToWorld, double scale, std::string source);

  // The density at a world point (0 outside the grid's active values).
  double density(const Vec3& world) const;
  // The integral of the density along origin + t dir (dir unit, world), t in [0, length], with
  // midpoint steps of at most `step` (world units) over the active parts.
  double integral(const Vec3& origin, const Vec3& dir, double length, double step) const;
  // D(s) along origin + s dir for s in [0, length] with entries at most `step` apart (midpoint
  // rule per interval), over the part of the ray inside the bounds.
  void tabulate(const Vec3& origin, const Vec3& dir, double length, double step, OpticalDepthTable& out) const;
  // World bounds of the active values (their index boxes, transformed), and the largest world
  // size of a voxel (the default quadrature step is half of it).
  const Vec3& boundsMin() const { return min_; }
  const Vec3& boundsMax() const { return max_; }
  double voxelSize() const { return voxelSize_; }
  double maxDensity() const { return maxDensity_; }
  const std::string& source() const { return source_; }
  // A hash of the grid's active voxels (coordinates and values, in the tree's order) and of
  // `scale`: the scene hash covers what the density is, not only where it comes from.
  uint64_t valuesHash() const { return valuesHash_; }

 private:
  openvdb::FloatGrid::Ptr grid_;
  Mat4 worldToObject_;
  double scale_;
  std::string source_;
  Vec3 min_, max_;
  double voxelSize_ = 0.0, maxDensity_ = 0.0;
  uint64_t valuesHash_ = 0;
  using Intersector = openvdb::tools::VolumeRayIntersector<openvdb::FloatGrid>;
  std::unique_ptr<Intersector> master_;  // copied per query (the copies share its topology)
};

// Reads the float grid `gridName` from the .vdb `path`. Throws InputError at the file, and at
// `namedAt` (the key that names it) when that is given: "SCENE: /media/0/density/file: PATH: ...".
openvdb::FloatGrid::Ptr readDensityGrid(const std::string& path, const std::string& gridName, const FileLoc& namedAt = {});

}  // namespace caustic
