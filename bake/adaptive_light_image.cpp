// Adaptive light image: refinement criteria, balancing and T-vertex triangulation (paper
// section 2.1, Fig. 4). See adaptive_light_image.h.
#include "adaptive_light_image.h"
#include "beam_geometry.h"
#include "process_memory.h"
#include "weak_media_grid.h"

#include "scene/errors.h"

#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <map>
#include <optional>
#include <unordered_map>

namespace caustic::bake {
namespace {

// Cells and vertices are addressed on the finest lattice R = base * 2^maxLevel.
uint64_t cellKey(int level, int i, int j) { return (uint64_t(level) << 56) | (uint64_t(i) << 28) | uint64_t(j); }

// Lattice vertex (I, J) of a face (the finest lattice), as a key.
uint64_t vertexKey(int I, int J) { return (uint64_t(uint32_t(I)) << 32) | uint64_t(uint32_t(J)); }

std::array<int, 3> decodeCell(uint64_t key) { return {int(key >> 56), int((key >> 28) & 0xfffffff), int(key & 0xfffffff)}; }

// Every node of the paths (escape nodes excluded), grown behind diffuse receivers by `extension`.
void growByNodes(Bounds& b, const std::vector<LightPath>& paths, double extension) {
  for (const LightPath& path : paths)
    for (size_t k = 0; k < path.nodes.size(); ++k) {
      const bool last = k + 1 == path.nodes.size();
      if (last && path.terminal() == PathEvent::Escape) continue;
      const Vec3& p = path.nodes[k].position;
      b.grow(p);
      if (last && path.terminal() == PathEvent::DiffuseReceiver)
        b.grow(p + path.nodes[k].direction * extensionAlongRay(extension, path.receiverCosine));
    }
}

// One face of the light image (AdaptiveLightImage, adaptive_light_image.h): pass 1 in the
// constructor, pass 2 in tile().
class FaceBuilder {
 public:
  FaceBuilder(const RayTracer& tracer, const LightEmitter& emitter, int face, const RefinementSettings& settings,
              const PathTraceSettings& traceSettings, double extension)
      : tracer_(tracer), emitter_(emitter), faceIndex_(face), settings_(settings), traceSettings_(traceSettings),
        extension_(extension), finest_(settings.baseResolution << settings.maxLevel) {
    const FaceMask mask = emitter_.mask(faceIndex_, settings_.baseResolution);
    for (int j = 0; j < settings_.baseResolution; ++j)
      for (int i = 0; i < settings_.baseResolution; ++i)
        if (mask.cell(i, j)) baseCells_.push_back({i, j});
    // Tiles: blocks of tileSide_ x tileSide_ base cells, so that a tile spans 2^kTileLevels
    // finest cells whatever the refinement levels (a uniform light image of many small base cells
    // is not rasterized a cell at a time), but at least kMinTilesPerEdge of them span a face (a
    // coarse light image is still rasterized in parallel).
    tileSide_ = std::min(1 << std::max(0, kTileLevels - settings_.maxLevel),
                         std::max(1, settings_.baseResolution / kMinTilesPerEdge));
    for (const auto& cell : baseCells_) {
      const std::array<int, 2> b = {cell[1] / tileSide_, cell[0] / tileSide_};
      auto [it, inserted] = tileOfBlock_.try_emplace(b, tiles_.size());
      if (inserted) tiles_.push_back({b[1] * tileSide_, b[0] * tileSide_, {}, {}});
      tiles_[it->second].baseCells.push_back(cell);
      tiles_[it->second].baseCellKeys.push_back(cellKey(0, cell[0], cell[1]));
    }
    for (TileCells& t : tiles_) std::sort(t.baseCellKeys.begin(), t.baseCellKeys.end());
  }

  // Pass 1: refine every tile on its own, then balance and place the T-vertices on the whole
  // face. Appends the leaves and the lattice vertices (coordinates only) to `structure`; with
  // `record`, keeps each tile's refinement (LightImagePass1) for a shard plan.
  void buildStructure(LightImage& structure, Bounds& bounds, LightImagePass1::Face* record) {
    std::vector<BaseCellResult> results(tiles_.size());
    tbb::parallel_for(size_t(0), tiles_.size(), [&](size_t k) {
      checkWorkingSet(settings_.memoryLimitGiB, "building the light image");
      refineTile(tiles_[k], results[k]);
    });
    if (record) {
      record->tiles.resize(tiles_.size());
      for (size_t k = 0; k < tiles_.size(); ++k)
        record->tiles[k] = {results[k].nodes, results[k].capped, results[k].toleranceCapped};
    }
    const std::vector<uint64_t> traced = collectResults(results, structure, bounds);
    const std::vector<uint64_t> added = finishStructure(structure, traced);
    // The vertices balancing and the T-vertices added are traced once here for the bounds.
    bounds.grow(tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, added.size()), Bounds::none(),
        [&](const tbb::blocked_range<size_t>& r, Bounds b) {
          std::vector<LightPath> paths;
          for (size_t k = r.begin(); k != r.end(); ++k) {
            paths.clear();
            emitter_.trace(tracer_, coordinate(added[k]), traceSettings_, paths);
            growByNodes(b, paths, extension_);
          }
          return b;
        },
        [](Bounds a, const Bounds& b) {
          a.grow(b);
          return a;
        }));
    structure.vertices.reserve(structure.vertices.size() + vertexKeys_.size());
    for (uint64_t key : vertexKeys_) structure.vertices.push_back({coordinate(key), {}});
  }

