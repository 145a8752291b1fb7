// Unit tests of the renderer against closed forms: the pinhole camera and its inverse, direct
// light on a Lambertian floor (albedo/pi * I cos / d^2), shadows cast by specular surfaces,
// caustic lookups from a hand-made grid (albedo/pi * E0), a white-furnace glass sphere
// (lossless Fresnel splits return the background), image files, and determinism.
#include "render/camera_rays.h"
#include "render/caustic_lookup.h"
#include "render/image_output.h"
#include "render/renderer.h"
#include "scene/caustic_grids.h"
#include "scene/errors.h"
#include "scene/image_check.h"
#include "scene/ray_tracer.h"
#include "scene/scene_json.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>
#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>

namespace caustic::render {
namespace {

constexpr double kPi = 3.14159265358979323846;

Shape quad(double z, double x0, double x1, double y0, double y1, int material) {
  Shape s;
  s.name = "quad";
  s.kind = ShapeKind::TriangleMesh;
  s.material = material;
  s.mesh.positions = {Vec3(x0, y0, z), Vec3(x1, y0, z), Vec3(x1, y1, z), Vec3(x0, y1, z)};
  s.mesh.triangles = {{0, 1, 2}, {0, 2, 3}};  // counter-clockwise seen from +z: normal +z
  return s;
}

// A Lambertian floor z = 0 over [-3, 3]^2 (wider than the view), one point light above it, a camera looking down.
Scene floorScene() {
  Scene scene;
  scene.sourcePath = "test_render";
  Material floor;
  floor.name = "floor";
  floor.kind = MaterialKind::Diffuse;
  floor.albedo = Rgb(0.2, 0.5, 0.8);
  scene.materials.push_back(floor);
  scene.shapes.push_back(quad(0.0, -3.0, 3.0, -3.0, 3.0, 0));
  Light light;
  light.name = "light";
  light.position = Vec3(0.3, -0.2, 1.5);
  light.intensity = 10.0;
  light.colour = Rgb(1.0, 0.5, 0.25);
  scene.lights.push_back(light);
  scene.camera.eye = Vec3(0.0, 0.0, 3.0);
  scene.camera.lookAt = Vec3(0.0, 0.0, 0.0);
  scene.camera.up = Vec3(0.0, 1.0, 0.0);
  scene.camera.fovYDegrees = 60.0;
  scene.camera.width = 64;
  scene.camera.height = 48;
  scene.render.samplesPerPixel = 1;
  return scene;
}

RenderOptions quietOptions(bool direct, bool caustics) {
  RenderOptions o;
  o.direct = direct;
  o.caustics = caustics;
  o.samplesPerPixel = 1;
  o.quiet = true;
  return o;
}

// Where the centre ray of pixel (x, y) meets the plane z = 0.
Vec3 floorPointOfPixel(const PinholeCamera& camera, int x, int y) {
  const Ray r = camera.rayThrough(x + 0.5, y + 0.5);
  const double t = -r.origin.z() / r.direction.z();
  return r.origin + r.direction * t;
}

// The pixel that contains world point p.
std::pair<int, int> pixelOf(const PinholeCamera& camera, const Vec3& p) {
  const auto pp = camera.project(p);
  EXPECT_TRUE(pp.has_value());
  return {int(std::floor(pp->x)), int(std::floor(pp->y))};
}

Rgb closedFormDirect(const Scene& scene, const Vec3& p) {
  const Light& light = scene.lights[0];
  const Vec3 toLight = light.position - p;
  const double d2 = toLight.lengthSqr();
  const double cosTheta = toLight.z() / std::sqrt(d2);
  return scene.materials[0].albedo / kPi * light.intensityRgb() * (cosTheta / d2);
}

void expectRelativeNear(const float* actual, const Rgb& expected, double tolerance,
                        const std::string& where) {
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(actual[c], expected[c], tolerance * std::abs(expected[c]))
        << where << " channel " << c;
  }
}

TEST(RenderCamera, CentreRayPointsAtLookAtAndProjectionInverts) {
  Camera cam;
  cam.eye = Vec3(1.0, -4.0, 2.5);
  cam.lookAt = Vec3(-0.5, 0.5, 0.2);
  cam.up = Vec3(0.0, 0.0, 1.0);
  cam.fovYDegrees = 35.0;
  cam.width = 101;
  cam.height = 81;
  const PinholeCamera camera(cam);
  // Odd sizes: the centre of pixel (50, 40) is the image centre.
  const Ray centre = camera.rayThrough(50.5, 40.5);
  const Vec3 expected = normalized(cam.lookAt - cam.eye);
  EXPECT_NEAR((centre.direction - expected).length(), 0.0, 1e-12);
  EXPECT_NEAR((centre.origin - cam.eye).length(), 0.0, 1e-12);

  // The vertical field of view: the top edge ray makes fov/2 with the axis.
  const Ray top = camera.rayThrough(50.5, 0.0);
  EXPECT_NEAR(std::acos(top.direction.dot(expected)) * 180.0 / kPi, 17.5, 1e-9);
  // Image up is world up here: row 0 looks higher than the centre.
  EXPECT_GT(top.direction.z(), centre.direction.z());

  for (const auto& [px, py] : {std::pair{0.0, 0.0}, {100.9, 80.9}, {13.25, 61.5}, {77.0, 3.7}}) {
    const Ray r = camera.rayThrough(px, py);
    const auto back = camera.project(r.origin + r.direction * 7.3);
    ASSERT_TRUE(back.has_value());
    EXPECT_NEAR(back->x, px, 1e-9);
    EXPECT_NEAR(back->y, py, 1e-9);
  }
  EXPECT_FALSE(camera.project(cam.eye - expected).has_value());  // behind the eye

  Camera degenerate = cam;
  degenerate.up = expected;
  EXPECT_THROW(PinholeCamera{degenerate}, InputError);
}

TEST(RenderShade, LambertianFloorMatchesClosedForm) {
  const Scene scene = floorScene();
  const RayTracer tracer(scene);
  const Image image = renderImage(scene, tracer, nullptr, quietOptions(true, false));
  ASSERT_EQ(image.width, 64);
  ASSERT_EQ(image.height, 48);
  const PinholeCamera camera(scene.camera);
  double maxRelativeError = 0.0;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      const Rgb expected = closedFormDirect(scene, floorPointOfPixel(camera, x, y));
      for (int c = 0; c < 3; ++c) {
        ASSERT_GT(expected[c], 0.0);
        maxRelativeError =
            std::max(maxRelativeError, std::abs(image.pixel(x, y)[c] - expected[c]) / expected[c]);
      }
    }
  }
  EXPECT_LT(maxRelativeError, 1e-4);
  // The brightest spot is right below the light.
  const auto [bx, by] = pixelOf(camera, Vec3(0.3, -0.2, 0.0));
  expectRelativeNear(image.pixel(bx, by), closedFormDirect(scene, floorPointOfPixel(camera, bx, by)),
                     1e-4, "below the light");
}

