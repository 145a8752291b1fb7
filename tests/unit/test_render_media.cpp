// Single scattering in participating media in the renderer (issue 13, render/volume_scattering.h;
// Briere and Poulin section 3.2 "Shading", Fig. 9), against closed forms and a 1-D quadrature:
//  * the baked term: an eye ray crossing a uniform beam of known flux density in a homogeneous
//    fog, sigma_s E (1 + 3 g cos) / (4 pi) integrated with the transmittance to the camera, for
//    a fog filling the air and for a fog box bounded by an index-matched interface;
//  * the direct term: the airlight of a point light (isotropic and Henyey-Greenstein) against a
//    fine Simpson quadrature of its integral along the ray, and a sun's closed form;
//  * transmittance: a diffuse floor seen through fog is its radiance (itself lit through the fog)
//    times exp(-sigma_t d);
//  * RenderOptions::media off (--no-media) renders exactly the scene without media;
//  * no NaN/Inf reaches the image, whatever the light, fog and grid values.
#include "render/camera_rays.h"
#include "render/caustic_lookup.h"
#include "render/renderer.h"
#include "render/volume_scattering.h"
#include "scene/caustic_grids.h"
#include "scene/medium.h"
#include "scene/ray_tracer.h"
#include "scene/scene_json.h"

#include "scene/density_field.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <random>
#include <string>

