// Baking: light image -> supporting rays -> beams -> rasterized sections (paper sections 2, 3).
//
// For every light, the adaptive light image (adaptive_light_image.h, paper 2.1) traces each vertex
// ray once and tiles the faces that see specular objects with triangles; every object path shared
// by a triangle's three rays is one beam (paper section 2). Beams end on the
// first diffuse surface, and the terminal section is extended past it (paper Fig. 8) so a lookup
// at the surface is not biased by the voxels behind it: by receiver_extension_voxels measured
// along the receiver's normal (extensionAlongRay), so grazing beams fill the band behind it too. Light-image triangles whose rays disagree
// on the path (paper section 5.2) are refined along the boundary (refineTriangle); what stays
// incoherent goes along the corner rays by track length (depositIncoherentRays), and its power is
// reported as incoherent.
#include "baker.h"

#include "adaptive_light_image.h"
#include "grid_bounds.h"
#include "light_image_budget.h"
#include "light_image.h"
#include "light_paths.h"
#include "process_memory.h"
#include "receiver_band.h"
#include "progress.h"
#include "section_raster.h"
#include "track_length.h"

#include "scene/errors.h"

#include <openvdb/tools/Composite.h>
#include <tbb/global_control.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>

namespace caustic::bake {
namespace {

// Light-image triangles are rasterized in this many fixed chunks, merged in a fixed order.
constexpr size_t kRasterChunks = 64;

// Bounds of every node of every specular path (escape nodes excluded), grown by the receiver
// extension: "automatic from where beams go".
Bounds beamBounds(const std::vector<LightImage>& images, double extension) {
  Bounds b = Bounds::none();
  for (const LightImage& image : images)
    for (const LightImageVertex& v : image.vertices)
      for (const LightPath& path : v.paths)
        for (size_t k = 0; k < path.nodes.size(); ++k) {
          const bool last = k + 1 == path.nodes.size();
          if (last && path.terminal() == PathEvent::Escape) continue;
          const Vec3& p = path.nodes[k].position;
          b.grow(p);
          if (last && path.terminal() == PathEvent::DiffuseReceiver) {
            b.grow(p + path.nodes[k].direction * extensionAlongRay(extension, path.receiverCosine));
          }
        }
  return b;
}

struct BeamTally {
  uint64_t beams = 0, coarseBeams = 0, sections = 0, edgeRays = 0, cutBeams = 0;
  double cutPower = 0.0;  // power of beams cut by the flux density cutoff (W)
  double specularPower = 0.0, incoherentPower = 0.0;
  double lostPower = 0.0;  // of the incoherent power, the slivers' (not deposited, kSliver)
  std::vector<double> incoherentPerLight;
  double trackLengthPower = 0.0;  // sum over sections of Phi * length inside the grid (W m)
  RasterCounters raster;
};

// Length of segment a -> b inside the box (slab clipping).
double segmentLengthInBox(const Vec3& a, const Vec3& b, const Bounds& box) {
  const Vec3 d = b - a;
  double t0 = 0.0, t1 = 1.0;
  for (int axis = 0; axis < 3; ++axis) {
    if (d[axis] == 0.0) {
      if (a[axis] < box.min[axis] || a[axis] > box.max[axis]) return 0.0;
      continue;
    }
    double ta = (box.min[axis] - a[axis]) / d[axis], tb = (box.max[axis] - a[axis]) / d[axis];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  return t1 > t0 ? (t1 - t0) * d.length() : 0.0;
}

// One corner of a light-image triangle: its direction from the light and its traced paths.
struct BeamCorner {
  Vec3 direction;
  const std::vector<LightPath>* paths;
};

// Which sections a light-image triangle rasterizes (weak-branch coarsening, PrefixSet in
// adaptive_light_image.h): a leaf triangle skips the branches its cell's ancestors claimed; a
// coarse-fan triangle rasterizes only the branches its cell claimed.
struct BranchFilter {
  const PrefixSet* branches = nullptr;
  bool coarse = false;
  // Coarse fans: the leaves' power over the fan's, per section (LightImage::branchScales).
  const std::vector<std::pair<std::vector<uint32_t>, Rgb>>* scales = nullptr;
  Rgb scale(const std::vector<uint32_t>& prefix) const {
    if (scales)
      for (const auto& e : *scales)
        if (e.first == prefix) return e.second;
    return Rgb(1.0);
  }
  bool rasterizes(const LightPath& p, size_t section) const {
    return !branches || inBranches(*branches, p.objectPath, section) == coarse;
  }
  // The triangle owns a path's beam where it rasterizes the path's last section.
  bool owns(const LightPath& p) const { return p.nodes.size() < 2 ? !coarse : rasterizes(p, p.nodes.size() - 2); }
};

const LightPath* findPath(const std::vector<LightPath>& paths, const LightPath& p) {
  for (const LightPath& q : paths)
    if (q.sameObjectPath(p)) return &q;
  return nullptr;
}

// The largest node flux density (W/m^2, as in lastSectionAboveCutoff) of the beams of one
// light-image triangle: the scene's peak, for the relative flux density cutoff, is the largest
// over all triangles.
double peakNodeFluxDensity(const std::array<BeamCorner, 3>& v, const Rgb& intensity) {
  const double iOmegaMean =
      meanComponent(intensity) * sphericalTriangleSolidAngle(v[0].direction, v[1].direction, v[2].direction);
  double peak = 0.0;
  for (const LightPath& a : *v[0].paths) {
    const LightPath* b = findPath(*v[1].paths, a);
    const LightPath* c = b ? findPath(*v[2].paths, a) : nullptr;
    if (!c) continue;
    const size_t nodeCount = a.nodes.size() - (a.terminal() == PathEvent::Escape ? 1 : 0);
    for (size_t k = 0; k < nodeCount; ++k) {
      const Vec3& d = a.nodes[k].direction;
      const double area = 0.5 * std::abs((b->nodes[k].position - a.nodes[k].position)
                                             .cross(c->nodes[k].position - a.nodes[k].position).dot(d));
      const double t = (meanComponent(a.nodes[k].throughput) + meanComponent(b->nodes[k].throughput) +
                        meanComponent(c->nodes[k].throughput)) / 3.0;
      // A degenerate node triangle (a focus exactly on a node) says nothing about the peak.
      if (area > 0.0) peak = std::max(peak, iOmegaMean * t / area);
    }
  }
  return peak;
}

// What rasterizeTriangle needs besides the triangle: the light, the tracer for edge refinement,
// the grid and the receiver extension.
struct TriangleContext {
  const RayTracer& tracer;
  const PathTraceSettings& trace;
  Vec3 lightPosition;
  int light = 0;
  Rgb intensity;
  const RasterGrid& grid;
  double extension = 0.0;
  int edgeLevels = 0;  // subdivisions for triangles whose rays disagree (edge refinement)
  int boundaryBisections = 0;  // bisections of each edge for a boundary's crossing (clipAtBoundary)
  double cutoffFluxDensity = 0.0;  // W/m^2; sections past where the beam stays fainter are cut (0: off)
};

// Flux density cutoff (paper 5.2): the index of the last section of a beam worth rasterizing.
// E_k = I dOmega T_k / A_k at node k, A_k the area of the rays' node triangle perpendicular to
// the section leaving it (terminal node: arriving). Section k (node k -> k+1) is kept when E_k or
// E_{k+1} reaches the cutoff or when the triangle's orientation flips inside it (a focus: the
// beam reconverges between its ends); every section after the last kept one is cut. Returns
// nodeCount - 2 (keep all) when nothing is cut.
size_t lastSectionAboveCutoff(const std::array<const LightPath*, 3>& rays, double iOmegaMean, double cutoff,
                              bool escapes) {
  const size_t nodeCount = rays[0]->nodes.size();
  if (nodeCount < 2) return size_t(-1);
  if (cutoff <= 0.0) return nodeCount - 2;
  auto signedArea = [&](size_t node, const Vec3& n) {
    const Vec3& a = rays[0]->nodes[node].position;
    return 0.5 * (rays[1]->nodes[node].position - a).cross(rays[2]->nodes[node].position - a).dot(n);
  };
  auto density = [&](size_t node, double area) {
    if (escapes && node + 1 == nodeCount) return 0.0;  // placed far outside the grid
    const double t = (meanComponent(rays[0]->nodes[node].throughput) + meanComponent(rays[1]->nodes[node].throughput) +
                      meanComponent(rays[2]->nodes[node].throughput)) / 3.0;
    return area != 0.0 ? iOmegaMean * t / std::abs(area) : 1e300;
  };
  size_t last = 0;
  bool any = false;
  for (size_t k = 0; k + 1 < nodeCount; ++k) {
    const Vec3 n = normalized(rays[0]->nodes[k].direction + rays[1]->nodes[k].direction + rays[2]->nodes[k].direction);
    const double a0 = signedArea(k, n), a1 = signedArea(k + 1, n);
    const bool focus = a0 * a1 < 0.0;
    if (focus || density(k, a0) >= cutoff || density(k + 1, a1) >= cutoff) {
      last = k;
      any = true;
    }
  }
  return any ? last : size_t(-1);  // -1: no section reaches the cutoff
}

// Edge refinement splits a triangle only when what it would drop is at least this fraction of the
// power the light sends into it: the faint boundaries of weak inner-reflection branches (a few
// per cent of Fresnel reflectance after several events) are not worth the rays.
constexpr double kEdgeRefineMinThroughput = 0.03;

// A beam section (paper section 2: node k -> k + 1 of a beam's three rays, named by the codes
// of nodes 0..k) that is coherent at every leaf of an edge-refinement subtree, with its power
// summed over those leaves: the sum of omega * mean corner throughput at node k, per channel.
struct MergedSection {
  std::vector<uint32_t> prefix;
  Rgb power{0.0};
};
using MergedSections = std::vector<MergedSection>;

// What a subtree hands up: its coherent sections, and its beams (the terminal-section prefixes
// of the paths coherent at every leaf, cut short or not), merged the same way and counted where
// they stop merging.
struct MergedBeams {
  MergedSections sections;
  std::vector<std::vector<uint32_t>> beams;
};

const MergedSection* findSection(const MergedSections& list, const std::vector<uint32_t>& prefix) {
  for (const MergedSection& m : list)
    if (m.prefix == prefix) return &m;
  return nullptr;
}

// A path of a corner's tree that has the section named by `prefix`.
const LightPath* pathWithSection(const std::vector<LightPath>& paths, const std::vector<uint32_t>& prefix) {
  for (const LightPath& p : paths)
    if (p.nodes.size() > prefix.size() && std::equal(prefix.begin(), prefix.end(), p.objectPath.begin())) return &p;
  return nullptr;
}

// Rasterizes one merged section over triangle v (section_raster.cpp). Its throughput is scaled
// so that the section carries exactly the power summed over the leaves, which keeps the power
// budget of every leaf (the sum over its paths never exceeds what the light sends into it).
void rasterizeMergedSection(const std::array<BeamCorner, 3>& v, const MergedSection& m, const TriangleContext& ctx,
                            GridAccumulator& acc, BeamTally& tally) {
  std::array<const LightPath*, 3> rays;
  for (int r = 0; r < 3; ++r)
    if (!(rays[r] = pathWithSection(*v[r].paths, m.prefix))) return;  // present at every leaf corner
  const size_t k = m.prefix.size() - 1;
  const double omega = sphericalTriangleSolidAngle(v[0].direction, v[1].direction, v[2].direction);
  const Rgb mean = (rays[0]->nodes[k].throughput + rays[1]->nodes[k].throughput + rays[2]->nodes[k].throughput) / 3.0;
  Rgb scale(0.0);
  for (int c = 0; c < 3; ++c) scale[c] = omega * mean[c] > 0.0 ? m.power[c] / (omega * mean[c]) : 0.0;
  const RasterGrid& grid = ctx.grid;
  const LightPath& a = *rays[0];
  SectionGeometry sec;
  const bool terminalDiffuse = k + 2 == a.nodes.size() && a.terminal() == PathEvent::DiffuseReceiver;
  for (int r = 0; r < 3; ++r) {
    const PathNode& from = rays[r]->nodes[k];
    const PathNode& to = rays[r]->nodes[k + 1];
    sec.start[r] = from.position;
    sec.end[r] = terminalDiffuse ? to.position + from.direction * extensionAlongRay(ctx.extension, rays[r]->receiverCosine)
                                 : to.position;
    sec.throughput[r] = from.throughput * scale;
    sec.fluxFactor[r] = from.fluxFactor;
    sec.curvatureTrace[r] = from.curvatureTrace;
    sec.curvatureDet[r] = from.curvatureDet;
  }
  sec.intensity = ctx.intensity;
  const Rgb iOmega = ctx.intensity * omega;
  rasterizeSection(sec, iOmega, grid, acc, tally.raster);
  ++tally.sections;
  for (int r = 0; r < 3; ++r)
    tally.trackLengthPower += meanComponent(iOmega) / 3.0 * meanComponent(sec.throughput[r]) *
                              segmentLengthInBox(sec.start[r], sec.end[r], grid.worldBox);
}

// Whether two rays' trees hold the same owned object paths (the paths `filter` gives the
// triangle): rays on the same side of every path boundary.
bool samePathSet(const std::vector<LightPath>& x, const std::vector<LightPath>& y, const BranchFilter& filter) {
  for (const LightPath& p : x)
    if (filter.owns(p) && !findPath(y, p)) return false;
  for (const LightPath& p : y)
    if (filter.owns(p) && !findPath(x, p)) return false;
  return true;
}

// The corner whose path set differs from the other two, which agree (one boundary crosses the
// triangle, cutting that corner off: a silhouette, a total-internal-reflection edge); -1 when
// all three differ.
int oddCorner(const std::array<BeamCorner, 3>& v, const BranchFilter& filter) {
  for (int i = 0; i < 3; ++i)
    if (samePathSet(*v[(i + 1) % 3].paths, *v[(i + 2) % 3].paths, filter)) return i;
  return -1;
}

// The children of an edge-refined triangle, each with its remaining edge-refinement levels, and
// the paths of the rays traced for them (stable storage: the children point into it).
struct SplitChildren {
  std::vector<std::array<BeamCorner, 3>> children;
  std::vector<int> levels;
  std::vector<std::unique_ptr<std::vector<LightPath>>> traced;
  BeamCorner trace(const Vec3& direction, const TriangleContext& ctx, BeamTally& tally) {
    traced.push_back(std::make_unique<std::vector<LightPath>>());
    traceSupportingRay(ctx.tracer, ctx.lightPosition, direction, ctx.trace, *traced.back());
    ++tally.edgeRays;
    return {direction, traced.back().get()};
  }
  // A child with two corners on one ray (a bisection that never left an end) has no solid
  // angle: it is left out.
  void add(const BeamCorner& a, const BeamCorner& b, const BeamCorner& c, int level) {
    if (a.paths == b.paths || b.paths == c.paths || c.paths == a.paths) return;
    children.push_back({a, b, c});
    levels.push_back(level);
  }
};

// Splits at the geodesic midpoints of the three edges into four children that tile the parent's
// solid angle exactly; they keep the parent's winding.
void splitInFour(const std::array<BeamCorner, 3>& v, const TriangleContext& ctx, int childLevels, SplitChildren& out,
                 BeamTally& tally) {
  std::array<BeamCorner, 3> mid;  // mid[0] on edge 0-1, mid[1] on 1-2, mid[2] on 2-0
  for (int e = 0; e < 3; ++e) mid[e] = out.trace(normalized(v[e].direction + v[(e + 1) % 3].direction), ctx, tally);
  out.add(v[0], mid[0], mid[2], childLevels);
  out.add(mid[0], v[1], mid[1], childLevels);
  out.add(mid[2], mid[1], v[2], childLevels);
  out.add(mid[0], mid[1], mid[2], childLevels);
}

// Bisects the great-circle arc from -> to `steps` times for where the path set changes: `inside`
// is the last point found with from's path set, `outside` the first without, 2^-steps of the arc
// apart.
void bisectArc(const BeamCorner& from, const BeamCorner& to, int steps, const TriangleContext& ctx,
               const BranchFilter& filter, SplitChildren& out, BeamTally& tally, BeamCorner& inside,
               BeamCorner& outside) {
  inside = from;
  outside = to;
  for (int s = 0; s < steps; ++s) {
    const BeamCorner mid = out.trace(normalized(inside.direction + outside.direction), ctx, tally);
    (samePathSet(*mid.paths, *from.paths, filter) ? inside : outside) = mid;
  }
}

// The edge-refinement level given to the two slivers of clipAtBoundary: leaves whose incoherent
// power is reported as lost instead of going along their corner rays (depositIncoherentRays). A
// sliver is 2^-boundary_bisections of an edge wide, so its power is negligible, but a ray would
// put all of it in the voxels along one line at the outline (measured on the planar-mirror
// property test at level 0: outline voxels 1.05e-3 -> 3.3e-3 of the local irradiance).
constexpr int kSliver = -1;

// Boundary clipping: one path boundary crosses the triangle and cuts off corner `odd` (a). Both
// edges from a are bisected for the crossing, and the triangle is split along the chords into
// a's side (a, p_in, q_in), the far side (p_out, b, c), (p_out, c, q_out), and the gap between
// them, two slivers 2^-steps of an edge wide that stay unrefined leaves (their incoherent power
// is counted as lost there). The five tile the parent exactly (every new vertex is on a
// great-circle edge), keep its winding, and follow the boundary to second order (what the chord
// misses is its sagitta), where splitting in four only halves the lost strip per level. Cost:
// 2 * steps rays and 3 children with beams, against about 3 * (2^(k+1) - 1) rays and 2k + 2
// children with beams for k levels of splitting in four.
void clipAtBoundary(const std::array<BeamCorner, 3>& v, int odd, int steps, const TriangleContext& ctx,
                    const BranchFilter& filter, int childLevels, SplitChildren& out, BeamTally& tally) {
  const BeamCorner& a = v[odd];
  const BeamCorner& b = v[(odd + 1) % 3];
  const BeamCorner& c = v[(odd + 2) % 3];
  BeamCorner pIn, pOut, qIn, qOut;
  bisectArc(a, b, steps, ctx, filter, out, tally, pIn, pOut);
  bisectArc(a, c, steps, ctx, filter, out, tally, qIn, qOut);
  out.add(a, pIn, qIn, childLevels);
  out.add(pOut, b, c, childLevels);
  out.add(pOut, c, qOut, childLevels);
  out.add(pIn, pOut, qOut, kSliver);
  out.add(pIn, qOut, qIn, kSliver);
}

// The incoherent remainder of a leaf triangle: each corner's sections that no beam of the triangle
// carries (its paths that another corner lacks, past the prefix they share with a beam) go along
// that corner's own ray with a third of the triangle's power, by exact track length
// (track_length.h), like three photons: the power is kept, only its shape inside the triangle is
// lost, which matters little for the weak branches left incoherent. (Not used for the slivers of
// clipAtBoundary, kSliver, whose power is reported as lost.)
void depositIncoherentRays(const std::array<BeamCorner, 3>& v, const MergedSections& coherent, const TriangleContext& ctx,
                           const BranchFilter& filter, double solidAngle, GridAccumulator& acc, BeamTally& tally) {
  if (filter.coarse) return;
  const Rgb iOmegaThird = ctx.intensity * (solidAngle / 3.0);
  std::vector<std::vector<uint32_t>> done;
  for (int r = 0; r < 3; ++r) {
    done.clear();
    for (const LightPath& p : *v[r].paths) {
      if (findPath(*v[(r + 1) % 3].paths, p) && findPath(*v[(r + 2) % 3].paths, p)) continue;
      const bool terminalDiffuse = p.terminal() == PathEvent::DiffuseReceiver;
      for (size_t k = 0; k + 1 < p.nodes.size(); ++k) {
        if (!filter.rasterizes(p, k)) continue;
        std::vector<uint32_t> prefix(p.objectPath.begin(), p.objectPath.begin() + k + 1);
        if (findSection(coherent, prefix) || std::find(done.begin(), done.end(), prefix) != done.end()) continue;
        const PathNode& from = p.nodes[k];
        const PathNode& to = p.nodes[k + 1];
        const Vec3 end = terminalDiffuse && k + 2 == p.nodes.size()
                             ? to.position + from.direction * extensionAlongRay(ctx.extension, p.receiverCosine)
                             : to.position;
        const Rgb phi(iOmegaThird.x() * from.throughput.x(), iOmegaThird.y() * from.throughput.y(),
                      iOmegaThird.z() * from.throughput.z());
        depositTrackLength(from.position, end, phi, ctx.grid, acc, tally.raster);
        tally.trackLengthPower += meanComponent(phi) * segmentLengthInBox(from.position, end, ctx.grid.worldBox);
        done.push_back(std::move(prefix));
      }
    }
  }
}

// The beams of one light-image triangle: each object path its three rays share (paper
// section 2), as far as `filter` gives it to this triangle.
//
// Edge refinement (beyond paper 5.2): a triangle whose rays disagree on the object path is cut
// with fresh supporting rays into children that tile its solid angle exactly, and they are
// refined again, up to `edgeLevels` times; what is still incoherent then is dropped and reported.
// Where one boundary cuts off one corner (a silhouette, the common case) it is clipped along the
// boundary (clipAtBoundary): the chord follows the boundary to second order, and only a sliver
// 2^-edgeLevels of an edge wide is dropped. Elsewhere it is split into four (splitInFour), which
// halves the dropped solid angle per level. Measured with 3 edge levels, splitting in four
// everywhere -> clipping (and the bare shared edges of coarse fans, addCoarseFan): glass sphere
// 32 + 4 levels 142,366 -> 82,540 beams at 1.56% -> 1.70% relative L1 (more of the
// grazing-reflection sliver is kept, not all of it placed right; bisecting 6 times instead of 3
// keeps more of it and is no better), 32 + 5 levels 368,078 -> 243,536 beams at 0.57% -> 0.63%;
// ring (defaults, no fans) 204,473 -> 132,640 beams at 0.77% -> 0.73% (0.55% at 6 bisections).
//
// Every power figure (beam power, incoherent and cut power) is taken at the leaves of that
// subtree, as if each leaf were rasterized alone. The sections are merged upward instead: a
// section coherent at every leaf under a node is rasterized once over that node's triangle with
// the leaves' summed power, so only the paths that change along the silhouette are cut into the
// small triangles (a glass sphere's refracted beams beside its reflected ones' boundary keep one
// beam, not one per leaf). Returns the sections coherent over the whole triangle; the caller
// rasterizes them.
MergedBeams refineTriangle(const std::array<BeamCorner, 3>& v, const TriangleContext& ctx, int edgeLevels,
                              const BranchFilter& filter, GridAccumulator& acc, BeamTally& tally) {
  const double solidAngle = sphericalTriangleSolidAngle(v[0].direction, v[1].direction, v[2].direction);
  const double iOmegaMean = meanComponent(ctx.intensity * solidAngle);
  auto power = [&](const LightPath& p) { return iOmegaMean * meanComponent(p.nodes.back().throughput); };

  // A vertex's path that another vertex lacks cannot form a beam (paper 5.2): its third of the
  // triangle's power is lost unless edge refinement recovers it. Only the paths this triangle
  // owns count (a claimed weak branch belongs to its cell's coarse fan, and is coherent there).
  double incoherentThroughput = 0.0;
  for (int r = 0; r < 3; ++r)
    for (const LightPath& p : *v[r].paths)
      if (filter.owns(p) && (!findPath(*v[(r + 1) % 3].paths, p) || !findPath(*v[(r + 2) % 3].paths, p)))
        incoherentThroughput += meanComponent(p.nodes.back().throughput);
  MergedBeams merged;
  if (edgeLevels > 0 && incoherentThroughput / 3.0 >= kEdgeRefineMinThroughput) {
    SplitChildren split;
    const int odd = oddCorner(v, filter);
    if (odd >= 0)
      clipAtBoundary(v, odd, std::max(edgeLevels, ctx.boundaryBisections), ctx, filter, edgeLevels - 1, split, tally);
    else
      splitInFour(v, ctx, edgeLevels - 1, split, tally);
    const size_t n = split.children.size();
    std::vector<MergedBeams> below(n);
    for (size_t c = 0; c < n; ++c)
      below[c] = refineTriangle(split.children[c], ctx, split.levels[c], filter, acc, tally);
    auto has = [](const std::vector<std::vector<uint32_t>>& list, const std::vector<uint32_t>& q) {
      return std::find(list.begin(), list.end(), q) != list.end();
    };
    for (const MergedSection& m : below[0].sections) {
      Rgb sum = m.power;
      bool everywhere = true;
      for (size_t c = 1; c < n && everywhere; ++c) {
        const MergedSection* mc = findSection(below[c].sections, m.prefix);
        if (mc) sum += mc->power;
        else everywhere = false;
      }
      if (everywhere) merged.sections.push_back({m.prefix, sum});
    }
    for (const auto& q : below[0].beams) {
      bool everywhere = true;
      for (size_t c = 1; c < n && everywhere; ++c) everywhere = has(below[c].beams, q);
      if (everywhere) merged.beams.push_back(q);
    }
    for (size_t c = 0; c < n; ++c) {
      for (const MergedSection& m : below[c].sections)
        if (!findSection(merged.sections, m.prefix)) rasterizeMergedSection(split.children[c], m, ctx, acc, tally);
      for (const auto& q : below[c].beams)
        if (!has(merged.beams, q)) {
          ++tally.beams;
          if (filter.coarse) ++tally.coarseBeams;
        }
    }
    return merged;
  }
  tally.incoherentPower += iOmegaMean * incoherentThroughput / 3.0;
  tally.incoherentPerLight[ctx.light] += iOmegaMean * incoherentThroughput / 3.0;

  // A leaf. The paths of one ray form a tree: paths that share an object-path prefix share its
  // sections (the chord inside a glass sphere is the prefix of both the refract-out and the
  // reflect-inside paths); each section is listed once.
  for (const LightPath& a : *v[0].paths) {
    const LightPath* b = findPath(*v[1].paths, a);
    const LightPath* c = b ? findPath(*v[2].paths, a) : nullptr;
    if (!c) continue;
    // A path of a claimed weak branch still has its sections before the branch rasterized by the
    // leaf triangles. Its power is counted here too, on the leaves, where every other path of the
    // same rays is counted (the coarse fan counts none, and carries the leaves' power).
    const bool owned = filter.owns(a);
    if (filter.coarse && !owned) continue;
    const std::array<const LightPath*, 3> rays = {&a, b, c};
    const size_t nodeCount = a.nodes.size();
    const size_t lastKept = lastSectionAboveCutoff(rays, iOmegaMean, ctx.cutoffFluxDensity, a.terminal() == PathEvent::Escape);
    if (!filter.coarse) tally.specularPower += (power(a) + power(*b) + power(*c)) / 3.0;
    if (owned) {
      merged.beams.emplace_back(a.objectPath.begin(), a.objectPath.end() - 1);
      if (lastKept + 2 < nodeCount || lastKept == size_t(-1)) {
        ++tally.cutBeams;
        tally.cutPower += (power(a) + power(*b) + power(*c)) / 3.0;
      }
    }
    for (size_t k = 0; k + 1 < nodeCount; ++k) {
      if (lastKept == size_t(-1) || k > lastKept) break;
      if (!filter.rasterizes(a, k)) continue;
      std::vector<uint32_t> prefix(a.objectPath.begin(), a.objectPath.begin() + k + 1);
      if (findSection(merged.sections, prefix)) continue;
      const Rgb scale = filter.coarse ? filter.scale(prefix) : Rgb(1.0);
      merged.sections.push_back({std::move(prefix), (a.nodes[k].throughput + b->nodes[k].throughput + c->nodes[k].throughput) *
                                               (solidAngle / 3.0) * scale});
    }
  }
  if (incoherentThroughput > 0.0 && edgeLevels != kSliver)
    depositIncoherentRays(v, merged.sections, ctx, filter, solidAngle, acc, tally);
  else if (incoherentThroughput > 0.0) {
    tally.lostPower += iOmegaMean * incoherentThroughput / 3.0;
  }
  return merged;
}

// Rasterizes every beam of one light-image triangle (refineTriangle).
void rasterizeTriangle(const std::array<BeamCorner, 3>& v, const TriangleContext& ctx, int edgeLevels,
                       const BranchFilter& filter, GridAccumulator& acc, BeamTally& tally) {
  const MergedBeams merged = refineTriangle(v, ctx, edgeLevels, filter, acc, tally);
  for (const MergedSection& m : merged.sections) rasterizeMergedSection(v, m, ctx, acc, tally);
  tally.beams += merged.beams.size();
  if (filter.coarse) tally.coarseBeams += merged.beams.size();
}

// Deterministic parallel rasterization: tbb::parallel_deterministic_reduce with a fixed grain
// splits and joins the same way for any thread count, so the float sums, and the grids, are
// bit-identical across runs and thread counts.
struct RasterBody {
  const std::vector<LightImage>& images;
  const std::vector<std::array<uint32_t, 2>>& tasks;  // (light, triangle)
  const Scene& scene;
  const RayTracer& tracer;
  const PathTraceSettings& trace;
  const RasterGrid& grid;
  double extension;
  double cutoffFluxDensity;
  Progress& progress;
  GridAccumulator acc;
  BeamTally tally;

  RasterBody(const std::vector<LightImage>& i, const std::vector<std::array<uint32_t, 2>>& t, const Scene& s,
             const RayTracer& rt, const PathTraceSettings& ts, const RasterGrid& g, double e, double cutoff,
             Progress& p)
      : images(i), tasks(t), scene(s), tracer(rt), trace(ts), grid(g), extension(e), cutoffFluxDensity(cutoff),
        progress(p), acc(g.band) {
    tally.incoherentPerLight.assign(s.lights.size(), 0.0);
  }
  RasterBody(RasterBody& o, tbb::split)
      : images(o.images), tasks(o.tasks), scene(o.scene), tracer(o.tracer), trace(o.trace), grid(o.grid),
        extension(o.extension), cutoffFluxDensity(o.cutoffFluxDensity),
        progress(o.progress), acc(o.grid.band) {
    tally.incoherentPerLight.assign(scene.lights.size(), 0.0);
  }
  void operator()(const tbb::blocked_range<size_t>& r) {
    checkWorkingSet(scene.bake.memoryLimitGiB, "rasterizing");
    for (size_t t = r.begin(); t != r.end(); ++t) {
      const LightImage& image = images[tasks[t][0]];
      const LightImageTriangle& tri = image.triangles[tasks[t][1]];
      const int light = int(tasks[t][0]);
      const TriangleContext ctx{tracer, trace, scene.lights[light].position, light, scene.lights[light].intensityRgb(),
                                grid, extension, scene.bake.edgeRefineLevels, scene.bake.boundaryBisections,
                                cutoffFluxDensity};
      std::array<BeamCorner, 3> corners;
      for (int r = 0; r < 3; ++r) {
        const LightImageVertex& vertex = image.vertices[tri.vertex[r]];
        corners[r] = {vertex.direction, &vertex.paths};
      }
      const BranchFilter filter{tri.branches >= 0 ? &image.branchSets[size_t(tri.branches)] : nullptr, tri.coarse,
                                tri.coarse ? &image.branchScales[size_t(tri.branches)] : nullptr};
      // A coarse fan's branches are coherent over its cell: nothing to edge-refine.
      rasterizeTriangle(corners, ctx, tri.coarse ? 0 : ctx.edgeLevels, filter, acc, tally);
    }
    progress.advance(r.size());
  }
  void join(RasterBody& o) {
    openvdb::tools::compSum(*acc.fluence, *o.acc.fluence);
    openvdb::tools::compSum(*acc.fluenceRgb, *o.acc.fluenceRgb);
    openvdb::tools::compSum(*acc.flux, *o.acc.flux);
    if (grid.modelErrorGrid) openvdb::tools::compSum(*acc.modelError, *o.acc.modelError);
    tally.beams += o.tally.beams;
    tally.coarseBeams += o.tally.coarseBeams;
    tally.sections += o.tally.sections;
    tally.edgeRays += o.tally.edgeRays;
    tally.cutBeams += o.tally.cutBeams;
    tally.cutPower += o.tally.cutPower;
    tally.specularPower += o.tally.specularPower;
    tally.incoherentPower += o.tally.incoherentPower;
    tally.lostPower += o.tally.lostPower;
    tally.trackLengthPower += o.tally.trackLengthPower;
    for (size_t l = 0; l < tally.incoherentPerLight.size(); ++l) tally.incoherentPerLight[l] += o.tally.incoherentPerLight[l];
    tally.raster.voxelSamples += o.tally.raster.voxelSamples;
    tally.raster.degenerateSections += o.tally.raster.degenerateSections;
    tally.raster.nonFiniteSamples += o.tally.raster.nonFiniteSamples;
  }
};

}  // namespace

BakeResult bakeCaustics(const Scene& scene, const RayTracer& tracer, const BakeOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  std::unique_ptr<tbb::global_control> threadLimit;
  if (options.threads > 0)
    threadLimit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                        size_t(options.threads));
  const BakeSettings& settings = scene.bake;
  const double h = settings.voxelSize;
  const double extension = settings.receiverExtension * h;

