// Lightmaps (issue 15, item 3): a named receiver's caustic irradiance as a texture in its UV
// space (scene/surface_uv.h), for any DCC tool or game engine to add to the receiver's material.
//
// Computed from the beams' footprints on the receiver itself, not by resampling the volume (a
// voxel that straddles a receiver mixes what lies on both sides of it). A beam's terminal section
// ends where its three rays hit the receiver (paper section 2): the triangle of those hits is the
// beam's footprint, and the triangle-area model (section 3) spreads the beam's power Phi =
// I dOmega T uniformly over it, which on a surface whose UV map is affine over the footprint
// (quads, disks, each mesh triangle) is uniform in UV too. Each footprint is clipped against the
// texels in UV (bake/polygon_coverage.h, exact areas), so texel t receives the power P_t of the
// parts that fall in it; the texel's irradiance is the box average E_t = P_t / A_t, A_t the
// receiver's surface area inside the texel (its UV triangles clipped the same way). Power is
// kept exactly: sum_t P_t is the power the beams deliver to the receiver. The incoherent rays'
// power (edge refinement's remainder, triangle_beams.cpp) lands in the texel of the ray's hit.
//
// Units: W/m^2 per RGB band, both sides of the surface summed; only specular light (as the grids:
// direct light is the renderer's). With the wavefront flux model the footprint still uses the
// triangle-area model's uniform density (the power per beam is the same).
#pragma once
#include "scene/scene.h"

#include <cstdint>
#include <string>
#include <vector>

namespace caustic {
class StagedOutput;
}

namespace caustic::bake {

inline constexpr int kMaxLightmapResolution = 8192;

// Memory per texel while baking: power (3 doubles), area (a double), irradiance (3 floats).
constexpr double kLightmapBytesPerTexel = 3 * 8 + 8 + 3 * 4;

struct LightmapRequest {
  std::string receiver;  // the shape's name
  std::string path;      // the .exr to write
  int width = 512, height = 512;
};

// The requested receivers, resolved against the scene: each must name one diffuse shape that has
// texture coordinates. Throws InputError naming the receiver and what is wrong.
class LightmapTargets {
 public:
  LightmapTargets() = default;
  LightmapTargets(const Scene& scene, const std::vector<LightmapRequest>& requests);
  bool empty() const { return shapes_.empty(); }
  size_t size() const { return shapes_.size(); }
  // The target that a shape's lightmap is, or -1.
  int targetOf(int shape) const {
    for (size_t t = 0; t < shapes_.size(); ++t)
      if (shapes_[t] == shape) return int(t);
    return -1;
  }
  int shape(size_t target) const { return shapes_[target]; }
  const LightmapRequest& request(size_t target) const { return requests_[target]; }

 private:
  std::vector<int> shapes_;
  std::vector<LightmapRequest> requests_;
};

// What one tile's beams deliver to the lightmaps, texel by texel, in order (merged in tile order
// for deterministic sums).
struct LightmapSplat {
  uint32_t target, texel;
  Rgb power;  // W
};
using LightmapSplats = std::vector<LightmapSplat>;

// A beam's footprint: the three rays' hits on the receiver `shape`, on triangles `primitives`
// (LightPath::receiverPrimitive), carrying `power` (W per band).
void splatFootprint(const Scene& scene, const LightmapTargets& targets, int shape, const std::array<int32_t, 3>& primitives,
                    const std::array<Vec3, 3>& hits, const Rgb& power, LightmapSplats& out);
// One ray's power at its hit.
void splatPoint(const Scene& scene, const LightmapTargets& targets, int shape, int32_t primitive, const Vec3& hit,
                const Rgb& power, LightmapSplats& out);

struct Lightmap {
  std::string receiver, path;
  int width = 0, height = 0;
  std::vector<Rgb> power;       // W per texel, row-major from v = 0
  std::vector<double> area;     // m^2 of the receiver per texel
  std::vector<float> irradiance;  // RGB, W/m^2 (power / area; 0 where the texel holds no surface)
  double powerW = 0.0;          // sum of the texels' power, mean over bands
  double surfaceArea = 0.0;     // the receiver's area, m^2 (sum of area)
  // Of powerW, what landed on texels no UV triangle covers (degenerate or out-of-range texture
  // coordinates): it is in no texel's irradiance (lightmapWarning).
  double uncoveredPowerW = 0.0;
};

// Why lightmap `m` does not show the power that reached its receiver, in words for a warning (""
// when at most kMaxUncoveredPowerFraction of it is on uncovered texels).
constexpr double kMaxUncoveredPowerFraction = 0.01;
std::string lightmapWarning(const Lightmap& m);

// The lightmaps' power images (empty), one per target.
std::vector<Lightmap> makeLightmaps(const Scene& scene, const LightmapTargets& targets);
void addSplats(const LightmapSplats& splats, std::vector<Lightmap>& maps);
// Texel areas and irradiance; the irradiance is checked finite.
void finishLightmaps(const Scene& scene, const LightmapTargets& targets, std::vector<Lightmap>& maps);

// A float RGB OpenEXR with header attributes caustic_receiver, caustic_unit_irradiance ("W/m2"),
// caustic_uv_convention, caustic_power_w. Throws OutputError.
void writeLightmapExr(const Lightmap& map, StagedOutput& out);

}  // namespace caustic::bake
