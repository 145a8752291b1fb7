// Per-light spectral deposit maps; see spectral_response.h.
#include "spectral_response.h"

#include "scene/errors.h"

#include <cmath>
#include <sstream>

#include <algorithm>
#include <cmath>

namespace caustic::bake {

bool sceneIsDispersive(const Scene& scene) {
  for (const Shape& s : scene.shapes)
    if (scene.materials[size_t(s.material)].dispersive()) return true;
  return false;
}

std::vector<double> wavelengthSamples(const BakeSettings& settings) {
  const int n = std::max(2, settings.wavelengthSamples);
  std::vector<double> nm(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i)
    nm[size_t(i)] = settings.wavelengthMinNm + (settings.wavelengthMaxNm - settings.wavelengthMinNm) * i / (n - 1);
  return nm;
}

void checkDispersionAtSamples(const Scene& scene) {
  if (!sceneIsDispersive(scene)) return;
  const std::vector<double> samples = wavelengthSamples(scene.bake);
  const bool gltf = scene.sourcePath.size() >= 5 && (scene.sourcePath.rfind(".gltf") == scene.sourcePath.size() - 5 ||
                                                     scene.sourcePath.rfind(".glb") == scene.sourcePath.size() - 4);
  for (std::size_t i = 0; i < scene.materials.size(); ++i) {
    const Material& m = scene.materials[i];
    if (!m.dispersive()) continue;
    for (const double nm : samples) {
      const double n = m.dispersion.ior(nm);
      if (std::isfinite(n) && n >= 1.0 && n <= 10.0) continue;
      std::ostringstream msg;
      msg.precision(9);
      msg << scene.sourcePath << ": /materials/" << i
          << (gltf ? "/extensions/KHR_materials_dispersion/dispersion" : "/dispersion") << ": the dispersion gives an index of "
          << n << " at " << nm << " nm, a wavelength the bake samples (" << samples.size() << " samples over "
          << scene.bake.wavelengthMinNm << ".." << scene.bake.wavelengthMaxNm
          << " nm); it must be finite and in [1, 10]";
      throw InputError(msg.str());
    }
  }
}

std::pair<double, double> sampleCell(const std::vector<double>& samplesNm, int w) {
  const size_t i = size_t(w);
  const double lo = i == 0 ? samplesNm.front() : 0.5 * (samplesNm[i - 1] + samplesNm[i]);
  const double hi = i + 1 == samplesNm.size() ? samplesNm.back() : 0.5 * (samplesNm[i] + samplesNm[i + 1]);
  return {lo, hi};
}

std::vector<Rgb> wavelengthShares(const std::vector<double>& samplesNm, const Light& light) {
  const SpectralResponse response(light, samplesNm.front(), samplesNm.back());
  std::vector<Rgb> shares;
  for (size_t w = 0; w < samplesNm.size(); ++w) {
    const auto [lo, hi] = sampleCell(samplesNm, int(w));
    const Rgb m = response.between(lo, hi).apply(Rgb(1.0));  // the whole range gives the colour
    Rgb share;
    for (int c = 0; c < 3; ++c)
      share[c] = light.colour[c] > 0.0 ? m[c] / light.colour[c] : 1.0 / double(samplesNm.size());
    shares.push_back(share);
  }
  return shares;
}

std::vector<Rgb> wavelengthShares(const std::vector<double>& samplesNm) { return wavelengthShares(samplesNm, Light{}); }

SpectralResponse::SpectralResponse(const Light& light, double minNm, double maxNm) : min_(minNm), max_(maxNm) {
  const int n = std::max(1, int(std::ceil(maxNm - minNm)));  // about 1 nm
  step_ = (maxNm - minNm) / n;
  auto s = [&](double nm) { return light.spectrum.at(nm, light.colour); };
  // The per-light white balance: integral of r s_L per channel over the range (trapezoid).
  Rgb total(0.0);
  for (int i = 0; i <= n; ++i) {
    const double nm = minNm + i * step_;
    total += srgbResponse(nm) * (s(nm) * step_ * (i == 0 || i == n ? 0.5 : 1.0));
  }
  Rgb balance(0.0);
  for (int c = 0; c < 3; ++c) balance[c] = total[c] > 0.0 ? light.colour[c] / total[c] : 0.0;
  auto integrand = [&](double nm) {
    const Rgb r = srgbResponse(nm) * s(nm);
    return r * balance;
  };
  cumulative_.resize(size_t(n) + 1);
  Rgb previous = integrand(minNm);
  for (int i = 1; i <= n; ++i) {
    const Rgb next = integrand(minNm + i * step_);
    cumulative_[size_t(i)].weight = cumulative_[size_t(i) - 1].weight + (previous + next) * (0.5 * step_);
    previous = next;
  }
}

ColourMap SpectralResponse::cumulative(double nm) const {
  const double x = std::clamp((nm - min_) / step_, 0.0, double(cumulative_.size() - 1));
  const size_t i = std::min(size_t(x), cumulative_.size() - 2);
  const double f = x - double(i);
  return {cumulative_[i].weight * (1.0 - f) + cumulative_[i + 1].weight * f};
}

ColourMap SpectralResponse::density(double nm) const {
  const double a = std::max(min_, nm - 0.5 * step_), b = std::min(max_, nm + 0.5 * step_);
  ColourMap m = between(a, b);
  m.weight /= std::max(1e-300, b - a);
  return m;
}

double SpectralResponse::fluxWeightedMean(double a, double b, const std::function<double(double)>& g) const {
  a = std::clamp(a, min_, max_);
  b = std::clamp(b, min_, max_);
  if (!(b > a)) return g(0.5 * (a + b));
  double weight = 0.0, weighted = 0.0;
  for (double x = a; x < b;) {
    double next = std::min(b, min_ + (std::floor((x - min_) / step_) + 1.0) * step_);  // the next table node
    if (!(next > x)) next = std::min(b, next + step_);
    const double w = meanComponent(between(x, next).weight);
    weight += w;
    weighted += w * g(0.5 * (x + next));
    x = next;
  }
  return weight > 0.0 ? weighted / weight : g(0.5 * (a + b));
}

ColourMap SpectralResponse::between(double a, double b) const {
  const ColourMap hi = cumulative(b), lo = cumulative(a);
  ColourMap m;
  // The integrand is >= 0 (clipped response, spectra >= 0): differences of equal cumulative
  // values that interpolation rounds apart are clamped to 0, not left at -1e-18.
  for (int c = 0; c < 3; ++c) m.weight[c] = std::max(0.0, hi.weight[c] - lo.weight[c]);
  return m;
}

}  // namespace caustic::bake