namespace caustic::render {
namespace {

constexpr double kPiMedia = 3.14159265358979323846;

// In-memory caustic grids holding a uniform beam over the voxels of `box`: fluence rate e
// (band average), fluence_rgb e * colour (colour of band mean 1), flux e * direction.
std::unique_ptr<CausticLookup> beamGrids(double h, const openvdb::CoordBBox& box, double e,
                                         const Rgb& colour, const Vec3& direction) {
  openvdb::initialize();
  const auto xform = openvdb::math::Transform::createLinearTransform(h);
  auto fluence = openvdb::FloatGrid::create(0.0f);
  fluence->setName(grids::kFluence);
  fluence->setTransform(xform);
  fluence->denseFill(box, float(e), true);
  auto rgb = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
  rgb->setName(grids::kFluenceRgb);
  rgb->setTransform(xform);
  rgb->denseFill(box, openvdb::Vec3f(float(e * colour.r()), float(e * colour.g()), float(e * colour.b())), true);
  auto flux = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
  flux->setName(grids::kFlux);
  flux->setTransform(xform);
  const Vec3 f = direction * e;
  flux->denseFill(box, openvdb::Vec3f(float(f.x()), float(f.y()), float(f.z())), true);
  return std::make_unique<CausticLookup>(fluence, rgb, flux, "beam grids");
}

Medium fog(const Rgb& sigmaA, const Rgb& sigmaS, double g) {
  Medium m;
  m.name = "fog";
  m.absorption = sigmaA;
  m.scattering = sigmaS;
  m.g = g;
  return m;
}

// A 1-pixel camera at `eye` looking at `lookAt` with a narrow field of view.
void pinholeOnePixel(Scene& scene, const Vec3& eye, const Vec3& lookAt, const Vec3& up, double fovDegrees) {
  scene.camera.eye = eye;
  scene.camera.lookAt = lookAt;
  scene.camera.up = up;
  scene.camera.fovYDegrees = fovDegrees;
  scene.camera.width = 1;
  scene.camera.height = 1;
}

RenderOptions options(bool direct, bool caustics, int spp) {
  RenderOptions o;
  o.direct = direct;
  o.caustics = caustics;
  o.samplesPerPixel = spp;
  o.quiet = true;
  return o;
}

// (exp(-s a) - exp(-s b)) / s: the integral of exp(-s t) over [a, b].
double expIntegral(double s, double a, double b) { return (std::exp(-s * a) - std::exp(-s * b)) / s; }

// Composite Simpson rule of f over [a, b] with n (even) intervals.
double simpson(const std::function<double(double)>& f, double a, double b, int n) {
  const double h = (b - a) / n;
  double s = f(a) + f(b);
  for (int i = 1; i < n; ++i) s += f(a + i * h) * (i % 2 ? 4.0 : 2.0);
  return s * h / 3.0;
}

// The baked term. A beam of power P through a cross-section A has flux density E = P / A; here a
// uniform beam of E = 2 W/m^2 fills the voxels [-20, 20]^3 (h = 0.05: the box +-1.025 m, the
// trilinear ramps at its faces integrate to half a voxel each), travelling along (0, -1, -1)/sqrt 2,
// in a fog filling the air. The eye ray from (0, -3, 0) along +y crosses the beam over
// t in [3 - 1.025, 3 + 1.025], where L_c = sigma_s,c / (4 pi) E colour_c (1 + 3 g F.w_o / E)
// exp(-sigma_t,c t), w_o = (0, -1, 0), F.w_o / E = 1/sqrt 2: the first-order HG expansion the
// renderer uses (exact for g = 0). No light, no geometry: the background behind an infinite fog
// is extinguished. Tolerance 1%: 16 samples per pixel march with offsets stratified over a voxel
// (an effective step of h/16), the rectangle rule's error at the faces and over the exponential
// is below 0.2% (measured: printed).
TEST(RenderMedia, BakedBeamInScatteringMatchesClosedForm) {
  const double h = 0.05, e = 2.0;
  const Rgb colour(1.2, 1.0, 0.8);
  const Vec3 beam = normalized(Vec3(0.0, -1.0, -1.0));
  const auto lookup = beamGrids(h, openvdb::CoordBBox(openvdb::Coord(-20), openvdb::Coord(20)), e, colour, beam);
  for (const double g : {0.0, 0.3, -0.3}) {
    Scene scene;
    scene.media.push_back(fog(Rgb(0.02, 0.05, 0.1), Rgb(0.5, 0.3, 0.2), g));
    scene.sceneMedium = 0;
    scene.render.background = Rgb(1.0);
    pinholeOnePixel(scene, Vec3(0.0, -3.0, 0.0), Vec3(0.0), Vec3(0.0, 0.0, 1.0), 1.0);
    const RayTracer tracer(scene);
    RenderStats stats;
    const Image image = renderImage(scene, tracer, lookup.get(), options(false, true, 16), &stats);
    const double halfChord = 20.5 * h;
    const double cosine = beam.dot(Vec3(0.0, -1.0, 0.0));
    for (int c = 0; c < 3; ++c) {
      const double sigmaT = scene.media[0].absorption[c] + scene.media[0].scattering[c];
      const double expected = scene.media[0].scattering[c] / (4.0 * kPiMedia) * e * colour[c] *
                              std::max(0.0, 1.0 + 3.0 * g * cosine) * expIntegral(sigmaT, 3.0 - halfChord, 3.0 + halfChord);
      const double got = image.pixel(0, 0)[c];
      EXPECT_NEAR(got, expected, 0.01 * expected) << "g " << g << " band " << c;
      std::printf("[ measured ] baked beam, g %+.1f band %d: %.6g vs closed form %.6g (%.3f%%)\n", g, c, got, expected,
                  100.0 * (got / expected - 1.0));
    }
    EXPECT_EQ(stats.nonFiniteSamples, 0u);
  }
}

// The same beam grid over a larger box (voxels [-30, 30]^3), the fog now only inside an
// index-matched interface box [-0.5, 0.5]^3 (Shape::medium), the camera outside in clear air: the
// ray scatters over the box's chord t in [2.5, 3.5] only, with transmittance counted from the box's
// face, and the background (uniform 1) comes through attenuated by exp(-sigma_t 1). Tolerance 1%
// as above (the grid is uniform over the chord: only the exponential's rectangle rule errs).
TEST(RenderMedia, FogInsideAnInterfaceBoxScattersOverItsChordOnly) {
  const double h = 0.05, e = 3.0;
  const Rgb colour(0.9, 1.0, 1.1);
  const Vec3 beam(0.0, 0.0, -1.0);  // across the ray: F.w_o = 0
  const auto lookup = beamGrids(h, openvdb::CoordBBox(openvdb::Coord(-30), openvdb::Coord(30)), e, colour, beam);
  const char* text = R"({"version": 2,
    "lights": [{"position": [0, 0, 3], "intensity": 1}],
    "materials": [{"name": "boundary", "type": "interface"}],
    "media": [{"name": "fog", "sigma_a": [0.1, 0.2, 0.3], "sigma_s": [0.6, 0.4, 0.2], "g": 0.5}],
    "shapes": [{"type": "box", "min": [-0.5, -0.5, -0.5], "max": [0.5, 0.5, 0.5], "material": "boundary", "medium": "fog"}],
    "camera": {"eye": [0, -3, 0], "look_at": [0, 0, 0], "up": [0, 0, 1], "fov_y_degrees": 1, "width": 1, "height": 1},
    "bake": {"voxel_size": 0.05, "light_image_resolution": 8, "max_specular_events": 2},
    "render": {"max_eye_depth": 8, "samples_per_pixel": 1, "background": [1, 1, 1]}})";
  const Scene scene = parseScene(text, "fog_box.json");
  const RayTracer tracer(scene);
  const Image image = renderImage(scene, tracer, lookup.get(), options(false, true, 16));
  for (int c = 0; c < 3; ++c) {
    const double sigmaT = scene.media[0].absorption[c] + scene.media[0].scattering[c];
    const double expected = std::exp(-sigmaT) + scene.media[0].scattering[c] / (4.0 * kPiMedia) * e * colour[c] *
                                                    expIntegral(sigmaT, 0.0, 1.0);
    const double got = image.pixel(0, 0)[c];
    EXPECT_NEAR(got, expected, 0.01 * expected) << "band " << c;
    std::printf("[ measured ] fog box band %d: %.6g vs closed form %.6g (%.3f%%)\n", c, got, expected,
                100.0 * (got / expected - 1.0));
  }
  // Without the medium's scattering term (no caustics) only the attenuated background is left.
  const Image attenuated = renderImage(scene, tracer, nullptr, options(false, false, 1));
  for (int c = 0; c < 3; ++c) {
    const double sigmaT = scene.media[0].absorption[c] + scene.media[0].scattering[c];
    EXPECT_NEAR(attenuated.pixel(0, 0)[c], std::exp(-sigmaT), 1e-4 * std::exp(-sigmaT)) << "band " << c;
  }
}

