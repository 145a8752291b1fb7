// Accuracy of the baked grids against closed forms (issue: foundation tests a, b, d).
//  (a) flat mirror: floor irradiance equals the image-source value rho * I * cos(theta) / d^2;
//  (b) glass sphere: power crossing a plane above the floor equals an independent quadrature of
//      the same light paths (Fresnel transmission twice, and the outer reflection);
//  (d) ring: the brightest caustic pixel lies at the paraxial cusp, R/3 from the centre.
#include "bake/baker.h"
#include "bake_quietly.h"
#include "render/camera_rays.h"
#include "render/caustic_lookup.h"
#include "render/renderer.h"
#include "scene/scene_json.h"
#include "sphere_paths.h"

#include <gtest/gtest.h>
#include <openvdb/tools/Interpolation.h>

#include <cmath>
#include <random>

using namespace caustic;

namespace {

std::string dataPath(const std::string& rel) { return std::string(CAUSTICS_DATA_DIR) + "/" + rel; }

// Independent ray-triangle test (not the tracer's), for the image-source footprint.
bool segmentHitsTriangle(const Vec3& o, const Vec3& q, const Vec3& a, const Vec3& b, const Vec3& c,
                         Vec3* where) {
  const Vec3 d = q - o;
  const Vec3 n = (b - a).cross(c - a);
  const double denom = d.dot(n);
  if (std::abs(denom) < 1e-300) return false;
  const double t = (a - o).dot(n) / denom;
  if (t <= 0.0 || t >= 1.0) return false;
  const Vec3 p = o + d * t;
  const double w0 = (b - p).cross(c - p).dot(n), w1 = (c - p).cross(a - p).dot(n),
               w2 = (a - p).cross(b - p).dot(n);
  if (w0 < 0 || w1 < 0 || w2 < 0) return false;
  if (where) *where = p;
  return true;
}

}  // namespace

// (a) Tolerance 2% (issue). Sources of error, all far below it: the planar light-image triangle
// vs its spherical solid angle, O((cell angle)^2) ~ 1e-3 at resolution 64; trilinear
// interpolation of a 1/d^2 field, O((h/d)^2) ~ 1e-4; float storage, 1e-7.
namespace {

void checkFlatMirrorAgainstImageSource(FluxModel model) {
  Scene scene = loadScene(dataPath("scenes/flat_mirror.json"));
  scene.bake.fluxModel = model;
  const auto result = test::bakeQuietly(scene);
  ASSERT_GT(result.stats.activeVoxels, 0u);

  int mirrorShape = -1, floorShape = -1;
  for (size_t s = 0; s < scene.shapes.size(); ++s)
    (scene.materialOf(int(s)).kind == MaterialKind::Mirror ? mirrorShape : floorShape) = int(s);
  ASSERT_GE(mirrorShape, 0);
  ASSERT_GE(floorShape, 0);
  const TriangleMesh& mirror = scene.shapes[mirrorShape].mesh;
  const TriangleMesh& floor = scene.shapes[floorShape].mesh;
  const double floorZ = floor.positions[0].z();
  for (const Vec3& p : floor.positions) ASSERT_NEAR(p.z(), floorZ, 1e-12) << "test assumes a level floor";
  const Vec3 floorNormal(0, 0, 1);

  const Vec3 light = scene.lights[0].position;
  const double intensity = meanComponent(scene.lights[0].intensityRgb());
  const double rho = meanComponent(scene.materials[scene.shapes[mirrorShape].material].reflectance);
  const Vec3 m0 = mirror.positions[mirror.triangles[0][0]];
  const Vec3 mn = normalized((mirror.positions[mirror.triangles[0][1]] - m0)
                                 .cross(mirror.positions[mirror.triangles[0][2]] - m0));
  const Vec3 image = light - mn * (2.0 * (light - m0).dot(mn));  // image source
  auto reflects = [&](const Vec3& q) {
    for (const auto& t : mirror.triangles)
      if (segmentHitsTriangle(image, q, mirror.positions[t[0]], mirror.positions[t[1]],
                              mirror.positions[t[2]], nullptr))
        return true;
    return false;
  };

  const double h = scene.bake.voxelSize;
  const Bounds& gb = result.stats.gridBounds;
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> ux(gb.min.x(), gb.max.x()), uy(gb.min.y(), gb.max.y());
  openvdb::tools::GridSampler<openvdb::Vec3fGrid, openvdb::tools::BoxSampler> sampler(*result.flux);
  int tested = 0;
  double worst = 0.0;
  for (int attempt = 0; attempt < 20000 && tested < 40; ++attempt) {
    const Vec3 q(ux(rng), uy(rng), floorZ);
    // More than two voxels from the edge of the reflection: all points 2.5 h around also reflect.
    bool interior = reflects(q);
    for (int k = 0; k < 8 && interior; ++k) {
      const double a = k * M_PI / 4;
      interior = reflects(q + Vec3(std::cos(a), std::sin(a), 0) * (2.5 * h));
    }
    if (!interior) continue;
    // The light must reach the mirror point unobstructed from the front side (it does here:
    // the mirror is the only object above the floor).
    const Vec3 toImage = image - q;
    const double d = toImage.length();
    const double expected = rho * intensity * std::max(0.0, toImage.dot(floorNormal) / d) / (d * d);
    const openvdb::Vec3f f = sampler.wsSample(openvdb::Vec3d(q.x(), q.y(), q.z()));
    const double baked = std::max(0.0, -double(f.z()));
    const double rel = std::abs(baked - expected) / expected;
    worst = std::max(worst, rel);
    EXPECT_LT(rel, 0.02) << "at floor point (" << q.x() << ", " << q.y() << "): baked " << baked
                         << " W/m^2, image source " << expected;
    ++tested;
  }
  EXPECT_GE(tested, 20) << "too few interior sample points in the reflection";
  ::testing::Test::RecordProperty("worst_relative_error", std::to_string(worst));
}

}  // namespace

