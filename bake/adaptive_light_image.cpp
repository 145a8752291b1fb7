// Adaptive light image: refinement criteria, balancing and T-vertex triangulation (paper
// section 2.1, Fig. 4). See adaptive_light_image.h.
#include "adaptive_light_image.h"

#include "scene/atomic_write.h"
#include "scene/errors.h"

#include <OpenImageIO/imageio.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <unordered_map>

namespace caustic::bake {
namespace {

// Cells and vertices are addressed on the finest lattice R = base * 2^maxLevel.
uint64_t cellKey(int level, int i, int j) { return (uint64_t(level) << 56) | (uint64_t(i) << 28) | uint64_t(j); }

class FaceBuilder {
 public:
  FaceBuilder(const Scene& scene, const RayTracer& tracer, const Vec3& light, int face,
              const RefinementSettings& settings, const PathTraceSettings& traceSettings,
              const std::vector<DirectionCone>& cones, LightImage& out)
      : scene_(scene), tracer_(tracer), light_(light), faceIndex_(face), face_(cubeFaces()[face]),
        settings_(settings), traceSettings_(traceSettings), cones_(cones), out_(out),
        finest_(settings.baseResolution << settings.maxLevel) {}

  void build() {
    const FaceMask mask = specularCellMask(scene_, light_, face_, settings_.baseResolution);
    std::vector<std::array<int, 3>> evaluate;
    for (int j = 0; j < settings_.baseResolution; ++j)
      for (int i = 0; i < settings_.baseResolution; ++i)
        if (mask.cell(i, j)) {
          nodes_[cellKey(0, i, j)] = true;
          evaluate.push_back({0, i, j});
        }
    // Refine level by level while the corner rays disagree.
    while (!evaluate.empty()) {
      std::vector<std::array<uint32_t, 4>> corners(evaluate.size());
      for (size_t c = 0; c < evaluate.size(); ++c) corners[c] = cornerVertices(evaluate[c]);
      traceNewVertices();
      std::vector<uint8_t> refine(evaluate.size(), 0), capped(evaluate.size(), 0);
      tbb::parallel_for(size_t(0), evaluate.size(), [&](size_t c) {
        const Disagreement why = disagrees(evaluate[c], corners[c]);
        if (why == Disagreement::None) return;
        if (evaluate[c][0] < settings_.maxLevel) refine[c] = 1;
        else capped[c] = why == Disagreement::Tolerance ? 2 : 1;
      });
      std::vector<std::array<int, 3>> next;
      for (size_t c = 0; c < evaluate.size(); ++c) {
        if (capped[c]) cappedCells_.push_back(cellKey(evaluate[c][0], evaluate[c][1], evaluate[c][2]));
        if (capped[c] == 2) ++out_.toleranceCappedLeaves;
        if (!refine[c]) continue;
        for (const auto& child : split(evaluate[c])) next.push_back(child);
      }
      evaluate.swap(next);
    }
    balance();
    triangulate();
  }

 private:
  uint32_t vertex(int I, int J) {
    const uint64_t key = (uint64_t(I) << 32) | uint64_t(J);
    auto [it, inserted] = vertexIndex_.try_emplace(key, uint32_t(out_.vertices.size()));
    if (inserted) {
      out_.vertices.push_back({faceVertexDirection(face_, finest_, I, J), {}});
      pending_.push_back(it->second);
    }
    return it->second;
  }

  int step(int level) const { return 1 << (settings_.maxLevel - level); }

  // Corners (00, 10, 11, 01) of a cell.
  std::array<uint32_t, 4> cornerVertices(const std::array<int, 3>& cell) {
    const int s = step(cell[0]), I = cell[1] * s, J = cell[2] * s;
    return {vertex(I, J), vertex(I + s, J), vertex(I + s, J + s), vertex(I, J + s)};
  }

  void traceNewVertices() {
    tbb::parallel_for(size_t(0), pending_.size(), [&](size_t k) {
      LightImageVertex& v = out_.vertices[pending_[k]];
      traceSupportingRay(tracer_, light_, v.direction, traceSettings_, v.paths);
    });
    pending_.clear();
  }

  std::array<std::array<int, 3>, 4> split(const std::array<int, 3>& cell) {
    nodes_[cellKey(cell[0], cell[1], cell[2])] = false;
    std::array<std::array<int, 3>, 4> children;
    for (int c = 0; c < 4; ++c) {
      children[c] = {cell[0] + 1, 2 * cell[1] + (c & 1), 2 * cell[2] + (c >> 1)};
      nodes_[cellKey(children[c][0], children[c][1], children[c][2])] = true;
    }
    return children;
  }