// The airlight of a point light in a homogeneous fog filling the air, no geometry:
//   L_c = integral_0^inf sigma_s,c p_HG(l . d) I_c exp(-sigma_t,c (t + r)) / r^2 dt,
// r the distance from x(t) to the light, l the unit vector from x(t) to it. The reference is a
// composite Simpson rule in t (step 1e-4 m near the light's foot, where the integrand varies
// over D = 0.5 m; 2e-3 m beyond to 400 m, where exp(-sigma_t t) < 1e-20), for each of the pixel's
// sample rays. Nothing occludes, so the renderer's estimate is its deterministic unoccluded
// integral (8 Gauss-Legendre strata in the equiangular angle). Tolerance 1%: measured errors
// (printed) are 0.005-0.2%, and 0.7% for g = -0.4, where the infinite ray's exponential tail behind
// the light is squeezed into the last stratum (volume_scattering.h).
TEST(RenderMedia, PointLightAirlightMatchesQuadrature) {
  for (const double g : {0.0, 0.6, -0.4}) {
    Scene scene;
    scene.media.push_back(fog(Rgb(0.05, 0.1, 0.02), Rgb(0.2, 0.15, 0.1), g));
    scene.sceneMedium = 0;
    Light light;
    light.position = Vec3(0.4, 2.0, 0.3);
    light.intensity = 5.0;
    light.colour = Rgb(1.0, 0.8, 0.6);
    scene.lights.push_back(light);
    pinholeOnePixel(scene, Vec3(0.0), Vec3(0.0, 1.0, 0.0), Vec3(0.0, 0.0, 1.0), 2.0);
    const RayTracer tracer(scene);
    const int spp = 4;
    const Image image = renderImage(scene, tracer, nullptr, options(true, false, spp));

    const PinholeCamera camera(scene.camera);
    SamplePoint points[spp];
    pixelSamples(0, 0, spp, points);
    for (int c = 0; c < 3; ++c) {
      const double sigmaT = scene.media[0].absorption[c] + scene.media[0].scattering[c];
      double expected = 0.0;
      for (const SamplePoint& s : points) {
        const Ray ray = camera.rayThrough(s.x, s.y);
        auto f = [&](double t) {
          const Vec3 toLight = light.position - (ray.origin + ray.direction * t);
          const double r = toLight.length();
          return scene.media[0].scattering[c] * henyeyGreenstein(g, toLight.dot(ray.direction) / r) *
                 light.intensityRgb()[c] * std::exp(-sigmaT * (t + r)) / (r * r);
        };
        expected += (simpson(f, 0.0, 10.0, 100000) + simpson(f, 10.0, 400.0, 195000)) / spp;
      }
      const double got = image.pixel(0, 0)[c];
      EXPECT_NEAR(got, expected, 0.01 * expected) << "g " << g << " band " << c;
      std::printf("[ measured ] point airlight, g %+.1f band %d: %.6g vs quadrature %.6g (%.3f%%)\n", g, c, got,
                  expected, 100.0 * (got / expected - 1.0));
    }
  }
}

// The airlight of a spot light (glTF falloff between inner and outer cone) in a homogeneous fog
// filling the air, no geometry, seen across its cone, from inside it, and looking up its axis
// towards the light (the line then cuts both nappes of the cone's quadratic): the renderer
// integrates only over the eye ray's in-cone interval (spotConeIntervals), against a composite
// Simpson rule over the whole ray of
//   sigma_s,c p_HG(l . d) I_c spotFactor exp(-sigma_t,c (t + r)) / r^2
// (step 2e-5 m to 10 m, where the falloff's kinks at the cone edges are resolved, 2e-3 m beyond).
// Tolerance 1% (measured: printed).
TEST(RenderMedia, SpotAirlightMatchesQuadrature) {
  struct View {
    const char* name;
    Vec3 eye, lookAt;
  };
  const View views[] = {{"across the cone", Vec3(-3.0, 0.0, 1.0), Vec3(0.0, 0.0, 0.8)},
                        {"from inside the cone", Vec3(0.0, 0.0, 0.5), Vec3(2.0, 0.3, 1.0)},
                        {"up the axis", Vec3(0.15, -0.1, 0.0), Vec3(0.0, 0.0, 3.0)}};
  for (const View& view : views) {
    for (const double g : {0.0, 0.5}) {
      Scene scene;
      scene.media.push_back(fog(Rgb(0.05, 0.1, 0.02), Rgb(0.2, 0.15, 0.1), g));
      scene.sceneMedium = 0;
      Light spot;
      spot.type = LightType::Spot;
      spot.position = Vec3(0.0, 0.0, 3.0);
      spot.direction = Vec3(0.0, 0.0, -1.0);
      spot.innerConeRadians = 8.0 * kPiMedia / 180.0;
      spot.outerConeRadians = 12.0 * kPiMedia / 180.0;
      spot.intensity = 20.0;
      spot.colour = Rgb(1.0, 0.8, 0.6);
      scene.lights.push_back(spot);
      pinholeOnePixel(scene, view.eye, view.lookAt, Vec3(0.3, 0.4, 0.5), 1.0);
      const RayTracer tracer(scene);
      const int spp = 4;
      const Image image = renderImage(scene, tracer, nullptr, options(true, false, spp));

      const PinholeCamera camera(scene.camera);
      SamplePoint points[spp];
      pixelSamples(0, 0, spp, points);
      for (int c = 0; c < 3; ++c) {
        const double sigmaT = scene.media[0].absorption[c] + scene.media[0].scattering[c];
        double expected = 0.0;
        for (const SamplePoint& s : points) {
          const Ray ray = camera.rayThrough(s.x, s.y);
          auto f = [&](double t) {
            const Vec3 toLight = spot.position - (ray.origin + ray.direction * t);
            const double r = toLight.length();
            return scene.media[0].scattering[c] * henyeyGreenstein(g, toLight.dot(ray.direction) / r) *
                   spot.spotFactor(-toLight / r) * spot.intensityRgb()[c] * std::exp(-sigmaT * (t + r)) / (r * r);
          };
          expected += (simpson(f, 0.0, 10.0, 500000) + simpson(f, 10.0, 400.0, 195000)) / spp;
        }
        const double got = image.pixel(0, 0)[c];
        EXPECT_NEAR(got, expected, 0.01 * expected) << view.name << " g " << g << " band " << c;
        std::printf("[ measured ] spot airlight %s, g %+.1f band %d: %.6g vs quadrature %.6g (%.3f%%)\n", view.name,
                    g, c, got, expected, 100.0 * (got / expected - 1.0));
      }
    }
  }
}

