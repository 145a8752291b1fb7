// Participating media (issue 13; Briere and Poulin section 3.2 "Shading", Fig. 9 and Fig. 11):
// homogeneous absorbing and scattering media that fill the scene's air or the inside of a closed
// dielectric shape, and the Henyey-Greenstein phase function their single scattering uses.
//
// Regions. A point of the scene is in the air (outside every dielectric) or inside the innermost
// dielectric shape around it. The air holds Scene::sceneMedium (none: clear air); a dielectric's
// inside holds its Shape::medium, or, without one, its material's Beer-Lambert absorption
// (absorbing glass, Material::absorption; clear glass: nothing). An "interface" material is a
// dielectric of index 1 (index-matched: light crosses it unbent, unreflected), so a medium can be
// bounded by any closed shape without a visible surface. MediumStack tracks the region along a ray.
#pragma once
#include "density_field.h"
#include "scene.h"

#include <array>
#include <cmath>
#include <cstdint>

namespace caustic {

class RayTracer;

// Per-band exp(-sigma length).
inline Rgb beerLambert(const Rgb& sigma, double length) {
  return Rgb(std::exp(-sigma.r() * length), std::exp(-sigma.g() * length), std::exp(-sigma.b() * length));
}

// The Henyey-Greenstein phase function (1/sr) for the cosine between the light's propagation
// direction and the scattered direction: (1 - g^2) / (4 pi (1 + g^2 - 2 g cos)^(3/2)).
inline double henyeyGreenstein(double g, double cosTheta) {
  const double denom = 1.0 + g * g - 2.0 * g * cosTheta;
  return (1.0 - g * g) / (4.0 * M_PI * denom * std::sqrt(denom));
}

// The scattering properties of one point of the scene (what its region holds).
// With a density field (heterogeneous) the coefficients are per unit density.
struct MediumProperties {
  Rgb absorption{0.0};  // sigma_a, 1/scene unit (per unit density when heterogeneous)
  Rgb scattering{0.0};  // sigma_s, 1/scene unit (per unit density when heterogeneous)
  double g = 0.0;       // Henyey-Greenstein anisotropy
  const DensityField* density = nullptr;  // null: homogeneous
  double densityStep = 0.0;               // quadrature step along rays (world units)
  Rgb extinction() const { return absorption + scattering; }
  bool attenuates() const { return extinction() != Rgb(0.0); }
  bool scatters() const { return scattering != Rgb(0.0); }
  // The optical-depth factor of a path: its length (homogeneous) or the integral of the
  // density along it (heterogeneous); the transmittance is beerLambert(extinction(), that).
  double depth(const Vec3& origin, const Vec3& dir, double length) const {
    return density ? density->integral(origin, dir, length, densityStep) : length;
  }
  Rgb transmittance(const Vec3& origin, const Vec3& dir, double length) const {
    return beerLambert(extinction(), depth(origin, dir, length));
  }
};

// What region `shape` (-1: the air) holds.
MediumProperties regionMedium(const Scene& scene, int shape);

// True when some region of the scene scatters light (a medium with sigma_s > 0): the baker then
// rasterizes beams through that region's whole volume, and the renderer shades it.
bool sceneHasScatteringMedia(const Scene& scene);
// True when some region attenuates light (a medium, or absorbing glass): tracers skip all region
// bookkeeping otherwise.
bool sceneHasAttenuatingRegions(const Scene& scene);

// The dielectric shapes a ray is inside, innermost last; the region is the innermost one's.
// Entering a dielectric pushes it; leaving one removes it wherever it is (tolerating shapes that
// overlap). Deeper nesting than kCapacity keeps the outer kCapacity shapes.
class MediumStack {
 public:
  static constexpr int kCapacity = 8;
  int region() const { return size_ > 0 ? shapes_[size_t(size_ - 1)] : -1; }
  bool empty() const { return size_ == 0; }
  void enter(int shape) {
    if (size_ < kCapacity) shapes_[size_t(size_++)] = int16_t(shape);
  }
  void leave(int shape) {
    for (int i = size_ - 1; i >= 0; --i)
      if (shapes_[size_t(i)] == shape) {
        for (int k = i; k + 1 < size_; ++k) shapes_[size_t(k)] = shapes_[size_t(k + 1)];
        --size_;
        return;
      }
  }
  // Crossing a dielectric's surface by refraction (or through an interface).
  void cross(int shape, bool entering) { entering ? enter(shape) : leave(shape); }

 private:
  std::array<int16_t, kCapacity> shapes_{};
  int size_ = 0;
};

// The dielectric shapes that contain point p (closed shapes, by the parity of the crossings of a
// ray from p), innermost last: where a light or the camera starts. Empty when the scene has no
// dielectrics (no ray is traced).
MediumStack mediumStackAt(const RayTracer& tracer, const Vec3& p);

}  // namespace caustic