  static const LightPath* find(const std::vector<LightPath>& paths, const LightPath& p) {
    for (const LightPath& q : paths)
      if (q.sameObjectPath(p)) return &q;
    return nullptr;
  }

  enum class Disagreement { None, Criteria, Tolerance };
  // The refinement criteria of paper section 2.1 on a cell's four corner rays.
  Disagreement disagrees(const std::array<int, 3>& cell, const std::array<uint32_t, 4>& corner) const {
    const auto& v = out_.vertices;
    // Object paths: the same set at every corner.
    for (int c = 1; c < 4; ++c) {
      if (v[corner[c]].paths.size() != v[corner[0]].paths.size()) return Disagreement::Criteria;
      for (const LightPath& p : v[corner[0]].paths)
        if (!find(v[corner[c]].paths, p)) return Disagreement::Criteria;
    }
    if (v[corner[0]].paths.empty()) {
      // Small objects: a specular shape smaller than the cell that its rays all missed.
      const DirectionCone cone = cellCone(face_, settings_.baseResolution << cell[0], cell[1], cell[2]);
      for (const DirectionCone& s : cones_)
        if (s.halfAngle < cone.halfAngle && conesMeet(cone, s)) return Disagreement::Criteria;
      return Disagreement::None;
    }
    // Beam cross-section: the largest edge of the corner rays' node triangles (escape nodes,
    // far outside the grid, excluded). A node triangle wider than maxBeamWidth is refined.
    // Between two nodes each edge moves linearly, so a section is never wider than its ends.
    double widest = 0.0;
    std::vector<std::array<const LightPath*, 4>> corners;
    for (const LightPath& p : v[corner[0]].paths) {
      std::array<const LightPath*, 4> q = {&p, find(v[corner[1]].paths, p), find(v[corner[2]].paths, p),
                                           find(v[corner[3]].paths, p)};
      corners.push_back(q);
      const size_t nodes = p.nodes.size();
      for (size_t k = 0; k < nodes; ++k) {
        if (k + 1 == nodes && p.terminal() == PathEvent::Escape) continue;
        for (int c = 1; c < 4; ++c)
          for (int e = 0; e < c; ++e)
            widest = std::max(widest, (q[c]->nodes[k].position - q[e]->nodes[k].position).length());
      }
    }
    if (widest > settings_.maxBeamWidth) return Disagreement::Criteria;
    // The a-posteriori estimate (paper section 3): triangle-area against interpolated-wavefront
    // flux density (per unit intensity, Fresnel excluded) at the receiver, for both triangles.
    // Solid angles of the cell's two triangles (0 1 2) and (0 2 3), for both flux criteria.
    const double omega[2] = {
        sphericalTriangleSolidAngle(v[corner[0]].direction, v[corner[1]].direction, v[corner[2]].direction),
        sphericalTriangleSolidAngle(v[corner[0]].direction, v[corner[2]].direction, v[corner[3]].direction)};
    if (settings_.tolerance > 0.0) {
      const int tri[2][3] = {{0, 1, 2}, {0, 2, 3}};
      for (const auto& q : corners) {
        if (q[0]->terminal() != PathEvent::DiffuseReceiver) continue;
        for (int t = 0; t < 2; ++t) {
          const PathNode &a = q[tri[t][0]]->nodes.back(), &b = q[tri[t][1]]->nodes.back(), &c = q[tri[t][2]]->nodes.back();
          const Vec3 n = normalized(a.direction + b.direction + c.direction);
          const double area = 0.5 * std::abs((b.position - a.position).cross(c.position - a.position).dot(n));
          const double eArea = area > 0.0 ? omega[t] / area : 1e300;
          const double eWave = (std::abs(a.fluxFactor) + std::abs(b.fluxFactor) + std::abs(c.fluxFactor)) / 3.0;
          if (std::abs(eArea - eWave) > settings_.tolerance * std::max(eArea, eWave)) return Disagreement::Tolerance;
        }
      }
    }
    // Direction and flux-density disagreement only matter while the beam is wider than
    // minBeamWidth: below it, the beam's power lands in the right voxels whatever its inner
    // shape (box-filtered voxels, section_raster.cpp deposits thin beams by track length).
    if (widest <= settings_.minBeamWidth) return Disagreement::None;
    const double cosMax = std::cos(settings_.maxAngleRadians);
    for (const auto& q : corners) {
      const LightPath& p = *q[0];
      const size_t nodes = p.nodes.size();
      // Direction after any event.
      for (size_t k = 0; k + 1 < nodes; ++k)
        for (int c = 1; c < 4; ++c)
          if (q[c]->nodes[k].direction.dot(p.nodes[k].direction) < cosMax) return Disagreement::Criteria;
      // Flux density at the terminal node: E ~ dOmega / (area perpendicular to the beam).
      auto flux = [&](int a, int b, int c, double omega) {
        const Vec3 n = normalized(q[a]->nodes.back().direction + q[b]->nodes.back().direction + q[c]->nodes.back().direction);
        const Vec3 pa = q[a]->nodes.back().position, pb = q[b]->nodes.back().position, pc = q[c]->nodes.back().position;
        const double area = 0.5 * std::abs((pb - pa).cross(pc - pa).dot(n));
        return area > 0.0 ? omega / area : 1e300;
      };
      const double eA = flux(0, 1, 2, omega[0]), eB = flux(0, 2, 3, omega[1]);
      if (std::max(eA, eB) > (1.0 + settings_.maxFluxRatio) * std::min(eA, eB)) return Disagreement::Criteria;
    }
    return Disagreement::None;
  }