// Sun and spot lights (issue 15, item 2): a directional light gives E cos(theta) everywhere on
// the floor; a spot I f(theta_axis) cos / d^2 with glTF's falloff f, 0 beyond its outer cone.
// Rendered pixels against those closed forms, to the same 1e-4 as the point light (the camera
// ray's hit point is double precision; the image is float).
TEST(RenderShade, SunAndSpotMatchClosedForms) {
  Scene scene = floorScene();
  scene.lights[0].type = LightType::Directional;
  scene.lights[0].direction = normalized(Vec3(0.3, 0.2, -1.0));
  scene.lights[0].intensity = 4.0;
  const Light sun = scene.lights[0];
  Light spot;
  spot.type = LightType::Spot;
  spot.position = Vec3(0.2, 0.1, 1.5);
  spot.direction = normalized(Vec3(0.1, -0.1, -1.0));
  spot.intensity = 20.0;
  spot.colour = Rgb(0.5, 1.0, 1.0);
  spot.innerConeRadians = 10.0 * kPi / 180.0;
  spot.outerConeRadians = 25.0 * kPi / 180.0;
  scene.lights.push_back(spot);
  const RayTracer tracer(scene);
  const Image image = renderImage(scene, tracer, nullptr, quietOptions(true, false));
  const PinholeCamera camera(scene.camera);
  double worst = 0.0;
  int lit = 0, outside = 0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) {
      const Vec3 p = floorPointOfPixel(camera, x, y);
      Rgb e = sun.intensityRgb() * -sun.direction.z();
      const Vec3 toSpot = spot.position - p;
      const double d2 = toSpot.lengthSqr(), cosTheta = toSpot.z() / std::sqrt(d2);
      const double angle = std::acos(std::clamp(-toSpot.dot(spot.direction) / std::sqrt(d2), -1.0, 1.0));
      const double ci = std::cos(spot.innerConeRadians), co = std::cos(spot.outerConeRadians);
      const double t = std::clamp((std::cos(angle) - co) / (ci - co), 0.0, 1.0);
      e += spot.intensityRgb() * (t * t * cosTheta / d2);
      (t > 0.0 ? lit : outside) += 1;
      const Rgb expected = scene.materials[0].albedo / kPi * e;
      for (int c = 0; c < 3; ++c) {
        const double err = std::abs(image.pixel(x, y)[c] - expected[c]) / expected[c];
        worst = std::max(worst, err);
      }
    }
  EXPECT_LT(worst, 1e-4);
  EXPECT_GT(lit, 100);
  EXPECT_GT(outside, 100);
}