// spotConeIntervals: the in-cone part of a line against points tested one by one (the interval
// ends within 1e-9 of a sign change of the spot factor), for lines across the cone, along its axis,
// from inside, missing it, and through the apex; a point light's interval is the whole segment.
TEST(RenderMedia, SpotConeIntervalsMatchPointTests) {
  Light spot;
  spot.type = LightType::Spot;
  spot.position = Vec3(0.2, -0.1, 2.0);
  spot.direction = normalized(Vec3(0.1, 0.2, -1.0));
  spot.innerConeRadians = 0.1;
  spot.outerConeRadians = 0.3;
  const struct {
    Vec3 p, d;
  } lines[] = {{Vec3(-3.0, 0.0, 0.5), Vec3(1.0, 0.0, 0.0)},  {Vec3(0.3, 0.1, -1.0), Vec3(0.0, 0.0, 1.0)},
               {Vec3(0.3, 0.2, 0.0), normalized(Vec3(1.0, 0.5, 0.3))}, {Vec3(3.0, 3.0, 0.0), Vec3(0.0, 1.0, 0.0)},
               {Vec3(0.2, -0.1, 3.0), Vec3(0.0, 0.0, -1.0)}, {Vec3(-2.0, -1.0, 1.0), normalized(Vec3(1.0, 0.4, 0.2))}};
  for (const auto& line : lines) {
    std::array<TimeInterval, 2> got;
    const int n = spotConeIntervals(spot, line.p, line.d, 0.0, 8.0, got);
    auto inside = [&](double t) { return spot.spotFactor(normalized(line.p + line.d * t - spot.position)) > 0.0; };
    for (int i = 0; i <= 8000; ++i) {
      const double t = i * 1e-3;
      bool inAny = false, nearEnd = false;
      for (int k = 0; k < n; ++k) {
        inAny |= t > got[size_t(k)].first && t < got[size_t(k)].second;
        nearEnd |= std::abs(t - got[size_t(k)].first) < 1e-9 || std::abs(t - got[size_t(k)].second) < 1e-9;
      }
      if (!nearEnd) {
        ASSERT_EQ(inAny, inside(t)) << "line from " << line.p << " t " << t;
      }
    }
  }
  Light point;
  std::array<TimeInterval, 2> all;
  ASSERT_EQ(spotConeIntervals(point, Vec3(0.0), Vec3(1.0, 0.0, 0.0), 0.5, 2.0, all), 1);
  EXPECT_EQ(all[0], TimeInterval(0.5, 2.0));
}

// A sun (irradiance E, travelling along s) in a fog filling the air, no geometry: the scene's
// bounds are empty, so the sunlight arrives unattenuated, and along an infinite eye ray
//   L_c = sigma_s,c p_HG(-s . d) E_c / sigma_t,c.
// Tolerance 0.5%: the exponential sampling uses the mean extinction of the bands, exact for a
// band of that extinction, with a small variance in the others over 16 strata (measured: printed).
TEST(RenderMedia, SunAirlightMatchesClosedForm) {
  Scene scene;
  const double g = 0.4;
  scene.media.push_back(fog(Rgb(0.05, 0.0, 0.2), Rgb(0.3, 0.2, 0.1), g));
  scene.sceneMedium = 0;
  Light sun;
  sun.type = LightType::Directional;
  sun.direction = normalized(Vec3(0.3, -0.5, -1.0));
  sun.intensity = 3.0;
  sun.colour = Rgb(1.0, 0.9, 0.7);
  scene.lights.push_back(sun);
  pinholeOnePixel(scene, Vec3(0.0), Vec3(0.0, 1.0, 0.2), Vec3(0.0, 0.0, 1.0), 1.0);
  const RayTracer tracer(scene);
  const Image image = renderImage(scene, tracer, nullptr, options(true, false, 1));
  const Ray ray = PinholeCamera(scene.camera).rayThrough(0.5, 0.5);
  for (int c = 0; c < 3; ++c) {
    const double sigmaT = scene.media[0].absorption[c] + scene.media[0].scattering[c];
    const double expected = scene.media[0].scattering[c] * henyeyGreenstein(g, -sun.direction.dot(ray.direction)) *
                            sun.intensityRgb()[c] / sigmaT;
    const double got = image.pixel(0, 0)[c];
    EXPECT_NEAR(got, expected, 0.005 * expected) << "band " << c;
    std::printf("[ measured ] sun airlight band %d: %.6g vs closed form %.6g (%.4f%%)\n", c, got, expected,
                100.0 * (got / expected - 1.0));
  }
}

