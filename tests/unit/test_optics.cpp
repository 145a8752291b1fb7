// Tests for scene/optics.h against closed forms: Snell's law, the Fresnel equations (energy
// conservation with an independently computed transmittance, normal incidence, Brewster's angle),
// total internal reflection at the critical angle asin(1/n), the dielectric split used at beam
// nodes, and mirror reflection.
//
// Tolerances. Every quantity checked here is computed in double precision by a handful of
// multiplications, one or two square roots and a normalization, so its rounding error is a few
// ulp (~1e-15 for values of order 1; indices go up to 3, which adds at most a factor of a few).
// kTol = 1e-12 leaves three orders of magnitude for that rounding and is still six orders below
// any real formula error (a wrong cosine, a swapped index or a missing factor shows up at 1e-6
// or far above). Angles near the critical angle are offset by kAngleStep = 1e-6 rad, far enough
// that the sign of 1 - sin^2(thetaT) is decided by the geometry and not by rounding.
#include "scene/optics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace caustic {
namespace {

constexpr double kTol = 1e-12;        // see the comment at the top of the file
constexpr double kAngleStep = 1e-6;   // radians, offset from the critical angle
constexpr double kPi = 3.14159265358979323846;

// Indices of refraction (relative, inside / outside) swept by the tests, from barely
// refracting to beyond diamond.
const std::vector<double> kIors = {1.0001, 1.01, 1.1, 1.333, 1.5, 1.77, 2.0, 2.42, 3.0};

// A few surface frames, so that nothing depends on the normal being an axis.
struct Frame {
  Vec3 n;  // unit surface normal
  Vec3 t;  // unit tangent, perpendicular to n
};

std::vector<Frame> frames() {
  std::vector<Frame> out;
  const Vec3 normals[] = {Vec3(0, 0, 1), Vec3(0, 0, -1), Vec3(1, 2, 3), Vec3(-0.3, 0.9, -0.1),
                          Vec3(1, 0, 0)};
  for (const Vec3& raw : normals) {
    const Vec3 n = normalized(raw);
    Vec3 t, b;
    orthonormalBasis(n, t, b);
    out.push_back({n, normalized(t + b * 0.37)});  // a tangent that is not a basis vector
  }
  return out;
}

// The unit propagation direction arriving at angle theta from the normal, travelling against n
// (d·n = -cos(theta) < 0), in the plane spanned by n and t.
Vec3 incoming(const Frame& f, double theta) { return f.t * std::sin(theta) - f.n * std::cos(theta); }

// Angles of incidence in [0, 89.9] degrees.
std::vector<double> incidenceAngles() {
  std::vector<double> a;
  for (int i = 0; i <= 899; i += 7) a.push_back(i * 0.1 * kPi / 180.0);
  a.push_back(89.9 * kPi / 180.0);
  return a;
}

// sin of the angle between unit vector v and the normal line of n.
double sinToNormal(const Vec3& v, const Vec3& n) { return v.cross(n).length(); }

// Unpolarized Fresnel transmittance (energy) from the transmission amplitude coefficients,
// computed independently of fresnelDielectric: T = (etaT cosT)/(etaI cosI) (ts^2 + tp^2)/2.
double fresnelTransmittance(double cosI, double etaI, double etaT) {
  const double sinT = etaI / etaT * std::sqrt(1.0 - cosI * cosI);
  const double cosT = std::sqrt(1.0 - sinT * sinT);
  const double ts = 2.0 * etaI * cosI / (etaI * cosI + etaT * cosT);
  const double tp = 2.0 * etaI * cosI / (etaT * cosI + etaI * cosT);
  return (etaT * cosT) / (etaI * cosI) * 0.5 * (ts * ts + tp * tp);
}

// Both directions through an interface of relative index n: entering (1 -> n) and leaving (n -> 1).
struct Crossing {
  double etaI, etaT;
};
std::vector<Crossing> crossings(double n) { return {{1.0, n}, {n, 1.0}}; }

// The critical angle for etaI > etaT, or pi/2 when there is none.
double criticalAngle(double etaI, double etaT) {
  return etaI > etaT ? std::asin(etaT / etaI) : 0.5 * kPi;
}

TEST(Optics, SnellsLawHoldsOverSweepOfAnglesAndIndicesBothWays) {
  int checked = 0;
  for (const Frame& f : frames()) {
    for (double n : kIors) {
      for (const Crossing& c : crossings(n)) {
        const double thetaC = criticalAngle(c.etaI, c.etaT);
        for (double theta : incidenceAngles()) {
          if (theta >= thetaC - kAngleStep) continue;  // total internal reflection: tested below
          const Vec3 d = incoming(f, theta);
          const auto t = refract(d, f.n, c.etaI, c.etaT);
          ASSERT_TRUE(t.has_value()) << "n=" << n << " etaI=" << c.etaI << " theta=" << theta;
          const double sinI = sinToNormal(d, f.n);
          const double sinT = sinToNormal(*t, f.n);
          EXPECT_NEAR(c.etaI * sinI, c.etaT * sinT, kTol)
              << "n=" << n << " etaI=" << c.etaI << " theta=" << theta;
          // The refracted ray crosses to the other side of the surface.
          EXPECT_LT(t->dot(f.n), 0.0);
          ++checked;
        }
      }
    }
  }
  EXPECT_GT(checked, 1000);
}

TEST(Optics, RefractedDirectionIsUnitAndCoplanarWithIncidentAndNormal) {
  for (const Frame& f : frames()) {
    for (double n : kIors) {
      for (const Crossing& c : crossings(n)) {
        const double thetaC = criticalAngle(c.etaI, c.etaT);
        for (double theta : incidenceAngles()) {
          if (theta >= thetaC - kAngleStep) continue;
          const Vec3 d = incoming(f, theta);
          const auto t = refract(d, f.n, c.etaI, c.etaT);
          ASSERT_TRUE(t.has_value());
          EXPECT_NEAR(t->length(), 1.0, kTol);
          // Coplanar: t has no component along d x n (the normal of the plane of incidence).
          EXPECT_NEAR(d.cross(f.n).dot(*t), 0.0, kTol);
          // Same side of the normal line as d: the tangential components point the same way.
          if (theta > 0.0) {
            EXPECT_GT(t->dot(f.t), 0.0);
          }
        }
      }
    }
  }
}

TEST(Optics, NormalIncidenceGoesStraightThrough) {
  for (const Frame& f : frames()) {
    for (double n : kIors) {
      for (const Crossing& c : crossings(n)) {
        const auto t = refract(-f.n, f.n, c.etaI, c.etaT);
        ASSERT_TRUE(t.has_value());
        EXPECT_NEAR((*t + f.n).length(), 0.0, kTol);
      }
    }
  }
}

TEST(Optics, FresnelReflectancePlusTransmittanceIsOneAndReflectanceIsInUnitInterval) {
  for (double n : kIors) {
    for (const Crossing& c : crossings(n)) {
      const double thetaC = criticalAngle(c.etaI, c.etaT);
      for (double theta : incidenceAngles()) {
        if (theta >= thetaC - kAngleStep) continue;
        const double cosI = std::cos(theta);
        const double R = fresnelDielectric(cosI, c.etaI, c.etaT);
        const double T = fresnelTransmittance(cosI, c.etaI, c.etaT);
        EXPECT_GE(R, 0.0);
        EXPECT_LE(R, 1.0);
        EXPECT_NEAR(R + T, 1.0, kTol) << "n=" << n << " etaI=" << c.etaI << " theta=" << theta;
        // The sign of cosI does not matter (the function takes |cos|).
        EXPECT_EQ(R, fresnelDielectric(-cosI, c.etaI, c.etaT));
      }
    }
  }
}

TEST(Optics, FresnelAtNormalIncidenceMatchesClosedForm) {
  for (double n : kIors) {
    for (const Crossing& c : crossings(n)) {
      const double r0 = (c.etaI - c.etaT) / (c.etaI + c.etaT);
      EXPECT_NEAR(fresnelDielectric(1.0, c.etaI, c.etaT), r0 * r0, kTol) << "n=" << n;
    }
  }
  // Glass in air: the textbook 4%.
  EXPECT_NEAR(fresnelDielectric(1.0, 1.0, 1.5), 0.04, kTol);
}

TEST(Optics, FresnelAtBrewsterAngleIsHalfTheSPolarizedReflectance) {
  // At Brewster's angle tan(thetaB) = etaT / etaI the p amplitude vanishes (thetaI + thetaT = 90
  // degrees), so the unpolarized R is rs^2 / 2 with rs = (etaI^2 - etaT^2) / (etaI^2 + etaT^2).
  // Brewster's angle is below the critical angle, so this holds in both directions.
  for (double n : kIors) {
    for (const Crossing& c : crossings(n)) {
      const double thetaB = std::atan(c.etaT / c.etaI);
      ASSERT_LT(thetaB, criticalAngle(c.etaI, c.etaT));
      const double a = c.etaI * c.etaI;
      const double b = c.etaT * c.etaT;
      const double rs = (a - b) / (a + b);
      EXPECT_NEAR(fresnelDielectric(std::cos(thetaB), c.etaI, c.etaT), 0.5 * rs * rs, kTol)
          << "n=" << n << " etaI=" << c.etaI;
      // thetaI + thetaT = 90 degrees there: the refracted ray is perpendicular to the reflected one.
      const Frame f{Vec3(0, 0, 1), Vec3(1, 0, 0)};
      const Vec3 d = incoming(f, thetaB);
      const auto t = refract(d, f.n, c.etaI, c.etaT);
      ASSERT_TRUE(t.has_value());
      EXPECT_NEAR(t->dot(reflect(d, f.n)), 0.0, kTol);
    }
  }
}

TEST(Optics, TotalInternalReflectionBeyondTheCriticalAngle) {
  for (const Frame& f : frames()) {
    for (double n : kIors) {
      const double thetaC = std::asin(1.0 / n);  // from inside (index n) towards air
      // Just below the critical angle: it still refracts, grazing, and R is below 1.
      {
        const double theta = thetaC - kAngleStep;
        const auto t = refract(incoming(f, theta), f.n, n, 1.0);
        ASSERT_TRUE(t.has_value()) << "n=" << n;
        EXPECT_NEAR(t->length(), 1.0, kTol);
        const double R = fresnelDielectric(std::cos(theta), n, 1.0);
        EXPECT_LT(R, 1.0) << "n=" << n;
        EXPECT_GT(R, 0.0) << "n=" << n;
      }
      // At and beyond it up to grazing: no refracted ray, and everything is reflected.
      std::vector<double> beyond = {thetaC + kAngleStep};
      for (double theta : incidenceAngles())
        if (theta > thetaC + kAngleStep) beyond.push_back(theta);
      beyond.push_back(0.5 * kPi - kAngleStep);
      for (double theta : beyond) {
        EXPECT_FALSE(refract(incoming(f, theta), f.n, n, 1.0).has_value())
            << "n=" << n << " theta=" << theta;
        EXPECT_EQ(fresnelDielectric(std::cos(theta), n, 1.0), 1.0) << "n=" << n << " theta=" << theta;
      }
      // From outside there is never total internal reflection.
      EXPECT_TRUE(refract(incoming(f, 0.5 * kPi - kAngleStep), f.n, 1.0, n).has_value());
    }
  }
}

TEST(Optics, SplitAtDielectricFromOutside) {
  for (const Frame& f : frames()) {
    for (double n : kIors) {
      for (double theta : incidenceAngles()) {
        const Vec3 d = incoming(f, theta);  // against the outward normal f.n: entering
        const DielectricSplit s = splitAtDielectric(d, f.n, n);
        EXPECT_TRUE(s.entering);
        ASSERT_TRUE(s.refracted.has_value()) << "no TIR from outside, n=" << n;
        const auto t = refract(d, f.n, 1.0, n);
        ASSERT_TRUE(t.has_value());
        EXPECT_NEAR((*s.refracted - *t).length(), 0.0, kTol);
        EXPECT_LT(s.refracted->dot(f.n), 0.0);  // goes inside
        EXPECT_NEAR(n * sinToNormal(*s.refracted, f.n), sinToNormal(d, f.n), kTol);
        EXPECT_NEAR((s.reflected - reflect(d, f.n)).length(), 0.0, kTol);
        EXPECT_GT(s.reflected.dot(f.n), 0.0);  // stays outside
        EXPECT_NEAR(s.reflectance, fresnelDielectric(std::cos(theta), 1.0, n), kTol);
        EXPECT_NEAR(s.reflectance + fresnelTransmittance(std::cos(theta), 1.0, n), 1.0, kTol);
      }
    }
  }
}

TEST(Optics, SplitAtDielectricFromInside) {
  for (const Frame& f : frames()) {
    for (double n : kIors) {
      const double thetaC = std::asin(1.0 / n);
      for (double theta : incidenceAngles()) {
        // Travelling along the outward normal: leaving the object. The facing normal is -f.n.
        const Frame inside{-f.n, f.t};
        const Vec3 d = incoming(inside, theta);
        const DielectricSplit s = splitAtDielectric(d, f.n, n);
        EXPECT_FALSE(s.entering);
        EXPECT_NEAR((s.reflected - reflect(d, f.n)).length(), 0.0, kTol);
        EXPECT_LT(s.reflected.dot(f.n), 0.0);  // stays inside
        if (theta < thetaC - kAngleStep) {
          ASSERT_TRUE(s.refracted.has_value()) << "n=" << n << " theta=" << theta;
          EXPECT_GT(s.refracted->dot(f.n), 0.0);  // goes outside
          EXPECT_NEAR(sinToNormal(*s.refracted, f.n), n * sinToNormal(d, f.n), kTol);
          EXPECT_NEAR(s.reflectance, fresnelDielectric(std::cos(theta), n, 1.0), kTol);
          EXPECT_NEAR(s.reflectance + fresnelTransmittance(std::cos(theta), n, 1.0), 1.0, kTol);
        } else if (theta > thetaC + kAngleStep) {
          EXPECT_FALSE(s.refracted.has_value()) << "n=" << n << " theta=" << theta;
          EXPECT_EQ(s.reflectance, 1.0);
        }
      }
    }
  }
}

TEST(Optics, ReflectPreservesAngleAndLength) {
  for (const Frame& f : frames()) {
    for (double theta : incidenceAngles()) {
      for (double length : {1.0, 0.25, 3.0}) {  // reflect is linear in d: any length is kept
        const Vec3 d = incoming(f, theta) * length;
        const Vec3 r = reflect(d, f.n);
        EXPECT_NEAR(r.length(), d.length(), kTol * length);
        // Angle of reflection equals angle of incidence, on the other side of the surface.
        EXPECT_NEAR(r.dot(f.n), -d.dot(f.n), kTol * length);
        // Tangential component unchanged and in the plane of incidence.
        EXPECT_NEAR(r.dot(f.t), d.dot(f.t), kTol * length);
        EXPECT_NEAR(d.cross(f.n).dot(r), 0.0, kTol * length * length);
        // Either orientation of the normal gives the same mirror direction; twice is identity.
        EXPECT_NEAR((reflect(d, -f.n) - r).length(), 0.0, kTol * length);
        EXPECT_NEAR((reflect(r, f.n) - d).length(), 0.0, kTol * length);
      }
    }
  }
}

}  // namespace
}  // namespace caustic
