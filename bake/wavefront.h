// Wavefront ("pencil", "ray tube") carried by a supporting ray: the local curvature of the
// wavefront and the flux density it implies, transferred along the ray and through specular
// reflections and refractions. Paper section 3 (Flux Density Computing): "The wavefronts are
// evaluated at the three intersection points Pi of the rays with this plane, and a barycentric
// interpolation of these wavefronts is assigned as the wavefront at P" -- the alternative to the
// triangle-area estimate E = I dOmega / dA, continuous (C0) across adjacent beams.
//
// Transfer equations (Stavroudis, "The Optics of Rays, Wavefronts and Caustics", 1972; Kneisly,
// JOSA 54, 1964; Shinya et al. 1987 "pencil tracing"; Mitchell & Hanrahan 1992):
//  * propagation by t in a homogeneous medium:  Q(t) = Q (I + tQ)^-1 = (Q + t det(Q) I) / det(I + tQ)
//    and E(t) = E(0) / det(I + tQ) = E(0) / ((1 + t k1)(1 + t k2)).
//  * at an interface (phase continuity to second order, the generalized Coddington equations):
//      etaT Pt^T Qt Pt = etaI Pi^T Qi Pi - (etaI dI.n - etaT dT.n) S
//    with S the surface shape operator in a tangent basis U = [u1 u2], Pi = [e1 e2]^T U for the
//    incident frame and Pt likewise for the outgoing one. With n facing the incident side
//    (dI.n = -cos_i, dT.n = -cos_t) the surface term is -(etaT cos_t - etaI cos_i) S for refraction
//    and +2 cos_i S for reflection (etaT = etaI, dT = reflected). The expression is invariant
//    under n -> -n (S flips with n), so either normal orientation may be passed.
//  * the flux density perpendicular to the ray changes by the cross-section ratio of the tube,
//    A_out / A_in = cos_t / cos_i (reflection: 1), i.e. E_out = E_in cos_i / cos_t.
//
// Sign conventions
//  * Wavefront curvature Q (1/m, symmetric 2x2 in the frame (e1, e2) perpendicular to d, with
//    e1 x e2 = d): positive = diverging. A point light at distance r gives Q = I / r. In ray
//    coordinates (x along e1/e2, z along d) the wavefront surface through the point is
//    z = -x^T Q x / 2 (it bends back towards the source of a diverging wave).
//  * Principal curvature k < 0: converging; the focus lies at distance -1/k ahead.
//  * Surface shape operator S (1/m): s_ij = u_i . dn/ds_j, derivative of the unit normal n along
//    the tangent directions. Positive where the surface bends away from n (a sphere with outward
//    normal: S = I / R; seen from inside, with the inward normal: S = -I / R).
//  * fluxFactor: E / I (1/m^2), the flux density perpendicular to the ray per unit intensity of the
//    light. It is SIGNED: after propagation through a focus (a zero of 1 + t k_i) it changes sign,
//    so sign(fluxFactor) = (-1)^(number of foci crossed). The physical flux density is
//    |fluxFactor| * I * throughput; the signed form keeps det(I + tQ) -- the tube's area ratio --
//    continuous for interpolation. A mirror's reversal of handedness does not change the sign.
//  * Fresnel factors, mirror reflectance and absorption are NOT included: the baker multiplies the
//    path throughput (PathNode::throughput) separately.
//  * At a focus (det(I + tQ) -> 0) or at grazing incidence (cos_t -> 0) the results saturate at
//    +-kMaxWavefrontValue instead of becoming Inf or NaN; no function here returns NaN or Inf for
//    finite input.
#pragma once
#include "scene/ray_tracer.h"
#include "scene/scene.h"

#include <array>