// A Lambertian floor z = 0 over [-3, 3]^2, a point light above it, the camera looking down.
Scene mediaFloorScene() {
  Scene scene;
  Material floor;
  floor.name = "floor";
  floor.albedo = Rgb(0.2, 0.5, 0.8);
  scene.materials.push_back(floor);
  Shape quad;
  quad.name = "floor";
  quad.kind = ShapeKind::TriangleMesh;
  quad.material = 0;
  quad.mesh.positions = {Vec3(-3, -3, 0), Vec3(3, -3, 0), Vec3(3, 3, 0), Vec3(-3, 3, 0)};
  quad.mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  scene.shapes.push_back(quad);
  Light light;
  light.position = Vec3(0.3, -0.2, 1.5);
  light.intensity = 10.0;
  light.colour = Rgb(1.0, 0.5, 0.25);
  scene.lights.push_back(light);
  scene.camera.eye = Vec3(0.0, 0.0, 3.0);
  scene.camera.lookAt = Vec3(0.0);
  scene.camera.up = Vec3(0.0, 1.0, 0.0);
  scene.camera.fovYDegrees = 60.0;
  scene.camera.width = 16;
  scene.camera.height = 12;
  return scene;
}

// A diffuse floor seen through a fog: with sigma_s = 0 (absorption only, nothing scatters into
// the ray) each pixel is the floor's radiance, lit by the light through the fog (exp(-sigma_t r)
// along the shadow ray of length r), times exp(-sigma_t d), d the eye-to-floor distance:
//   L_c = albedo_c / pi * I_c cos / r^2 * exp(-sigma_t,c (r + d)).
// The same with the fog inside an interface box around the camera, the light and the floor (the
// camera's region found by ray casting, Shape::medium), and for baked caustics (already attenuated
// by the baker: only exp(-sigma_t d) is added). Tolerance 1e-4 relative, as the clear-air floor
// test (test_render.cpp): every term is closed form; the offsets of the shadow rays' origins are
// ~1e-5 m.
TEST(RenderMedia, SurfaceSeenThroughFogIsAttenuatedByBeerLambert) {
  const Rgb sigmaA(0.1, 0.3, 0.05);
  for (const bool inBox : {false, true}) {
    Scene scene = mediaFloorScene();
    scene.media.push_back(fog(sigmaA, Rgb(0.0), 0.0));
    if (inBox) {
      Material boundary;
      boundary.name = "boundary";
      boundary.kind = MaterialKind::Dielectric;
      boundary.ior = 1.0;
      scene.materials.push_back(boundary);
      Shape box;
      box.name = "box";
      box.kind = ShapeKind::Sphere;  // a sphere of radius 5 around the floor's middle holds it all
      box.center = Vec3(0.0, 0.0, 0.5);
      box.radius = 5.0;
      box.material = 1;
      box.medium = 0;
      scene.shapes.push_back(box);
    } else {
      scene.sceneMedium = 0;
    }
    const RayTracer tracer(scene);
    const PinholeCamera camera(scene.camera);
    const Image image = renderImage(scene, tracer, nullptr, options(true, false, 1));
    const float e0 = 4.0f;
    const auto lookup = beamGrids(0.05, openvdb::CoordBBox(openvdb::Coord(-70, -70, -3), openvdb::Coord(70, 70, 3)), e0,
                                  Rgb(1.0), Vec3(0.0, 0.0, -1.0));
    const Image caustic = renderImage(scene, tracer, lookup.get(), options(false, true, 1));
    for (const auto& [x, y] : {std::pair{8, 6}, {2, 3}, {13, 10}}) {
      const Ray r = camera.rayThrough(x + 0.5, y + 0.5);
      const double d = -r.origin.z() / r.direction.z();
      const Vec3 p = r.origin + r.direction * d;
      const Vec3 toLight = scene.lights[0].position - p;
      const double dist = toLight.length();
      for (int c = 0; c < 3; ++c) {
        const double surface = scene.materials[0].albedo[c] / kPiMedia * scene.lights[0].intensityRgb()[c] *
                               (toLight.z() / dist) / (dist * dist);
        const double expected = surface * std::exp(-sigmaA[c] * (dist + d));
        EXPECT_NEAR(image.pixel(x, y)[c], expected, 1e-4 * expected) << "in box " << inBox << " pixel " << x << "," << y;
        const double expectedCaustic = scene.materials[0].albedo[c] / kPiMedia * e0 * std::exp(-sigmaA[c] * d);
        EXPECT_NEAR(caustic.pixel(x, y)[c], expectedCaustic, 1e-4 * expectedCaustic)
            << "in box " << inBox << " pixel " << x << "," << y;
      }
    }
  }
}

