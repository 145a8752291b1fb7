// Analytic flat-mirror reference by the image source (see mirror_reference.h).
#include "mirror_reference.h"

#include "bake/light_paths.h"

#include "photon_tracer.h"

#include "scene/errors.h"

#include <openvdb/tools/Composite.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <memory>
#include <vector>

namespace caustic::bench {
namespace {

// Mesh vertices farther than this (relative to the mirror's size) from its plane make it non-flat.
constexpr double kFlatTolerance = 1e-9;

struct FlatMirror {
  int shape = -1;
  Vec3 point, normal;                    // plane
  std::vector<std::array<Vec3, 3>> triangles;
  Rgb reflectance;
};

bool findMirror(const Scene& scene, FlatMirror& m, std::string& why) {
  if (scene.lights.size() != 1 || scene.lights[0].type != LightType::Point) {
    why = "it needs exactly one point light";
    return false;
  }
  if (scene.bake.maxSpecularEvents < 1) {
    why = "bake.max_specular_events is 0";
    return false;
  }
  for (size_t s = 0; s < scene.shapes.size(); ++s) {
    if (!scene.materialOf(int(s)).isSpecular()) continue;
    if (m.shape >= 0) {
      why = "it needs exactly one specular shape";
      return false;
    }
    m.shape = int(s);
  }
  if (m.shape < 0) {
    why = "it has no specular shape";
    return false;
  }
  const Shape& shape = scene.shapes[m.shape];
  const Material& material = scene.materialOf(m.shape);
  if (material.kind != MaterialKind::Mirror || shape.kind != ShapeKind::TriangleMesh || shape.mesh.triangles.empty()) {
    why = "its specular shape must be a mirror triangle mesh (quad)";
    return false;
  }
  m.reflectance = material.reflectance;
  const auto& mesh = shape.mesh;
  double size = 0.0;
  Vec3 n(0.0);
  for (const auto& t : mesh.triangles) {
    const Vec3 a = mesh.positions[t[0]], b = mesh.positions[t[1]], c = mesh.positions[t[2]];
    n += (b - a).cross(c - a);
    m.triangles.push_back({a, b, c});
    size = std::max({size, (b - a).length(), (c - a).length()});
  }
  m.point = mesh.positions[mesh.triangles[0][0]];
  m.normal = normalized(n);
  for (const Vec3& p : mesh.positions)
    if (std::abs((p - m.point).dot(m.normal)) > kFlatTolerance * std::max(1.0, size)) {
      why = "its mirror is not flat";
      return false;
    }
  return true;
}

// True if q (on the plane) lies inside triangle t (inclusive).
bool insideTriangle(const Vec3& q, const std::array<Vec3, 3>& t, const Vec3& n) {
  for (int k = 0; k < 3; ++k)
    if ((t[(k + 1) % 3] - t[k]).cross(q - t[k]).dot(n) < 0.0) return false;
  return true;
}

}  // namespace

bool hasFlatMirrorReference(const Scene& scene, std::string* why) {
  FlatMirror m;
  std::string reason;
  const bool ok = findMirror(scene, m, reason);
  if (why) *why = reason;
  return ok;
}

openvdb::FloatGrid::Ptr flatMirrorFluence(const Scene& scene, const RayTracer& tracer, int samplesPerAxis,
                                          int threads) {
  FlatMirror mirror;
  std::string why;
  if (!findMirror(scene, mirror, why))
    throw InputError(FileLoc(scene.sourcePath), "no analytic flat-mirror reference: " + why);
  if (samplesPerAxis < 1) throw InputError("samples per axis must be >= 1");
  std::unique_ptr<tbb::global_control> threadLimit;
  if (threads > 0)
    threadLimit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(threads));

  const bake::GridPlan layout = benchGridPlan(scene, tracer);
  const double h = scene.bake.voxelSize;
  const double extension = scene.bake.receiverExtension * h;
  const Vec3 light = scene.lights[0].position;
  const double lightSide = (light - mirror.point).dot(mirror.normal);
  const Vec3 image = light - mirror.normal * (2.0 * lightSide);
  const double rhoI = meanComponent(scene.lights[0].intensityRgb() * mirror.reflectance);

