// What each wavelength of a dispersed beam deposits into the RGB grids (issue 14; the seed
// paper's section 4.3 samples wavelengths "according to the spectrum of the light in the beam").
//
// A light emits s_L(l) per wavelength (scene/spectrum.h: the basis spectrum of its RGB colour, or
// its blackbody or table). A wavelength l carrying RGB throughput t (the path's Fresnel and
// mirror factors; grey through clear glass) deposits, per channel c,
//     r_L,c(l) s_L(l) t_c,   r_L(l) = diag(colour_L / integral r s_L) r(l),
// r the CIE 1931 response through the sRGB matrix (negative lobes clipped, scene/spectrum.h) and
// r_L that response white-balanced per light, so that the wavelengths add up to exactly the
// light's colour (integral r_L s_L = colour_L): a beam that splits and stays together deposits
// the colour it had before splitting, and every channel's power is conserved through the split
// whatever the throughput (reading an RGB throughput as a spectrum through the basis would mix
// channels and create or lose power in strongly dispersive glass, as the stress suite found;
// measurements: docs/design-measurements.md, "Channel-wise colour maps"). SpectralResponse
// tabulates the cumulative integral of r_L s_L over the bake's range at about 1 nm and returns it
// over any interval: sub-intervals always add up to the whole.
#pragma once
#include "scene/scene.h"

#include <array>
#include <functional>
#include <utility>
#include <vector>

namespace caustic::bake {

// The map RGB throughput -> RGB deposit of a wavelength interval: a weight per channel.
struct ColourMap {
  Rgb weight{0.0};
  Rgb apply(const Rgb& t) const { return weight * t; }
};

// Whether any dielectric of the scene disperses (else a bake does no spectral work at all).
bool sceneIsDispersive(const Scene& scene);

// The bake's wavelength samples: BakeSettings::wavelengthSamples evenly spaced over
// [wavelengthMinNm, wavelengthMaxNm], both ends included.
std::vector<double> wavelengthSamples(const BakeSettings& settings);

// Every dispersive dielectric's index at every wavelength the bake samples (wavelengthSamples of
// scene.bake, after --settings and --wavelengths) must be finite and in [1, 10] (the loaders check
// the models over 360..830 nm; this checks the very wavelengths used). Throws InputError
// "SCENE: /materials/i/dispersion: ... at W nm" (glTF: .../KHR_materials_dispersion/dispersion).
void checkDispersionAtSamples(const Scene& scene);

// Each sample's share of each colour channel of a white light, over the interval it stands for
// alone (sampleCell): the weights of the reflection shared by all wavelengths where a ray splits
// (light_paths.cpp). Each channel's shares sum to 1.
std::vector<Rgb> wavelengthShares(const std::vector<double>& samplesNm);
// The same for a light's own spectrum and colour (its colour maps; a channel the light does not
// emit gets equal shares): the baker's per-light weights, which keep the split power exact.
std::vector<Rgb> wavelengthShares(const std::vector<double>& samplesNm, const Light& light);

// The interval sample w stands for alone: half-way to its neighbours, the range's ends at the ends.
std::pair<double, double> sampleCell(const std::vector<double>& samplesNm, int w);

class SpectralResponse {
 public:
  SpectralResponse(const Light& light, double minNm, double maxNm);
  // The deposit map of the wavelengths in [a, b] (clamped to the range).
  ColourMap between(double a, double b) const;
  // The map per nanometre at `nm` (the derivative of the cumulative map; the photon baseline's
  // wavelength-per-photon deposits, which average to `between` over the range).
  ColourMap density(double nm) const;
  // The mean over [a, b] of g(wavelength) weighted by what each wavelength deposits (band mean),
  // by the table's ~1 nm pieces, each piece's g at its centre: where in [a, b] a sub-beam's flux
  // sits (triangle_beams.cpp places it there, so a narrow line between two samples lands where
  // its own wavelength goes). g at the middle where [a, b] carries nothing.
  double fluxWeightedMean(double a, double b, const std::function<double(double)>& g) const;
  double minNm() const { return min_; }
  double maxNm() const { return max_; }

 private:
  ColourMap cumulative(double nm) const;
  double min_, max_, step_;
  std::vector<ColourMap> cumulative_;  // at min_ + i step_
};

}  // namespace caustic::bake