// The same floor through a heterogeneous absorbing medium (scene/density_field.h): a density grid
// rho(x) = 0.8 + b.x (voxel 0.1, trilinear interpolation exact for it) filling the air. Along a
// straight path the density integral is its length times rho at its midpoint, so
//   L_c = albedo_c / pi * I_c cos / r^2 * exp(-sigma_c [r rho(mid(p, light)) + d rho(mid(eye, p))]).
// Tolerance 1e-4 relative: the midpoint rule is exact for the linear density, the rest as above.
TEST(RenderMedia, SurfaceSeenThroughADensityGridIsAttenuatedByItsIntegral) {
  openvdb::initialize();
  const Vec3 b(0.1, -0.05, 0.12);
  auto rho = [&](const Vec3& x) { return 0.8 + b.dot(x); };
  auto grid = openvdb::FloatGrid::create(0.0f);
  grid->setTransform(openvdb::math::Transform::createLinearTransform(0.1));
  {
    auto acc = grid->getAccessor();
    for (int i = -45; i <= 45; ++i)
      for (int j = -45; j <= 45; ++j)
        for (int k = -10; k <= 45; ++k) acc.setValue(openvdb::Coord(i, j, k), float(rho(Vec3(i, j, k) * 0.1)));
  }
  const Rgb sigmaA(0.1, 0.3, 0.05);
  Scene scene = mediaFloorScene();
  Medium smoke = fog(sigmaA, Rgb(0.0), 0.0);
  smoke.density = std::make_shared<const DensityField>(grid, Mat4::identity(), 1.0, "test grid");
  smoke.densityStep = 0.05;
  scene.media.push_back(smoke);
  scene.sceneMedium = 0;
  const RayTracer tracer(scene);
  const PinholeCamera camera(scene.camera);
  const Image image = renderImage(scene, tracer, nullptr, options(true, false, 1));
  for (const auto& [x, y] : {std::pair{8, 6}, {2, 3}, {13, 10}}) {
    const Ray r = camera.rayThrough(x + 0.5, y + 0.5);
    const double d = -r.origin.z() / r.direction.z();
    const Vec3 p = r.origin + r.direction * d;
    const Vec3 toLight = scene.lights[0].position - p;
    const double dist = toLight.length();
    const double depth = dist * rho((p + scene.lights[0].position) * 0.5) + d * rho((p + r.origin) * 0.5);
    for (int c = 0; c < 3; ++c) {
      const double surface = scene.materials[0].albedo[c] / kPiMedia * scene.lights[0].intensityRgb()[c] * (toLight.z() / dist) / (dist * dist);
      const double expected = surface * std::exp(-sigmaA[c] * depth);
      EXPECT_NEAR(image.pixel(x, y)[c], expected, 1e-4 * expected) << "pixel " << x << "," << y << " band " << c;
    }
  }
}

// Removes every medium from a scene: what --no-media must render.
Scene withoutMedia(Scene scene) {
  scene.media.clear();
  scene.sceneMedium = -1;
  for (Shape& s : scene.shapes) s.medium = -1;
  return scene;
}

// RenderOptions::media off (caustic-render --no-media) renders exactly (bit for bit) what the same
// scene without its media renders: no scattering, no attenuation of surfaces, direct light or
// background; absorbing glass still absorbs. And with the media on the image differs (so the
// comparison means something).
TEST(RenderMedia, NoMediaRendersTheSceneWithoutMedia) {
  const char* text = R"({"version": 2,
    "lights": [{"position": [0.5, -0.5, 3], "intensity": 8}, {"type": "directional", "direction": [0.2, 0.1, -1], "irradiance": 1.5}],
    "materials": [{"name": "floor", "type": "diffuse", "albedo": [0.7, 0.6, 0.5]},
                  {"name": "glass", "type": "dielectric", "ior": 1.5},
                  {"name": "amber", "type": "dielectric", "ior": 1.5, "attenuation_colour": [0.9, 0.5, 0.2], "attenuation_distance": 0.3},
                  {"name": "boundary", "type": "interface"}],
    "media": [{"name": "haze", "sigma_a": [0.02, 0.02, 0.02], "sigma_s": [0.1, 0.1, 0.1], "g": 0.3},
              {"name": "smoke", "sigma_a": [0.3, 0.2, 0.1], "sigma_s": [0.8, 0.8, 0.8], "g": -0.2}],
    "medium": "haze",
    "shapes": [{"type": "quad", "material": "floor", "corner": [-2, -2, 0], "edge1": [4, 0, 0], "edge2": [0, 4, 0]},
               {"type": "sphere", "material": "glass", "center": [0, 0, 0.6], "radius": 0.5},
               {"type": "box", "material": "amber", "min": [0.8, -0.3, 0], "max": [1.3, 0.3, 0.5]},
               {"type": "box", "material": "boundary", "medium": "smoke", "min": [-1.4, -0.4, 0.0], "max": [-0.6, 0.4, 0.8]}],
    "camera": {"eye": [0, -4, 2], "look_at": [0, 0, 0.4], "up": [0, 0, 1], "fov_y_degrees": 40, "width": 32, "height": 24},
    "bake": {"voxel_size": 0.05, "light_image_resolution": 8, "max_specular_events": 2},
    "render": {"max_eye_depth": 8, "samples_per_pixel": 2, "background": [0.2, 0.3, 0.4]}})";
  const Scene scene = parseScene(text, "media.json");
  const Scene clear = withoutMedia(scene);
  const auto lookup = beamGrids(0.05, openvdb::CoordBBox(openvdb::Coord(-40, -40, -2), openvdb::Coord(40, 40, 20)), 0.5,
                                Rgb(1.0, 0.9, 0.8) / (2.7 / 3.0), normalized(Vec3(0.1, 0.0, -1.0)));
  const RayTracer tracer(scene), clearTracer(clear);
  RenderOptions off = options(true, true, 2);
  off.media = false;
  const Image noMedia = renderImage(scene, tracer, lookup.get(), off);
  const Image reference = renderImage(clear, clearTracer, lookup.get(), options(true, true, 2));
  ASSERT_EQ(noMedia.rgb.size(), reference.rgb.size());
  for (size_t i = 0; i < noMedia.rgb.size(); ++i) ASSERT_EQ(noMedia.rgb[i], reference.rgb[i]) << "value " << i;
  const Image withMedia = renderImage(scene, tracer, lookup.get(), options(true, true, 2));
  int differing = 0;
  for (size_t i = 0; i < withMedia.rgb.size(); ++i)
    differing += std::abs(withMedia.rgb[i] - reference.rgb[i]) > 0.01f * std::abs(reference.rgb[i]) + 1e-6f;
  EXPECT_GT(differing, int(withMedia.rgb.size() / 2));
}