  bool isLeaf(int level, int i, int j) const {
    auto it = nodes_.find(cellKey(level, i, j));
    return it != nodes_.end() && it->second;
  }
  bool isSubdivided(int level, int i, int j) const {
    auto it = nodes_.find(cellKey(level, i, j));
    return it != nodes_.end() && !it->second;
  }

  // Splits leaves until neighbouring leaves differ by at most one level.
  void balance() {
    std::vector<std::array<int, 3>> work;
    for (const auto& [key, leaf] : nodes_)
      if (leaf) work.push_back({int(key >> 56), int((key >> 28) & 0xfffffff), int(key & 0xfffffff)});
    std::sort(work.begin(), work.end());
    while (!work.empty()) {
      const auto cell = work.back();
      work.pop_back();
      if (!isLeaf(cell[0], cell[1], cell[2])) continue;
      const int level = cell[0], size = settings_.baseResolution << level;
      const int di[4] = {1, -1, 0, 0}, dj[4] = {0, 0, 1, -1};
      for (int n = 0; n < 4; ++n) {
        const int ni = cell[1] + di[n], nj = cell[2] + dj[n];
        if (ni < 0 || nj < 0 || ni >= size || nj >= size) continue;
        for (int a = level; a >= 0; --a) {
          const int ai = ni >> (level - a), aj = nj >> (level - a);
          if (nodes_.count(cellKey(a, ai, aj)) == 0) continue;
          if (a < level - 1 && isLeaf(a, ai, aj)) {
            for (const auto& child : split({a, ai, aj})) work.push_back(child);
            work.push_back(cell);
          }
          break;
        }
      }
    }
  }

  void triangulate() {
    std::vector<std::array<int, 3>> leaves;
    for (const auto& [key, leaf] : nodes_)
      if (leaf) leaves.push_back({int(key >> 56), int((key >> 28) & 0xfffffff), int(key & 0xfffffff)});
    std::sort(leaves.begin(), leaves.end());
    std::sort(cappedCells_.begin(), cappedCells_.end());
    for (const auto& cell : leaves) {
      const int level = cell[0], i = cell[1], j = cell[2], s = step(level), I = i * s, J = j * s;
      const uint64_t key = cellKey(level, i, j);
      out_.leaves.push_back({faceIndex_, level, i, j, std::binary_search(cappedCells_.begin(), cappedCells_.end(), key)});
      if (out_.leavesPerLevel.size() <= size_t(level)) out_.leavesPerLevel.resize(level + 1, 0);
      ++out_.leavesPerLevel[level];
      // Boundary loop (counter-clockwise in (i, j)), with T-vertices where the neighbour is finer.
      std::vector<uint32_t> loop;
      const bool bottom = isSubdivided(level, i, j - 1), right = isSubdivided(level, i + 1, j);
      const bool top = isSubdivided(level, i, j + 1), left = isSubdivided(level, i - 1, j);
      const int h = s / 2;
      loop.push_back(vertex(I, J));
      if (bottom) loop.push_back(vertex(I + h, J));
      loop.push_back(vertex(I + s, J));
      if (right) loop.push_back(vertex(I + s, J + h));
      loop.push_back(vertex(I + s, J + s));
      if (top) loop.push_back(vertex(I + h, J + s));
      loop.push_back(vertex(I, J + s));
      if (left) loop.push_back(vertex(I, J + h));
      if (loop.size() == 4) {
        out_.triangles.push_back({{loop[0], loop[1], loop[2]}, faceIndex_, level});
        out_.triangles.push_back({{loop[0], loop[2], loop[3]}, faceIndex_, level});
      } else {
        const uint32_t centre = vertex(I + h, J + h);
        for (size_t k = 0; k < loop.size(); ++k)
          out_.triangles.push_back({{centre, loop[k], loop[(k + 1) % loop.size()]}, faceIndex_, level});
      }
    }
    out_.cappedLeaves += cappedCells_.size();
    traceNewVertices();
  }