  // Pass 1 from a recorded refinement (a shard plan, shard_plan.h), tracing nothing: the same
  // structure as buildStructure, since a tile's traced rays are the corners of its cells. The
  // record is checked to be a quadtree over this face's base cells (InputError otherwise).
  void restoreStructure(LightImage& structure, const LightImagePass1::Face& record) {
    if (record.tiles.size() != tiles_.size())
      throw InputError("face " + std::to_string(faceIndex_) + ": " + std::to_string(record.tiles.size()) +
                       " tiles recorded, the scene's light image has " + std::to_string(tiles_.size()));
    std::vector<BaseCellResult> results(tiles_.size());
    for (size_t k = 0; k < tiles_.size(); ++k) {
      const LightImagePass1::Tile& t = record.tiles[k];
      checkWorkingSet(settings_.memoryLimitGiB, "rebuilding the light image from a shard plan");
      checkRecordedTile(k, t);
      BaseCellResult& r = results[k];
      r.nodes = t.nodes;
      r.vertices.reserve(4 * t.nodes.size());
      r.capped = t.capped;
      r.toleranceCapped = t.toleranceCapped;
      for (const auto& [key, leaf] : t.nodes) {
        const auto cell = decodeCell(key);
        const int s = step(cell[0]), I = cell[1] * s, J = cell[2] * s;
        for (const uint64_t v : {vertexKey(I, J), vertexKey(I + s, J), vertexKey(I + s, J + s), vertexKey(I, J + s)})
          r.vertices.push_back(v);
      }
    }
    Bounds unused = Bounds::none();  // the plan holds the bounds
    const std::vector<uint64_t> traced = collectResults(results, structure, unused);
    finishStructure(structure, traced);
    structure.vertices.reserve(structure.vertices.size() + vertexKeys_.size());
    for (uint64_t key : vertexKeys_) structure.vertices.push_back({coordinate(key), {}});
  }

  size_t tileCount() const { return tiles_.size(); }
  uint64_t tileLeaves(size_t k) const { return tileLeaves_.at(k); }
  const RayTracer& tracer() const { return tracer_; }
  std::array<int, 2> tileOrigin(size_t k) const { return {tiles_[k].i0, tiles_[k].j0}; }

  // Pass 2: tile k as a LightImage of its own; `keys` receives each vertex's lattice key.
  LightImage tile(size_t k, const RayTracer& tracer, std::vector<uint64_t>& keys) const {
    Tile t(*this, tiles_[k], tracer);
    t.build();
    keys = std::move(t.keys);
    return std::move(t.out);
  }

  // Tile k's leaves and the lattice keys of their triangles' vertices, hashed (FNV-1a): what pass 2
  // builds the tile from before it traces anything.
  uint64_t tileStructureHash(size_t k) const {
    uint64_t h = 0xcbf29ce484222325ull;
    auto mix = [&](uint64_t v) {
      for (int b = 0; b < 8; ++b) h = (h ^ ((v >> (8 * b)) & 0xffu)) * 0x100000001b3ull;
    };
    const Tile t(*this, tiles_[k], tracer_);
    std::vector<std::array<int, 3>> leaves;
    for (const auto& base : tiles_[k].baseCells) t.collectLeaves({0, base[0], base[1]}, leaves);
    std::sort(leaves.begin(), leaves.end());
    std::vector<uint64_t> loop;
    for (const auto& cell : leaves) {
      mix(cellKey(cell[0], cell[1], cell[2]));
      const std::optional<uint64_t> centre = leafLoop(cell, loop);
      mix(loop.size());
      for (uint64_t key : loop) mix(key);
      mix(centre ? *centre : ~uint64_t(0));
    }
    return h;
  }


 private:
  struct TileCells {
    int i0, j0;                                 // its first base cell's (i, j)
    std::vector<std::array<int, 2>> baseCells;  // the active base cells in it, in a fixed order
    std::vector<uint64_t> baseCellKeys;         // their cell keys, sorted (checkRecordedTile)
  };

  struct BaseCellResult {
    std::vector<std::pair<uint64_t, bool>> nodes;  // cell key -> is leaf
    std::vector<uint64_t> capped;                   // leaves still refinable at the maximum level
    uint64_t toleranceCapped = 0;
    std::vector<uint64_t> vertices;                 // lattice keys of the rays traced
    Bounds bounds = Bounds::none();
  };

  // Merges the tiles' refinements into the face's quadtree; returns the lattice keys traced.
  std::vector<uint64_t> collectResults(std::vector<BaseCellResult>& results, LightImage& structure, Bounds& bounds) {
    std::vector<uint64_t> traced;
    size_t nodes = nodes_.size(), vertices = 0;
    for (const BaseCellResult& r : results) {
      nodes += r.nodes.size();
      vertices += r.vertices.size();
    }
    nodes_.reserve(nodes + nodes / 4);  // balancing adds a few
    traced.reserve(vertices);
    for (BaseCellResult& r : results) {
      for (const auto& [key, leaf] : r.nodes) nodes_[key] = leaf;
      cappedCells_.insert(cappedCells_.end(), r.capped.begin(), r.capped.end());
      structure.toleranceCappedLeaves += r.toleranceCapped;
      bounds.grow(r.bounds);
      traced.insert(traced.end(), r.vertices.begin(), r.vertices.end());
      r = BaseCellResult{};
    }
    std::sort(traced.begin(), traced.end());
    traced.erase(std::unique(traced.begin(), traced.end()), traced.end());
    return traced;
  }

