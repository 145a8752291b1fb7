#include "scene_hash.h"

#include "density_field.h"

#include <cstdint>
#include <cstdio>
#include <cstring>

namespace caustic {
namespace {

class Fnv1a64 {
 public:
  void bytes(const void* data, size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < n; ++i) h_ = (h_ ^ p[i]) * 0x100000001b3ull;
  }
  void u64(uint64_t v) { bytes(&v, sizeof v); }
  void f64(double v) {
    if (v == 0.0) v = 0.0;  // -0 and +0 are the same value
    bytes(&v, sizeof v);
  }
  void vec(const Vec3& v) { f64(v.x()), f64(v.y()), f64(v.z()); }
  void colour(const Rgb& c) { f64(c.r()), f64(c.g()), f64(c.b()); }  // the same bytes as vec's
  uint64_t value() const { return h_; }

 private:
  uint64_t h_ = 0xcbf29ce484222325ull;
};

void hashLights(Fnv1a64& h, const Scene& scene) {
  h.u64(scene.lights.size());
  for (const Light& l : scene.lights) {
    h.vec(l.position);
    h.colour(l.intensityRgb());
    // Point lights hash as they always did (files baked before spot and directional lights match).
    if (l.type != LightType::Point) {
      h.u64(uint64_t(l.type));
      h.vec(l.direction);
      h.vec(Vec3(l.innerConeRadians, l.outerConeRadians, l.coneWidthFloor));
    }
    if (l.spectrum.kind != LightSpectrum::Kind::Rgb) {  // format version 3; RGB lights hash as before
      h.u64(uint64_t(l.spectrum.kind) + 100);
      h.f64(l.spectrum.kelvin);
      for (const auto& e : l.spectrum.table) h.f64(e[0]), h.f64(e[1]);
    }
  }
}

void hashMaterial(Fnv1a64& h, const Material& m) {
  h.u64(uint64_t(m.kind));
  h.colour(m.albedo);
  h.colour(m.reflectance);
  h.f64(m.ior);
  if (m.absorbs()) {  // clear materials hash as they always did
    h.colour(m.attenuationColour);
    h.f64(m.attenuationDistance);
  }
  if (m.dispersive()) {  // format version 3; non-dispersive materials hash as before
    const Dispersion& d = m.dispersion;
    h.u64(uint64_t(d.model) + 100);
    for (double x : d.cauchy) h.f64(x);
    for (double x : d.sellmeierB) h.f64(x);
    for (double x : d.sellmeierC) h.f64(x);
    h.f64(d.nd), h.f64(d.abbe);
  }
}

void hashShape(Fnv1a64& h, const Shape& s) {
  h.u64(uint64_t(s.kind));
  h.u64(uint64_t(s.material));
  h.vec(s.center);
  h.f64(s.radius);
  h.vec(s.normal);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) h.f64(s.objectToWorld(r, c));
  h.u64(s.mesh.positions.size());
  for (const Vec3& p : s.mesh.positions) h.vec(p);
  h.u64(s.mesh.normals.size());
  for (const Vec3& n : s.mesh.normals) h.vec(n);
  h.u64(s.mesh.triangles.size());
  for (const auto& t : s.mesh.triangles) h.bytes(t.data(), sizeof(uint32_t) * 3);
}

// Participating media (format version 2); scenes without them hash as they always did.
void hashMedia(Fnv1a64& h, const Scene& scene) {
  if (scene.media.empty()) return;
  h.u64(scene.media.size());
  for (const Medium& m : scene.media) {
    h.colour(m.absorption);
    h.colour(m.scattering);
    h.f64(m.g);
    if (m.density) {  // heterogeneous: the grid's file, its placement and values, the step
      h.bytes(m.density->source().data(), m.density->source().size());
      h.vec(m.density->boundsMin());
      h.vec(m.density->boundsMax());
      h.f64(m.density->maxDensity());
      h.f64(m.densityStep);
      h.u64(m.density->valuesHash());  // another grid at the same path, bounds and maximum differs
    }
  }
  h.u64(uint64_t(int64_t(scene.sceneMedium)));
  for (const Shape& s : scene.shapes) h.u64(uint64_t(int64_t(s.medium)));
}

}  // namespace

uint64_t shapeContentHash(const Scene& scene, size_t shape) {
  Fnv1a64 h;
  const Shape& s = scene.shapes.at(shape);
  hashShape(h, s);
  hashMaterial(h, scene.materials.at(size_t(s.material)));
  h.u64(uint64_t(int64_t(s.medium)));
  return h.value();
}

uint64_t sceneContentHashWithoutShapes(const Scene& scene) {
  Fnv1a64 h;
  hashLights(h, scene);
  h.u64(scene.materials.size());
  for (const Material& m : scene.materials) hashMaterial(h, m);
  h.u64(scene.shapes.size());
  hashMedia(h, scene);
  return h.value();
}

std::string sceneContentHash(const Scene& scene) {
  Fnv1a64 h;
  hashLights(h, scene);
  h.u64(scene.materials.size());
  for (const Material& m : scene.materials) hashMaterial(h, m);
  h.u64(scene.shapes.size());
  for (const Shape& s : scene.shapes) hashShape(h, s);
  hashMedia(h, scene);
  char text[32];
  std::snprintf(text, sizeof text, "fnv1a64:%016llx", static_cast<unsigned long long>(h.value()));
  return text;
}

}  // namespace caustic