  Bounds world = Bounds::none();
  world.grow(scene.geometryBounds());
  for (const PointLight& l : scene.lights) world.grow(l.position);
  if (!settings.autoBounds) world.grow(settings.bounds);
  PathTraceSettings traceSettings;
  traceSettings.maxSpecularEvents = settings.maxSpecularEvents;
  traceSettings.escapeDistance = 2.0 * std::max(1e-300, (world.max - world.min).length());

  // Explicit bounds are checked before any work is done.
  if (!settings.autoBounds) indexBoundsThatFit(settings.bounds, h, settings.memoryLimitGiB, scene.sourcePath + ": /bake/bounds");

  // 1. The adaptive light image of every light: vertex rays traced once and cached.
  RefinementSettings refine;
  refine.baseResolution = settings.lightImageResolution;
  refine.maxLevel = settings.lightImageMaxLevel;
  refine.maxAngleRadians = settings.refineAngleDegrees * M_PI / 180.0;
  refine.maxFluxRatio = settings.refineFluxRatio;
  refine.maxFluxVariation = settings.refineFluxVariation;
  refine.maxBeamWidth = settings.maxBeamWidthVoxels * h;
  refine.minBeamWidth = settings.minBeamWidthVoxels * h;
  refine.tolerance = settings.tolerance;
  refine.weakBranchThroughput = settings.weakBranchThroughput;
  refine.pathThroughput = settings.refinePathThroughput;
  refine.memoryLimitGiB = settings.memoryLimitGiB;
  checkLightImagesFit(scene, tracer, refine, traceSettings, settings.memoryLimitGiB);  // before any tracing
  std::vector<LightImage> images;
  {
    Progress progress("caustic-bake: light image", uint64_t(scene.lights.size()) * 6, !options.quiet);
    for (const PointLight& light : scene.lights)
      images.push_back(buildLightImage(scene, tracer, light.position, refine, traceSettings, &progress));
  }