  // Balances the quadtree, lists the leaves and the lattice vertices of their triangles (paper
  // Fig. 4) into `structure`; returns the vertices not among `traced` (sorted).
  std::vector<uint64_t> finishStructure(LightImage& structure, const std::vector<uint64_t>& traced) {
    balance();
    std::vector<std::array<int, 3>> leaves;
    leaves.reserve(nodes_.size());
    for (const auto& [key, leaf] : nodes_)
      if (leaf) leaves.push_back(decodeCell(key));
    std::sort(leaves.begin(), leaves.end());
    std::sort(cappedCells_.begin(), cappedCells_.end());
    vertexKeys_.reserve(traced.size() + leaves.size());
    vertexKeys_ = traced;
    structure.leaves.reserve(structure.leaves.size() + leaves.size());
    std::vector<uint64_t> loop;
    tileLeaves_.assign(tiles_.size(), 0);
    for (const auto& cell : leaves) {
      const uint64_t key = cellKey(cell[0], cell[1], cell[2]);
      const std::array<int, 2> block = {(cell[2] >> cell[0]) / tileSide_, (cell[1] >> cell[0]) / tileSide_};
      if (const auto it = tileOfBlock_.find(block); it != tileOfBlock_.end()) ++tileLeaves_[it->second];
      structure.leaves.push_back({faceIndex_, cell[0], cell[1], cell[2],
                                  std::binary_search(cappedCells_.begin(), cappedCells_.end(), key)});
      if (structure.leavesPerLevel.size() <= size_t(cell[0])) structure.leavesPerLevel.resize(cell[0] + 1, 0);
      ++structure.leavesPerLevel[cell[0]];
      const std::optional<uint64_t> centre = leafLoop(cell, loop);
      vertexKeys_.insert(vertexKeys_.end(), loop.begin(), loop.end());
      if (centre) vertexKeys_.push_back(*centre);
    }
    structure.cappedLeaves += cappedCells_.size();
    std::sort(vertexKeys_.begin(), vertexKeys_.end());
    vertexKeys_.erase(std::unique(vertexKeys_.begin(), vertexKeys_.end()), vertexKeys_.end());
    std::vector<uint64_t> added;
    std::set_difference(vertexKeys_.begin(), vertexKeys_.end(), traced.begin(), traced.end(), std::back_inserter(added));
    return added;
  }

  // A recorded tile (restoreStructure) is what refineTile makes: its cells sorted and each once,
  // every one inside the face at a level up to the maximum, its level-0 cells the tile's base
  // cells, every other cell's parent a refined cell of the tile, every refined cell's four
  // children there, and its capped cells leaves at the maximum level.
  void checkRecordedTile(size_t k, const LightImagePass1::Tile& t) const {
    const auto bad = [&](const std::string& why) {
      throw InputError("face " + std::to_string(faceIndex_) + ", tile " + std::to_string(k) + ": " + why);
    };
    std::unordered_map<uint64_t, bool> cells;
    size_t base = 0;
    for (size_t n = 0; n < t.nodes.size(); ++n) {
      const auto [key, leaf] = t.nodes[n];
      if (n > 0 && !(t.nodes[n - 1].first < key)) bad("the cells are not sorted, or one is given twice");
      const auto c = decodeCell(key);
      const int size = settings_.baseResolution << std::min(c[0], 30);
      if (c[0] > settings_.maxLevel || c[1] >= size || c[2] >= size || cellKey(c[0], c[1], c[2]) != key)
        bad("cell key " + std::to_string(key) + " is not a cell of this light image");
      if (c[0] == 0) {
        ++base;
        if (!std::binary_search(tiles_[k].baseCellKeys.begin(), tiles_[k].baseCellKeys.end(), key))
          bad("base cell (" + std::to_string(c[1]) + ", " + std::to_string(c[2]) + ") is not in this tile");
      }
      if (!leaf && c[0] == settings_.maxLevel) bad("a cell at the maximum level is refined");
      cells.emplace(key, leaf);
    }
    if (base != tiles_[k].baseCells.size()) bad("base cells missing");
    for (const auto& [key, leaf] : t.nodes) {
      const auto c = decodeCell(key);
      if (c[0] > 0) {
        const auto parent = cells.find(cellKey(c[0] - 1, c[1] / 2, c[2] / 2));
        if (parent == cells.end() || parent->second) bad("a cell whose parent is not a refined cell of the tile");
      }
      if (!leaf)
        for (int q = 0; q < 4; ++q)
          if (cells.count(cellKey(c[0] + 1, 2 * c[1] + (q & 1), 2 * c[2] + (q >> 1))) == 0) bad("a refined cell lacks a child");
    }
    for (const uint64_t key : t.capped) {
      const auto it = cells.find(key);
      if (it == cells.end() || !it->second || decodeCell(key)[0] != settings_.maxLevel)
        bad("a capped cell that is not a leaf at the maximum level");
    }
    if (t.toleranceCapped > t.capped.size()) bad("more tolerance-capped cells than capped ones");
  }

  Vec3 coordinate(uint64_t key) const { return emitter_.vertex(faceIndex_, finest_, int(key >> 32), int(key & 0xffffffffu)); }
  int step(int level) const { return 1 << (settings_.maxLevel - level); }

  // Rays traced while refining one tile, dropped when it is done.
  struct LocalVertices {
    std::unordered_map<uint64_t, uint32_t> index;
    std::vector<LightImageVertex> vertices;
    std::vector<uint32_t> pending;
    uint32_t at(const FaceBuilder& f, uint64_t key) {
      auto [it, inserted] = index.try_emplace(key, uint32_t(vertices.size()));
      if (inserted) {
        vertices.push_back({f.coordinate(key), {}});
        pending.push_back(it->second);
      }
      return it->second;
    }
    void trace(const FaceBuilder& f) {
      tbb::parallel_for(size_t(0), pending.size(), [&](size_t k) {
        LightImageVertex& v = vertices[pending[k]];
        f.emitter_.trace(f.tracer_, v.coordinate, f.traceSettings_, v.paths);
      });
      pending.clear();
    }
  };