TEST(BakeAccuracy, FlatMirrorMatchesImageSource) { checkFlatMirrorAgainstImageSource(FluxModel::TriangleArea); }

// The wavefront model on a flat mirror: the reflected wave is the image source's spherical wave,
// exactly (flat surface: zero curvature), so the same 2% bound holds.
TEST(BakeAccuracy, FlatMirrorMatchesImageSourceWithWavefrontModel) {
  checkFlatMirrorAgainstImageSource(FluxModel::Wavefront);
}

// (b) Power through the plane z = z0 (a voxel layer just above the floor), from the flux
// vector: P = sum over the layer of -F_z h^2 (the plane integral of the normal flux component).
// Expected: the same paths by quadrature over the sphere's solid angle, with closed-form
// sphere hits and Fresnel: two refractions (I T(theta)^2 domega, exits through the plane inside
// the grid) plus the outer reflection where it crosses the plane inside the grid. Max specular
// events is 2, so paths with internal reflections end inside the sphere.
// Tolerance 3% (issue); the dominant error is the light-image triangles on the sphere's
// silhouette, whose rays disagree on the path and are dropped (reported as incoherent power).
// Measured: 3.2% at resolution 256, 1.5% at 512, 0.7% at 1024 (first order in the cell size, as
// a one-cell band predicts); the test runs at 512.
namespace {

struct PlanePower {
  double grid = 0.0;      // W through z = h from the baked flux grid
  double expected = 0.0;  // W from the closed-form quadrature
  bake::BakeStats stats;
};

// Power through the voxel layer z = h of the glass-sphere scene (max 2 specular events) from the
// baked flux, and from an independent quadrature of the R and TT paths.
PlanePower glassSpherePlanePower(int resolution, int edgeRefineLevels) {
  Scene scene = loadScene(dataPath("scenes/glass_sphere.json"));
  scene.bake.maxSpecularEvents = 2;
  scene.bake.lightImageResolution = resolution;
  scene.bake.lightImageMaxLevel = 0;  // uniform: the measured numbers below are for uniform images
  scene.bake.edgeRefineLevels = edgeRefineLevels;
  const auto result = test::bakeQuietly(scene);
  const double h = scene.bake.voxelSize;
  const int layer = 1;  // z = h above the floor at z = 0, inside the default narrow band
  const double z0 = layer * h;

  double gridPower = 0.0;
  const openvdb::CoordBBox bbox = result.flux->evalActiveVoxelBoundingBox();
  auto acc = result.flux->getConstAccessor();
  for (int x = bbox.min().x(); x <= bbox.max().x(); ++x)
    for (int y = bbox.min().y(); y <= bbox.max().y(); ++y)
      gridPower += -double(acc.getValue(openvdb::Coord(x, y, layer)).z()) * h * h;

  // Independent closed-form optics.
  int sphereShape = -1;
  for (size_t s = 0; s < scene.shapes.size(); ++s)
    if (scene.shapes[s].kind == ShapeKind::Sphere) sphereShape = int(s);
  EXPECT_GE(sphereShape, 0);
  if (sphereShape < 0) return {};
  const Vec3 c = scene.shapes[sphereShape].objectToWorld.transform(scene.shapes[sphereShape].center);
  const double r = scene.shapes[sphereShape].radius;
  const double n = scene.materials[scene.shapes[sphereShape].material].ior;
  const Vec3 light = scene.lights[0].position;
  const double intensity = meanComponent(scene.lights[0].intensityRgb());
  const Bounds& gb = result.stats.gridBounds;
  auto crossesInside = [&](const Vec3& p, const Vec3& d) {
    if (d.z() >= 0 || p.z() <= z0) return false;
    const Vec3 q = p + d * ((z0 - p.z()) / d.z());
    return q.x() >= gb.min.x() && q.x() <= gb.max.x() && q.y() >= gb.min.y() && q.y() <= gb.max.y();
  };
  double expected = 0.0;
  closed_form::forEachSpherePath(light, c, r, n, 4000, 720, [&](const closed_form::SpherePathSample& s) {
    if (crossesInside(s.entry, s.reflected)) expected += intensity * s.r1 * s.domega;
    if (s.out && crossesInside(s.exit, *s.out)) expected += intensity * (1 - s.r1) * (1 - s.r2) * s.domega;
  });
  return {gridPower, expected, result.stats};
}

}  // namespace

