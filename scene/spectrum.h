// Spectra and colour for dispersion (issue 14; the seed paper's section 4.3: sections "for a
// number of sampled wavelengths according to the spectrum of the light in the beam").
//
//  * Colour-matching: the CIE 1931 2-degree standard observer (the standard's 5 nm table,
//    380-780 nm, spectral_tables.inc from tools/make_spectral_tables.py), linearly interpolated,
//    through the IEC 61966-2-1 (sRGB) XYZ-to-linear-sRGB matrix. Its negative lobes (spectral
//    colours lie outside sRGB) are clipped at 0: a rainbow's colours are the nearest sRGB ones
//    and no grid value is ever negative.
//  * RGB to spectrum: Mallett & Yuksel 2019 ("Spectral Primary Decomposition for Rendering with
//    sRGB Reflectance"), solved for emission with an equal-energy white: s(l) = r B_r(l) +
//    g B_g(l) + b B_b(l) with B_r + B_g + B_b = 1 (white is flat), 0 <= B_i <= 1 (bounded) and
//    the smoothest such basis whose spectra have the colours of sRGB's primaries.
//  * Blackbody: Planck's law. Tabulated: (nm, relative power) pairs, linear between them, 0
//    outside.
#pragma once
#include "vec.h"

#include <array>
#include <vector>

namespace caustic {

inline constexpr double kVisibleMinNm = 380.0, kVisibleMaxNm = 780.0;  // the tables' range

// CIE 1931 x, y, z at `nm` (0 outside 380..780).
Vec3 cieXyz(double nm);
// Linear sRGB of a unit of power at `nm`, negative lobes clipped: max(M_sRGB (x, y, z), 0).
Rgb srgbResponse(double nm);
// The RGB-to-spectrum basis B_r, B_g, B_b at `nm` (each in [0, 1], summing to 1).
Rgb spectralBasis(double nm);
// Planck's spectral radiance at `nm` and `kelvin`, W / (m^2 sr nm).
double planck(double nm, double kelvin);

// What a light emits per wavelength, up to a scale (Light::spectrum).
struct LightSpectrum {
  enum class Kind { Rgb, Blackbody, Table };
  Kind kind = Kind::Rgb;
  double kelvin = 6500.0;
  std::vector<std::array<double, 2>> table;  // Table: (nm, relative power), nm increasing
  // The relative power at `nm` of a light of RGB `colour` (Kind::Rgb: the basis spectrum of the
  // colour; otherwise the blackbody or table, the colour ignored).
  double at(double nm, const Rgb& colour) const;
};

// The linear-sRGB colour of a spectral light, scaled so that its mean component is 1 (a light's
// intensity keeps its meaning); a flat spectrum gives (1, 1, 1) (each channel is divided by the
// flat spectrum's: the white point is equal energy, as the basis's). Integrated at 1 nm over
// 380..780 nm. Zero for a spectrum without power in the visible range.
Rgb spectrumColour(const LightSpectrum& spectrum);

}  // namespace caustic
