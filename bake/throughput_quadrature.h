// Beam power by integration, not interpolation (issue 28, item 1).
//
// Paper section 3 gives a beam's flux density as E_P = I dOmega / dA: the power I dOmega that
// the light sends into the light-image triangle, spread over the section. Once the beam has met
// dielectrics, mirrors, media or a spot's falloff, the power is I * integral of T(omega) over the
// triangle, where T is the throughput of the beam's object path at the section's start. The
// corners' mean, I dOmega (T_0 + T_1 + T_2) / 3, is that integral only where T is linear across
// the triangle. Near a sphere's silhouette the Fresnel reflectance climbs to 1 (and the
// transmittance falls to 0) like the square root of the distance to the silhouette in the light
// image; a corner mean over-weights that convex rise, first order in the cell size (a black
// glass sphere's floor reflection 5.7% too high at 32 + 4 levels).
//
// integrateThroughput replaces the mean by an adaptive quadrature where it matters: on a triangle
// whose corner throughputs spread by more than `spread` (relative), the triangle is split in four
// at its edges' midpoints (geodesic for a point light: the children tile its solid angle exactly),
// the three midpoints' rays are traced, and the composite corner-mean rule over the children is
// compared with the parent's. Where the two differ by more than `tolerance` of the triangle's
// power, the children are integrated again, up to `maxDepth` splits; elsewhere the estimate is
// the composite rule plus its Richardson correction, (4 Q_children - Q_parent) / 3, which is exact
// for T quadratic in the light-image coordinate (the corner-mean rule's error is second order and
// falls by 4 per split). So the rays concentrate along the curve of the light image where T is
// not smooth: their count grows as 1/h there, not 1/h^2. Where T is close to linear the beam
// keeps its three rays and only the power it carries is integrated; elsewhere it becomes the
// quadrature's sub-beams (below).
//
// A sample whose ray lacks the section's object path (a boundary inside the triangle that the
// corners did not see) stops the refinement of that section there; it keeps its estimate from the
// level above.
//
// Sub-beams (issue 31's spheres-1406211007, issue 28 item 1): the power of a section is only half
// of it; where it sits inside the beam is the other. The section's rasterizer spreads it as the
// corners' throughputs, linearly (section_raster.h), which is the integral's own model where T is
// linear. Where the quadrature had to split below its first level (T far from linear over the
// triangle: a grazing reflection with T from 1e-5 to 0.7 over one beam, a spot's cone edge), the
// section is deposited as the sub-triangles where its quadrature ended instead, each a beam of
// its own three traced rays carrying its part of the integral: the geometry and the flux follow
// the rays there, as a refined light image would, and their parts add up to the same power. A
// section whose quadrature ended at its first split keeps its one beam (its T is linear to the
// tolerance).
#pragma once
#include "beam_geometry.h"
#include "light_emitter.h"
#include "light_paths.h"

#include "scene/ray_tracer.h"
#include "scene/rgb.h"

#include <array>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