// Absorbing glass (issue 13): looking straight down through a slab of thickness L and
// sigma_a = -ln(c) / d per band at a uniform background B, every path ends on the background, so
// L_pixel / B = R + (1 - R)^2 e^-tau / (1 - R e^-tau) with tau = sigma L and R the normal-incidence
// Fresnel reflectance ((n - 1) / (n + 1))^2 (the geometric series of the inner reflections, cut at
// max_eye_depth 8: R^7 ~ 1e-10). Centre pixel, per band, within 1e-4: each inner segment starts
// and ends RayTracer::epsilonAt off the faces, ~1e-7 of the scene's size, so the path inside is
// shorter by about 2 epsilon per crossing and tau by sigma 2 epsilon (measured: 6e-6 and 8e-6
// relative in the two darker bands).
TEST(RenderShade, AbsorbingSlabAttenuatesByBeerLambert) {
  const char* text = R"({"version": 1, "lights": [{"position": [0, 0, 5], "intensity": 1}],
    "materials": [{"name": "amber", "type": "dielectric", "ior": 1.5, "attenuation_colour": [0.9, 0.5, 0.2], "attenuation_distance": 0.05}],
    "shapes": [{"type": "box", "min": [-1, -1, -0.05], "max": [1, 1, 0.05], "material": "amber"}],
    "camera": {"eye": [0, 0, 3], "look_at": [0, 0, 0], "up": [0, 1, 0], "fov_y_degrees": 10, "width": 9, "height": 9},
    "bake": {"voxel_size": 0.1, "light_image_resolution": 8, "max_specular_events": 2},
    "render": {"max_eye_depth": 8, "samples_per_pixel": 1, "background": [2, 2, 2]}})";
  const Scene scene = parseScene(text, "slab.json");
  const RayTracer tracer(scene);
  RenderOptions o = quietOptions(false, false);
  const Image image = renderImage(scene, tracer, nullptr, o);
  const double r = std::pow((1.5 - 1.0) / (1.5 + 1.0), 2.0);
  const Rgb colour(0.9, 0.5, 0.2);
  for (int c = 0; c < 3; ++c) {
    const double tau = -std::log(colour[c]) / 0.05 * 0.1, e = std::exp(-tau);
    const double expected = 2.0 * (r + (1.0 - r) * (1.0 - r) * e / (1.0 - r * e));
    EXPECT_NEAR(image.pixel(4, 4)[c], expected, 1e-4 * expected) << "band " << c;
  }
}

TEST(RenderShade, MirrorBlocksDirectLight) {
  Scene scene = floorScene();
  Material mirror;
  mirror.name = "mirror";
  mirror.kind = MaterialKind::Mirror;
  scene.materials.push_back(mirror);
  // A small mirror just below the light: its shadow on the floor is +-0.75 around (0.3, -0.2).
  scene.shapes.push_back(quad(1.4, 0.25, 0.35, -0.25, -0.15, 1));
  const RayTracer tracer(scene);
  const Image image = renderImage(scene, tracer, nullptr, quietOptions(true, false));
  const PinholeCamera camera(scene.camera);

  const auto [sx, sy] = pixelOf(camera, Vec3(0.3, -0.2, 0.0));
  const Vec3 shadowed = floorPointOfPixel(camera, sx, sy);
  // The eye sees the floor there, not the mirror.
  const Ray r = camera.rayThrough(sx + 0.5, sy + 0.5);
  const Vec3 atMirrorHeight = r.origin + r.direction * ((1.4 - r.origin.z()) / r.direction.z());
  ASSERT_FALSE(atMirrorHeight.x() > 0.25 && atMirrorHeight.x() < 0.35 &&
               atMirrorHeight.y() > -0.25 && atMirrorHeight.y() < -0.15);
  ASSERT_GT(closedFormDirect(scene, shadowed).r(), 0.1);  // lit without the mirror
  for (int c = 0; c < 3; ++c) EXPECT_EQ(image.pixel(sx, sy)[c], 0.0f) << "channel " << c;

  const auto [lx, ly] = pixelOf(camera, Vec3(-1.0, 0.8, 0.0));  // outside the shadow
  expectRelativeNear(image.pixel(lx, ly),
                     closedFormDirect(scene, floorPointOfPixel(camera, lx, ly)), 1e-4, "lit");
}