namespace caustic::bake {

// Saturation value for curvatures (1/m) and flux factors (1/m^2) at a focus or grazing incidence.
inline constexpr double kMaxWavefrontValue = 1e30;

struct Wavefront {
  Vec3 d{0.0, 0.0, 1.0};   // unit propagation direction
  Vec3 e1{1.0, 0.0, 0.0};  // unit, perpendicular to d
  Vec3 e2{0.0, 1.0, 0.0};  // unit, e1 x e2 = d
  double q11 = 0.0, q12 = 0.0, q22 = 0.0;  // curvature matrix Q in (e1, e2), 1/m, + = diverging
  double fluxFactor = 0.0;  // signed E / I, 1/m^2 (see the sign conventions above)
};

// Local second-order description of a surface at a point: unit normal n (either orientation),
// tangent basis (u1, u2) perpendicular to n, and the symmetric shape operator
// S = [[s11, s12], [s12, s22]] (1/m), s_ij = u_i . dn/ds_j (positive where the surface bends away
// from n).
struct SurfaceCurvature {
  Vec3 n{0.0, 0.0, 1.0};
  Vec3 u1{1.0, 0.0, 0.0};
  Vec3 u2{0.0, 1.0, 0.0};
  double s11 = 0.0, s12 = 0.0, s22 = 0.0;
};

// Spherical wave from a point light, observed at `distance` (> 0) along unit direction d:
// Q = I / distance, fluxFactor = 1 / distance^2. A distance of zero saturates.
Wavefront wavefrontFromPointLight(const Vec3& d, double distance);
// Plane wave of a directional light along unit d: Q = 0, fluxFactor = 1 (E / E_sun, the flux
// factor of a directional light's paths is relative to its irradiance, not per W/sr).
Wavefront planeWave(const Vec3& d);

// Transfer by distance t along the ray (t may be negative to go back). Through a focus the flux
// factor changes sign; at the focus itself it saturates at +-kMaxWavefrontValue.
Wavefront propagate(const Wavefront& w, double t);

// Principal curvatures k1 <= k2 (eigenvalues of Q), 1/m.
std::array<double, 2> principalCurvatures(const Wavefront& w);
// Signed distances to the two foci along the ray, -1/k for each principal curvature (ordered
// like principalCurvatures): positive ahead (converging), negative behind (diverging; the virtual
// source). A flat principal section gives +-kMaxWavefrontValue.
std::array<double, 2> focalDistances(const Wavefront& w);

// Re-expresses w in another frame (e1, e2) perpendicular to w.d (e.g. to compare matrices).
Wavefront inFrame(const Wavefront& w, const Vec3& e1, const Vec3& e2);

// Surface constructors.
// Sphere in world space: outward normal, S = I / radius.
SurfaceCurvature sphereCurvature(const Vec3& centerWorld, double radiusWorld, const Vec3& pointWorld);
// A sphere (centre, radius in object space) under any invertible affine transform (an ellipsoid):
// exact shape operator of the implicit surface |worldToObject(x) - c|^2 = r^2, outward normal.
SurfaceCurvature transformedSphereCurvature(const Vec3& centerObject, double radiusObject,
                                            const Mat4& worldToObject, const Vec3& pointWorld);
// A plane: zero curvature.
SurfaceCurvature flatCurvature(const Vec3& n);
// Smooth mesh: the derivative of the interpolated vertex-normal field n(b) = normalize(sum b_i n_i)
// across triangle (p0, p1, p2), projected to the tangent plane of n(b) and symmetrized.
// barycentrics = (b0, b1, b2), summing to 1. The normal follows the vertex normals' orientation.
SurfaceCurvature meshCurvatureFromVertexNormals(const Vec3& p0, const Vec3& p1, const Vec3& p2,
                                                const Vec3& n0, const Vec3& n1, const Vec3& n2,
                                                const Vec3& barycentrics);
// The curvature of the scene surface at a hit: spheres (any affine transform) analytically, disks
// and flat-shaded meshes flat, meshes with vertex normals through their normals. n is the hit's
// shading normal.
SurfaceCurvature surfaceCurvatureAt(const Scene& scene, const Hit& hit);

// Wavefront leaving a mirror along reflectedDir (unit; normally reflect(in.d, s.n)).
Wavefront reflectWavefront(const Wavefront& in, const SurfaceCurvature& s, const Vec3& reflectedDir);
// Wavefront refracted along refractedDir (unit, Snell-consistent with s.n) from index etaI to etaT.
Wavefront refractWavefront(const Wavefront& in, const SurfaceCurvature& s, const Vec3& refractedDir,
                           double etaI, double etaT);

// Barycentric interpolation of three wavefronts evaluated on one plane (paper section 3): the
// direction is the normalized blend, the curvature tensors E Q E^T are blended in world space and
// projected onto the blended direction's frame, and the signed flux factors are blended linearly.
Wavefront interpolateWavefronts(const Wavefront& w0, const Wavefront& w1, const Wavefront& w2,
                                const Vec3& barycentrics);

}  // namespace caustic::bake