// (b) Tolerance 3% (issue). Uniform 512 without edge refinement: measured 1.5%, first order in
// the cell size (3.2% at 256, 0.7% at 1024), from the light-image triangles across the sphere's
// silhouette whose rays disagree on the path and are dropped (paper 5.2).
TEST(BakeAccuracy, GlassSpherePowerThroughPlaneMatchesQuadrature) {
  const PlanePower p = glassSpherePlanePower(512, 0);
  ASSERT_GT(p.expected, 0.0);
  const double rel = std::abs(p.grid - p.expected) / p.expected;
  EXPECT_LT(rel, 0.03) << "grid " << p.grid << " W, quadrature " << p.expected << " W";
  RecordProperty("relative_error", std::to_string(rel));
}

// Edge refinement (bake.edge_refine_levels) recovers the power of silhouette triangles: each level
// halves the dropped solid angle along the silhouette. At uniform 128 the dropped (incoherent)
// power must fall at least 8x with 4 levels (ideal 16x; the 3% throughput threshold leaves some
// faint boundaries unrefined), and the plane power must then match the quadrature within 1%,
// where without it the error is several per cent (measured: 6.5% without, 0.49% with, incoherent
// power 16x lower).
TEST(BakeAccuracy, EdgeRefinementRecoversSilhouettePower) {
  const PlanePower plain = glassSpherePlanePower(128, 0);
  const PlanePower refined = glassSpherePlanePower(128, 4);
  ASSERT_GT(plain.expected, 0.0);
  const double relPlain = std::abs(plain.grid - plain.expected) / plain.expected;
  const double relRefined = std::abs(refined.grid - refined.expected) / refined.expected;
  EXPECT_GT(plain.stats.incoherentPowerW, 0.0);
  EXPECT_LE(refined.stats.incoherentPowerW * 8.0, plain.stats.incoherentPowerW)
      << "incoherent power " << plain.stats.incoherentPowerW << " W without, " << refined.stats.incoherentPowerW
      << " W with 4 edge levels";
  EXPECT_GT(refined.stats.edgeRays, 0u);
  EXPECT_LT(relRefined, 0.01) << "grid " << refined.grid << " W, quadrature " << refined.expected << " W (without: "
                              << relPlain << ")";
  EXPECT_LT(relRefined, relPlain);
  RecordProperty("relative_error_plain", std::to_string(relPlain));
  RecordProperty("relative_error_refined", std::to_string(relRefined));
  RecordProperty("incoherent_ratio", std::to_string(plain.stats.incoherentPowerW / refined.stats.incoherentPowerW));
}

// (d) Ring with the light directly above its rim (x = +R): on the horizontal cross-section the
// paraxial mirror equation 1/s + 1/s' = 2/R with s = 2R puts the cusp at s' = 2R/3 from the far
// wall, i.e. R/3 from the centre at x = -R/3. The brightest caustic floor pixel must lie within
// 0.05 R of it.
TEST(BakeAccuracy, RingCardioidCuspAtParaxialFocus) {
  Scene scene = loadScene(dataPath("scenes/ring.json"));
  const double R = 1.0;  // data/scenes/ring.json: inner wall radius 1, centred at the origin
  ASSERT_NEAR(scene.lights[0].position.x(), R, 1e-9);
  ASSERT_NEAR(scene.lights[0].position.y(), 0.0, 1e-9);
  const auto result = test::bakeQuietly(scene);
  const RayTracer tracer(scene);
  const render::CausticLookup lookup(result.fluence, result.fluenceRgb, result.flux, "ring bake");
  render::RenderOptions options;
  options.direct = false;
  options.samplesPerPixel = 1;
  options.quiet = true;
  const render::Image image = render::renderImage(scene, tracer, &lookup, options);

  const render::PinholeCamera camera(scene.camera);
  double best = -1.0;
  Vec3 bestPoint(0.0);
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) {
      const float* px = image.pixel(x, y);
      const double v = px[0] + px[1] + px[2];
      const render::Ray ray = camera.rayThrough(x + 0.5, y + 0.5);
      if (ray.direction.z() >= 0) continue;
      const Vec3 floorPoint = ray.origin + ray.direction * (-ray.origin.z() / ray.direction.z());
      if (floorPoint.length() > 0.98 * R) continue;  // inside the ring, away from the wall
      if (v > best) best = v, bestPoint = floorPoint;
    }
  ASSERT_GT(best, 0.0);
  const Vec3 cusp(-R / 3.0, 0.0, 0.0);
  const double miss = (bestPoint - cusp).length();
  EXPECT_LT(miss, 0.05 * R) << "brightest caustic pixel at (" << bestPoint.x() << ", " << bestPoint.y()
                            << "), paraxial cusp at (" << cusp.x() << ", 0)";
  RecordProperty("cusp_miss_over_R", std::to_string(miss / R));
}
