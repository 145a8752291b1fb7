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
// not smooth: their count grows as 1/h there, not 1/h^2. The geometry of the beam (its three
// rays, its flux model) is unchanged: only the power it carries is integrated.
//
// A sample whose ray lacks the section's object path (a boundary inside the triangle that the
// corners did not see) stops the refinement of that section there; it keeps its estimate from the
// level above.
#pragma once
#include "beam_geometry.h"
#include "light_emitter.h"
#include "light_paths.h"

#include "scene/ray_tracer.h"
#include "scene/rgb.h"

#include <array>
#include <cstdint>
#include <vector>

namespace caustic::bake {

struct ThroughputQuadratureSettings {
  // Integrate a section where its corner throughputs spread (max - min, band mean) by more than
  // this: the corner mean's error is a fraction of spread * measure (a sixth for a square-root
  // rise, about spread^2 / 12 of the power where T is smooth), so weak branches, whose
  // throughput is small everywhere, are left to the corner rule.
  double spread = 0.02;
  // Refine a sub-triangle while the children's estimate differs from its own by more than this
  // fraction of the triangle's power (times sqrt(light-image triangle / triangle) for the
  // children of edge refinement, whose power is a small part of their light-image triangle's).
  double tolerance = 1e-2;
  int maxDepth = 4;  // splits in four below the triangle; 0: the corners' mean (no integration)
};

// Which section of a beam's object path: nodes 0..k's codes (a prefix, adaptive_light_image.h).
using SectionPrefix = std::vector<uint32_t>;

// The throughput at the start of section `prefix` of a ray's path tree, if it has that section.
const Rgb* sectionThroughput(const std::vector<LightPath>& paths, const SectionPrefix& prefix);

// Whether the corners' throughputs of a section spread enough to be integrated, on a triangle
// that is `share` of its light-image triangle (edge refinement's children are parts of one).
bool needsIntegration(const std::array<Rgb, 3>& corner, double share, const ThroughputQuadratureSettings& settings);

// For each section prefix (every corner of v has it), the integral over light-image triangle v of
// the section's start throughput, per band: measure (sr, or m^2 for a directional light) times
// the mean throughput. `rays` counts the rays traced.
std::vector<Rgb> integrateThroughput(const std::array<BeamCorner, 3>& v, const std::vector<SectionPrefix>& prefixes,
                                     double imageMeasure, const LightEmitter& emitter, const RayTracer& tracer,
                                     const PathTraceSettings& trace, const ThroughputQuadratureSettings& settings,
                                     uint64_t& rays);

}  // namespace caustic::bake
