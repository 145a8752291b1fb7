// Adaptive light image: refinement criteria, balancing and T-vertex triangulation (paper
// section 2.1, Fig. 4). See adaptive_light_image.h.
#include "adaptive_light_image.h"
#include "process_memory.h"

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
      checkWorkingSet(settings_.memoryLimitGiB, "building the light image");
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
    coarsenWeakBranches();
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
    // Object paths: every path carrying at least settings_.pathThroughput at some corner is at
    // every corner (weaker paths that change inside the cell do not refine it: their beams are
    // cut along the boundary by edge refinement, or their rays carry their power, baker.cpp).
    for (int c = 0; c < 4; ++c)
      for (const LightPath& p : v[corner[c]].paths) {
        if (meanComponent(p.nodes.back().throughput) < settings_.pathThroughput) continue;
        for (int o = 0; o < 4; ++o)
          if (o != c && !find(v[corner[o]].paths, p)) return Disagreement::Criteria;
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
      if (!q[1] || !q[2] || !q[3]) continue;  // a weak path that changes inside the cell
      // Weak paths (below pathThroughput at every corner) drive no criterion.
      double strongest = 0.0;
      for (int c = 0; c < 4; ++c) strongest = std::max(strongest, meanComponent(q[c]->nodes.back().throughput));
      if (strongest < settings_.pathThroughput) continue;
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
      // Flux density variation over the corners, weighted by the path's throughput.
      if (settings_.maxFluxVariation > 0.0 && p.terminal() == PathEvent::DiffuseReceiver) {
        double lo = 1e300, hi = 0.0, t = 0.0;
        for (int c = 0; c < 4; ++c) {
          const PathNode& node = q[c]->nodes.back();
          const double tc = meanComponent(node.throughput);
          const double e = tc * std::abs(node.fluxFactor);
          lo = std::min(lo, e), hi = std::max(hi, e), t += 0.25 * tc;
        }
        if (!std::isfinite(hi)) return Disagreement::Criteria;  // a focus on a corner ray
        if (hi > 0.0 && t * (hi - lo) > settings_.maxFluxVariation * (hi + lo)) return Disagreement::Criteria;
      }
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
      const size_t firstTriangle = out_.triangles.size();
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
      leafTriangles_[key] = {firstTriangle, out_.triangles.size()};
    }
    out_.cappedLeaves += cappedCells_.size();
    traceNewVertices();
  }

  static std::array<int, 3> decodeCell(uint64_t key) {
    return {int(key >> 56), int((key >> 28) & 0xfffffff), int(key & 0xfffffff)};
  }
  const uint32_t* findVertex(int I, int J) const {
    auto it = vertexIndex_.find((uint64_t(I) << 32) | uint64_t(J));
    return it == vertexIndex_.end() ? nullptr : &it->second;
  }

  // Weak-branch coarsening (adaptive_light_image.h, PrefixSet), top-down from the base cells so
  // that each branch is claimed by the largest cell over which it is weak and coherent.
  void coarsenWeakBranches() {
    if (settings_.weakBranchThroughput <= 0.0 || settings_.maxLevel == 0) return;
    std::vector<std::array<int, 3>> roots;
    for (const auto& entry : nodes_)
      if ((entry.first >> 56) == 0) roots.push_back(decodeCell(entry.first));
    std::sort(roots.begin(), roots.end());
    std::vector<size_t> leafTriangles;
    for (const auto& root : roots) visitForBranches(root, -1, leafTriangles);
    // The fans go in once every claim is known: a fan's edge with a same-size neighbour that
    // claims the same branches needs no vertex between the corners (addCoarseFan).
    for (const PendingFan& f : pendingFans_) {
      const size_t fan = out_.triangles.size();
      addCoarseFan(f.cell, f.own);
      setBranchScales(f.own, f.leaves, fan);
    }
    pendingFans_.clear();
  }

  // `inherited`: the branch set (index into out_.branchSets) claimed by the cell's ancestors.
  // Appends the cell's leaf triangles to `leafTriangles`.
  void visitForBranches(const std::array<int, 3>& cell, int32_t inherited, std::vector<size_t>& leafTriangles) {
    const uint64_t key = cellKey(cell[0], cell[1], cell[2]);
    if (isLeaf(cell[0], cell[1], cell[2])) {
      const auto range = leafTriangles_.at(key);
      for (size_t t = range.first; t < range.second; ++t) {
        if (inherited >= 0) out_.triangles[t].branches = inherited;
        leafTriangles.push_back(t);
      }
      return;
    }
    int32_t below = inherited;
    PrefixSet claims = weakBranchesOf(cell, inherited);
    int32_t own = -1;
    if (!claims.empty()) {
      PrefixSet all = inherited >= 0 ? out_.branchSets[size_t(inherited)] : PrefixSet{};
      all.insert(all.end(), claims.begin(), claims.end());
      out_.branchSets.push_back(std::move(claims));
      own = int32_t(out_.branchSets.size() - 1);
      out_.branchSets.push_back(std::move(all));
      out_.branchScales.resize(out_.branchSets.size());
      below = own + 1;
    }
    const size_t first = leafTriangles.size();
    for (int c = 0; c < 4; ++c)
      visitForBranches({cell[0] + 1, 2 * cell[1] + (c & 1), 2 * cell[2] + (c >> 1)}, below, leafTriangles);
    if (own >= 0) {
      claims_[key] = own;
      pendingFans_.push_back({cell, own, std::vector<size_t>(leafTriangles.begin() + first, leafTriangles.end())});
    }
  }

  // The power of each section of a branch set over some triangles: sum of omega * mean corner
  // throughput, per section prefix.
  void addBranchPower(const PrefixSet& set, size_t t, std::vector<std::pair<std::vector<uint32_t>, Rgb>>& sums) const {
    const auto& tri = out_.triangles[t];
    const auto& v = out_.vertices;
    const double omega = sphericalTriangleSolidAngle(v[tri.vertex[0]].direction, v[tri.vertex[1]].direction,
                                                     v[tri.vertex[2]].direction);
    PrefixSet counted;  // this triangle's sections so far: paths share their prefixes
    for (const LightPath& a : v[tri.vertex[0]].paths) {
      const LightPath* b = find(v[tri.vertex[1]].paths, a);
      const LightPath* c = b ? find(v[tri.vertex[2]].paths, a) : nullptr;
      if (!c) continue;
      for (size_t k = 0; k + 1 < a.nodes.size(); ++k) {
        if (!inBranches(set, a.objectPath, k)) continue;
        std::vector<uint32_t> prefix(a.objectPath.begin(), a.objectPath.begin() + k + 1);
        if (std::find(counted.begin(), counted.end(), prefix) != counted.end()) continue;
        counted.push_back(prefix);
        auto it = std::find_if(sums.begin(), sums.end(), [&](const auto& e) { return e.first == prefix; });
        if (it == sums.end()) it = sums.insert(sums.end(), {std::move(prefix), Rgb(0.0)});
        it->second += (a.nodes[k].throughput + b->nodes[k].throughput + c->nodes[k].throughput) * (omega / 3.0);
      }
    }
  }

  void setBranchScales(int32_t own, const std::vector<size_t>& leaves, size_t fanBegin) {
    const PrefixSet& set = out_.branchSets[size_t(own)];
    std::vector<std::pair<std::vector<uint32_t>, Rgb>> leafSums, fanSums;
    for (size_t t : leaves) addBranchPower(set, t, leafSums);
    for (size_t t = fanBegin; t < out_.triangles.size(); ++t) addBranchPower(set, t, fanSums);
    auto& scales = out_.branchScales[size_t(own)];
    for (const auto& [prefix, fanPower] : fanSums) {
      Rgb leafPower(0.0), scale(0.0);
      for (const auto& e : leafSums)
        if (e.first == prefix) leafPower = e.second;
      for (int c = 0; c < 3; ++c) scale[c] = fanPower[c] > 0.0 ? leafPower[c] / fanPower[c] : 0.0;
      scales.push_back({prefix, scale});
    }
  }

  // The branches a refined cell claims: prefixes (not inside an ancestor's claim) whose
  // throughput is below the threshold at every vertex in the closed cell, with the same paths in
  // the branch at every one of them.
  PrefixSet weakBranchesOf(const std::array<int, 3>& cell, int32_t inherited) const {
    const int s = step(cell[0]), I0 = cell[1] * s, J0 = cell[2] * s;
    if (!findVertex(I0 + s / 2, J0 + s / 2)) return {};
    std::vector<uint32_t> inside;
    for (int J = J0; J <= J0 + s; ++J)
      for (int I = I0; I <= I0 + s; ++I)
        if (const uint32_t* k = findVertex(I, J)) inside.push_back(*k);
    const double tau = settings_.weakBranchThroughput;
    const auto& v = out_.vertices;
    PrefixSet candidates;
    for (const LightPath& p : v[inside[0]].paths)
      for (size_t m = 0; m + 1 < p.nodes.size(); ++m)
        if (maxComponent(p.nodes[m].throughput) < tau)
          candidates.emplace_back(p.objectPath.begin(), p.objectPath.begin() + m + 1);
    std::sort(candidates.begin(), candidates.end(),
              [](const auto& a, const auto& b) { return a.size() != b.size() ? a.size() < b.size() : a < b; });
    candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
    // The paths of a vertex in branch q, sorted by object path.
    auto branch = [&](uint32_t vertex, const std::vector<uint32_t>& q, std::vector<const LightPath*>& out) {
      out.clear();
      for (const LightPath& p : v[vertex].paths)
        if (p.objectPath.size() > q.size() && std::equal(q.begin(), q.end(), p.objectPath.begin())) out.push_back(&p);
      std::sort(out.begin(), out.end(), [](const LightPath* a, const LightPath* b) { return a->objectPath < b->objectPath; });
    };
    PrefixSet claims;
    std::vector<const LightPath*> reference, other;
    for (const auto& q : candidates) {
      const size_t m = q.size() - 1;
      // Not inside a branch claimed above or here, and not holding one claimed above (its
      // sections would be rasterized twice).
      if (inherited >= 0) {
        const PrefixSet& above = out_.branchSets[size_t(inherited)];
        if (inBranches(above, q, m)) continue;
        if (std::any_of(above.begin(), above.end(), [&](const auto& a) { return inBranches({q}, a, a.size() - 1); })) continue;
      }
      if (inBranches(claims, q, m)) continue;
      branch(inside[0], q, reference);
      bool ok = !reference.empty();
      for (size_t k = 0; ok && k < inside.size(); ++k) {
        branch(inside[k], q, other);
        ok = other.size() == reference.size() && maxComponent(other[0]->nodes[m].throughput) < tau;
        for (size_t n = 0; ok && n < other.size(); ++n) ok = other[n]->objectPath == reference[n]->objectPath;
      }
      if (ok) claims.push_back(q);
    }
    return claims;
  }

  // Whether the same-size cell (level, i, j) is a coarse fan of exactly the branches of `own`.
  bool claimsSame(int level, int i, int j, int32_t own) const {
    const int cells = settings_.baseResolution << level;
    if (i < 0 || j < 0 || i >= cells || j >= cells) return false;
    const auto it = claims_.find(cellKey(level, i, j));
    if (it == claims_.end()) return false;
    const PrefixSet& a = out_.branchSets[size_t(own)];
    const PrefixSet& b = out_.branchSets[size_t(it->second)];
    return a.size() == b.size() && std::is_permutation(a.begin(), a.end(), b.begin());
  }

  // The coarse fan of a cell: its centre to the vertices on its boundary, counter-clockwise.
  // Along an edge whose neighbour rasterizes these branches at leaf triangles (or a fan of other
  // branches) every lattice vertex on it is kept, so the fan meets the leaf triangles there
  // without T-junctions (paper Fig. 4). Along an edge shared with a same-size fan of the same
  // branches both fans keep only the corners, by the same symmetric test: the branch is
  // crack-free there too, at half the fan triangles for a cell refined once.
  void addCoarseFan(const std::array<int, 3>& cell, int32_t branches) {
    const int s = step(cell[0]), I0 = cell[1] * s, J0 = cell[2] * s;
    const int level = cell[0], i = cell[1], j = cell[2];
    const bool bare[4] = {claimsSame(level, i, j - 1, branches), claimsSame(level, i + 1, j, branches),
                          claimsSame(level, i, j + 1, branches), claimsSame(level, i - 1, j, branches)};
    std::vector<uint32_t> loop;
    auto add = [&](int I, int J, bool corner, int edge) {
      if (!corner && bare[edge]) return;
      if (const uint32_t* k = findVertex(I, J)) loop.push_back(*k);
    };
    for (int I = I0; I < I0 + s; ++I) add(I, J0, I == I0, 0);
    for (int J = J0; J < J0 + s; ++J) add(I0 + s, J, J == J0, 1);
    for (int I = I0 + s; I > I0; --I) add(I, J0 + s, I == I0 + s, 2);
    for (int J = J0 + s; J > J0; --J) add(I0, J, J == J0 + s, 3);
    const uint32_t centre = *findVertex(I0 + s / 2, J0 + s / 2);
    for (size_t k = 0; k < loop.size(); ++k)
      out_.triangles.push_back({{centre, loop[k], loop[(k + 1) % loop.size()]}, faceIndex_, cell[0], branches, true});
    out_.coarseTriangles += loop.size();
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
  std::unordered_map<uint64_t, std::pair<size_t, size_t>> leafTriangles_;  // leaf key -> its triangles
  // Weak-branch coarsening: the claimed cells (key -> their branchSets index), and their fans
  // waiting for every claim to be known.
  std::unordered_map<uint64_t, int32_t> claims_;
  struct PendingFan {
    std::array<int, 3> cell;
    int32_t own;
    std::vector<size_t> leaves;
  };
  std::vector<PendingFan> pendingFans_;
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