  // The voxels to evaluate: the band, or the whole index box.
  std::vector<openvdb::Coord> voxels;
  if (layout.band) {
    for (auto it = layout.band->cbeginValueOn(); it; ++it) {
      if (it.isVoxelValue()) voxels.push_back(it.getCoord());
      else
        for (auto c = it.getBoundingBox().begin(); c; ++c) voxels.push_back(*c);
    }
  } else if (!layout.fine.indexBounds.empty()) {
    for (auto c = layout.fine.indexBounds.begin(); c; ++c) voxels.push_back(*c);
  }

  // phi at a point, 0 outside the reflected beam.
  auto fluenceAt = [&](const Vec3& p) -> double {
    const double pSide = (p - mirror.point).dot(mirror.normal);
    if (pSide * lightSide <= 0.0) return 0.0;  // behind the mirror: no reflected light
    const double dImage = std::abs(lightSide), dP = std::abs(pSide);
    const Vec3 x = image + (p - image) * (dImage / (dImage + dP));  // where L'->P meets the plane
    bool onMirror = false;
    for (const auto& t : mirror.triangles)
      if (insideTriangle(x, t, mirror.normal)) {
        onMirror = true;
        break;
      }
    if (!onMirror) return 0.0;
    // Light -> X unoccluded (the mirror itself ends the segment).
    const Vec3 toX = x - light;
    const double lx = toX.length();
    if (tracer.occluded(light, toX / lx, tracer.epsilonAt(light), lx - 2.0 * tracer.epsilonAt(x))) return 0.0;
    // X -> P no farther than the reflected ray's first hit (+ the extension past a diffuse hit).
    const Vec3 u = normalized(p - image);
    const double xp = (p - x).length();
    const auto hit = tracer.intersect(x, u, tracer.epsilonAt(x));
    if (hit) {
      const double reach =
          hit->t + (scene.materialOf(hit->shape).isSpecular()
                        ? 0.0
                        : bake::extensionAlongRay(extension, u.dot(hit->geometricNormal)));
      if (xp > reach) return 0.0;
    }
    return rhoI / (p - image).lengthSqr();
  };

  // K^3 Halton points (bases 2, 3, 5) per voxel rather than a K^3 midpoint grid: the outline of
  // the reflection and the end of the receiver extension cut voxels along planes, often aligned
  // with the grid, where a regular grid errs by up to 1/(2K) of the voxel and a Halton set by
  // about 1/K^3.
  const int k = samplesPerAxis;
  const int count = k * k * k;
  std::vector<Vec3> offsets(count);
  auto radicalInverse = [](int base, int i) {
    double inv = 1.0 / base, f = inv, r = 0.0;
    for (; i > 0; i /= base, f *= inv) r += f * (i % base);
    return r;
  };
  for (int i = 0; i < count; ++i)
    offsets[i] = Vec3(radicalInverse(2, i + 1), radicalInverse(3, i + 1), radicalInverse(5, i + 1)) - Vec3(0.5);
  std::vector<float> values(voxels.size(), 0.0f);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, voxels.size(), 16), [&](const auto& r) {
    for (size_t v = r.begin(); v != r.end(); ++v) {
      const Vec3 centre(voxels[v].x(), voxels[v].y(), voxels[v].z());
      double sum = 0.0;
      for (const Vec3& o : offsets) sum += fluenceAt((centre + o) * h);
      values[v] = float(sum / count);
    }
  });

  auto grid = openvdb::FloatGrid::create(0.0f);
  auto acc = grid->getAccessor();
  for (size_t v = 0; v < voxels.size(); ++v)
    if (values[v] > 0.0f) acc.setValue(voxels[v], values[v]);
  grid->setTransform(openvdb::math::Transform::createLinearTransform(h));
  grid->setName("fluence");
  grid->setGridClass(openvdb::GRID_FOG_VOLUME);
  grid->insertMeta("caustic_estimator", openvdb::StringMetadata("analytic flat mirror (image source)"));
  grid->insertMeta("caustic_samples_per_axis", openvdb::Int32Metadata(k));
  return grid;
}

}  // namespace caustic::bench
