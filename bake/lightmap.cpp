// Lightmaps from the beams' footprints on their receivers; see lightmap.h.
#include "lightmap.h"

#include "polygon_coverage.h"

#include "scene/atomic_write.h"
#include "scene/errors.h"
#include "scene/image_files.h"
#include "scene/surface_uv.h"

#include <algorithm>
#include <map>
#include <cmath>
#include <sstream>

namespace caustic::bake {

namespace {

// The shapes `name` names (issue 30: the names a user sees): a shape's own name (native, or glTF's
// MESH/PRIMITIVE), or a glTF object (node) name, alone when the node places one primitive, or as
// OBJECT/PRIMITIVE. Several matches are an error the caller reports.
std::vector<int> shapesNamed(const Scene& scene, const std::string& name) {
  std::vector<int> byShape, byObject;
  std::map<std::string, std::vector<int>> perObject;  // node name -> its shapes, in order
  for (size_t s = 0; s < scene.shapes.size(); ++s)
    if (!scene.shapes[s].objectName.empty()) perObject[scene.shapes[s].objectName].push_back(int(s));
  for (size_t s = 0; s < scene.shapes.size(); ++s)
    if (scene.shapes[s].name == name) byShape.push_back(int(s));
  if (!byShape.empty()) return byShape;
  if (auto it = perObject.find(name); it != perObject.end()) return it->second;
  const auto slash = name.rfind('/');
  if (slash != std::string::npos)
    if (auto it = perObject.find(name.substr(0, slash)); it != perObject.end()) {
      const std::string p = name.substr(slash + 1);
      for (int s : it->second) {
        const std::string& own = scene.shapes[size_t(s)].name;
        if (own.size() > p.size() && own.compare(own.size() - p.size(), p.size(), p) == 0 &&
            own[own.size() - p.size() - 1] == '/')
          byObject.push_back(s);
      }
    }
  return byObject;
}

// "Plane/0" or "Plane/0 (object Floor)".
std::string bothNames(const Shape& shape) {
  return shape.objectName.empty() ? shape.name : shape.name + " (object " + shape.objectName + ")";
}

}  // namespace

LightmapTargets::LightmapTargets(const Scene& scene, const std::vector<LightmapRequest>& requests) {
  for (const LightmapRequest& r : requests) {
    const std::string at = "--lightmap " + r.receiver + ": ";
    const std::vector<int> named = shapesNamed(scene, r.receiver);
    if (named.size() > 1) {
      std::string which;
      for (int s : named) which += (which.empty() ? "" : ", ") + bothNames(scene.shapes[size_t(s)]);
      throw InputError(at + "several shapes of " + scene.sourcePath + " have this name (" + which +
                       "): name one as MESH/PRIMITIVE or OBJECT/PRIMITIVE");
    }
    if (named.empty()) {
      std::string names;
      for (size_t s = 0; s < scene.shapes.size(); ++s)
        if (!scene.materialOf(int(s)).isSpecular()) names += (names.empty() ? "" : ", ") + bothNames(scene.shapes[s]);
      throw InputError(at + "no shape of " + scene.sourcePath + " has this name (its diffuse shapes: " +
                       (names.empty() ? "none" : names) + ")");
    }
    const int found = named.front();
    if (scene.materialOf(found).isSpecular())
      throw InputError(at + "the shape is a mirror or glass; only diffuse shapes receive caustics");
    if (!hasSurfaceUv(scene.shapes[size_t(found)]))
      throw InputError(at + "the shape has no texture coordinates (quads, disks and meshes with glTF TEXCOORD_0 or "
                            "OBJ vt have them; spheres and boxes do not)");
    if (targetOf(found) >= 0) throw InputError(at + "the receiver is named twice");
    if (r.width < 1 || r.height < 1 || r.width > kMaxLightmapResolution || r.height > kMaxLightmapResolution)
      throw InputError(at + "the resolution must be in [1, " + std::to_string(kMaxLightmapResolution) + "]");
    shapes_.push_back(found);
    requests_.push_back(r);
  }
  // Memory, before any tracing (issue 31: 4 receivers at 8192^2 reached 13.7 GiB before the
  // working-set check stopped them): each texel holds its power, area and irradiance.
  double bytes = 0.0;
  for (const LightmapRequest& r : requests_) bytes += double(r.width) * double(r.height) * kLightmapBytesPerTexel;
  if (bytes > scene.bake.memoryLimitGiB * double(1ull << 30)) {
    std::ostringstream msg;
    msg << "--lightmap: " << requests_.size() << " lightmap(s) need " << bytes / double(1ull << 30) << " GiB ("
        << kLightmapBytesPerTexel << " bytes per texel), over the limit of " << scene.bake.memoryLimitGiB
        << " GiB (" << scene.sourcePath << ": /bake/memory_limit_gib); lower --lightmap-resolution";
    throw ResourceError(msg.str());
  }
}

namespace {

// Texel coordinates of a UV: x = u W, y = v H (texel (i, j) is [i, i+1) x [j, j+1)).
Point2 texelPoint(const Uv& uv, const LightmapRequest& r) { return {uv[0] * r.width, uv[1] * r.height}; }

// Calls visit(texel, fraction) for the parts of UV triangle (a, b, c) over the texels, fraction
// of the triangle's UV area each (the whole triangle's area, also outside [0, 1]^2, is the
// denominator). False if the triangle has no area.
template <class Visit>
bool coverTriangle(const std::array<Point2, 3>& p, const LightmapRequest& r, Visit&& visit) {
  // Texture coordinates far outside [0, 1] (a mesh's UVs may be anything finite) would overflow
  // the pixel loop's int conversions: such a triangle covers no texel of this map.
  for (const Point2& q : p)
    if (!(std::abs(q.x) < 1e9 && std::abs(q.y) < 1e9)) return false;
  Polygon2 poly;
  poly.add(p[0]);
  poly.add(p[1]);
  poly.add(p[2]);
  double area2 = doubleSignedArea(poly);
  if (area2 < 0.0) std::swap(poly.v[1], poly.v[2]), area2 = -area2;
  if (!(area2 > 0.0) || !std::isfinite(area2)) return false;
  const double area = 0.5 * area2;
  forEachPixelCoverage(poly, 0, r.width - 1, 0, r.height - 1, [&](int i, int j, double a, const Point2&) {
    visit(uint32_t(j) * uint32_t(r.width) + uint32_t(i), a / area);
  });
  return true;
}

}  // namespace

void splatPoint(const Scene& scene, const LightmapTargets& targets, int shape, int32_t primitive, const Vec3& hit,
                const Rgb& power, LightmapSplats& out) {
  const int t = targets.targetOf(shape);
  if (t < 0 || primitive < 0) return;
  const LightmapRequest& r = targets.request(size_t(t));
  const Point2 p = texelPoint(surfaceUv(scene.shapes[size_t(shape)], primitive, hit), r);
  if (!std::isfinite(p.x) || !std::isfinite(p.y)) return;
  // Clamped in double first: a UV far outside [0, 1] must not overflow the int conversion.
  const int i = int(std::clamp(std::floor(p.x), 0.0, double(r.width - 1)));
  const int j = int(std::clamp(std::floor(p.y), 0.0, double(r.height - 1)));
  out.push_back({uint32_t(t), uint32_t(j) * uint32_t(r.width) + uint32_t(i), power});
}

void splatFootprint(const Scene& scene, const LightmapTargets& targets, int shape, const std::array<int32_t, 3>& primitives,
                    const std::array<Vec3, 3>& hits, const Rgb& power, LightmapSplats& out) {
  const int t = targets.targetOf(shape);
  if (t < 0) return;
  const LightmapRequest& r = targets.request(size_t(t));
  const Shape& s = scene.shapes[size_t(shape)];
  std::array<Point2, 3> p;
  for (int k = 0; k < 3; ++k) {
    if (primitives[k] < 0) return;
    p[k] = texelPoint(surfaceUv(s, primitives[k], hits[k]), r);
  }
  const bool covered = coverTriangle(p, r, [&](uint32_t texel, double fraction) {
    out.push_back({uint32_t(t), texel, power * fraction});
  });
  // A footprint of no area (a focus on the surface): its power at the centroid.
  if (!covered) splatPoint(scene, targets, shape, primitives[0], (hits[0] + hits[1] + hits[2]) / 3.0, power, out);
}

std::vector<Lightmap> makeLightmaps(const Scene& scene, const LightmapTargets& targets) {
  std::vector<Lightmap> maps(targets.size());
  for (size_t t = 0; t < targets.size(); ++t) {
    const LightmapRequest& r = targets.request(t);
    maps[t].receiver = r.receiver;
    maps[t].path = r.path;
    maps[t].width = r.width;
    maps[t].height = r.height;
    maps[t].power.assign(size_t(r.width) * size_t(r.height), Rgb(0.0));
  }
  return maps;
}

void addSplats(const LightmapSplats& splats, std::vector<Lightmap>& maps) {
  for (const LightmapSplat& s : splats) maps[s.target].power[s.texel] += s.power;
}

void finishLightmaps(const Scene& scene, const LightmapTargets& targets, std::vector<Lightmap>& maps) {
  for (size_t t = 0; t < targets.size(); ++t) {
    Lightmap& m = maps[t];
    const LightmapRequest& r = targets.request(t);
    m.area.assign(m.power.size(), 0.0);
    for (const UvTriangle& tri : uvTriangles(scene.shapes[size_t(targets.shape(t))])) {
      std::array<Point2, 3> p;
      for (int k = 0; k < 3; ++k) p[k] = texelPoint(tri.uv[k], r);
      coverTriangle(p, r, [&](uint32_t texel, double fraction) { m.area[texel] += tri.worldArea * fraction; });
    }
    m.irradiance.assign(3 * m.power.size(), 0.0f);
    m.powerW = 0.0;
    m.surfaceArea = 0.0;
    m.uncoveredPowerW = 0.0;
    for (size_t k = 0; k < m.power.size(); ++k) {
      m.powerW += meanComponent(m.power[k]);
      m.surfaceArea += m.area[k];
      if (!(m.area[k] > 0.0)) {  // no surface here (outside a disk, between UV islands)
        m.uncoveredPowerW += meanComponent(m.power[k]);
        continue;
      }
      for (int c = 0; c < 3; ++c) {
        const double e = m.power[k][c] / m.area[k];
        if (!std::isfinite(e) || e > 3e38)
          throw OutputError(m.path + ": the lightmap of " + m.receiver + " has a non-finite irradiance at texel " +
                            std::to_string(k % size_t(m.width)) + ", " + std::to_string(k / size_t(m.width)));
        m.irradiance[3 * k + size_t(c)] = float(e);
      }
    }
  }
}

std::string lightmapWarning(const Lightmap& m) {
  if (!(m.powerW > 0.0) || m.uncoveredPowerW <= kMaxUncoveredPowerFraction * m.powerW) return "";
  std::ostringstream why;
  why << "the lightmap of " << m.receiver << " shows only " << std::lround(100.0 * (1.0 - m.uncoveredPowerW / m.powerW))
      << "% of the " << m.powerW << " W that reached it: the rest landed where its texture coordinates cover no texel"
      << (m.surfaceArea > 0.0 ? "" : " (its UV triangles have no area)")
      << "; check the mesh's UVs (degenerate, or outside [0, 1])";
  return why.str();
}

void writeLightmapExr(const Lightmap& map, StagedOutput& out) {
  ExrAttributes attributes;
  attributes.strings = {{"Software", "caustic-bake"},
                        {"caustic_receiver", map.receiver},
                        {"caustic_unit_irradiance", "W/m2"},
                        {"caustic_uv_convention", "glTF: u right, v down; row 0 is v in [0, 1/height]"},
                        {"caustic_quantity", "caustic irradiance on the surface (specular light only), texel box average"}};
  attributes.floats = {{"caustic_power_w", float(map.powerW)}};
  out.writeFile([&](const std::string& temp) {
    writeRgbFloatExr(temp, map.width, map.height, map.irradiance.data(), attributes);
  });
}

}  // namespace caustic::bake
