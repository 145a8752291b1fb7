// Objects resting on a receiver: a dielectric face coplanar with a diffuse or mirror surface.
//
// A ray inside the glass reaches the base and the floor at the same distance; which one Embree
// reports is its traversal's tie-break, different from ray to ray. The tracer resolves the tie
// (scene/ray_tracer.h, "Contact"): the surface in contact with the glass is the one hit, so every
// ray through the base ends on the floor. Without it, neighbouring supporting rays disagree on
// their paths and the light-image triangles between them turn incoherent (the crystal pyramid
// resting on its floor: 1.9 W of 4.5 W by track length, and a bake 28 times slower).
#include "bake/baker.h"
#include "scene/ray_tracer.h"
#include "scene/scene_json.h"

#include "bake_quietly.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <random>
#include <string>

namespace caustic {
namespace {

using Json = nlohmann::json;

Json vec3(const Vec3& v) { return Json::array({v.x(), v.y(), v.z()}); }

// Rotation by `degrees` about unit `axis` (Rodrigues).
Vec3 rotate(const Vec3& v, const Vec3& axis, double degrees) {
  const double a = degrees * M_PI / 180.0, c = std::cos(a), s = std::sin(a);
  return v * c + axis.cross(v) * s + axis * (axis.dot(v) * (1.0 - c));
}

struct ContactSetup {
  Vec3 axis{0.0, 0.0, 1.0};
  double degrees = 0.0;
  double scale = 1.0;
  double lift = 0.0;  // the box's base above the floor, in units of the box's height
  std::string floorMaterial = "floor";
  Vec3 world(const Vec3& local) const { return rotate(local * scale, axis, degrees); }
};

// A glass box (0.4 x 0.4 x 0.3 before scaling) standing on a 2 x 2 floor, both turned by the
// setup's rotation; a point light above it.
Json contactScene(const ContactSetup& c) {
  const double lift = c.lift * 0.3;
  Json floor = {{"name", "floor"}, {"type", "quad"}, {"material", c.floorMaterial},
                {"corner", vec3(c.world(Vec3(-1.0, -1.0, 0.0)))},
                {"edge1", vec3(c.world(Vec3(2.0, 0.0, 0.0)))},
                {"edge2", vec3(c.world(Vec3(0.0, 2.0, 0.0)))}};
  Json box = {{"name", "block"}, {"type", "box"}, {"material", "glass"},
              {"min", vec3(Vec3(-0.2, -0.2, lift) * c.scale)}, {"max", vec3(Vec3(0.2, 0.2, 0.3 + lift) * c.scale)},
              {"transform", {{"rotate", {{"axis", vec3(c.axis)}, {"degrees", c.degrees}}}}}};
  const Vec3 lo = c.world(Vec3(-1.0, -1.0, -0.05)), hi = c.world(Vec3(1.0, 1.0, 1.0));
  Vec3 bmin(std::min(lo.x(), hi.x()), std::min(lo.y(), hi.y()), std::min(lo.z(), hi.z()));
  Vec3 bmax(std::max(lo.x(), hi.x()), std::max(lo.y(), hi.y()), std::max(lo.z(), hi.z()));
  for (const Vec3& corner : {Vec3(-1, -1, -0.05), Vec3(1, -1, -0.05), Vec3(-1, 1, -0.05), Vec3(1, 1, -0.05),
                             Vec3(-1, -1, 1), Vec3(1, -1, 1), Vec3(-1, 1, 1), Vec3(1, 1, 1)}) {
    const Vec3 w = c.world(corner);
    for (int a = 0; a < 3; ++a) bmin[a] = std::min(bmin[a], w[a]), bmax[a] = std::max(bmax[a], w[a]);
  }
  return {{"version", 1},
          {"lights", Json::array({{{"name", "key"}, {"type", "point"}, {"position", vec3(c.world(Vec3(0.05, 0.03, 1.2)))},
                                   {"intensity", 10.0}}})},
          {"materials", Json::array({{{"name", "floor"}, {"type", "diffuse"}, {"albedo", {0.8, 0.8, 0.8}}},
                                     {{"name", "chrome"}, {"type", "mirror"}},
                                     {{"name", "glass"}, {"type", "dielectric"}, {"ior", 1.5}}})},
          {"shapes", Json::array({floor, box})},
          {"camera", {{"eye", vec3(c.world(Vec3(0.0, -3.0, 1.5)))}, {"look_at", vec3(c.world(Vec3(0.0, 0.0, 0.1)))},
                      {"up", vec3(c.world(Vec3(0.0, 0.0, 1.0)))}, {"fov_y_degrees", 40.0}, {"width", 64}, {"height", 48}}},
          {"bake", {{"bounds", {{"min", vec3(bmin)}, {"max", vec3(bmax)}}},
                    {"voxel_size", 0.02 * c.scale},
                    {"light_image_resolution", 32},
                    {"light_image_max_level", 1},
                    {"max_specular_events", 4}}}};
}

ContactSetup randomSetup(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  ContactSetup c;
  Vec3 axis(u(rng), u(rng), u(rng));
  c.axis = axis / axis.length();
  c.degrees = 180.0 * u(rng);
  c.scale = std::pow(10.0, 1.5 * u(rng));  // 0.03 to 30
  return c;
}

// Every ray from inside the glass through its base ends on the floor (shape 0), at every
// rotation and scale drawn; the tie-break alone gets a share of them wrong.
TEST(Contact, RaysThroughTheBaseEndOnTheFloor) {
  std::mt19937_64 rng(20261221);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int scene = 0; scene < 6; ++scene) {
    for (const char* floorMaterial : {"floor", "chrome"}) {
      ContactSetup c = scene == 0 ? ContactSetup() : randomSetup(rng);
      c.floorMaterial = floorMaterial;
      const Scene s = parseScene(contactScene(c).dump(), "contact.json");
      const RayTracer tracer(s);
      int wrong = 0, rays = 0;
      for (int i = 0; i < 2000; ++i) {
        const Vec3 start = c.world(Vec3(-0.19 + 0.38 * u(rng), -0.19 + 0.38 * u(rng), 0.01 + 0.28 * u(rng)));
        // To a point of the base, away from its edges.
        const Vec3 target = c.world(Vec3(-0.19 + 0.38 * u(rng), -0.19 + 0.38 * u(rng), 0.0));
        Vec3 d = target - start;
        d /= d.length();
        const auto hit = tracer.intersect(start, d, tracer.epsilonAt(start));
        ASSERT_TRUE(hit.has_value());
        ++rays;
        if (hit->shape != 0) ++wrong;
      }
      EXPECT_EQ(wrong, 0) << "scene " << scene << " (" << floorMaterial << ", scale " << c.scale << "): " << wrong
                          << " of " << rays << " rays through the base hit the glass instead of the floor";
    }
  }
}

// The bake of the box resting on the floor is as coherent as that of the box lifted off it by a
// hair (0.1% of its height, far above the contact tolerance): the power that goes by track length
// instead of beams differs by at most 1% of the light's power on the specular objects. Tie-broken
// by Embree, the resting box sent 10-16% of it that way against 0.6-0.9% lifted (measured before
// the contact rule, 3 scenes), and 18-79% of the rays through its base hit the glass.
TEST(Contact, RestingBoxBakesAsCoherentlyAsALiftedOne) {
  std::mt19937_64 rng(7);
  for (int scene = 0; scene < 3; ++scene) {
    ContactSetup c = scene == 0 ? ContactSetup() : randomSetup(rng);
    const bake::BakeResult resting = test::bakeQuietly(parseScene(contactScene(c).dump(), "resting.json"));
    c.lift = 1e-3;
    const bake::BakeResult lifted = test::bakeQuietly(parseScene(contactScene(c).dump(), "lifted.json"));
    const double power = resting.stats.specularPowerW;
    ASSERT_GT(power, 0.0);
    EXPECT_LE(std::abs(resting.stats.incoherentPowerW - lifted.stats.incoherentPowerW), 0.01 * power)
        << "scene " << scene << ": incoherent " << resting.stats.incoherentPowerW << " W resting, "
        << lifted.stats.incoherentPowerW << " W lifted, of " << power << " W on specular objects";
  }
}

// A ray leaving a glass sphere at a grazing angle does not hit the sphere again (issue 31, scale
// invariance): Embree's float ray starts at the exit point rounded to float, up to 6e-8 of its
// magnitude inside the sphere, which puts a root about that over the exit's cosine along the
// ray, beyond the tracer's epsilon for cosines below ~1e-2. The tracer drops a float hit that the
// double ray does not confirm (scene/ray_tracer.cpp, refineHit); taking it sent such rays back
// into the sphere, and which ones did changed with the last bits of the scene's coordinates.
// Seeded random spheres anywhere over a large floor, at scales 1e-3 to 1e4, exit cosines 1e-7 to
// 1e-2: a ray may reach the floor, never the sphere.
TEST(Contact, GrazingExitsFromASphereMissItOnSeededRandomScenes) {
  std::mt19937_64 rng(20261224);
  std::uniform_real_distribution<double> u(-1.0, 1.0), unit(0.0, 1.0);
  int rays = 0, spurious = 0;
  for (int scene = 0; scene < 8; ++scene) {
    const double scale = std::pow(10.0, -3.0 + 7.0 * unit(rng));
    const Vec3 centre = Vec3(3.0 * u(rng), 3.0 * u(rng), 2.0 + 2.0 * unit(rng)) * scale;
    const double radius = (0.2 + 0.8 * unit(rng)) * scale;
    const Json sphereJson = {
        {"version", 1},
        {"lights", Json::array({{{"name", "key"}, {"type", "point"}, {"position", vec3(centre + Vec3(0, 0, 3) * scale)},
                                 {"intensity", 1.0}}})},
        {"materials", Json::array({{{"name", "floor"}, {"type", "diffuse"}, {"albedo", {0.8, 0.8, 0.8}}},
                                   {{"name", "glass"}, {"type", "dielectric"}, {"ior", 1.5}}})},
        {"shapes", Json::array({{{"name", "floor"}, {"type", "quad"}, {"material", "floor"},
                                 {"corner", vec3(Vec3(-100, -100, -50) * scale)}, {"edge1", vec3(Vec3(200, 0, 0) * scale)},
                                 {"edge2", vec3(Vec3(0, 200, 0) * scale)}},
                                {{"name", "ball"}, {"type", "sphere"}, {"material", "glass"}, {"center", vec3(centre)},
                                 {"radius", radius}}})},
        {"camera", {{"eye", vec3(centre + Vec3(0, -3, 0) * scale)}, {"look_at", vec3(centre)}, {"up", {0, 0, 1}},
                    {"fov_y_degrees", 40.0}, {"width", 16}, {"height", 12}}},
        {"bake", {{"voxel_size", 0.05 * scale}, {"light_image_resolution", 8}, {"max_specular_events", 4}}}};
    const Scene s = parseScene(sphereJson.dump(), "grazing.json");
    const RayTracer tracer(s);
    for (int i = 0; i < 500; ++i) {
      Vec3 n(u(rng), u(rng), u(rng));
      n = n / n.length();
      const Vec3 p = centre + n * radius;
      Vec3 t = n.cross(Vec3(u(rng), u(rng), u(rng)));
      t = t / t.length();
      const double cosine = std::pow(10.0, -7.0 + 5.0 * unit(rng));
      Vec3 d = t * std::sqrt(1.0 - cosine * cosine) + n * cosine;
      d = d / d.length();
      if (d.dot(n) <= 0.0) continue;
      ++rays;
      const auto hit = tracer.intersect(p, d, tracer.epsilonAt(p));
      if (hit && hit->shape == 1) ++spurious;  // (the floor, shape 0, is a hit)
    }
  }
  ASSERT_GT(rays, 2000);
  EXPECT_EQ(spurious, 0) << spurious << " of " << rays << " rays leaving a sphere at a grazing angle hit it again";
}

// The same for a mesh: a ray leaving a glass box (a triangle mesh, turned about a random axis so
// that its planes are not on float coordinates) at a grazing angle through one of its faces does
// not hit the box again. The float origin rounds across the face's plane as across a sphere; the
// tracer drops a float hit whose triangle's plane the double ray meets at or before tMin
// (refineHit). Seeded random boxes at scales 1e-3 to 1e4, points away from the faces' edges, exit
// cosines 1e-5 to 1e-2. Without that rule 1,736 of 4,000 rays at cosines 1e-6 to 1e-2 hit the box
// again. (Nearer the plane a ray passes over the face's far edge within Embree's float resolution,
// cosine x distance below ~1e-7 of the coordinates: 3 of those 4,000, at cosines 1e-6 to 3.2e-6,
// hit the adjacent face at that edge, where the float test decides, as at every edge, which keeps
// meshes watertight.)
TEST(Contact, GrazingExitsFromAMeshMissItOnSeededRandomScenes) {
  std::mt19937_64 rng(20261225);
  std::uniform_real_distribution<double> u(-1.0, 1.0), unit(0.0, 1.0);
  int rays = 0, spurious = 0;
  for (int scene = 0; scene < 8; ++scene) {
    ContactSetup c = randomSetup(rng);
    c.scale = std::pow(10.0, -3.0 + 7.0 * unit(rng));
    c.lift = 1.0;  // off the floor: no contact
    const Scene s = parseScene(contactScene(c).dump(), "grazing_mesh.json");
    const RayTracer tracer(s);
    const TriangleMesh& box = s.shapes.at(1).mesh;
    Vec3 centre(0.0);
    for (const Vec3& q : box.positions) centre += q / double(box.positions.size());
    for (int i = 0; i < 500; ++i) {
      const auto& tri = box.triangles[size_t(unit(rng) * double(box.triangles.size())) % box.triangles.size()];
      const Vec3 &p0 = box.positions[tri[0]], &p1 = box.positions[tri[1]], &p2 = box.positions[tri[2]];
      double a = 0.0, b = 1.0;
      while (a + b > 0.9) a = 0.05 + 0.85 * unit(rng), b = 0.05 + 0.85 * unit(rng);  // inside, away from the edges
      const Vec3 p = p0 + (p1 - p0) * a + (p2 - p0) * b;
      Vec3 n = normalized((p1 - p0).cross(p2 - p0));
      if ((p - centre).dot(n) < 0.0) n = -n;  // outward
      Vec3 t = n.cross(Vec3(u(rng), u(rng), u(rng)));
      t = t / t.length();
      const double cosine = std::pow(10.0, -5.0 + 3.0 * unit(rng));
      Vec3 d = t * std::sqrt(1.0 - cosine * cosine) + n * cosine;
      d = d / d.length();
      ++rays;
      const auto hit = tracer.intersect(p, d, tracer.epsilonAt(p));
      if (hit && hit->shape == 1) ++spurious;
    }
  }
  ASSERT_GT(rays, 3000);
  EXPECT_EQ(spurious, 0) << spurious << " of " << rays << " rays leaving a box at a grazing angle hit it again";
}

}  // namespace
}  // namespace caustic