TEST(RenderShade, MirrorReflectsBackgroundWeightedByReflectance) {
  Scene scene = floorScene();
  scene.materials[0].kind = MaterialKind::Mirror;
  scene.materials[0].reflectance = Rgb(0.5, 0.7, 0.9);
  scene.render.background = Rgb(0.25, 1.0, 2.0);
  scene.lights.clear();
  const RayTracer tracer(scene);
  const Image image = renderImage(scene, tracer, nullptr, quietOptions(true, false));
  expectRelativeNear(image.pixel(32, 24), Rgb(0.125, 0.7, 1.8), 1e-6, "mirror");
}

TEST(RenderShade, GlassSphereFurnaceReturnsBackground) {
  Scene scene;
  Material glass;
  glass.kind = MaterialKind::Dielectric;
  glass.ior = 1.5;
  scene.materials.push_back(glass);
  Shape sphere;
  sphere.kind = ShapeKind::Sphere;
  sphere.center = Vec3(0.0);
  sphere.radius = 1.0;
  scene.shapes.push_back(sphere);
  scene.camera.eye = Vec3(0.0, -4.0, 0.0);
  scene.camera.lookAt = Vec3(0.0);
  scene.camera.up = Vec3(0.0, 0.0, 1.0);
  scene.camera.fovYDegrees = 35.0;
  scene.camera.width = 24;
  scene.camera.height = 24;
  // Near the silhouette R is ~0.9 at every internal bounce: 32 bounces would lose ~6e-4.
  scene.render.maxEyeDepth = 200;
  scene.render.background = Rgb(0.3, 0.6, 0.9);
  const RayTracer tracer(scene);
  RenderStats stats;
  const Image image = renderImage(scene, tracer, nullptr, quietOptions(true, false), &stats);
  EXPECT_EQ(stats.nonFiniteSamples, 0u);
  // R + T = 1 at every split: whatever the path, the background comes back (up to the branches
  // dropped below SurfaceShader::kMinBranchWeight).
  for (int y = 0; y < 24; ++y) {
    for (int x = 0; x < 24; ++x) {
      expectRelativeNear(image.pixel(x, y), scene.render.background, 1e-5,
                         "pixel " + std::to_string(x) + "," + std::to_string(y));
    }
  }
}

// Writes fluence E0, fluence_rgb E0 * colour and flux F over a slab around z = 0.
std::string writeConstantCaustics(const std::string& name, float e0, const openvdb::Vec3f& colour,
                                  const openvdb::Vec3f& flux, bool withFlux = true) {
  openvdb::initialize();
  const auto xform = openvdb::math::Transform::createLinearTransform(0.05);
  const openvdb::CoordBBox box(openvdb::Coord(-30, -30, -3), openvdb::Coord(30, 30, 3));
  auto fluence = openvdb::FloatGrid::create(0.0f);
  fluence->setName(grids::kFluence);
  fluence->setTransform(xform);
  fluence->denseFill(box, e0, true);
  auto rgb = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
  rgb->setName(grids::kFluenceRgb);
  rgb->setTransform(xform);
  rgb->denseFill(box, colour * e0, true);
  auto f = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
  f->setName(grids::kFlux);
  f->setTransform(xform);
  f->denseFill(box, flux, true);
  openvdb::GridPtrVec gridsOut{fluence, rgb};
  if (withFlux) gridsOut.push_back(f);
  const std::string path = ::testing::TempDir() + "/caustic_render_" + name + ".vdb";
  openvdb::io::File(path).write(gridsOut);
  return path;
}