  // Refines the base cells of a tile level by level while their cells' corner rays disagree (a
  // cell's criteria read only its own corners, so this is the quadtree refining the whole face
  // would give).
  void refineTile(const TileCells& tile, BaseCellResult& result) const {
    std::unordered_map<uint64_t, bool> nodes;
    LocalVertices local;
    std::vector<std::array<int, 3>> evaluate;
    for (const auto& base : tile.baseCells) {
      nodes[cellKey(0, base[0], base[1])] = true;
      evaluate.push_back({0, base[0], base[1]});
    }
    while (!evaluate.empty()) {
      std::vector<std::array<uint32_t, 4>> corners(evaluate.size());
      for (size_t c = 0; c < evaluate.size(); ++c) {
        const int s = step(evaluate[c][0]), I = evaluate[c][1] * s, J = evaluate[c][2] * s;
        corners[c] = {local.at(*this, vertexKey(I, J)), local.at(*this, vertexKey(I + s, J)),
                      local.at(*this, vertexKey(I + s, J + s)), local.at(*this, vertexKey(I, J + s))};
      }
      local.trace(*this);
      std::vector<uint8_t> refine(evaluate.size(), 0), capped(evaluate.size(), 0);
      tbb::parallel_for(size_t(0), evaluate.size(), [&](size_t c) {
        const auto& v = local.vertices;
        const Disagreement why = disagrees(evaluate[c], {&v[corners[c][0]], &v[corners[c][1]], &v[corners[c][2]], &v[corners[c][3]]});
        if (why == Disagreement::None) return;
        if (evaluate[c][0] < settings_.maxLevel) refine[c] = 1;
        else capped[c] = why == Disagreement::Tolerance ? 2 : 1;
      });
      std::vector<std::array<int, 3>> next;
      for (size_t c = 0; c < evaluate.size(); ++c) {
        const auto& cell = evaluate[c];
        if (capped[c]) result.capped.push_back(cellKey(cell[0], cell[1], cell[2]));
        if (capped[c] == 2) ++result.toleranceCapped;
        if (!refine[c]) continue;
        nodes[cellKey(cell[0], cell[1], cell[2])] = false;
        for (int q = 0; q < 4; ++q) {
          const std::array<int, 3> child = {cell[0] + 1, 2 * cell[1] + (q & 1), 2 * cell[2] + (q >> 1)};
          nodes[cellKey(child[0], child[1], child[2])] = true;
          next.push_back(child);
        }
      }
      evaluate.swap(next);
    }
    result.nodes.assign(nodes.begin(), nodes.end());
    std::sort(result.nodes.begin(), result.nodes.end());
    for (const auto& [key, index] : local.index) {
      result.vertices.push_back(key);
      growByNodes(result.bounds, local.vertices[index].paths, extension_);
    }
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

  enum class Disagreement { None, Criteria, Tolerance };
  // The refinement criteria of paper section 2.1 on a cell's four corner rays.
  Disagreement disagrees(const std::array<int, 3>& cell, const std::array<const LightImageVertex*, 4>& v) const {
    // Object paths: every path carrying at least settings_.pathThroughput at some corner is at
    // every corner (weaker paths that change inside the cell do not refine it: their beams are
    // cut along the boundary by edge refinement, or their rays carry their power, baker.cpp).
    for (int c = 0; c < 4; ++c)
      for (const LightPath& p : v[c]->paths) {
        if (meanComponent(criterionThroughputAtEnd(p)) < settings_.pathThroughput) continue;
        for (int o = 0; o < 4; ++o)
          if (o != c && !findSamePath(v[o]->paths, p)) return Disagreement::Criteria;
      }
    if (v[0]->paths.empty()) {
      // Small objects: a specular shape smaller than the cell that its rays all missed.
      return emitter_.smallShapeInCell(faceIndex_, settings_.baseResolution << cell[0], cell[1], cell[2])
                 ? Disagreement::Criteria
                 : Disagreement::None;
    }
    // Beam cross-section: the largest edge of the corner rays' node triangles (escape nodes,
    // far outside the grid, excluded). A node triangle wider than maxBeamWidth is refined.
    // Between two nodes each edge moves linearly, so a section is never wider than its ends.
    double widest = 0.0;
    std::vector<std::array<const LightPath*, 4>> corners;
    for (const LightPath& p : v[0]->paths) {
      std::array<const LightPath*, 4> q = {&p, findSamePath(v[1]->paths, p), findSamePath(v[2]->paths, p),
                                           findSamePath(v[3]->paths, p)};
      if (!q[1] || !q[2] || !q[3]) continue;  // a weak path that changes inside the cell
      // Weak paths (below pathThroughput at every corner) drive no criterion.
      double strongest = 0.0;
      for (int c = 0; c < 4; ++c) strongest = std::max(strongest, meanComponent(criterionThroughputAtEnd(*q[c])));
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
    // Measures (solid angles, or areas for a directional light) of the cell's two triangles
    // (0 1 2) and (0 2 3), for both flux criteria.
    const double omega[2] = {emitter_.measure(v[0]->coordinate, v[1]->coordinate, v[2]->coordinate),
                             emitter_.measure(v[0]->coordinate, v[2]->coordinate, v[3]->coordinate)};
    if (settings_.tolerance > 0.0) {
      const int tri[2][3] = {{0, 1, 2}, {0, 2, 3}};
      for (const auto& q : corners) {
        if (q[0]->terminal() != PathEvent::DiffuseReceiver) continue;
        for (int t = 0; t < 2; ++t) {
          const PathNode &a = q[tri[t][0]]->nodes.back(), &b = q[tri[t][1]]->nodes.back(), &c = q[tri[t][2]]->nodes.back();
          const Vec3 n = normalized(a.direction + b.direction + c.direction);
          const double eArea = nodeFluxDensity(omega[t], signedAreaPerpendicular(a.position, b.position, c.position, n));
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
        return nodeFluxDensity(omega, signedAreaPerpendicular(pa, pb, pc, n));
      };
      const double eA = flux(0, 1, 2, omega[0]), eB = flux(0, 2, 3, omega[1]);
      if (std::max(eA, eB) > (1.0 + settings_.maxFluxRatio) * std::min(eA, eB)) return Disagreement::Criteria;
      // Flux density variation over the corners, weighted by the path's throughput.
      if (settings_.maxFluxVariation > 0.0 && p.terminal() == PathEvent::DiffuseReceiver) {
        double lo = 1e300, hi = 0.0, t = 0.0;
        for (int c = 0; c < 4; ++c) {
          const PathNode& node = q[c]->nodes.back();
          const double tc = meanComponent(criterionThroughputAtEnd(*q[c]));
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
  bool vertexExists(int I, int J) const { return std::binary_search(vertexKeys_.begin(), vertexKeys_.end(), vertexKey(I, J)); }

  // Splits leaves until neighbouring leaves differ by at most one level.
  void balance() {
    std::vector<std::array<int, 3>> work;
    for (const auto& [key, leaf] : nodes_)
      if (leaf) work.push_back(decodeCell(key));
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

  // A leaf's boundary loop (counter-clockwise in (i, j)) of lattice keys, with T-vertices where
  // the neighbour is finer; returns the centre's key when the loop has T-vertices (the leaf is a
  // fan around its centre) and nothing for a plain cell (two triangles).
  std::optional<uint64_t> leafLoop(const std::array<int, 3>& cell, std::vector<uint64_t>& loop) const {
    const int level = cell[0], i = cell[1], j = cell[2], s = step(level), I = i * s, J = j * s, h = s / 2;
    const bool bottom = isSubdivided(level, i, j - 1), right = isSubdivided(level, i + 1, j);
    const bool top = isSubdivided(level, i, j + 1), left = isSubdivided(level, i - 1, j);
    loop.clear();
    loop.push_back(vertexKey(I, J));
    if (bottom) loop.push_back(vertexKey(I + h, J));
    loop.push_back(vertexKey(I + s, J));
    if (right) loop.push_back(vertexKey(I + s, J + h));
    loop.push_back(vertexKey(I + s, J + s));
    if (top) loop.push_back(vertexKey(I + h, J + s));
    loop.push_back(vertexKey(I, J + s));
    if (left) loop.push_back(vertexKey(I, J + h));
    if (loop.size() == 4) return std::nullopt;
    return vertexKey(I + h, J + h);
  }

  // Pass 2 for one tile.
  struct Tile {
    const FaceBuilder& f;
    const TileCells& cells;
    const RayTracer& tracer;  // f's, or a view of it that records the tile's footprint
    LightImage out;
    std::vector<uint64_t> keys;                      // lattice key of each vertex of out
    std::unordered_map<uint64_t, uint32_t> index;    // lattice key -> vertex of out
    std::unordered_map<uint64_t, std::pair<size_t, size_t>> leafTriangleRanges;  // leaf key -> its triangles
    // Weak-branch coarsening: the claimed cells (key -> their branchSets index), and their fans
    // waiting for every claim to be known.
    std::unordered_map<uint64_t, int32_t> claimedCells;
    struct PendingFan {
      std::array<int, 3> cell;
      int32_t own;
      std::vector<size_t> leaves;
    };
    std::vector<PendingFan> pendingFans;

    Tile(const FaceBuilder& face, const TileCells& tileCells, const RayTracer& tileTracer)
        : f(face), cells(tileCells), tracer(tileTracer) {
      out.settings = f.settings_;
    }

    uint32_t vertex(uint64_t key) {
      auto [it, inserted] = index.try_emplace(key, uint32_t(out.vertices.size()));
      if (inserted) {
        out.vertices.push_back({f.coordinate(key), {}});
        keys.push_back(key);
      }
      return it->second;
    }
    // A lattice vertex that exists on the face, traced for this tile if it is not yet.
    const uint32_t* findVertex(int I, int J) {
      if (!f.vertexExists(I, J)) return nullptr;
      const uint64_t key = vertexKey(I, J);
      if (!index.count(key)) {
        LightImageVertex& v = out.vertices[vertex(key)];
        f.emitter_.trace(tracer, v.coordinate, f.traceSettings_, v.paths);
      }
      return &index.at(key);
    }

    void collectLeaves(const std::array<int, 3>& cell, std::vector<std::array<int, 3>>& leaves) const {
      if (f.isLeaf(cell[0], cell[1], cell[2])) {
        leaves.push_back(cell);
        return;
      }
      if (!f.isSubdivided(cell[0], cell[1], cell[2])) return;
      for (int c = 0; c < 4; ++c) collectLeaves({cell[0] + 1, 2 * cell[1] + (c & 1), 2 * cell[2] + (c >> 1)}, leaves);
    }

    void build() {
      std::vector<std::array<int, 3>> leaves;
      for (const auto& base : cells.baseCells) collectLeaves({0, base[0], base[1]}, leaves);
      std::sort(leaves.begin(), leaves.end());
      std::vector<uint64_t> loopKeys;
      std::vector<uint32_t> loop;
      for (const auto& cell : leaves) {
        const size_t firstTriangle = out.triangles.size();
        const std::optional<uint64_t> centreKey = f.leafLoop(cell, loopKeys);
        loop.clear();
        for (uint64_t key : loopKeys) loop.push_back(vertex(key));
        if (!centreKey) {
          out.triangles.push_back({{loop[0], loop[1], loop[2]}, f.faceIndex_, cell[0]});
          out.triangles.push_back({{loop[0], loop[2], loop[3]}, f.faceIndex_, cell[0]});
        } else {
          const uint32_t centre = vertex(*centreKey);
          for (size_t k = 0; k < loop.size(); ++k)
            out.triangles.push_back({{centre, loop[k], loop[(k + 1) % loop.size()]}, f.faceIndex_, cell[0]});
        }
        leafTriangleRanges[cellKey(cell[0], cell[1], cell[2])] = {firstTriangle, out.triangles.size()};
      }
      tbb::parallel_for(size_t(0), out.vertices.size(), [&](size_t k) {
        LightImageVertex& v = out.vertices[k];
        f.emitter_.trace(tracer, v.coordinate, f.traceSettings_, v.paths);
      });
      if (f.settings_.weakBranchThroughput > 0.0 && f.settings_.maxLevel > 0) coarsenWeakBranches();
    }

    // Weak-branch coarsening (adaptive_light_image.h, PrefixSet), top-down from the base cell so
    // that each branch is claimed by the largest cell over which it is weak and coherent.
    void coarsenWeakBranches() {
      std::vector<size_t> leafTriangleList;
      for (const auto& base : cells.baseCells) visitForBranches({0, base[0], base[1]}, -1, leafTriangleList);
      // The fans go in once every claim is known: a fan's edge with a same-size neighbour that
      // claims the same branches needs no vertex between the corners (addCoarseFan).
      for (const PendingFan& fan : pendingFans) {
        const size_t first = out.triangles.size();
        addCoarseFan(fan.cell, fan.own);
        setBranchScales(fan.own, fan.leaves, first);
      }
      pendingFans.clear();
    }

    // `inherited`: the branch set (index into out.branchSets) claimed by the cell's ancestors.
    // Appends the cell's leaf triangles to `leafTriangles`.
    void visitForBranches(const std::array<int, 3>& cell, int32_t inherited, std::vector<size_t>& leafTriangles) {
      const uint64_t key = cellKey(cell[0], cell[1], cell[2]);
      if (f.isLeaf(cell[0], cell[1], cell[2])) {
        const auto range = leafTriangleRanges.at(key);
        for (size_t t = range.first; t < range.second; ++t) {
          if (inherited >= 0) out.triangles[t].branches = inherited;
          leafTriangles.push_back(t);
        }
        return;
      }
      int32_t below = inherited;
      PrefixSet claims = weakBranchesOf(cell, inherited);
      int32_t own = -1;
      if (!claims.empty()) {
        PrefixSet all = inherited >= 0 ? out.branchSets[size_t(inherited)] : PrefixSet{};
        all.insert(all.end(), claims.begin(), claims.end());
        out.branchSets.push_back(std::move(claims));
        own = int32_t(out.branchSets.size() - 1);
        out.branchSets.push_back(std::move(all));
        out.branchScales.resize(out.branchSets.size());
        below = own + 1;
      }
      const size_t first = leafTriangles.size();
      for (int c = 0; c < 4; ++c)
        visitForBranches({cell[0] + 1, 2 * cell[1] + (c & 1), 2 * cell[2] + (c >> 1)}, below, leafTriangles);
      if (own >= 0) {
        claimedCells[key] = own;
        pendingFans.push_back({cell, own, std::vector<size_t>(leafTriangles.begin() + first, leafTriangles.end())});
      }
    }

    // The power of each section of a branch set over some triangles: sum of omega * mean corner
    // throughput, per section prefix.
    void addBranchPower(const PrefixSet& set, size_t t, std::vector<std::pair<std::vector<uint32_t>, Rgb>>& sums) {
      const auto& tri = out.triangles[t];
      const auto& v = out.vertices;
      const double omega = f.emitter_.measure(v[tri.vertex[0]].coordinate, v[tri.vertex[1]].coordinate,
                                              v[tri.vertex[2]].coordinate);
      PrefixSet counted;  // this triangle's sections so far: paths share their prefixes
      for (const LightPath& a : v[tri.vertex[0]].paths) {
        const LightPath* b = findSamePath(v[tri.vertex[1]].paths, a);
        const LightPath* c = b ? findSamePath(v[tri.vertex[2]].paths, a) : nullptr;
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
      const PrefixSet& set = out.branchSets[size_t(own)];
      std::vector<std::pair<std::vector<uint32_t>, Rgb>> leafSums, fanSums;
      for (size_t t : leaves) addBranchPower(set, t, leafSums);
      for (size_t t = fanBegin; t < out.triangles.size(); ++t) addBranchPower(set, t, fanSums);
      auto& scales = out.branchScales[size_t(own)];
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
    PrefixSet weakBranchesOf(const std::array<int, 3>& cell, int32_t inherited) {
      const int s = f.step(cell[0]), I0 = cell[1] * s, J0 = cell[2] * s;
      if (!findVertex(I0 + s / 2, J0 + s / 2)) return {};
      std::vector<uint32_t> inside;
      for (int J = J0; J <= J0 + s; ++J)
        for (int I = I0; I <= I0 + s; ++I)
          if (const uint32_t* k = findVertex(I, J)) inside.push_back(*k);
      const double tau = f.settings_.weakBranchThroughput;
      const auto& v = out.vertices;
      PrefixSet candidates;
      for (const LightPath& p : v[inside[0]].paths)
        for (size_t m = 0; m + 1 < p.nodes.size(); ++m)
          if (maxComponent(criterionThroughput(p, m)) < tau)
            candidates.emplace_back(p.objectPath.begin(), p.objectPath.begin() + m + 1);
      std::sort(candidates.begin(), candidates.end(),
                [](const auto& a, const auto& b) { return a.size() != b.size() ? a.size() < b.size() : a < b; });
      candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
      // The paths of a vertex in branch q, sorted by object path.
      auto branch = [&](uint32_t vertex, const std::vector<uint32_t>& q, std::vector<const LightPath*>& found) {
        found.clear();
        for (const LightPath& p : v[vertex].paths)
          if (p.objectPath.size() > q.size() && std::equal(q.begin(), q.end(), p.objectPath.begin())) found.push_back(&p);
        std::sort(found.begin(), found.end(), [](const LightPath* a, const LightPath* b) { return a->objectPath < b->objectPath; });
      };
      PrefixSet claims;
      std::vector<const LightPath*> reference, other;
      for (const auto& q : candidates) {
        const size_t m = q.size() - 1;
        // Not inside a branch claimed above or here, and not holding one claimed above (its
        // sections would be rasterized twice).
        if (inherited >= 0) {
          const PrefixSet& above = out.branchSets[size_t(inherited)];
          if (inBranches(above, q, m)) continue;
          if (std::any_of(above.begin(), above.end(), [&](const auto& a) { return inBranches({q}, a, a.size() - 1); })) continue;
        }
        if (inBranches(claims, q, m)) continue;
        branch(inside[0], q, reference);
        bool ok = !reference.empty();
        const double tauHere = ok && throughScatteringMedium(reference, m) ? std::min(tau, kMediaWeakBranchThroughput) : tau;
        for (size_t k = 0; ok && k < inside.size(); ++k) {
          branch(inside[k], q, other);
          ok = other.size() == reference.size() && maxComponent(criterionThroughput(*other[0], m)) < tauHere;
          for (size_t n = 0; ok && n < other.size(); ++n) ok = other[n]->objectPath == reference[n]->objectPath;
        }
        if (ok) claims.push_back(q);
      }
      return claims;
    }

    // Whether a section of the branch (the segments leaving nodes m and on of its paths) runs
    // through a medium that scatters: such a branch is coarsened only below
    // kMediaWeakBranchThroughput.
    bool throughScatteringMedium(const std::vector<const LightPath*>& paths, size_t m) const {
      const Scene& scene = f.tracer_.scene();
      for (const LightPath* p : paths)
        for (size_t k = m; k + 1 < p->nodes.size(); ++k)
          if (nodeRegion(scene, *p, k).scatters()) return true;
      return false;
    }

    // Whether the same-size cell (level, i, j) is a coarse fan of exactly the branches of `own`.
    bool claimsSame(int level, int i, int j, int32_t own) const {
      // Only within the tile: across its border every lattice vertex is kept (AdaptiveLightImage).
      if (i < 0 || j < 0) return false;
      const int bi = (i >> level) - cells.i0, bj = (j >> level) - cells.j0;
      if (bi < 0 || bj < 0 || bi >= f.tileSide_ || bj >= f.tileSide_) return false;
      const auto it = claimedCells.find(cellKey(level, i, j));
      if (it == claimedCells.end()) return false;
      const PrefixSet& a = out.branchSets[size_t(own)];
      const PrefixSet& b = out.branchSets[size_t(it->second)];
      return a.size() == b.size() && std::is_permutation(a.begin(), a.end(), b.begin());
    }

    // The coarse fan of a cell: its centre to the vertices on its boundary, counter-clockwise.
    // Along an edge whose neighbour rasterizes these branches at leaf triangles (or a fan of other
    // branches) every lattice vertex on it is kept, so the fan meets the leaf triangles there
    // without T-junctions (paper Fig. 4). Along an edge shared with a same-size fan of the same
    // branches both fans keep only the corners, by the same symmetric test: the branch is
    // crack-free there too, at half the fan triangles for a cell refined once.
    void addCoarseFan(const std::array<int, 3>& cell, int32_t branches) {
      const int s = f.step(cell[0]), I0 = cell[1] * s, J0 = cell[2] * s;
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
        out.triangles.push_back({{centre, loop[k], loop[(k + 1) % loop.size()]}, f.faceIndex_, cell[0], branches, true});
      out.coarseTriangles += loop.size();
    }
  };

  const RayTracer& tracer_;
  const LightEmitter& emitter_;
  int faceIndex_;
  const RefinementSettings& settings_;
  const PathTraceSettings& traceSettings_;
  double extension_;
  int finest_;
  std::vector<std::array<int, 2>> baseCells_;   // the active base cells, in a fixed order
  int tileSide_ = 1;                             // base cells per tile edge
  std::vector<TileCells> tiles_;
  std::map<std::array<int, 2>, size_t> tileOfBlock_;  // (j, i) of a block of base cells -> its tile
  std::vector<uint64_t> tileLeaves_;                   // leaves per tile (pass 1)
  std::unordered_map<uint64_t, bool> nodes_;     // cell key -> is leaf
  std::vector<uint64_t> vertexKeys_;             // the lattice vertices, sorted
  std::vector<uint64_t> cappedCells_;
};

}  // namespace

struct AdaptiveLightImage::Faces {
  explicit Faces(const LightEmitter& e) : emitter(e) {}
  LightEmitter emitter;
  RefinementSettings settings;
  PathTraceSettings trace;
  std::vector<std::unique_ptr<FaceBuilder>> faces;
  std::vector<std::pair<size_t, size_t>> tiles;  // (face, tile of that face)
  LightImage structure;
  Bounds bounds = Bounds::none();
};

AdaptiveLightImage::AdaptiveLightImage(const RayTracer& tracer, const LightEmitter& emitter,
                                       const RefinementSettings& settings, const PathTraceSettings& traceSettings,
                                       double receiverExtension, Progress* progress, LightImagePass1* record)
    : faces_(std::make_unique<Faces>(emitter)) {
  Faces& f = *faces_;
  f.settings = settings;
  f.trace = traceSettings;
  f.structure.settings = settings;
  if (record) *record = LightImagePass1{};
  // Progress counts six faces per light whatever the emitter (a directional light has one).
  for (int face = 0; face < 6; ++face) {
    if (face < f.emitter.faceCount()) {
      f.faces.push_back(std::make_unique<FaceBuilder>(tracer, f.emitter, face, f.settings, f.trace, receiverExtension));
      LightImagePass1::Face* recordFace = nullptr;
      if (record) recordFace = &record->faces.emplace_back();
      f.faces.back()->buildStructure(f.structure, f.bounds, recordFace);
      for (size_t k = 0; k < f.faces.back()->tileCount(); ++k) f.tiles.push_back({f.faces.size() - 1, k});
    }
    if (progress) progress->advance(1);
  }
  if (record) record->beamBounds = f.bounds;
}

AdaptiveLightImage::AdaptiveLightImage(const RayTracer& tracer, const LightEmitter& emitter,
                                       const RefinementSettings& settings, const PathTraceSettings& traceSettings,
                                       double receiverExtension, const LightImagePass1& pass1)
    : faces_(std::make_unique<Faces>(emitter)) {
  Faces& f = *faces_;
  f.settings = settings;
  f.trace = traceSettings;
  f.structure.settings = settings;
  if (pass1.faces.size() != size_t(f.emitter.faceCount()))
    throw InputError(std::to_string(pass1.faces.size()) + " light-image faces recorded, the light has " +
                     std::to_string(f.emitter.faceCount()));
  for (int face = 0; face < f.emitter.faceCount(); ++face) {
    f.faces.push_back(std::make_unique<FaceBuilder>(tracer, f.emitter, face, f.settings, f.trace, receiverExtension));
    f.faces.back()->restoreStructure(f.structure, pass1.faces[size_t(face)]);
    for (size_t k = 0; k < f.faces.back()->tileCount(); ++k) f.tiles.push_back({f.faces.size() - 1, k});
  }
  f.bounds = pass1.beamBounds;
}

AdaptiveLightImage::~AdaptiveLightImage() = default;
AdaptiveLightImage::AdaptiveLightImage(AdaptiveLightImage&&) noexcept = default;
AdaptiveLightImage& AdaptiveLightImage::operator=(AdaptiveLightImage&&) noexcept = default;

size_t AdaptiveLightImage::tileCount() const { return faces_->tiles.size(); }

uint64_t AdaptiveLightImage::tileLeaves(size_t k) const {
  const auto [face, t] = faces_->tiles.at(k);
  return faces_->faces[face]->tileLeaves(t);
}

LightImage AdaptiveLightImage::tile(size_t k) const {
  std::vector<uint64_t> keys;
  const auto [face, t] = faces_->tiles.at(k);
  return faces_->faces[face]->tile(t, faces_->faces[face]->tracer(), keys);
}

LightImage AdaptiveLightImage::tile(size_t k, const RayTracer& tracer) const {
  std::vector<uint64_t> keys;
  const auto [face, t] = faces_->tiles.at(k);
  return faces_->faces[face]->tile(t, tracer, keys);
}

uint64_t AdaptiveLightImage::tileKey(size_t k) const {
  const auto [face, t] = faces_->tiles.at(k);
  const std::array<int, 2> origin = faces_->faces[face]->tileOrigin(t);
  return (uint64_t(face) << 56) | (uint64_t(uint32_t(origin[0])) << 28) | uint64_t(uint32_t(origin[1]));
}

uint64_t AdaptiveLightImage::tileStructureHash(size_t k) const {
  const auto [face, t] = faces_->tiles.at(k);
  return faces_->faces[face]->tileStructureHash(t) ^ (uint64_t(face) << 56);
}

const LightImage& AdaptiveLightImage::structure() const { return faces_->structure; }

const Bounds& AdaptiveLightImage::beamBounds() const { return faces_->bounds; }

LightImage AdaptiveLightImage::whole() const {
  LightImage image = faces_->structure;
  image.vertices.clear();
  std::unordered_map<uint64_t, uint32_t> merged;  // (face, lattice key) -> vertex of image
  std::vector<uint64_t> keys;
  for (const auto& [face, t] : faces_->tiles) {
    LightImage tile = faces_->faces[face]->tile(t, faces_->faces[face]->tracer(), keys);
    std::vector<uint32_t> to(tile.vertices.size());
    for (size_t v = 0; v < tile.vertices.size(); ++v) {
      const uint64_t key = keys[v] ^ (uint64_t(face) << 61);  // lattice coordinates stay below 2^29
      auto [it, inserted] = merged.try_emplace(key, uint32_t(image.vertices.size()));
      if (inserted) image.vertices.push_back(std::move(tile.vertices[v]));
      to[v] = it->second;
    }
    const int32_t setOffset = int32_t(image.branchSets.size());
    for (LightImageTriangle tri : tile.triangles) {
      for (uint32_t& v : tri.vertex) v = to[v];
      if (tri.branches >= 0) tri.branches += setOffset;
      image.triangles.push_back(tri);
    }
    for (auto& set : tile.branchSets) image.branchSets.push_back(std::move(set));
    for (auto& scales : tile.branchScales) image.branchScales.push_back(std::move(scales));
    image.coarseTriangles += tile.coarseTriangles;
  }
  return image;
}

LightImage buildLightImage(const Scene& scene, const RayTracer& tracer, const Vec3& lightPosition,
                           const RefinementSettings& settings, const PathTraceSettings& traceSettings,
                           Progress* progress) {
  Light light;
  light.position = lightPosition;
  return AdaptiveLightImage(tracer, LightEmitter(scene, light, &tracer), settings, traceSettings, 0.0, progress).whole();
}

}  // namespace caustic::bake
