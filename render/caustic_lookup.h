// Reading baked caustics back: opens a caustics .vdb (grid names in scene/caustic_grids.h) and
// answers "how much specular light reaches this surface point", the renderer's only use of the
// baked grids (paper section 3.2: the flux density at P and its interpolated incident direction
// are inserted in the local reflection model).
//
// Lookup convention (irradiance on a diffuse surface at world point P with unit normal n):
//
//   E_scalar(P, n) = max(0, -F(P) . n)                      [W/m^2, band average]
//   E_rgb(P, n)    = fluence_rgb(P) * E_scalar / fluence(P)  when fluence(P) > kMinFluence, else 0
//
// F (flux vector), fluence and fluence_rgb are each sampled trilinearly (OpenVDB BoxSampler) in
// their own grid's index space; inactive voxels read as 0. n must point to the side the light is
// wanted from (the renderer passes the normal facing the eye), so light arriving from behind
// the surface gives 0.
// The first line is exact when every beam at P arrives from the front side of the surface
// (DESIGN.md: sum_b E_b max(0, -d_b . n) = max(0, -F . n)). The colour split is exact when all
// beams at P share one direction (then E_rgb,c = fluence_rgb,c * cos); with several beam
// directions of different colours it distributes the scalar irradiance in proportion to each
// band's fluence, an approximation the three grids cannot avoid.
// Results are always finite and >= 0: non-finite samples read as 0 and are counted.
#pragma once
#include "render/march_blocks.h"
#include "scene/vec.h"

#include <openvdb/openvdb.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace caustic::render {

class CausticLookup {
 public:
  // Fluence values at or below this (W/m^2) count as "no specular light here"; it only guards the
  // division fluence_rgb / fluence, far below any irradiance an image can show.
  static constexpr double kMinFluence = 1e-20;

  // Opens `path` and reads the grids kFluence (float), kFluenceRgb (Vec3f) and kFlux (Vec3f).
  // Throws InputError naming the file when it cannot be opened, is not a VDB file, has a newer
  // grid format version, a grid is missing or of the wrong type, or a grid's voxel size is not one
  // caustic-bake can write (non-finite, not uniform, below kMinVoxelSize) or disagrees with the
  // other grids or the metadata.
  explicit CausticLookup(const std::string& path);
  // Uses grids already in memory (e.g. straight from the baker). `sourceName` names them in
  // messages. Throws InputError when a grid is null.
  CausticLookup(openvdb::FloatGrid::ConstPtr fluence, openvdb::Vec3fGrid::ConstPtr fluenceRgb,
                openvdb::Vec3fGrid::ConstPtr flux, std::string sourceName);

  const std::string& sourceName() const { return sourceName_; }
  // The file's metadata (caustic_voxel_size, caustic_scene_hash, ...; docs/grid-format.md); empty
  // for grids given in memory.
  const openvdb::MetaMap& fileMetadata() const { return fileMeta_; }
  const openvdb::FloatGrid& fluence() const { return *fluence_; }
  const openvdb::Vec3fGrid& fluenceRgb() const { return *fluenceRgb_; }
  const openvdb::Vec3fGrid& flux() const { return *flux_; }

  // A per-thread (or per-tile) query object: it owns its ValueAccessors, which must not be shared
  // between threads. Cheap to create; keep one per tile. The CausticLookup must outlive it.
  class Sampler {
   public:
    explicit Sampler(const CausticLookup& lookup);
    Sampler(Sampler&&) noexcept;
    Sampler& operator=(Sampler&&) noexcept;
    ~Sampler();

    // Caustic irradiance RGB (W/m^2 per band) at world point pWorld on a surface with unit normal
    // nWorld, by the convention above. Never NaN/Inf, never negative.
    Rgb irradiance(const Vec3& pWorld, const Vec3& nWorld);
    // Raw trilinear samples at pWorld (0 outside the active voxels).
    double fluenceAt(const Vec3& pWorld);
    Vec3 fluxAt(const Vec3& pWorld);
    Rgb fluenceRgbAt(const Vec3& pWorld);
    // The fluence_rgb and (when `flux` is not null) flux samples along a march through a medium
    // (render/volume_scattering.h), at index-space point pIndex of the grids' common transform:
    // the same trilinear values as fluenceRgbAt and fluxAt at the world point (BoxSampler's
    // interpolation of the same eight stored values, summed in the same order), faster: from the
    // block of the leaf holding the stencil's base voxel (MarchBlocks, march_blocks.h) where there
    // is one; otherwise, where the 2x2x2 stencil lies inside one leaf node (7 of 8 points per
    // axis), from that leaf's buffer, found in the grid's LeafTable (below) and cached per grid;
    // across leaves each corner from its own leaf; the accessors only where no leaf is stored.
    // Requires sharedTransform().
    Rgb fluenceRgbAtIndex(const Vec3& pIndex, Vec3* flux);
    // Whether fluence_rgb and flux share one transform (fluenceRgbAtIndex may be used).
    bool sharedTransform() const;

    // Lookups whose samples were not finite (and were read as 0).
    uint64_t nonFiniteCount() const { return nonFinite_; }

   private:
    struct Accessors;
    std::unique_ptr<Accessors> acc_;
    uint64_t nonFinite_ = 0;
  };

  Sampler sampler() const { return Sampler(*this); }

 private:
  // Every leaf of a Vec3f grid by its position, in a dense array over the leaves' bounding box
  // (fluenceRgbAtIndex: a march through a medium steps into a new leaf almost every lookup, and
  // an array index replaces the accessor's descent). Empty when the box would hold more than
  // kMaxEntries entries (a huge sparse grid): the accessor is used then.
  struct LeafTable {
    static constexpr size_t kMaxEntries = size_t(1) << 22;  // 32 MiB of pointers
    openvdb::Coord origin;                  // leaf coordinates (voxel >> 3) of entry 0
    int nx = 0, ny = 0, nz = 0;
    std::vector<const openvdb::Vec3f*> leaves;  // the leaf's values, or null where none
    void build(const openvdb::Vec3fGrid& grid);
    // The values of the leaf holding voxel ijk, or null (no leaf there, or no table).
    const openvdb::Vec3f* at(const openvdb::Coord& ijk) const {
      const int x = (ijk.x() >> 3) - origin.x(), y = (ijk.y() >> 3) - origin.y(), z = (ijk.z() >> 3) - origin.z();
      if (unsigned(x) >= unsigned(nx) || unsigned(y) >= unsigned(ny) || unsigned(z) >= unsigned(nz)) return nullptr;
      return leaves[(size_t(x) * size_t(ny) + size_t(y)) * size_t(nz) + size_t(z)];
    }
  };
  LeafTable rgbLeaves_, fluxLeaves_;
  MarchBlocks marchBlocks_;  // empty where the grids do not share a transform, or too large
  void buildMarchTables();  // the three above, from the grids

  openvdb::FloatGrid::ConstPtr fluence_;
  openvdb::Vec3fGrid::ConstPtr fluenceRgb_;
  openvdb::Vec3fGrid::ConstPtr flux_;
  std::string sourceName_;
  openvdb::MetaMap fileMeta_;
};

}  // namespace caustic::render