  // 2. Grid bounds, and refusal of grids that cannot fit.
  Bounds bounds = settings.autoBounds ? beamBounds(images, extension) : settings.bounds;
  if (settings.autoBounds)  // flat or point bounds become a slab or box of voxels
    bounds = bounds.hasPoints() ? Bounds{bounds.min - Vec3(2.0 * h), bounds.max + Vec3(2.0 * h)} : Bounds{};
  BakeResult result;
  result.stats.voxelSize = h;
  result.stats.tolerance = settings.tolerance;
  result.stats.gridBounds = bounds;
  RasterGrid grid;
  grid.voxelSize = h;
  grid.model = settings.fluxModel;
  grid.modelErrorGrid = options.modelErrorGrid;
  if (!bounds.empty()) {
    grid.indexBounds = indexBoundsThatFit(bounds, h, settings.memoryLimitGiB,
                                          scene.sourcePath + (settings.autoBounds ? ": /bake/bounds (auto)" : ": /bake/bounds"));
    grid.worldBox = voxelCoverage(grid.indexBounds, h);
  }

  // 3. Rasterize the beams of every light-image triangle, without locks (see RasterBody).
  std::vector<std::array<uint32_t, 2>> tasks;
  for (size_t l = 0; l < images.size(); ++l)
    for (size_t t = 0; t < images[l].triangles.size(); ++t) tasks.push_back({uint32_t(l), uint32_t(t)});
  for (const PointLight& l : scene.lights) result.stats.emittedPowerW += 4.0 * M_PI * meanComponent(l.intensityRgb());

