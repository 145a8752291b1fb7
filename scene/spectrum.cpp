// CIE colour matching, the RGB-to-spectrum basis, Planck's law; see spectrum.h.
#include "spectrum.h"

#include <algorithm>
#include <cmath>

namespace caustic {
namespace {

#include "spectral_tables.inc"

// IEC 61966-2-1 (sRGB): XYZ -> linear sRGB (the same matrix tools/make_spectral_tables.py uses).
constexpr double kXyzToSrgb[3][3] = {{3.2406, -1.5372, -0.4986}, {-0.9689, 1.8758, 0.0415}, {0.0557, -0.2040, 1.0570}};

// Linear interpolation of a 5 nm table; 0 outside it.
double lookup(const double (&table)[kSpectralTableSize], double nm) {
  const double x = (nm - kSpectralTableMinNm) / kSpectralTableStepNm;
  if (!(x >= 0.0) || x > kSpectralTableSize - 1) return 0.0;
  const int i = std::min(int(x), kSpectralTableSize - 2);
  const double f = x - i;
  return table[i] * (1.0 - f) + table[i + 1] * f;
}

}  // namespace

Vec3 cieXyz(double nm) { return Vec3(lookup(kCieX, nm), lookup(kCieY, nm), lookup(kCieZ, nm)); }

Rgb srgbResponse(double nm) {
  const Vec3 xyz = cieXyz(nm);
  Rgb rgb;
  for (int c = 0; c < 3; ++c)
    rgb[c] = std::max(0.0, kXyzToSrgb[c][0] * xyz.x() + kXyzToSrgb[c][1] * xyz.y() + kXyzToSrgb[c][2] * xyz.z());
  return rgb;
}

Rgb spectralBasis(double nm) {
  // Held constant beyond the table's ends (a partition of unity everywhere).
  const double clamped = std::clamp(nm, kVisibleMinNm, kVisibleMaxNm);
  return Rgb(lookup(kBasisR, clamped), lookup(kBasisG, clamped), lookup(kBasisB, clamped));
}

double planck(double nm, double kelvin) {
  constexpr double h = 6.62607015e-34, c = 299792458.0, k = 1.380649e-23;
  const double l = nm * 1e-9;
  const double x = h * c / (l * k * kelvin);
  if (x > 700.0) return 0.0;  // exp overflows; the power there is below 1e-300 of the peak
  return 2.0 * h * c * c / (l * l * l * l * l) / std::expm1(x) * 1e-9;
}

double LightSpectrum::at(double nm, const Rgb& colour) const {
  switch (kind) {
    case Kind::Rgb: return dot(spectralBasis(nm), colour);
    case Kind::Blackbody: return planck(nm, kelvin);
    case Kind::Table: {
      if (table.empty() || nm < table.front()[0] || nm > table.back()[0]) return 0.0;
      const auto it = std::lower_bound(table.begin(), table.end(), nm, [](const std::array<double, 2>& e, double x) { return e[0] < x; });
      if (it == table.begin()) return (*it)[1];
      const auto& b = *it;
      const auto& a = *(it - 1);
      const double f = b[0] > a[0] ? (nm - a[0]) / (b[0] - a[0]) : 1.0;
      return a[1] + (b[1] - a[1]) * f;
    }
  }
  return 0.0;
}

Rgb spectrumColour(const LightSpectrum& spectrum) {
  Rgb sum(0.0), flat(0.0);
  for (int nm = int(kVisibleMinNm); nm <= int(kVisibleMaxNm); ++nm) {
    const double w = nm == int(kVisibleMinNm) || nm == int(kVisibleMaxNm) ? 0.5 : 1.0;  // trapezoid
    const Rgb r = srgbResponse(nm);
    sum += r * (w * spectrum.at(nm, Rgb(1.0)));
    flat += r * w;
  }
  const Rgb colour = sum / flat;
  const double mean = meanComponent(colour);
  return mean > 0.0 ? colour / mean : Rgb(0.0);
}

}  // namespace caustic
