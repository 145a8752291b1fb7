// Wavefront transfer along supporting rays (paper section 3, "Flux Density Computing": the
// interpolated-wavefront estimate of the flux density). Equations and sign conventions are stated
// in wavefront.h: propagation Q(t) = Q (I + tQ)^-1, E(t) = E / det(I + tQ); the generalized
// Coddington equations (Stavroudis 1972, Kneisly 1964) at reflections and refractions; the
// cross-section ratio cos_t / cos_i for the flux density across an interface.
//
// Numerics. Propagation works on the principal curvatures (eigen-decomposition of the 2x2 Q) so
// that a focus in one principal section does not spoil the other by cancellation. Every division
// that can reach zero (a focus, grazing incidence, a point light at distance 0) goes through
// saturatingDivide, which returns +-kMaxWavefrontValue instead of Inf or NaN.
#include "bake/wavefront.h"

#include <cmath>

namespace caustic::bake {
namespace {

// Directions whose cross product is shorter than this are treated as parallel (normal incidence):
// the plane of incidence is then undefined and the outgoing frame is transported instead.
constexpr double kParallelTolerance = 1e-12;

double clampMagnitude(double v) {
  return std::max(-kMaxWavefrontValue, std::min(kMaxWavefrontValue, v));
}

// num / den, saturated at +-kMaxWavefrontValue; 0/0 is 0 (nothing to divide).
double saturatingDivide(double num, double den) {
  if (num == 0.0) return 0.0;
  if (den == 0.0) return std::copysign(kMaxWavefrontValue, num);
  const double r = num / den;
  if (!std::isfinite(r)) return std::copysign(kMaxWavefrontValue, num) * std::copysign(1.0, den);
  return clampMagnitude(r);
}

// A unit vector perpendicular to d, as close as possible to v; falls back to any perpendicular.
Vec3 perpendicularTo(const Vec3& d, const Vec3& v) {
  const Vec3 p = v - d * v.dot(d);
  if (p.length() > kParallelTolerance) return normalized(p);
  Vec3 t, b;
  orthonormalBasis(d, t, b);
  return t;
}

// The world-space curvature tensor E Q E^T of w applied to v (a 3x3 symmetric map that is zero
// along w.d).
Vec3 tensorApply(const Wavefront& w, const Vec3& v) {
  const double a = w.e1.dot(v), b = w.e2.dot(v);
  return w.e1 * (w.q11 * a + w.q12 * b) + w.e2 * (w.q12 * a + w.q22 * b);
}

// Symmetric 2x2 eigen-decomposition: eigenvalues k1 <= k2 and the angle of k1's eigenvector in
// the (e1, e2) frame.
struct Principal {
  double k1, k2, c, s;  // eigenvector of k1 = (c, s); of k2 = (-s, c)
};

Principal principal(double q11, double q12, double q22) {
  const double mean = 0.5 * (q11 + q22);
  const double radius = std::hypot(0.5 * (q11 - q22), q12);
  // The eigenvector of the smaller eigenvalue is at angle (atan2(2 q12, q11 - q22) + pi) / 2.
  const double angle = 0.5 * std::atan2(-2.0 * q12, -(q11 - q22));
  return {mean - radius, mean + radius, std::cos(angle), std::sin(angle)};
}

// The outgoing frame at an interface: e2 perpendicular to the plane of incidence (sagittal),
// e1 = e2 x d in it (tangential); at normal incidence the incoming e2 is transported.
void outgoingFrame(const Wavefront& in, const Vec3& n, const Vec3& dOut, Vec3& e1, Vec3& e2) {
  const Vec3 sagittal = in.d.cross(n);
  e2 = perpendicularTo(dOut, sagittal.length() > kParallelTolerance ? sagittal : in.e2);
  e1 = e2.cross(dOut);
}

// The shared interface transfer (see wavefront.h):
//   etaT Pt^T Qt Pt = etaI Pi^T Qi Pi - (etaI dI.n - etaT dT.n) S.
Wavefront transferAtInterface(const Wavefront& in, const SurfaceCurvature& s, const Vec3& outDir,
                              double etaI, double etaT) {
  Wavefront out;
  out.d = normalized(outDir);
  outgoingFrame(in, s.n, out.d, out.e1, out.e2);

  // Incident curvature seen on the surface's tangent basis, plus the surface term.
  const double surfaceFactor = etaI * in.d.dot(s.n) - etaT * out.d.dot(s.n);
  const double m11 = etaI * s.u1.dot(tensorApply(in, s.u1)) - surfaceFactor * s.s11;
  const double m12 = etaI * s.u1.dot(tensorApply(in, s.u2)) - surfaceFactor * s.s12;
  const double m22 = etaI * s.u2.dot(tensorApply(in, s.u2)) - surfaceFactor * s.s22;

  // Pt = [e1 e2]^T [u1 u2]; Qt = Pt^-T M Pt^-1 / etaT = adj(Pt)^T M adj(Pt) / (etaT det(Pt)^2).
  const double p11 = out.e1.dot(s.u1), p12 = out.e1.dot(s.u2);
  const double p21 = out.e2.dot(s.u1), p22 = out.e2.dot(s.u2);
  const double det = p11 * p22 - p12 * p21;
  // adj(Pt) = [[p22, -p12], [-p21, p11]]; its columns a1 = (p22, -p21), a2 = (-p12, p11).
  const double a1u = p22, a1v = -p21, a2u = -p12, a2v = p11;
  auto form = [&](double xu, double xv, double yu, double yv) {
    return xu * (m11 * yu + m12 * yv) + xv * (m12 * yu + m22 * yv);
  };
  const double scale = etaT * det * det;
  out.q11 = saturatingDivide(form(a1u, a1v, a1u, a1v), scale);
  out.q12 = saturatingDivide(form(a1u, a1v, a2u, a2v), scale);
  out.q22 = saturatingDivide(form(a2u, a2v, a2u, a2v), scale);

  // Flux density perpendicular to the ray: E_out = E_in cos_i / cos_t (no Fresnel factor).
  const double cosI = std::abs(in.d.dot(s.n));
  const double cosT = std::abs(out.d.dot(s.n));
  out.fluxFactor = saturatingDivide(in.fluxFactor * cosI, cosT);
  return out;
}

SurfaceCurvature flatWithBasis(const Vec3& n) {
  SurfaceCurvature s;
  s.n = normalized(n);
  orthonormalBasis(s.n, s.u1, s.u2);
  return s;
}

}  // namespace

Wavefront wavefrontFromPointLight(const Vec3& d, double distance) {
  Wavefront w;
  w.d = normalized(d);
  orthonormalBasis(w.d, w.e1, w.e2);
  w.q11 = w.q22 = saturatingDivide(1.0, distance);
  w.q12 = 0.0;
  w.fluxFactor = std::abs(saturatingDivide(w.q11, distance));
  return w;
}

Wavefront planeWave(const Vec3& d) {
  Wavefront w;
  w.d = normalized(d);
  orthonormalBasis(w.d, w.e1, w.e2);
  w.q11 = w.q12 = w.q22 = 0.0;
  w.fluxFactor = 1.0;
  return w;
}

Wavefront propagate(const Wavefront& w, double t) {
  const Principal p = principal(w.q11, w.q12, w.q22);
  const double a1 = 1.0 + t * p.k1, a2 = 1.0 + t * p.k2;
  const double k1 = saturatingDivide(p.k1, a1), k2 = saturatingDivide(p.k2, a2);
  Wavefront out = w;
  // Q(t) = R diag(k1, k2) R^T with R = [[c, -s], [s, c]].
  out.q11 = clampMagnitude(k1 * p.c * p.c + k2 * p.s * p.s);
  out.q12 = clampMagnitude((k1 - k2) * p.c * p.s);
  out.q22 = clampMagnitude(k1 * p.s * p.s + k2 * p.c * p.c);
  // Divide by each factor in turn: a1 * a2 can underflow where each alone does not.
  out.fluxFactor = saturatingDivide(saturatingDivide(w.fluxFactor, a1), a2);
  return out;
}

std::array<double, 2> principalCurvatures(const Wavefront& w) {
  const Principal p = principal(w.q11, w.q12, w.q22);
  return {p.k1, p.k2};
}

std::array<double, 2> focalDistances(const Wavefront& w) {
  const std::array<double, 2> k = principalCurvatures(w);
  auto focal = [](double ki) { return ki == 0.0 ? -kMaxWavefrontValue : saturatingDivide(-1.0, ki); };
  return {focal(k[0]), focal(k[1])};
}

Wavefront inFrame(const Wavefront& w, const Vec3& e1, const Vec3& e2) {
  Wavefront out = w;
  out.e1 = e1;
  out.e2 = e2;
  out.q11 = e1.dot(tensorApply(w, e1));
  out.q12 = e1.dot(tensorApply(w, e2));
  out.q22 = e2.dot(tensorApply(w, e2));
  return out;
}

SurfaceCurvature sphereCurvature(const Vec3& centerWorld, double radiusWorld, const Vec3& pointWorld) {
  SurfaceCurvature s = flatWithBasis(pointWorld - centerWorld);
  s.s11 = s.s22 = saturatingDivide(1.0, radiusWorld);
  return s;
}

SurfaceCurvature transformedSphereCurvature(const Vec3& centerObject, double radiusObject,
                                            const Mat4& worldToObject, const Vec3& pointWorld) {
  // f(x) = |M^T x + t - c|^2 - r^2 with OpenVDB's row-vector matrices (x_obj = x M + t), so
  // grad f = 2 M v (v = x_obj - c) and Hess f = 2 M M^T; the shape operator of the implicit
  // surface with n = grad f / |grad f| is u_i^T Hess f u_j / |grad f| = u_i^T M M^T u_j / |M v|.
  const Vec3 v = worldToObject.transform(pointWorld) - centerObject;
  auto mul = [&](const Vec3& x) {  // M x
    return Vec3(worldToObject(0, 0) * x.x() + worldToObject(0, 1) * x.y() + worldToObject(0, 2) * x.z(),
                worldToObject(1, 0) * x.x() + worldToObject(1, 1) * x.y() + worldToObject(1, 2) * x.z(),
                worldToObject(2, 0) * x.x() + worldToObject(2, 1) * x.y() + worldToObject(2, 2) * x.z());
  };
  auto mulT = [&](const Vec3& x) {  // M^T x
    return Vec3(worldToObject(0, 0) * x.x() + worldToObject(1, 0) * x.y() + worldToObject(2, 0) * x.z(),
                worldToObject(0, 1) * x.x() + worldToObject(1, 1) * x.y() + worldToObject(2, 1) * x.z(),
                worldToObject(0, 2) * x.x() + worldToObject(1, 2) * x.y() + worldToObject(2, 2) * x.z());
  };
  const Vec3 g = mul(v);
  SurfaceCurvature s = flatWithBasis(g);
  const double gLen = g.length();
  const Vec3 a1 = mulT(s.u1), a2 = mulT(s.u2);  // u_i^T M M^T u_j = (M^T u_i).(M^T u_j)
  s.s11 = saturatingDivide(a1.dot(a1), gLen);
  s.s12 = saturatingDivide(a1.dot(a2), gLen);
  s.s22 = saturatingDivide(a2.dot(a2), gLen);
  (void)radiusObject;  // the point lies on the surface; the radius is implied by it
  return s;
}

SurfaceCurvature flatCurvature(const Vec3& n) { return flatWithBasis(n); }

SurfaceCurvature meshCurvatureFromVertexNormals(const Vec3& p0, const Vec3& p1, const Vec3& p2,
                                                const Vec3& n0, const Vec3& n1, const Vec3& n2,
                                                const Vec3& barycentrics) {
  const Vec3 nSum = n0 * barycentrics.x() + n1 * barycentrics.y() + n2 * barycentrics.z();
  const double len = nSum.length();
  const Vec3 geometric = (p1 - p0).cross(p2 - p0);
  if (!(len > 0.0)) return flatWithBasis(geometric);
  SurfaceCurvature s = flatWithBasis(nSum);
  // With X(u, v) = p0 + u (p1 - p0) + v (p2 - p0) and n(u, v) = N / |N|, N = b0 n0 + u n1 + v n2
  // (b0 = 1 - u - v): dn/du = (I - n n^T)(n1 - n0) / |N|, dn/dv likewise; the tangential parts of
  // dn and dX are what the shape operator relates (dn = S dX), and u_i . dX ignores the normal part.
  const Vec3 dnDu = (n1 - n0) / len, dnDv = (n2 - n0) / len;
  const Vec3 dxDu = p1 - p0, dxDv = p2 - p0;
  // A = [u_i . dX], D = [u_i . dn]; S = D A^-1, symmetrized.
  const double a11 = s.u1.dot(dxDu), a12 = s.u1.dot(dxDv), a21 = s.u2.dot(dxDu), a22 = s.u2.dot(dxDv);
  const double d11 = s.u1.dot(dnDu), d12 = s.u1.dot(dnDv), d21 = s.u2.dot(dnDu), d22 = s.u2.dot(dnDv);
  const double det = a11 * a22 - a12 * a21;
  // A triangle seen edge-on from its shading normal has no usable parameterization: flat.
  if (!(std::abs(det) > kParallelTolerance * dxDu.cross(dxDv).length())) return s;
  // A^-1 = [[a22, -a12], [-a21, a11]] / det.
  const double s11 = (d11 * a22 - d12 * a21) / det;
  const double s12 = (-d11 * a12 + d12 * a11) / det;
  const double s21 = (d21 * a22 - d22 * a21) / det;
  const double s22 = (-d21 * a12 + d22 * a11) / det;
  s.s11 = clampMagnitude(s11);
  s.s12 = clampMagnitude(0.5 * (s12 + s21));
  s.s22 = clampMagnitude(s22);
  return s;
}

SurfaceCurvature surfaceCurvatureAt(const Scene& scene, const Hit& hit) {
  const Shape& shape = scene.shapes[hit.shape];
  switch (shape.kind) {
    case ShapeKind::Sphere:
      return transformedSphereCurvature(shape.center, shape.radius, shape.worldToObject, hit.position);
    case ShapeKind::Disk:
      return flatCurvature(hit.geometricNormal);
    case ShapeKind::TriangleMesh: break;
  }
  const TriangleMesh& mesh = shape.mesh;
  if (mesh.normals.empty() || hit.primitive < 0) return flatCurvature(hit.geometricNormal);
  const auto& tri = mesh.triangles[hit.primitive];
  const Vec3 &p0 = mesh.positions[tri[0]], &p1 = mesh.positions[tri[1]], &p2 = mesh.positions[tri[2]];
  // Barycentrics of the hit point (projected onto the triangle's plane).
  const Vec3 e1 = p1 - p0, e2 = p2 - p0, r = hit.position - p0;
  const double d11 = e1.dot(e1), d12 = e1.dot(e2), d22 = e2.dot(e2);
  const double r1 = r.dot(e1), r2 = r.dot(e2);
  const double den = d11 * d22 - d12 * d12;
  if (!(den > 0.0)) return flatCurvature(hit.geometricNormal);
  const double u = (d22 * r1 - d12 * r2) / den, v = (d11 * r2 - d12 * r1) / den;
  SurfaceCurvature s = meshCurvatureFromVertexNormals(
      p0, p1, p2, mesh.normals[tri[0]], mesh.normals[tri[1]], mesh.normals[tri[2]],
      Vec3(1.0 - u - v, u, v));
  if (s.n.dot(hit.shadingNormal) < 0.0) {  // follow the hit's orientation; S flips with n
    s.n = -s.n;
    s.u2 = -s.u2;  // keep (u1, u2, n) right-handed
    s.s11 = -s.s11;  // s12 = u1 . dn/ds2 keeps its sign (both n and s2 flip)
    s.s22 = -s.s22;
  }
  return s;
}

Wavefront reflectWavefront(const Wavefront& in, const SurfaceCurvature& s, const Vec3& reflectedDir) {
  return transferAtInterface(in, s, reflectedDir, 1.0, 1.0);
}

Wavefront refractWavefront(const Wavefront& in, const SurfaceCurvature& s, const Vec3& refractedDir,
                           double etaI, double etaT) {
  return transferAtInterface(in, s, refractedDir, etaI, etaT);
}

Wavefront interpolateWavefronts(const Wavefront& w0, const Wavefront& w1, const Wavefront& w2,
                                const Vec3& barycentrics) {
  const double b[3] = {barycentrics.x(), barycentrics.y(), barycentrics.z()};
  const Wavefront* w[3] = {&w0, &w1, &w2};
  Wavefront out;
  out.d = normalized(w0.d * b[0] + w1.d * b[1] + w2.d * b[2]);
  if (!(out.d.length() > 0.0)) out.d = w0.d;
  out.e1 = perpendicularTo(out.d, w0.e1);
  out.e2 = out.d.cross(out.e1);
  out.q11 = out.q12 = out.q22 = out.fluxFactor = 0.0;
  for (int i = 0; i < 3; ++i) {
    out.q11 += b[i] * out.e1.dot(tensorApply(*w[i], out.e1));
    out.q12 += b[i] * out.e1.dot(tensorApply(*w[i], out.e2));
    out.q22 += b[i] * out.e2.dot(tensorApply(*w[i], out.e2));
    out.fluxFactor += b[i] * w[i]->fluxFactor;
  }
  out.q11 = clampMagnitude(out.q11);
  out.q12 = clampMagnitude(out.q12);
  out.q22 = clampMagnitude(out.q22);
  out.fluxFactor = clampMagnitude(out.fluxFactor);
  return out;
}

}  // namespace caustic::bake