  const Scene& scene_;
  const RayTracer& tracer_;
  Vec3 light_;
  int faceIndex_;
  const CubeFace& face_;
  const RefinementSettings& settings_;
  const PathTraceSettings& traceSettings_;
  const std::vector<DirectionCone>& cones_;
  LightImage& out_;
  int finest_;
  std::unordered_map<uint64_t, bool> nodes_;        // cell key -> is leaf
  std::unordered_map<uint64_t, uint32_t> vertexIndex_;
  std::vector<uint32_t> pending_;                   // vertices not traced yet
  std::vector<uint64_t> cappedCells_;
};

}  // namespace

LightImage buildLightImage(const Scene& scene, const RayTracer& tracer, const Vec3& lightPosition,
                           const RefinementSettings& settings, const PathTraceSettings& traceSettings,
                           Progress* progress) {
  LightImage image;
  image.settings = settings;
  const std::vector<DirectionCone> cones = specularCones(scene, lightPosition);
  for (int f = 0; f < 6; ++f) {
    if (!cones.empty()) FaceBuilder(scene, tracer, lightPosition, f, settings, traceSettings, cones, image).build();
    if (progress) progress->advance(1);
  }
  return image;
}

void writeLightImagePicture(const LightImage& image, const std::string& path, int facePixels) {
  const int width = 3 * facePixels, height = 2 * facePixels;
  std::vector<uint8_t> pixels(size_t(width) * height * 3, 0);
  const int maxLevel = std::max(1, image.settings.maxLevel);
  for (const LightImageCell& cell : image.leaves) {
    const int ox = (cell.face % 3) * facePixels, oy = (cell.face / 3) * facePixels;
    const double cells = double(image.settings.baseResolution << cell.level);
    const int x0 = int(cell.i * facePixels / cells), x1 = int((cell.i + 1) * facePixels / cells);
    const int y0 = int(cell.j * facePixels / cells), y1 = int((cell.j + 1) * facePixels / cells);
    const double t = double(cell.level) / maxLevel;
    const uint8_t fill[3] = {uint8_t(60 + 195 * t), uint8_t(90 + 120 * (1 - t)), uint8_t(cell.atMaxLevelIncoherent ? 40 : 200 - 150 * t)};
    for (int y = y0; y < std::max(y1, y0 + 1) && y < facePixels; ++y)
      for (int x = x0; x < std::max(x1, x0 + 1) && x < facePixels; ++x) {
        const bool edge = x == x0 || y == y0;
        uint8_t* p = &pixels[3 * (size_t(oy + facePixels - 1 - y) * width + ox + x)];
        for (int c = 0; c < 3; ++c) p[c] = edge ? uint8_t(fill[c] / 3) : fill[c];
      }
  }
  writeAtomically(path, "light-image picture", [&](const std::string& temp) {
    auto out = OIIO::ImageOutput::create(temp);
    if (!out) throw OutputError("no OpenImageIO writer for this format: " + OIIO::geterror());
    const OIIO::ImageSpec spec(width, height, 3, OIIO::TypeDesc::UINT8);
    if (!out->open(temp, spec) || !out->write_image(OIIO::TypeDesc::UINT8, pixels.data())) {
      const std::string message = out->geterror();
      out->close();
      throw OutputError(message);
    }
    if (!out->close()) throw OutputError(out->geterror());
  });
}

}  // namespace caustic::bake