TEST(RenderCaustics, ConstantGridGivesAlbedoOverPiTimesE0) {
  const float e0 = 7.5f;
  const openvdb::Vec3f colour(1.2f, 1.0f, 0.8f);  // band average 1: fluence is the mean
  const std::string path = writeConstantCaustics("down", e0, colour, {0.0f, 0.0f, -e0});
  const CausticLookup lookup(path);
  const Scene scene = floorScene();
  const RayTracer tracer(scene);
  const PinholeCamera camera(scene.camera);
  const Image caustic = renderImage(scene, tracer, &lookup, quietOptions(false, true));
  const Image both = renderImage(scene, tracer, &lookup, quietOptions(true, true));
  const Rgb albedo = scene.materials[0].albedo;
  const Rgb expected = albedo / kPi * rgbFromVec3(colour) * double(e0);
  for (const Vec3& p : {Vec3(0.0, 0.0, 0.0), Vec3(0.3, -0.2, 0.0), Vec3(1.2, 1.2, 0.0)}) {
    const auto [x, y] = pixelOf(camera, p);
    expectRelativeNear(caustic.pixel(x, y), expected, 1e-5, "caustic");
    const Rgb sum = expected + closedFormDirect(scene, floorPointOfPixel(camera, x, y));
    expectRelativeNear(both.pixel(x, y), sum, 1e-4, "direct + caustic");
  }
  const auto [ox, oy] = pixelOf(camera, Vec3(2.0 - 1e-3, 0.0, 0.0));  // beyond the grid (1.5)
  for (int c = 0; c < 3; ++c) EXPECT_EQ(caustic.pixel(ox, oy)[c], 0.0f);

  // A trilinear lookup half a voxel inside the edge of the region blends with the empty outside,
  // fluence and flux alike: the colour ratio survives, the irradiance halves.
  auto sampler = lookup.sampler();
  const Rgb edge = sampler.irradiance(Vec3(30.5 * 0.05, 0.0, 0.0), Vec3(0.0, 0.0, 1.0));
  EXPECT_NEAR(edge.r(), 0.5 * e0 * colour.x(), 1e-5 * e0);
  EXPECT_EQ(sampler.nonFiniteCount(), 0u);
}

TEST(RenderCaustics, LightFromBelowDoesNotReachTheTopSide) {
  const float e0 = 3.0f;
  const std::string path = writeConstantCaustics("up", e0, {1.0f, 1.0f, 1.0f}, {0.0f, 0.0f, e0});
  const CausticLookup lookup(path);
  auto sampler = lookup.sampler();
  const Rgb top = sampler.irradiance(Vec3(0.1, 0.2, 0.0), Vec3(0.0, 0.0, 1.0));
  const Rgb bottom = sampler.irradiance(Vec3(0.1, 0.2, 0.0), Vec3(0.0, 0.0, -1.0));
  EXPECT_EQ(top, Rgb(0.0));
  EXPECT_NEAR(bottom.g(), e0, 1e-6 * e0);
  // Oblique normal: the cosine factor of -F.n.
  const Vec3 n = normalized(Vec3(1.0, 0.0, -1.0));
  EXPECT_NEAR(sampler.irradiance(Vec3(0.0), n).r(), e0 * std::sqrt(0.5), 1e-6 * e0);
}

TEST(RenderCaustics, MissingFileOrGridIsAnInputErrorNamingTheFile) {
  const std::string missing = ::testing::TempDir() + "/caustic_render_no_such_file.vdb";
  try {
    CausticLookup lookup(missing);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
  const std::string noFlux =
      writeConstantCaustics("noflux", 1.0f, {1.0f, 1.0f, 1.0f}, {0.0f, 0.0f, -1.0f}, false);
  try {
    CausticLookup lookup(noFlux);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(noFlux), std::string::npos) << what;
    EXPECT_NE(what.find(grids::kFlux), std::string::npos) << what;
  }
}

