// Tests for bake/wavefront.h (paper section 3: the interpolated-wavefront flux density) against
// closed forms: spherical-wave propagation E = 1/r^2, the plane-mirror image source, the mirror
// equation and Coddington's sagittal/tangential foci, the single refracting surface, the ball lens
// (thick-lens paraxial focus, and a finite-difference ray tube of three closely traced rays off
// axis), curvature from a tessellated sphere's vertex normals, and the exact ellipsoid.
//
// Tolerances.
//  * kExact = 1e-12 relative: closed forms that the transfer equations reproduce exactly (no
//    approximation, only a few dozen rounded operations of order-1 values).
//  * kFocus = 1e-9 relative: focal distances -1/k from a curvature that is a difference of
//    order-1 terms (at most a few digits of cancellation).
//  * kParaxial = 1e-6 relative: a near-axis ray at 1e-5 rad, where the paraxial formula is off by
//    O((h/R)^2) ~ 1e-9.
//  * kTube = 1e-4 relative: a three-ray tube of angular size kTubeAngle = 1e-6 rad. The straight-
//    edged triangle of a curved tube is off by O(kTubeAngle) relative, with a factor that grows
//    near a focus (measured: 4.6e-6 at 0.038 before the first focus, shrinking linearly with
//    kTubeAngle), plus rounding of ~1e-16 / 1e-6 in the coordinate differences.
//  * kMesh = 1e-2 relative: vertex-normal curvature of a triangle spanning 0.02 rad of a sphere.
#include "bake/wavefront.h"
#include "scene/optics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace caustic::bake {
namespace {

constexpr double kExact = 1e-12;
constexpr double kFocus = 1e-9;
constexpr double kParaxial = 1e-6;
constexpr double kTube = 1e-4;
constexpr double kTubeAngle = 1e-6;
constexpr double kMesh = 1e-2;
constexpr double kPi = 3.14159265358979323846;

double relErr(double got, double want) { return std::abs(got - want) / std::abs(want); }
double deg(double d) { return d * kPi / 180.0; }

bool finite(const Wavefront& w) {
  return std::isfinite(w.q11) && std::isfinite(w.q12) && std::isfinite(w.q22) &&
         std::isfinite(w.fluxFactor) && isFinite(w.d) && isFinite(w.e1) && isFinite(w.e2);
}

void expectOrthonormalFrame(const Wavefront& w) {
  EXPECT_NEAR(w.d.length(), 1.0, kExact);
  EXPECT_NEAR(w.e1.dot(w.d), 0.0, kExact);
  EXPECT_NEAR(w.e2.dot(w.d), 0.0, kExact);
  EXPECT_NEAR((w.e1.cross(w.e2) - w.d).length(), 0.0, kExact);
}

// Two foci sorted ascending.
std::array<double, 2> sortedFoci(const Wavefront& w) {
  std::array<double, 2> f = focalDistances(w);
  std::sort(f.begin(), f.end());
  return f;
}

TEST(Wavefront, SphericalWavePropagation) {
  const double r0 = 0.7;
  const Wavefront w0 = wavefrontFromPointLight(normalized(Vec3(0.3, -0.5, 0.8)), r0);
  expectOrthonormalFrame(w0);
  EXPECT_LT(relErr(w0.fluxFactor, 1.0 / (r0 * r0)), kExact);
  for (double t : {-0.3, 0.1, 1.0, 10.0, 123.4}) {
    const Wavefront w = propagate(w0, t);
    const double r = r0 + t;
    EXPECT_LT(relErr(w.fluxFactor, 1.0 / (r * r)), kExact) << "t = " << t;
    EXPECT_LT(relErr(w.q11, 1.0 / r), kExact);
    EXPECT_LT(relErr(w.q22, 1.0 / r), kExact);
    EXPECT_NEAR(w.q12, 0.0, kExact / r);
  }
}

TEST(Wavefront, PropagationComposesAndKeepsAstigmatismAxes) {
  Wavefront w = wavefrontFromPointLight(Vec3(0, 0, 1), 1.0);
  w.q11 = 0.8; w.q12 = -0.35; w.q22 = -0.2; w.fluxFactor = 2.0;
  const Wavefront a = propagate(propagate(w, 0.4), 0.9), b = propagate(w, 1.3);
  EXPECT_NEAR(a.q11, b.q11, kExact);
  EXPECT_NEAR(a.q12, b.q12, kExact);
  EXPECT_NEAR(a.q22, b.q22, kExact);
  EXPECT_LT(relErr(a.fluxFactor, b.fluxFactor), kExact);
  // E(t) = E0 / det(I + tQ) = E0 / ((1 + t k1)(1 + t k2)).
  const double t = 1.3, det = (1 + t * 0.8) * (1 - t * 0.2) - t * t * 0.35 * 0.35;
  EXPECT_LT(relErr(b.fluxFactor, 2.0 / det), kExact);
}

TEST(Wavefront, FocusSaturatesAndFlipsSign) {
  // A cylindrical wave converging to a line focus 2 m ahead.
  Wavefront w = wavefrontFromPointLight(Vec3(0, 0, 1), 1.0);
  w.q11 = -0.5; w.q12 = 0.0; w.q22 = 0.0; w.fluxFactor = 1.0;
  const Wavefront atFocus = propagate(w, 2.0);
  EXPECT_TRUE(finite(atFocus));
  EXPECT_EQ(std::abs(atFocus.fluxFactor), kMaxWavefrontValue);
  EXPECT_LT(propagate(w, 2.0 + 1e-3).fluxFactor, 0.0);  // one focus crossed: negative
  EXPECT_LT(relErr(propagate(w, 3.0).fluxFactor, 1.0 / (1.0 - 1.5)), kExact);
  EXPECT_TRUE(finite(propagate(atFocus, 1.0)));
  EXPECT_TRUE(finite(wavefrontFromPointLight(Vec3(0, 0, 1), 0.0)));
}

TEST(Wavefront, FlatMirrorGivesTheImageSource) {
  const double a = 1.3, b = 0.8;
  const Vec3 n = normalized(Vec3(0.2, -0.4, 1.0));
  Vec3 t, bt;
  orthonormalBasis(n, t, bt);
  for (double angle : {0.0, 40.0, 75.0}) {
    const Vec3 d = t * std::sin(deg(angle)) - n * std::cos(deg(angle));
    const Vec3 r = reflect(d, n);
    const Wavefront w = propagate(reflectWavefront(wavefrontFromPointLight(d, a), flatCurvature(n), r), b);
    expectOrthonormalFrame(w);
    EXPECT_LT(relErr(w.fluxFactor, 1.0 / ((a + b) * (a + b))), kExact) << angle << " degrees";
    const auto k = principalCurvatures(w);
    EXPECT_LT(relErr(k[0], 1.0 / (a + b)), kExact);
    EXPECT_LT(relErr(k[1], 1.0 / (a + b)), kExact);
  }
}

// A concave spherical mirror (centre on the source side) at incidence angle i: the source is s
// before the mirror point; returns the reflected wavefront at the mirror.
Wavefront concaveMirror(double s, double radius, double incidence) {
  const Vec3 center(0.1, -0.2, 0.3);
  const Vec3 nIn = normalized(Vec3(-0.3, 0.5, 0.8));  // towards the centre
  const Vec3 p = center - nIn * radius;
  Vec3 t, b;
  orthonormalBasis(nIn, t, b);
  const Vec3 d = t * std::sin(incidence) - nIn * std::cos(incidence);
  const SurfaceCurvature sc = sphereCurvature(center, radius, p);
  return reflectWavefront(wavefrontFromPointLight(d, s), sc, reflect(d, sc.n));
}

TEST(Wavefront, ConcaveMirrorEquationAtNormalIncidence) {
  const double s = 3.0, radius = 2.0;
  const double sImage = 1.0 / (2.0 / radius - 1.0 / s);  // 1/s + 1/s' = 2/R: s' = 1.5
  const Wavefront w = concaveMirror(s, radius, 0.0);
  for (double f : focalDistances(w)) EXPECT_LT(relErr(f, sImage), kFocus);
  // Flux along the converging beam: E = (1/s^2) / (1 - t/s')^2; saturated but finite at s'.
  for (double t : {0.5, 1.2, 2.7}) {
    const double want = 1.0 / (s * s) / ((1.0 - t / sImage) * (1.0 - t / sImage));
    EXPECT_LT(relErr(propagate(w, t).fluxFactor, want), kExact) << "t = " << t;
  }
  // At the point focus both factors 1 + t k_i round to about +-1e-16: the magnitude saturates,
  // the sign is decided by rounding.
  EXPECT_TRUE(finite(propagate(w, sImage)));
  EXPECT_GT(std::abs(propagate(w, sImage).fluxFactor), 1e20);
}

TEST(Wavefront, ConcaveMirrorCoddingtonSagittalAndTangentialFoci) {
  const double s = 3.0, radius = 2.0;
  for (double angleDeg : {10.0, 40.0, 60.0}) {
    const double i = deg(angleDeg);
    const double tangential = 1.0 / (2.0 / (radius * std::cos(i)) - 1.0 / s);
    const double sagittal = 1.0 / (2.0 * std::cos(i) / radius - 1.0 / s);
    const Wavefront w = concaveMirror(s, radius, i);
    expectOrthonormalFrame(w);
    std::array<double, 2> want = {tangential, sagittal};
    std::sort(want.begin(), want.end());
    const auto got = sortedFoci(w);
    EXPECT_LT(relErr(got[0], want[0]), kFocus) << angleDeg << " degrees";
    EXPECT_LT(relErr(got[1], want[1]), kFocus) << angleDeg << " degrees";
    // The outgoing frame is (tangential, sagittal): Q is diagonal in it.
    EXPECT_LT(relErr(-1.0 / w.q11, tangential), kFocus);
    EXPECT_LT(relErr(-1.0 / w.q22, sagittal), kFocus);
    EXPECT_NEAR(w.q12, 0.0, kFocus);
  }
}

TEST(Wavefront, SingleRefractingSurfaceOnAxis) {
  // Axis +z, vertex at the origin; centre of curvature at z = R (R > 0: convex towards the source).
  const Vec3 d(0, 0, 1);
  const double s = 2.0;
  struct Case { double n1, n2, radius; };
  for (const Case c : {Case{1.0, 1.5, 0.5}, Case{1.0, 1.5, -0.8}, Case{1.5, 1.0, 0.7},
                       Case{1.33, 1.0, -0.4}}) {
    const SurfaceCurvature sc = sphereCurvature(Vec3(0, 0, c.radius), std::abs(c.radius), Vec3(0.0));
    const Wavefront w = refractWavefront(wavefrontFromPointLight(d, s), sc, d, c.n1, c.n2);
    // n1/s + n2/s' = (n2 - n1)/R; the refracted wave converges to s' (s' < 0: virtual image).
    const double sImage = c.n2 / ((c.n2 - c.n1) / c.radius - c.n1 / s);
    for (double f : focalDistances(w)) EXPECT_LT(relErr(f, sImage), kExact);
    EXPECT_LT(relErr(w.fluxFactor, 1.0 / (s * s)), kExact);  // cos_i = cos_t = 1
  }
}

// Ball lens: glass sphere of radius 0.5 and index 1.5 at the origin, point light 2.1 from its
// centre on -z.
constexpr double kBallRadius = 0.5, kBallIor = 1.5, kLightDistance = 2.1;
const Vec3 kBallLight(0.0, 0.0, -kLightDistance);

// Nearest (entering) or farther (leaving from a point on the sphere) root of |o + t d| = R.
double sphereRoot(const Vec3& o, const Vec3& d, bool nearRoot) {
  const double b = o.dot(d), c = o.dot(o) - kBallRadius * kBallRadius;
  const double h = std::sqrt(b * b - c);
  const double q = -b - std::copysign(h, b);  // stable pair of roots q and c / q
  const double t1 = q, t2 = c / q;
  return nearRoot ? std::min(t1, t2) : std::max(t1, t2);
}

struct BallExit {
  Vec3 point, dir;
  Wavefront wave;  // at the exit point, leaving
};

BallExit traceBall(const Vec3& d) {
  const double t1 = sphereRoot(kBallLight, d, true);
  const Vec3 p1 = kBallLight + d * t1;
  const Vec3 n1 = normalized(p1);
  const Vec3 d1 = *refract(d, n1, 1.0, kBallIor);
  Wavefront w = refractWavefront(wavefrontFromPointLight(d, t1), sphereCurvature(Vec3(0.0), kBallRadius, p1),
                                 d1, 1.0, kBallIor);
  const double t2 = sphereRoot(p1, d1, false);
  const Vec3 p2 = p1 + d1 * t2;
  const Vec3 n2 = normalized(p2);
  const Vec3 d2 = *refract(d1, -n2, kBallIor, 1.0);
  w = refractWavefront(propagate(w, t2), sphereCurvature(Vec3(0.0), kBallRadius, p2), d2, kBallIor, 1.0);
  return {p2, d2, w};
}

TEST(Wavefront, BallLensNearAxisMatchesThickLensFocus) {
  // Effective focal length nR / (2(n - 1)) from the centre (principal planes at the centre);
  // 1/s + 1/s' = 1/f with both measured from the centre.
  const double f = kBallIor * kBallRadius / (2.0 * (kBallIor - 1.0));
  const double sImage = 1.0 / (1.0 / f - 1.0 / kLightDistance);  // 7/6
  const Vec3 d = normalized(Vec3(1e-5 * std::cos(0.7), 1e-5 * std::sin(0.7), 1.0));
  const BallExit exit = traceBall(d);
  for (double focus : focalDistances(exit.wave)) EXPECT_LT(relErr(focus, sImage - kBallRadius), kParaxial);
  // E(z) = 1 / (s^2 (1 - z/s')^2): the cone from the source leaves the principal plane with the
  // same height and converges to the image point.
  for (double t : {0.0, 0.3, 1.5, 4.0}) {
    const double z = exit.point.z() + t * exit.dir.z();
    const double want = 1.0 / (kLightDistance * kLightDistance * std::pow(1.0 - z / sImage, 2));
    EXPECT_LT(relErr(propagate(exit.wave, t).fluxFactor, want), kParaxial) << "t = " << t;
  }
}

TEST(Wavefront, BallLensOffAxisMatchesThreeRayTube) {
  // A ray 8 degrees off axis (incidence about 36 degrees at the first surface), tilted out of the
  // coordinate planes. The tube is three rays kTubeAngle from it at 0, 120 and 240 degrees around
  // it: the triangle is centred on the central ray, so the first-order error of the area estimate
  // cancels (a one-sided triangle d0, d0 + eps a, d0 + eps b is off by ~60 eps here near a focus).
  const double off = deg(8.0), azimuth = 0.6;
  const Vec3 d0(std::sin(off) * std::cos(azimuth), std::sin(off) * std::sin(azimuth), std::cos(off));
  Vec3 a, b;
  orthonormalBasis(d0, a, b);
  Vec3 dirs[3];
  BallExit exits[3];
  for (int i = 0; i < 3; ++i) {
    const double angle = 2.0 * kPi * i / 3.0;
    dirs[i] = normalized(d0 + (a * std::cos(angle) + b * std::sin(angle)) * kTubeAngle);
    exits[i] = traceBall(dirs[i]);
  }
  const BallExit central = traceBall(d0);
  // Source cross-section on the plane at unit distance perpendicular to d0 (= solid angle).
  auto signedArea = [](const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& normal) {
    return 0.5 * (p1 - p0).cross(p2 - p0).dot(normal);
  };
  Vec3 s[3];
  for (int i = 0; i < 3; ++i) s[i] = dirs[i] / dirs[i].dot(d0);
  const double sourceArea = signedArea(s[0], s[1], s[2], d0);

  const Wavefront& w = central.wave;
  const auto foci = sortedFoci(w);
  ASSERT_GT(foci[0], 0.0);  // both foci ahead: converging in both sections
  const double between = 0.5 * (foci[0] + foci[1]);
  for (double L : {0.5 * foci[0], 0.2, between, 1.5 * foci[1] + 0.5}) {
    // The tube's cross-section on the plane through the central ray's point at L, perpendicular
    // to it; flux is conserved along the tube (no Fresnel factors on either side).
    const Vec3 planePoint = central.point + central.dir * L;
    Vec3 y[3];
    for (int i = 0; i < 3; ++i) {
      const double t = (planePoint - exits[i].point).dot(central.dir) / exits[i].dir.dot(central.dir);
      y[i] = exits[i].point + exits[i].dir * t;
    }
    const double tubeFlux = sourceArea / signedArea(y[0], y[1], y[2], central.dir);
    const double waveFlux = propagate(w, L).fluxFactor;
    EXPECT_LT(relErr(waveFlux, tubeFlux), kTube)
        << "L = " << L << " wave " << waveFlux << " tube " << tubeFlux;
  }
  EXPECT_LT(propagate(w, between).fluxFactor, 0.0);  // between the two foci: one crossed
}

// A triangle of a sphere (radius R, centre c) spanning `span` radians around direction axis.
struct SphereTriangle { Vec3 p[3], n[3]; };
SphereTriangle sphereTriangle(const Vec3& c, double radius, const Vec3& axis, double span) {
  Vec3 t, b;
  orthonormalBasis(axis, t, b);
  const Vec3 dirs[3] = {normalized(axis - t * span * 0.4 - b * span * 0.3),
                        normalized(axis + t * span * 0.6 - b * span * 0.2),
                        normalized(axis + t * span * 0.1 + b * span * 0.7)};
  SphereTriangle tri;
  for (int i = 0; i < 3; ++i) tri.n[i] = dirs[i], tri.p[i] = c + dirs[i] * radius;
  return tri;
}

std::array<double, 2> eigen(double s11, double s12, double s22) {
  Wavefront w;
  w.q11 = s11; w.q12 = s12; w.q22 = s22;
  return principalCurvatures(w);
}

TEST(Wavefront, MeshCurvatureFromSphereVertexNormals) {
  const double radius = 2.0;
  const Vec3 c(0.3, -1.0, 0.5);
  const SphereTriangle tri = sphereTriangle(c, radius, normalized(Vec3(0.4, 0.1, -0.9)), 0.02);
  for (const Vec3 bary : {Vec3(1.0 / 3, 1.0 / 3, 1.0 / 3), Vec3(0.7, 0.2, 0.1), Vec3(0.0, 0.5, 0.5)}) {
    const SurfaceCurvature s =
        meshCurvatureFromVertexNormals(tri.p[0], tri.p[1], tri.p[2], tri.n[0], tri.n[1], tri.n[2], bary);
    const auto k = eigen(s.s11, s.s12, s.s22);
    EXPECT_LT(relErr(k[0], 1.0 / radius), kMesh);
    EXPECT_LT(relErr(k[1], 1.0 / radius), kMesh);
    // Reflection off the mesh matches the analytic sphere's foci within the same tolerance.
    const Vec3 p = tri.p[0] * bary.x() + tri.p[1] * bary.y() + tri.p[2] * bary.z();
    const Vec3 d = normalized(Vec3(-0.2, 0.3, 1.0) - s.n * 0.5);
    const Wavefront in = wavefrontFromPointLight(d, 1.7);
    const auto fm = sortedFoci(reflectWavefront(in, s, reflect(d, s.n)));
    const SurfaceCurvature exact = sphereCurvature(c, radius, p);
    const auto fe = sortedFoci(reflectWavefront(in, exact, reflect(d, s.n)));
    EXPECT_LT(relErr(fm[0], fe[0]), kMesh);
    EXPECT_LT(relErr(fm[1], fe[1]), kMesh);
  }
  // Equal vertex normals (a flat-shaded triangle): zero curvature.
  const SurfaceCurvature flat = meshCurvatureFromVertexNormals(
      tri.p[0], tri.p[1], tri.p[2], tri.n[0], tri.n[0], tri.n[0], Vec3(0.2, 0.3, 0.5));
  EXPECT_EQ(flat.s11, 0.0);
  EXPECT_EQ(flat.s12, 0.0);
  EXPECT_EQ(flat.s22, 0.0);
}

TEST(Wavefront, MeshCurvatureFromCylinderVertexNormals) {
  // Cylinder of radius 0.8 around z: principal curvatures 0 (along z) and 1/R.
  const double radius = 0.8;
  const double phi[3] = {0.30, 0.32, 0.305};
  const double z[3] = {0.0, 0.004, 0.018};
  Vec3 p[3], n[3];
  for (int i = 0; i < 3; ++i)
    n[i] = Vec3(std::cos(phi[i]), std::sin(phi[i]), 0.0), p[i] = n[i] * radius + Vec3(0, 0, z[i]);
  const SurfaceCurvature s = meshCurvatureFromVertexNormals(p[0], p[1], p[2], n[0], n[1], n[2],
                                                            Vec3(0.3, 0.3, 0.4));
  const auto k = eigen(s.s11, s.s12, s.s22);
  EXPECT_LT(std::abs(k[0]), kMesh / radius);
  EXPECT_LT(relErr(k[1], 1.0 / radius), kMesh);
}

TEST(Wavefront, TransformedSphereIsAnExactEllipsoid) {
  // Unit sphere scaled by (a, b, c), rotated and translated. At the tip of the a axis the
  // principal curvatures are a/b^2 and a/c^2; at the tip of the c axis c/a^2 and c/b^2.
  const double a = 1.5, b = 0.6, c = 0.9;
  const Vec3 r0 = normalized(Vec3(1, 2, 2)), r1 = normalized(Vec3(2, 1, -2));
  const Vec3 r2 = r0.cross(r1), T(0.2, -0.7, 1.1);
  Scene scene;
  scene.materials.push_back({});
  Shape sphere;
  sphere.objectToWorld = Mat4(a * r0.x(), a * r0.y(), a * r0.z(), 0.0, b * r1.x(), b * r1.y(), b * r1.z(),
                              0.0, c * r2.x(), c * r2.y(), c * r2.z(), 0.0, T.x(), T.y(), T.z(), 1.0);
  sphere.worldToObject = sphere.objectToWorld.inverse();
  scene.shapes.push_back(sphere);
  struct Tip { Vec3 object; double k1, k2; Vec3 outward; };
  for (const Tip& tip : {Tip{Vec3(1, 0, 0), a / (b * b), a / (c * c), r0},
                         Tip{Vec3(0, 0, -1), c / (a * a), c / (b * b), -r2}}) {
    Hit hit;
    hit.shape = 0;
    hit.position = sphere.objectToWorld.transform(tip.object);
    const SurfaceCurvature s = surfaceCurvatureAt(scene, hit);
    EXPECT_NEAR((s.n - tip.outward).length(), 0.0, kExact);
    const auto k = eigen(s.s11, s.s12, s.s22);
    std::array<double, 2> want = {tip.k1, tip.k2};
    std::sort(want.begin(), want.end());
    EXPECT_LT(relErr(k[0], want[0]), kExact);
    EXPECT_LT(relErr(k[1], want[1]), kExact);
  }
}

TEST(Wavefront, InterpolationIsFrameIndependentAndSpherical) {
  const double r = 1.6;
  const Vec3 d = normalized(Vec3(0.1, 0.7, -0.2));
  Wavefront w0 = wavefrontFromPointLight(d, r);
  w0.q11 = 0.9; w0.q12 = 0.2; w0.q22 = -0.4;
  // The same wavefront in two rotated frames interpolates to itself.
  const double c = std::cos(0.8), s = std::sin(0.8);
  const Wavefront w1 = inFrame(w0, w0.e1 * c + w0.e2 * s, w0.e2 * c - w0.e1 * s);
  const Wavefront w2 = inFrame(w0, w0.e2, -w0.e1);
  const Wavefront wi = inFrame(interpolateWavefronts(w0, w1, w2, Vec3(0.2, 0.5, 0.3)), w0.e1, w0.e2);
  EXPECT_NEAR(wi.q11, 0.9, kExact);
  EXPECT_NEAR(wi.q12, 0.2, kExact);
  EXPECT_NEAR(wi.q22, -0.4, kExact);
  EXPECT_LT(relErr(wi.fluxFactor, w0.fluxFactor), kExact);
  // Three rays of one spherical wave 1e-3 rad apart: curvature 1/r to O(angle^2).
  Vec3 t, b;
  orthonormalBasis(d, t, b);
  const Wavefront a0 = wavefrontFromPointLight(d, r);
  const Wavefront a1 = wavefrontFromPointLight(normalized(d + t * 1e-3), r);
  const Wavefront a2 = wavefrontFromPointLight(normalized(d + b * 1e-3), r);
  const Wavefront ai = interpolateWavefronts(a0, a1, a2, Vec3(0.4, 0.3, 0.3));
  for (double k : principalCurvatures(ai)) EXPECT_LT(relErr(k, 1.0 / r), kParaxial);
  EXPECT_LT(relErr(ai.fluxFactor, 1.0 / (r * r)), kExact);
}

TEST(Wavefront, GrazingRefractionStaysFinite) {
  // Leaving a glass sphere (outward normal +z at the origin) exactly at the critical angle: the
  // refracted ray is tangent (cos_t = 0); curvature and flux saturate instead of becoming Inf.
  const double critical = std::asin(1.0 / 1.5);
  const Vec3 d(std::sin(critical), 0.0, std::cos(critical));
  const SurfaceCurvature sc = sphereCurvature(Vec3(0, 0, -1), 1.0, Vec3(0.0));
  const Wavefront w = refractWavefront(wavefrontFromPointLight(d, 0.4), sc, Vec3(1, 0, 0), 1.5, 1.0);
  EXPECT_TRUE(finite(w));
  EXPECT_EQ(std::abs(w.fluxFactor), kMaxWavefrontValue);
  EXPECT_TRUE(finite(propagate(w, 0.5)));
}

}  // namespace
}  // namespace caustic::bake