// Adversarial inputs: a point light on the centre ray (the equiangular distance to the line is 0),
// one at the camera's eye, a spot, a sun; fogs from nearly transparent to opaque (sigma_s 1e6),
// g close to +-1; grids holding NaN, Inf and 3e38. Every pixel must be finite and >= 0.
TEST(RenderMedia, NoNanOrInfReachesTheImage) {
  const double h = 0.05;
  openvdb::initialize();
  const auto xform = openvdb::math::Transform::createLinearTransform(h);
  const openvdb::CoordBBox box(openvdb::Coord(-20), openvdb::Coord(20));
  auto fluence = openvdb::FloatGrid::create(0.0f);
  fluence->setName(grids::kFluence);
  fluence->setTransform(xform);
  fluence->denseFill(box, 3e38f, true);
  auto rgb = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
  rgb->setName(grids::kFluenceRgb);
  rgb->setTransform(xform);
  rgb->denseFill(box, openvdb::Vec3f(3e38f), true);
  auto flux = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
  flux->setName(grids::kFlux);
  flux->setTransform(xform);
  flux->denseFill(box, openvdb::Vec3f(0.0f, 3e38f, -3e38f), true);
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  rgb->tree().setValue(openvdb::Coord(0, 0, 0), openvdb::Vec3f(nan, 1.0f, inf));
  rgb->tree().setValue(openvdb::Coord(1, 2, 0), openvdb::Vec3f(-inf, nan, 1.0f));
  flux->tree().setValue(openvdb::Coord(0, 1, 0), openvdb::Vec3f(nan, inf, -inf));
  const CausticLookup lookup(fluence, rgb, flux, "bad grids");

  for (const double sigmaS : {1e-9, 0.3, 1e6}) {
    for (const double g : {-0.999, 0.0, 0.999}) {
      Scene scene;
      scene.media.push_back(fog(Rgb(0.0, 0.01, 1e3), Rgb(sigmaS, sigmaS, 0.0), g));
      scene.sceneMedium = 0;
      Light onAxis;
      onAxis.position = Vec3(0.0, 0.0, 0.0);  // on the centre ray of the odd-sized image
      onAxis.intensity = 1e30;
      Light atEye = onAxis;
      atEye.position = Vec3(0.0, -3.0, 0.0);
      Light spot = onAxis;
      spot.type = LightType::Spot;
      spot.position = Vec3(0.0, 1.0, 0.0);
      spot.direction = Vec3(0.0, -1.0, 0.0);
      spot.innerConeRadians = spot.outerConeRadians = 0.1;
      Light sun;
      sun.type = LightType::Directional;
      sun.direction = Vec3(0.0, -1.0, 0.0);  // straight into the camera: the HG peak
      sun.intensity = 1e30;
      scene.lights = {onAxis, atEye, spot, sun};
      Material floor;
      scene.materials.push_back(floor);
      Shape ball;
      ball.kind = ShapeKind::Sphere;
      ball.center = Vec3(0.0, 2.0, 0.0);
      ball.radius = 0.5;
      scene.shapes.push_back(ball);
      scene.camera.eye = Vec3(0.0, -3.0, 0.0);
      scene.camera.lookAt = Vec3(0.0);
      scene.camera.up = Vec3(0.0, 0.0, 1.0);
      scene.camera.width = 9;
      scene.camera.height = 7;
      const RayTracer tracer(scene);
      const Image image = renderImage(scene, tracer, &lookup, options(true, true, 2));
      for (size_t i = 0; i < image.rgb.size(); ++i) {
        ASSERT_TRUE(std::isfinite(image.rgb[i])) << "sigma_s " << sigmaS << " g " << g << " value " << i;
        ASSERT_GE(image.rgb[i], 0.0f) << "sigma_s " << sigmaS << " g " << g << " value " << i;
      }
    }
  }
}

