// The light-image memory estimate (issue 12, item 9); the bound and what is counted are in
// light_image_budget.h.
#include "light_image_budget.h"

#include "light_emitter.h"
#include "light_image.h"

#include "scene/errors.h"

#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <sstream>

namespace caustic::bake {
namespace {

// The block glibc's malloc gives a request of n bytes: the size plus an 8-byte header, rounded up
// to 16, at least 32.
double heapBlock(size_t n) { return n == 0 ? 0.0 : double(std::max<size_t>(32, (n + 8 + 15) & ~size_t(15))); }

// The angle between a cube face's axis and its corners, atan(sqrt(2)).
const double kFaceCornerAngle = std::atan(std::sqrt(2.0));

// Solid angle of a cone of half-angle a (clamped to the whole sphere).
double capSolidAngle(double a) { return 2.0 * M_PI * (1.0 - std::cos(std::min(a, M_PI))); }

// Directions inside a cone, spread evenly (a Fibonacci spiral over the cap).
Vec3 coneDirection(const DirectionCone& cone, int k, int count) {
  const Vec3 w = normalized(cone.axis);
  const Vec3 helper = std::abs(w.x()) < 0.9 ? Vec3(1, 0, 0) : Vec3(0, 1, 0);
  const Vec3 u = normalized(helper.cross(w)), v = w.cross(u);
  const double cosMax = std::cos(std::min(cone.halfAngle, M_PI));
  const double cosTheta = 1.0 - (1.0 - cosMax) * (k + 0.5) / count;
  const double sinTheta = std::sqrt(std::max(0.0, 1.0 - cosTheta * cosTheta));
  const double azimuth = k * M_PI * (3.0 - std::sqrt(5.0));  // the golden angle
  return normalized(w * cosTheta + (u * std::cos(azimuth) + v * std::sin(azimuth)) * sinTheta);
}

}  // namespace

double vertexBytes(const LightImageVertex& vertex) {
  // The vertex in a tile's LightImage::vertices, twice for the vector's growth, and its lookup entries.
  double bytes = 2.0 * sizeof(LightImageVertex) + kBytesPerVertexIndex;
  bytes += heapBlock(vertex.paths.capacity() * sizeof(LightPath));
  for (const LightPath& p : vertex.paths)
    bytes += heapBlock(p.objectPath.capacity() * sizeof(uint32_t)) + heapBlock(p.nodes.capacity() * sizeof(PathNode));
  return bytes;
}

namespace {

// The cone of directions from the light that hit a shape: for an analytic sphere the cone of the
// sphere itself (its radius scaled by the transform's largest stretch), for other shapes the
// cone specularCones gives (the sphere around the world bounds).
DirectionCone hitCone(const Scene& scene, const DirectionCone& loose, const Vec3& lightPosition) {
  const Shape& shape = scene.shapes[size_t(loose.shape)];
  if (shape.kind != ShapeKind::Sphere) return loose;
  const Mat4& m = shape.objectToWorld;
  const Vec3 centre = m.transform(shape.center);
  // The largest singular value of the linear part: power iteration on A^T A, then a margin.
  openvdb::math::Mat3d a = m.getMat3();
  const openvdb::math::Mat3d ata = a.transpose() * a;
  Vec3 x(1.0, 0.7, 0.3);
  double stretch2 = 0.0;
  for (int it = 0; it < 64; ++it) {
    const Vec3 y = ata.transform(x);
    stretch2 = y.length() / std::max(1e-300, x.length());
    x = y / std::max(1e-300, y.length());
  }
  const double radius = shape.radius * std::sqrt(stretch2) * 1.001;
  const Vec3 toCentre = centre - lightPosition;
  const double distance = toCentre.length();
  if (!(distance > radius) || !std::isfinite(radius)) return loose;
  DirectionCone tight{toCentre / distance, std::asin(radius / distance), loose.shape};
  return tight.halfAngle < loose.halfAngle ? tight : loose;
}

}  // namespace

// A directional light's face (light_emitter.h): the cells of each level that can meet a specular
// shape's disc widened by three cell diagonals (as for the cones below), at most four times the
// level above.
LightImageEstimate directionalCellBound(const LightEmitter& emitter, const RefinementSettings& settings) {
  LightImageEstimate e;
  if (emitter.faceCount() == 0) return e;
  const FaceMask mask = emitter.mask(0, settings.baseResolution);
  e.cells = mask.activeCells;
  e.vertices = std::min(kVerticesPerBaseCell * e.cells, std::pow(settings.baseResolution + 1.0, 2.0));
  double cells = e.cells;
  for (int level = 0; level < settings.maxLevel && cells > 0.0; ++level) {
    const double side = 2.0 / (double(settings.baseResolution) * std::ldexp(1.0, level));
    double meeting = 0.0;
    for (const LightEmitter::Disc& d : emitter.specularDiscs())
      meeting += M_PI * std::pow(d.radius + 3.0 * std::sqrt(2.0) * side + side, 2.0) / (side * side);
    cells = 4.0 * std::min(cells, meeting);
    e.cells += cells;
    e.vertices += kVerticesPerCell * cells;
  }
  return e;
}

LightImageEstimate lightImageCellBound(const Scene& scene, const Vec3& lightPosition, const RefinementSettings& settings) {
  LightImageEstimate e;
  const std::vector<DirectionCone> cones = specularCones(scene, lightPosition);
  if (cones.empty()) return e;
  std::vector<DirectionCone> hits;
  for (const DirectionCone& c : cones) hits.push_back(hitCone(scene, c, lightPosition));
  double level0 = 0.0, corners0 = 0.0;
  for (const CubeFace& face : cubeFaces()) {
    const FaceMask mask = specularCellMask(scene, lightPosition, face, settings.baseResolution);
    level0 += mask.activeCells;
    // The level-0 vertices exactly: the distinct corners of the active cells (neighbours share
    // them; counting kVerticesPerBaseCell per cell overstated a uniform light image fourfold).
    const int r = mask.resolution;
    std::vector<uint8_t> corner(size_t(r + 1) * size_t(r + 1), 0);
    for (int j = 0; j < r; ++j)
      for (int i = 0; i < r; ++i)
        if (mask.cell(i, j))
          for (int c = 0; c < 4; ++c) corner[size_t(j + (c >> 1)) * size_t(r + 1) + size_t(i + (c & 1))] = 1;
    for (uint8_t c : corner) corners0 += c;
  }
  double cells = level0;  // evaluated at this level
  e.cells = level0;
  e.vertices = std::min(kVerticesPerBaseCell * level0, corners0);
  for (int level = 0; level < settings.maxLevel && cells > 0.0; ++level) {
    const double side = 2.0 / (double(settings.baseResolution) * std::ldexp(1.0, level));  // face units
    const double diameter = std::sqrt(2.0) * side;          // radians, at least a cell's angular diameter
    double meeting = 0.0;  // cells of this level that can meet a specular cone
    for (size_t k = 0; k < cones.size(); ++k) {
      // Cells with a specular path meet the shape's hit cone; the small-object criterion refines
      // cells wider than the shape's (loose) cone that meet it.
      const DirectionCone& c = diameter > cones[k].halfAngle ? cones[k] : hits[k];
      const double widened = c.halfAngle + 3.0 * diameter;
      // A cell at angle a from its face's axis covers side^2 cos^3(a) sr or more; a face reaches
      // kFaceCornerAngle from its axis. The smallest cell the widened cone can meet, over the faces.
      double smallest = 1e300;
      for (const CubeFace& face : cubeFaces()) {
        const double toFace = std::acos(std::clamp(normalized(c.axis).dot(face.axis), -1.0, 1.0));
        if (toFace - widened > kFaceCornerAngle) continue;  // the cone misses this face
        smallest = std::min(smallest, side * side * std::pow(std::cos(std::min(toFace + widened, kFaceCornerAngle)), 3.0));
      }
      if (smallest < 1e300) meeting += capSolidAngle(widened) / smallest;
    }
    cells = 4.0 * std::min(cells, meeting);
    e.cells += cells;
    e.vertices += kVerticesPerCell * cells;
  }
  return e;
}

LightImageEstimate estimateLightImages(const Scene& scene, const RayTracer& tracer, const RefinementSettings& settings,
                                       const PathTraceSettings& traceSettings, int threads) {
  LightImageEstimate total;
  const double workers = threads > 0 ? double(threads)
                                     : double(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
  // A tile spans 2^max(max_level, kTileLevels) finest cells per edge (adaptive_light_image.h).
  const double tileVertices = std::pow(std::ldexp(1.0, std::max(settings.maxLevel, kTileLevels)) + 1.0, 2.0);
  double probedBytes = 0.0;
  int probedWithPaths = 0;
  for (const Light& light : scene.lights) {
    const LightEmitter emitter(scene, light);
    // Probe rays: spread over each specular shape's cone from the light, or its disc across a
    // directional light (a Fibonacci spiral).
    std::vector<Vec3> probes;
    LightImageEstimate e;
    if (light.isDirectional()) {
      e = directionalCellBound(emitter, settings);
      for (const LightEmitter::Disc& d : emitter.specularDiscs())
        for (int k = 0; k < kProbeRaysPerCone; ++k) {
          const double r = d.radius * std::sqrt((k + 0.5) / kProbeRaysPerCone), azimuth = k * M_PI * (3.0 - std::sqrt(5.0));
          probes.push_back(emitter.coordinate(0, d.u + r * std::cos(azimuth), d.v + r * std::sin(azimuth)));
        }
    } else {
      e = lightImageCellBound(scene, light.position, settings);
      for (const DirectionCone& cone : specularCones(scene, light.position))
        for (int k = 0; k < kProbeRaysPerCone; ++k) probes.push_back(coneDirection(cone, k, kProbeRaysPerCone));
    }
    total.cells += e.cells;
    total.vertices += e.vertices;
    for (const Vec3& probe : probes) {
      LightImageVertex v{probe, {}};
      emitter.trace(tracer, v.coordinate, traceSettings, v.paths);
      ++total.probeRays;
      if (v.paths.empty()) continue;
      probedBytes += vertexBytes(v);
      ++probedWithPaths;
    }
  }
  total.bytesPerVertex = probedWithPaths > 0 ? probedBytes / probedWithPaths : vertexBytes(LightImageVertex{});
  total.workingVertices = std::min(total.vertices, workers * tileVertices);
  return total;
}

void checkLightImagesFit(const Scene& scene, const RayTracer& tracer, const RefinementSettings& settings,
                         const PathTraceSettings& traceSettings, double limitGiB) {
  const LightImageEstimate e = estimateLightImages(scene, tracer, settings, traceSettings);
  const double gib = e.bytes() / 1073741824.0;
  if (gib <= limitGiB) return;
  std::ostringstream msg;
  msg.precision(3);
  msg << (scene.sourcePath.empty() ? std::string("the scene") : scene.sourcePath)
      << ": /bake: the light image is too large: up to " << e.vertices << " vertex rays in " << e.cells
      << " cells (bake.light_image_resolution " << settings.baseResolution << ", bake.light_image_max_level "
      << settings.maxLevel << ", " << scene.lights.size() << (scene.lights.size() == 1 ? " light" : " lights")
      << "), and the paths of " << e.workingVertices << " vertices at once at about " << e.bytesPerVertex
      << " bytes each (measured on " << e.probeRays << " probe rays), need up to " << gib << " GiB, over the limit of " << limitGiB
      << " GiB (bake.memory_limit_gib). This is an upper bound (every cell that can meet a specular object "
         "refined to the maximum level); lower bake.light_image_max_level or bake.light_image_resolution, or "
         "raise bake.memory_limit_gib";
  throw ResourceError(msg.str());
}

}  // namespace caustic::bake
