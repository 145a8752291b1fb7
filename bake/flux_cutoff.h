// The flux density cutoff (paper section 5.2, bake.flux_cutoff): sections of a beam past where it
// stays fainter than a fraction of the scene's peak node flux density are not rasterized.
#pragma once
#include "beam_geometry.h"
#include "light_emitter.h"

#include <array>
#include <cstddef>

namespace caustic::bake {

// The largest node flux density (W/m^2, as in lastSectionAboveCutoff) of the beams of one
// light-image triangle: the scene's peak, for the relative flux density cutoff, is the largest
// over all triangles.
double peakNodeFluxDensity(const std::array<BeamCorner, 3>& v, const LightEmitter& emitter);

// Flux density cutoff (paper 5.2): the index of the last section of a beam worth rasterizing.
// E_k = I dOmega T_k / A_k at node k, A_k the area of the rays' node triangle perpendicular to
// the section leaving it (terminal node: arriving). Section k (node k -> k+1) is kept when E_k or
// E_{k+1} reaches the cutoff or when the triangle's orientation flips inside it (a focus: the
// beam reconverges between its ends); every section after the last kept one is cut. Returns
// nodeCount - 2 (keep all) when nothing is cut.
size_t lastSectionAboveCutoff(const std::array<const LightPath*, 3>& rays, double iOmegaMean, double cutoff,
                              bool escapes);

}  // namespace caustic::bake