// The march over each ray's whole crossing of the grid's box (VolumeOptions::denseLeafFraction,
// taken where the leaves nearly fill their box) against the march over the intersector's spans of
// leaves, on seeded random sparse grids of what the baker stores (active voxels only): clusters
// with gaps of empty leaves between them, some stencils across leaf boundaries into empty
// neighbours, negative coordinates. Cameras on random sides look through the clusters at a
// random g. Both visit the same lattice of march points wherever a stencil can read a stored
// value, so every pixel must agree to rounding (the transmittance is one product per span, so the
// products differ in the last bits): tolerance 1e-9 of the image's largest value. A span clipped
// short of a stencil's reach, or a box clipped wrongly, is off by whole voxels' worth.
TEST(RenderMedia, DenseMarchEqualsTheIntersectorsSpans) {
  openvdb::initialize();
  for (const uint64_t seed : {11u, 12u, 13u}) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const double h = 0.05;
    const auto xform = openvdb::math::Transform::createLinearTransform(h);
    auto fluence = openvdb::FloatGrid::create(0.0f);
    auto rgb = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
    auto flux = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
    for (auto g : {static_cast<openvdb::GridBase*>(fluence.get()), static_cast<openvdb::GridBase*>(rgb.get()),
                   static_cast<openvdb::GridBase*>(flux.get())})
      g->setTransform(xform->copy());
    auto fluenceAcc = fluence->getAccessor();
    auto rgbAcc = rgb->getAccessor();
    auto fluxAcc = flux->getAccessor();
    for (int cluster = 0; cluster < 8; ++cluster) {
      const openvdb::Coord c(int(60 * u(rng)) - 30, int(60 * u(rng)) - 30, int(60 * u(rng)) - 30);
      const int r = 1 + int(5 * u(rng));
      for (int i = 0; i < 30 * r * r; ++i) {
        const openvdb::Coord ijk = c.offsetBy(int(2 * r * u(rng)) - r, int(2 * r * u(rng)) - r, int(2 * r * u(rng)) - r);
        const openvdb::Vec3f v(float(u(rng)), float(u(rng)), float(u(rng)));
        rgbAcc.setValueOn(ijk, v);
        fluenceAcc.setValueOn(ijk, (v.x() + v.y() + v.z()) / 3.0f);
        fluxAcc.setValueOn(ijk, openvdb::Vec3f(float(u(rng) - 0.5), float(u(rng) - 0.5), float(u(rng) - 0.5)) * 0.5f);
      }
    }
    openvdb::CoordBBox leafBox;
    ASSERT_TRUE(rgb->tree().evalLeafBoundingBox(leafBox));
    const double boxLeaves = double(leafBox.dim().x() / 8) * double(leafBox.dim().y() / 8) * double(leafBox.dim().z() / 8);
    ASSERT_LT(double(rgb->tree().leafCount()), 0.5 * boxLeaves) << "seed " << seed << ": the grid must be sparse";
    const CausticLookup lookup(fluence, rgb, flux, "random grids");

    Scene scene;
    scene.media.push_back(fog(Rgb(0.05, 0.1, 0.2), Rgb(0.4, 0.3, 0.2), 0.8 * u(rng) - 0.4));
    scene.sceneMedium = 0;
    const Vec3 side = normalized(Vec3(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5));
    scene.camera.eye = side * 4.0;
    scene.camera.lookAt = Vec3(0.0);
    scene.camera.up = std::abs(side.z()) < 0.9 ? Vec3(0.0, 0.0, 1.0) : Vec3(1.0, 0.0, 0.0);
    scene.camera.fovYDegrees = 45.0;
    scene.camera.width = 40;
    scene.camera.height = 30;
    const RayTracer tracer(scene);
    RenderOptions dense = options(false, true, 3), spans = options(false, true, 3);
    dense.denseLeafFraction = 0.0;
    spans.denseLeafFraction = 2.0;
    const Image a = renderImage(scene, tracer, &lookup, dense);
    const Image b = renderImage(scene, tracer, &lookup, spans);
    ASSERT_EQ(a.rgb.size(), b.rgb.size());
    double largest = 0.0, worst = 0.0;
    for (size_t i = 0; i < a.rgb.size(); ++i) {
      largest = std::max(largest, double(b.rgb[i]));
      worst = std::max(worst, std::abs(double(a.rgb[i]) - double(b.rgb[i])));
    }
    ASSERT_GT(largest, 0.0) << "seed " << seed << ": the cameras must see the clusters";
    EXPECT_LE(worst, 1e-9 * largest) << "seed " << seed;
    std::printf("[ measured ] seed %llu: %zu of %.0f box leaves; largest difference %.3g of the largest value %.4g\n",
                static_cast<unsigned long long>(seed), size_t(rgb->tree().leafCount()), boxLeaves, worst / largest, largest);
  }
}

}  // namespace
}  // namespace caustic::render
