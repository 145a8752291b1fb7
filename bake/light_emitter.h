// What a light emits, as its light image sees it (paper section 2.2: "each point light can require
// up to six light images, defining a cube around the source"). The light image is a set of
// faces, each a quadtree of cells over (u, v) in [-1, 1]^2 (adaptive_light_image.h); a vertex of
// a face has a light-image coordinate, and the emitter turns it into a supporting ray and a
// triangle of three of them into the measure whose emission is the beam's power:
//  * point light: the six cube faces around it; the coordinate is the unit direction of the ray
//    (gnomonic, light_image.h), the measure the solid angle (sr), the emission I (W/sr);
//  * spot light: the same, restricted to the cells that meet its cone, each ray weighted by the
//    spot's falloff (Light::spotFactor) from the start, so the falloff is a throughput like any
//    other and the criteria refine where it varies;
//  * directional light (issue 15, item 2): one face, the rectangle that covers the specular
//    shapes' bounding spheres projected along the light's direction, on a plane upstream of the
//    whole scene; the coordinate is the ray's origin on that plane, every ray travels along the
//    light's direction, the measure is the triangle's area on the plane (m^2, perpendicular to
//    the rays) and the emission the irradiance E (W/m^2). The flux density of a beam is then
//    E * A0 * T / A, and a flat mirror's reflected patch carries exactly rho * E.
#pragma once
#include "light_image.h"
#include "light_paths.h"

#include "scene/ray_tracer.h"
#include "scene/scene.h"

#include <vector>

namespace caustic::bake {

class LightEmitter {
 public:
  // With a tracer, a point or spot light inside dielectric shapes starts its rays in their
  // region (scene/medium.h, mediumStackAt); without one, in the air.
  LightEmitter(const Scene& scene, const Light& light, const RayTracer* tracer = nullptr);

  const Light& light() const { return light_; }
  bool directional() const { return light_.isDirectional(); }
  // Faces of the light image: 6 (point, spot) or 1 (directional); 0 without specular shapes.
  int faceCount() const;
  // The light-image coordinate of face point (u, v) in [-1, 1]^2.
  Vec3 coordinate(int face, double u, double v) const;
  // Of lattice vertex (i, j) of a face at `resolution` cells per edge.
  Vec3 vertex(int face, int resolution, int i, int j) const {
    return coordinate(face, 2.0 * double(i) / resolution - 1.0, 2.0 * double(j) / resolution - 1.0);
  }
  // The coordinate halfway along a light-image edge (edge refinement, triangle_beams.cpp).
  Vec3 midpoint(const Vec3& a, const Vec3& b) const { return directional() ? (a + b) * 0.5 : normalized(a + b); }
  // The measure of the light-image triangle (a, b, c): solid angle (sr) or area (m^2).
  double measure(const Vec3& a, const Vec3& b, const Vec3& c) const;
  // Per channel: W/sr (point, spot) or W/m^2 (directional). Beam power = emission * measure * T.
  Rgb emission() const { return light_.intensityRgb(); }
  // The supporting ray through a coordinate.
  EmittedRay ray(const Vec3& coordinate) const;
  // Dispersion: the light's wavelength shares its rays carry (EmittedRay::wavelengthShares); the
  // vector must outlive the emitter's use.
  void setWavelengthShares(const std::vector<Rgb>* shares) { wavelengthShares_ = shares; }
  void trace(const RayTracer& tracer, const Vec3& coordinate, const PathTraceSettings& settings,
             std::vector<LightPath>& paths) const {
    traceEmittedRay(tracer, ray(coordinate), settings, paths);
  }
  // Which cells of a face can see a specular object (with a cell to spare), as specularCellMask.
  FaceMask mask(int face, int resolution) const;
  // The small-object criterion: a specular shape's bound, smaller than cell (i, j) of a face at
  // `resolution`, overlaps the cell (its rays may all miss it).
  bool smallShapeInCell(int face, int resolution, int i, int j) const;
  // The power the light emits (mean over channels, W): 4 pi I for a point light, the integral
  // of the falloff for a spot, E times the face's area for a directional light (what leaves
  // through its light image).
  double emittedPowerW() const;
  // The directional light's emission rectangle: origin (u = v = -1), its two edges (u, v from
  // -1 to 1) and the light's direction.
  struct Rectangle {
    Vec3 corner, edgeU, edgeV, direction;
  };
  const Rectangle& rectangle() const { return rect_; }
  // A directional light: the specular shapes' bounding spheres seen along it, in face units.
  struct Disc {
    double u, v, radius;
  };
  const std::vector<Disc>& specularDiscs() const { return discs_; }

 private:
  Light light_;
  const std::vector<Rgb>* wavelengthShares_ = nullptr;
  std::vector<DirectionCone> cones_;  // point and spot: the specular shapes' cones
  std::vector<Disc> discs_;           // directional
  Rectangle rect_{};
  MediumStack startMedia_;  // point and spot: the dielectrics around the light
};

}  // namespace caustic::bake