namespace caustic::bake {

struct ThroughputQuadratureSettings {
  // Integrate a section where its corner throughputs spread (max - min, band mean) by more than
  // this: the corner mean's error is a fraction of spread * measure (a sixth for a square-root
  // rise, about spread^2 / 12 of the power where T is smooth), so weak branches, whose
  // throughput is small everywhere, are left to the corner rule.
  double spread = 0.02;
  // Integrate it too, for its power only, where the corners' throughputs differ by more than
  // relativeSpread of the largest and by more than relativeFloor: a weak branch whose corner
  // rule is wrong by a large part of its own power though not of its triangle's (a grazing
  // reflection off glass of index 1.0016, with T from 1e-5 to 0.02 over a beam: its corner mean
  // was 2.6x the integral, and such beams were all that reached a part of the grid in issue 31's
  // soak scene spheres-1406211007). Such sections keep their one beam: their power is what the
  // corner rule gets wrong, their place inside the beam matters little against the strong
  // branches' (glass_sphere's rel. L1 0.1272% with their sub-beams, 0.1255% without, at 4.1 M
  // sections against 3.3 M).
  double relativeSpread = 0.5;
  double relativeFloor = 1e-4;
  // Such power-only sections take at most this many splits, and only on triangles whose rays
  // hold at most powerOnlyMaxPaths paths: in nested dispersive glass nearly every triangle holds
  // one of its hundreds of weak branches whose T varies by half, and each quadrature ray traces
  // all of them (the stress suite's nested_glass index 15: 5.1 s without the rule; with it, 24.5 s
  // at full depth (119,106 quadrature rays), 16.9 s at one split (31,482); with the path bound
  // 5.2 s). spheres-1406211007's P3: 1.13 at full depth, 1.25 at one split, 1.14 at two.
  int powerOnlyDepth = 2;
  int powerOnlyMaxPaths = 8;
  // Refine a sub-triangle while the children's estimate differs from its own by more than this
  // fraction of the triangle's power (times sqrt(light-image triangle / triangle) for the
  // children of edge refinement, whose power is a small part of their light-image triangle's).
  double tolerance = 1e-2;
  int maxDepth = 4;  // splits in four below the triangle; 0: the corners' mean (no integration)
  bool subBeams = true;  // deposit the sub-beams (false: the integral over the section's own beam)
};

// Which section of a beam's object path: nodes 0..k's codes (a prefix, adaptive_light_image.h).
using SectionPrefix = std::vector<uint32_t>;

// The throughput at the start of section `prefix` of a ray's path tree, if it has that section.
const Rgb* sectionThroughput(const std::vector<LightPath>& paths, const SectionPrefix& prefix);

// Whether the corners' throughputs of a section spread enough to be integrated, on a triangle
// that is `share` of its light-image triangle (edge refinement's children are parts of one):
// None (the corners' mean), Power (the integral, over the section's own beam) or SubBeams (the
// integral, deposited as the quadrature's sub-beams where it is not linear).
enum class ThroughputIntegration { None, Power, SubBeams };
ThroughputIntegration needsIntegration(const std::array<Rgb, 3>& corner, double share,
                                       const ThroughputQuadratureSettings& settings);

// The dispersed sections that differ only in their wavelength sample form one family (they are
// integrated, split and deposited together): family[i] is the index of the first prefix of i's
// family, i itself for a prefix without a wavelength and for the first of each family.
// prefixOf(i) gives prefix i of `count`.
template <class PrefixOf>
std::vector<size_t> wavelengthFamilies(size_t count, PrefixOf prefixOf) {
  std::vector<size_t> family(count);
  std::vector<std::pair<SectionPrefix, size_t>> firsts;  // the wavelength-blind key, its first section
  for (size_t i = 0; i < count; ++i) {
    family[i] = i;
    const SectionPrefix& prefix = prefixOf(i);
    if (prefixWavelength(prefix) < 0) continue;
    SectionPrefix key = withWavelength(prefix, 0);
    size_t f = 0;
    while (f < firsts.size() && firsts[f].first != key) ++f;
    if (f < firsts.size()) family[i] = firsts[f].second;
    else firsts.emplace_back(std::move(key), i);
  }
  return family;
}
inline std::vector<size_t> wavelengthFamilies(const std::vector<SectionPrefix>& prefixes) {
  return wavelengthFamilies(prefixes.size(), [&](size_t i) -> const SectionPrefix& { return prefixes[i]; });
}

// One part of a light-image triangle where a section's quadrature ended: its three rays (every one
// has the section) and the integral of the section's start throughput over it.
struct QuadratureBeam {
  std::array<BeamCorner, 3> corners;
  Rgb power{0.0};
};

// integrateThroughput's result, per section prefix: the integral over the whole triangle, and the
// sub-beams it is deposited as (empty: the triangle's own beam). The sub-beams' corners point into
// `traced`, which owns the quadrature's rays.
struct ThroughputIntegral {
  std::vector<Rgb> power;
  std::vector<std::vector<QuadratureBeam>> subBeams;
  std::vector<std::unique_ptr<std::vector<LightPath>>> traced;
};

// For each section prefix (every corner of v has it), the integral over light-image triangle v of
// the section's start throughput, per band: measure (sr, or m^2 for a directional light) times
// the mean throughput, and where it is not linear, the sub-beams that carry it (above).
// `powerOnly[i]`: section i is integrated for its power only (ThroughputIntegration::Power), to at
// most settings.powerOnlyDepth splits. `rays` counts the rays traced.
ThroughputIntegral integrateThroughput(const std::array<BeamCorner, 3>& v, const std::vector<SectionPrefix>& prefixes,
                                     double imageMeasure, const LightEmitter& emitter, const RayTracer& tracer,
                                     const PathTraceSettings& trace, const ThroughputQuadratureSettings& settings,
                                     const std::vector<uint8_t>& powerOnly, uint64_t& rays);

}  // namespace caustic::bake