TEST(RenderImage, ExrRoundTripsAndPngIsEncoded) {
  Image image(3, 2);
  for (size_t i = 0; i < image.rgb.size(); ++i) image.rgb[i] = 0.125f * float(i);
  image.pixel(0, 0)[0] = 0.25f;  // sRGB(0.25) = 0.5371 -> 137
  image.pixel(0, 0)[1] = 0.5f;   // with exposure +1: 1.0 -> 255
  const std::string dir = ::testing::TempDir();
  const std::string exr = dir + "/caustic_render_roundtrip.exr";
  writeExr(image, exr);
  auto in = OIIO::ImageInput::open(exr);
  ASSERT_TRUE(in) << OIIO::geterror();
  ASSERT_EQ(in->spec().width, 3);
  ASSERT_EQ(in->spec().nchannels, 3);
  std::vector<float> back(image.rgb.size());
  ASSERT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::FLOAT, back.data()));
  in->close();
  EXPECT_EQ(back, image.rgb);

  const std::string png = dir + "/caustic_render_preview.png";
  writePng(image, png, 1.0);
  auto pin = OIIO::ImageInput::open(png);
  ASSERT_TRUE(pin) << OIIO::geterror();
  std::vector<uint8_t> bytes(image.rgb.size());
  ASSERT_TRUE(pin->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, bytes.data()));
  pin->close();
  EXPECT_EQ(bytes[0], uint8_t(std::lround(255.0 * linearToSrgb(0.5))));
  EXPECT_EQ(bytes[1], 255);
  EXPECT_EQ(bytes[2], uint8_t(std::lround(255.0 * linearToSrgb(0.5))));  // 0.25 * 2

  const std::string bad = dir + "/caustic_render_no_such_folder/out.exr";
  try {
    writeExr(image, bad);
    FAIL() << "no exception";
  } catch (const OutputError& e) {
    EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
  }
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    EXPECT_EQ(entry.path().filename().string().find(".caustic_render_roundtrip.tmp"),
              std::string::npos) << "temporary file left behind: " << entry.path();
  }
}

// The read-back check every image output goes through before it is renamed into place
// (scene/image_check.h, OpenEXR and libpng directly): a whole EXR (several zip chunks) and PNG pass
// at their size; the wrong size, a file cut short (half of it, its first 40 bytes) and a file that
// is neither format are refused with OutputError.
TEST(RenderImage, ReadBackRefusesTruncatedAndForeignFiles) {
  Image image(200, 130);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.0f, 4.0f);
  for (float& v : image.rgb) v = u(rng);
  const std::string dir = ::testing::TempDir();
  const std::string exr = dir + "/caustic_readback.exr", png = dir + "/caustic_readback.png";
  writeExr(image, exr);
  writePng(image, png, 0.0);
  for (const std::string& path : {exr, png}) {
    EXPECT_NO_THROW(verifyImageFile(path, 200, 130)) << path;
    EXPECT_THROW(verifyImageFile(path, 201, 130), OutputError) << path;
    std::ifstream in(path, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_GT(bytes.size(), 1000u) << path;
    for (size_t keep : {bytes.size() / 2, size_t(40)}) {
      const std::string cut = path + ".cut";
      std::ofstream(cut, std::ios::binary).write(bytes.data(), std::streamsize(keep));
      try {
        verifyImageFile(cut, 200, 130);
        ADD_FAILURE() << path << " cut to " << keep << " bytes was accepted";
      } catch (const OutputError& e) {
        EXPECT_NE(std::string(e.what()).find("cannot be read back"), std::string::npos) << e.what();
      }
      std::filesystem::remove(cut);
    }
  }
  const std::string text = dir + "/caustic_readback.txt";
  std::ofstream(text) << "not an image at all\n";
  EXPECT_THROW(verifyImageFile(text), OutputError);
  std::filesystem::remove(text);
}

TEST(RenderImage, JitteredRenderIsDeterministicAcrossThreadCounts) {
  const Scene scene = floorScene();
  const RayTracer tracer(scene);
  RenderOptions options = quietOptions(true, false);
  options.samplesPerPixel = 5;
  options.threads = 1;
  const Image one = renderImage(scene, tracer, nullptr, options);
  options.threads = 0;
  const Image all = renderImage(scene, tracer, nullptr, options);
  EXPECT_EQ(one.rgb, all.rgb);
  SamplePoint samples[5];
  pixelSamples(7, 9, 5, samples);
  for (const SamplePoint& s : samples) {
    EXPECT_GE(s.x, 7.0);
    EXPECT_LT(s.x, 8.0);
    EXPECT_GE(s.y, 9.0);
    EXPECT_LT(s.y, 10.0);
  }
}

}  // namespace
}  // namespace caustic::render
