// A dielectric's index of refraction as a function of wavelength (issue 14; the seed paper's
// section 4.3: "when a light beam interacts with a refractive surface ... we construct new
// sections for a number of sampled wavelengths"). Three published models:
//  * Cauchy: n = A + B / l^2 + C / l^4, l in micrometres (B in um^2, C in um^4);
//  * Sellmeier (glass catalogues, e.g. Schott's): n^2 = 1 + sum_i B_i l^2 / (l^2 - C_i), l in
//    micrometres, C_i in um^2;
//  * Abbe: n_d and the Abbe number V_d = (n_d - 1) / (n_F - n_C), through the two-term Cauchy
//    equation that glTF's KHR_materials_dispersion defines (its README, "Overview"):
//      B = (n_d - 1) / (V_d (l_F^-2 - l_C^-2)),  A = n_d - B / l_d^2,  n = max(A + B / l^2, 1),
//    with the Fraunhofer lines l_F = 486.13, l_d = 587.56, l_C = 656.27 nm. (Its rounded form,
//    n_d + (n_d - 1) / V_d (523655 / l^2 - 1.5168) with l in nm, agrees to 1e-5.) The extension
//    stores dispersion = 20 / V_d; scene_gltf.cpp maps it one to one.
// Material::ior of a dispersive dielectric is n(l_d): what every wavelength-blind part of the
// program (the renderer's eye rays, the reflection where a beam splits) uses.
#pragma once
#include <array>
#include <cmath>

namespace caustic {

inline constexpr double kFraunhoferF = 486.13, kFraunhoferD = 587.56, kFraunhoferC = 656.27;  // nm

struct Dispersion {
  enum class Model { None, Cauchy, Sellmeier, Abbe };
  Model model = Model::None;
  std::array<double, 3> cauchy{0.0, 0.0, 0.0};      // A, B (um^2), C (um^4)
  std::array<double, 3> sellmeierB{0.0, 0.0, 0.0};  // B1..B3
  std::array<double, 3> sellmeierC{0.0, 0.0, 0.0};  // C1..C3 (um^2)
  double nd = 1.5, abbe = 0.0;                      // Abbe model: n_d and V_d

  bool dispersive() const { return model != Model::None; }

  // The index at `nm` nanometres (finite for the validated inputs over 300..900 nm).
  double ior(double nm) const {
    const double l2 = (nm * 1e-3) * (nm * 1e-3);  // um^2
    switch (model) {
      case Model::Cauchy: return cauchy[0] + cauchy[1] / l2 + cauchy[2] / (l2 * l2);
      case Model::Sellmeier: {
        double n2 = 1.0;
        for (int i = 0; i < 3; ++i) n2 += sellmeierB[i] * l2 / (l2 - sellmeierC[i]);
        return std::sqrt(std::max(n2, 0.0));
      }
      case Model::Abbe: {
        const double invF = 1.0 / (kFraunhoferF * kFraunhoferF), invC = 1.0 / (kFraunhoferC * kFraunhoferC);
        const double b = (nd - 1.0) / (abbe * (invF - invC));  // nm^2
        const double a = nd - b / (kFraunhoferD * kFraunhoferD);
        return std::max(a + b / (nm * nm), 1.0);
      }
      case Model::None: break;
    }
    return nd;
  }
};

}  // namespace caustic