  // Narrow band: without participating media only the voxels around diffuse receivers are used.
  openvdb::MaskGrid::Ptr band;
  if (settings.narrowBandVoxels > 0.0 && !grid.indexBounds.empty()) {
    band = receiverBandMask(scene, h, settings.narrowBandVoxels, grid.indexBounds);
    grid.band = band.get();
    grid.bandBounds = band->evalActiveVoxelBoundingBox();
    result.stats.bandVoxels = band->activeVoxelCount();
  }
  // Flux density cutoff (paper 5.2), relative to the scene's peak node flux density.
  double cutoffFluxDensity = 0.0;
  if (settings.fluxCutoff > 0.0) {
    auto corners = [&](size_t t) {
      const LightImage& image = images[tasks[t][0]];
      const LightImageTriangle& tri = image.triangles[tasks[t][1]];
      std::array<BeamCorner, 3> c;
      for (int r = 0; r < 3; ++r) c[r] = {image.vertices[tri.vertex[r]].direction, &image.vertices[tri.vertex[r]].paths};
      return c;
    };
    const double peak = tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, tasks.size()), 0.0,
        [&](const tbb::blocked_range<size_t>& r, double m) {
          for (size_t t = r.begin(); t != r.end(); ++t)  // coarse fans hold weak branches only
            if (!images[tasks[t][0]].triangles[tasks[t][1]].coarse)
              m = std::max(m, peakNodeFluxDensity(corners(t), scene.lights[tasks[t][0]].intensityRgb()));
          return m;
        },
        [](double a, double b) { return std::max(a, b); });
    cutoffFluxDensity = settings.fluxCutoff * peak;
  }
  Progress progress("caustic-bake: rasterizing", tasks.size(), !options.quiet && !grid.indexBounds.empty());
  RasterBody body(images, tasks, scene, tracer, traceSettings, grid, extension, cutoffFluxDensity, progress);
  if (!grid.indexBounds.empty()) {
    // A fixed number of chunks (not per thread): each chunk's grids cost a tree allocation, and
    // the split tree must not depend on the thread count.
    const size_t grain = std::max<size_t>(1, (tasks.size() + kRasterChunks - 1) / kRasterChunks);
    tbb::parallel_deterministic_reduce(tbb::blocked_range<size_t>(0, tasks.size(), grain), body,
                                       tbb::simple_partitioner());
  }
  result.fluence = body.acc.fluence;
  result.fluenceRgb = body.acc.fluenceRgb;
  result.flux = body.acc.flux;
  if (options.modelErrorGrid) result.modelError = body.acc.modelError;
  result.stats.beams = body.tally.beams;
  result.stats.coarseBeams = body.tally.coarseBeams;
  result.stats.sections = body.tally.sections;
  result.stats.edgeRays = body.tally.edgeRays;
  result.stats.cutBeams = body.tally.cutBeams;
  result.stats.cutPowerW = body.tally.cutPower;
  result.stats.cutoffFluxDensity = cutoffFluxDensity;
  result.stats.voxelSamples = body.tally.raster.voxelSamples;
  result.stats.degenerateSections = body.tally.raster.degenerateSections;
  result.stats.nonFiniteSamples = body.tally.raster.nonFiniteSamples;
  result.stats.specularPowerW = body.tally.specularPower;
  result.stats.incoherentPowerW = body.tally.incoherentPower;
  result.stats.lostPowerW = body.tally.lostPower;
  result.stats.trackLengthPowerWm = body.tally.trackLengthPower;
  for (const LightImage& image : images) {
    result.stats.vertexRays += image.vertices.size();
    result.stats.lightImageTriangles += image.triangles.size() - image.coarseTriangles;
    result.stats.coarseTriangles += image.coarseTriangles;
    result.stats.cappedLeaves += image.cappedLeaves;
    result.stats.toleranceCappedLeaves += image.toleranceCappedLeaves;
    if (result.stats.leavesPerLevel.size() < image.leavesPerLevel.size())
      result.stats.leavesPerLevel.resize(image.leavesPerLevel.size(), 0);
    for (size_t k = 0; k < image.leavesPerLevel.size(); ++k) result.stats.leavesPerLevel[k] += image.leavesPerLevel[k];
  }
  result.stats.incoherentPowerPerLightW = body.tally.incoherentPerLight;
  if (!options.lightImagePicture.empty())
    for (size_t l = 0; l < images.size(); ++l) {
      std::string path = options.lightImagePicture;
      if (images.size() > 1) {
        const auto dot = path.rfind('.');
        path = path.substr(0, dot) + "_light" + std::to_string(l) + (dot == std::string::npos ? "" : path.substr(dot));
      }
      writeLightImagePicture(images[l], path);
    }

  const auto transform = openvdb::math::Transform::createLinearTransform(h);
  result.fluence->setTransform(transform);
  result.fluenceRgb->setTransform(transform);
  result.flux->setTransform(transform);
  if (result.modelError) result.modelError->setTransform(transform);
  result.stats.activeVoxels = result.fluence->activeVoxelCount();
  result.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  result.stats.peakRssBytes = peakResidentBytes();
  return result;
}

}  // namespace caustic::bake
