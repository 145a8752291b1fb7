// The beams of one light-image triangle, edge refinement and merged sections; see
// triangle_beams.h.
#include "triangle_beams.h"

#include "flux_cutoff.h"
#include "light_image.h"
#include "prefix_lookup.h"

#include <algorithm>
#include <cmath>
#include <memory>

namespace caustic::bake {
namespace {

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
  // Deposited already, as the sub-beams of its throughput quadrature (throughput_quadrature.h):
  // never merged upward nor rasterized again; still coherent for the incoherent rays.
  bool subBeams = false;
};
using MergedSections = std::vector<MergedSection>;

// What a subtree hands up: its coherent sections, and its beams (the terminal-section prefixes
// of the paths coherent at every leaf, cut short or not), merged the same way and counted where
// they stop merging.
struct MergedBeams {
  MergedSections sections;
  std::vector<std::vector<uint32_t>> beams;
};

// The three corners' trees of a triangle, searched by hash (prefix_lookup.h).
struct CornerPaths {
  explicit CornerPaths(const std::array<BeamCorner, 3>& v) : p{PathLookup(*v[0].paths), PathLookup(*v[1].paths), PathLookup(*v[2].paths)} {}
  std::array<PathLookup, 3> p;
  const PathLookup& operator[](int r) const { return p[size_t(r)]; }
};

const std::vector<uint32_t>& sectionCodes(const MergedSection& m) { return m.prefix; }
const std::vector<uint32_t>& sectionPointerCodes(const MergedSection* m) { return m->prefix; }
const std::vector<uint32_t>& beamCodes(const std::vector<uint32_t>& b) { return b; }
using SectionList = PrefixList<MergedSection, decltype(&sectionCodes)>;
using SectionPointerList = PrefixList<const MergedSection*, decltype(&sectionPointerCodes)>;
using BeamList = PrefixList<std::vector<uint32_t>, decltype(&beamCodes)>;

// The fraction of the spectrum wavelength sample w stands for alone (1 for w = -1, no dispersion):
// what a dispersed path's power counts in the tallies and criteria, where each sample's path
// carries the whole throughput and its colour map makes it a part.
double spectralShare(const TriangleContext& ctx, int w) {
  if (w < 0 || !ctx.dispersion) return 1.0;
  const std::vector<double>& nm = ctx.dispersion->wavelengthsNm;
  const auto [lo, hi] = sampleCell(nm, w);
  return (hi - lo) / (nm.back() - nm.front());
}

// The emission of a dispersed path's throughput t for the wavelengths sample w stands for alone,
// per unit of the light-image measure.
Rgb spectralEmission(const TriangleContext& ctx, int w, const Rgb& t) {
  const auto [lo, hi] = sampleCell(ctx.dispersion->wavelengthsNm, w);
  return ctx.dispersion->response.between(lo, hi).apply(t) * ctx.dispersion->lightScale;
}

// One merged section over triangle v, ready to deposit: its geometry (section_raster.h) with the
// throughputs scaled so that it carries exactly the power summed over the leaves (which keeps
// the power budget of every leaf: the sum over its paths never exceeds what the light sends into
// it), and, where it ends on a diffuse receiver, its footprint there for lightmaps.
struct BuiltSection {
  Section section;     // section.h; its emission and attenuation tables are set when it is deposited
  double omega = 0.0;  // the light-image triangle's measure
};

// Whether every corner of triangle v has the section named by `prefix` (what building it needs).
bool coherentOver(const CornerPaths& corners, const std::vector<uint32_t>& prefix) {
  for (int r = 0; r < 3; ++r)
    if (!corners[r].withSection(prefix)) return false;
  return true;
}

bool buildMergedSection(const std::array<BeamCorner, 3>& v, const CornerPaths& corners, const MergedSection& m,
                        const TriangleContext& ctx, BuiltSection& out) {
  std::array<const LightPath*, 3> rays;
  for (int r = 0; r < 3; ++r)
    if (!(rays[r] = corners[r].withSection(m.prefix))) return false;  // present at every leaf corner
  const size_t k = m.prefix.size() - 1;
  out.omega = ctx.emitter.measure(v[0].coordinate, v[1].coordinate, v[2].coordinate);
  const Rgb mean = (rays[0]->nodes[k].throughput + rays[1]->nodes[k].throughput + rays[2]->nodes[k].throughput) / 3.0;
  Rgb scale(0.0);
  for (int c = 0; c < 3; ++c) scale[c] = out.omega * mean[c] > 0.0 ? m.power[c] / (out.omega * mean[c]) : 0.0;
  const LightPath& a = *rays[0];
  Section& s = out.section;
  SectionGeometry& sec = s.geometry;
  s.endsOnReceiver = k + 2 == a.nodes.size() && a.terminal() == PathEvent::DiffuseReceiver;
  s.branchThroughput = 0.0;
  for (int r = 0; r < 3; ++r) {
    const PathNode& from = rays[r]->nodes[k];
    const PathNode& to = rays[r]->nodes[k + 1];
    s.branchThroughput = std::max(s.branchThroughput, meanComponent(criterionThroughput(*rays[r], k)));
    sec.start[r] = from.position;
    sec.end[r] = s.endsOnReceiver ? to.position + from.direction * extensionAlongRay(ctx.extension, rays[r]->receiverCosine)
                                  : to.position;
    sec.throughput[r] = from.throughput * scale;
    sec.fluxFactor[r] = from.fluxFactor;
    sec.curvatureTrace[r] = from.curvatureTrace;
    sec.curvatureDet[r] = from.curvatureDet;
    s.footprint.primitives[size_t(r)] = rays[r]->receiverPrimitive;
    s.footprint.hits[size_t(r)] = to.position;
    s.footprint.arriving[size_t(r)] = to.throughput * scale;
  }
  s.footprint.shape = codeShape(a.objectPath.back());
  sec.intensity = ctx.intensity;
  s.region = nodeRegion(ctx.tracer.scene(), a, k);
  sec.extinction = s.region.extinction();
  return true;
}

// Hands a built section with emission `emission` (W/sr or W/m^2 per channel) to the sinks, with
// its optical-depth tables in a heterogeneous region.
void depositSection(BuiltSection& b, const Rgb& emission, const TriangleContext& ctx, BeamTally& tally) {
  Section& s = b.section;
  SectionGeometry& sec = s.geometry;
  sec.intensity = emission;
  // A heterogeneous region: each ray's optical depth along the section, tabulated.
  thread_local std::array<OpticalDepthTable, 3> depthTables;
  sec.depth = nullptr;
  if (s.region.density && s.region.attenuates()) {
    for (int r = 0; r < 3; ++r) {
      const Vec3 d = sec.end[r] - sec.start[r];
      const double len = d.length();
      s.region.density->tabulate(sec.start[r], d / len, len, s.region.densityStep, depthTables[size_t(r)]);
    }
    sec.depth = &depthTables;
  }
  s.iOmega = emission * b.omega;
  ctx.sink.add(s);
  ++tally.sections;
}

// Deposits one merged section over triangle v.
void rasterizeMergedSection(const std::array<BeamCorner, 3>& v, const CornerPaths& corners, const MergedSection& m,
                            const TriangleContext& ctx, BeamTally& tally) {
  BuiltSection b;
  if (!buildMergedSection(v, corners, m, ctx, b)) return;
  depositSection(b, ctx.intensity, ctx, tally);
}

// Sub-beams of a dispersed section pair are at most this far apart (voxels) at their ends: the
// wavelengths' flux is spread over the voxels between two samples' sections in steps a box
// filter of one voxel cannot resolve, so a rainbow is smooth, not a row of stripes.
constexpr double kSubBeamSpacingVoxels = 1.0;
constexpr int kMaxSubBeams = 64;

// The material of the dielectric where a dispersed prefix split into wavelengths.
const Material* splitMaterial(const Scene& scene, const std::vector<uint32_t>& prefix) {
  for (uint32_t c : prefix)
    if (codeWavelength(c) >= 0 && codeShape(c) >= 0) return &scene.materialOf(codeShape(c));
  return nullptr;
}

// Deposits section b for the wavelengths [lo, hi], colour-mapped (spectral_response.h).
void depositSpectral(BuiltSection b, double lo, double hi, const TriangleContext& ctx, BeamTally& tally) {
  if (!(hi > lo)) return;
  const ColourMap map = ctx.dispersion->response.between(lo, hi);
  // Wavelengths the light does not emit (between the lines of a line spectrum) carry nothing:
  // their sub-beams would only make voxels active at zero.
  if (map.weight == Rgb(0.0)) return;
  for (int r = 0; r < 3; ++r) {
    b.section.geometry.throughput[r] = map.apply(b.section.geometry.throughput[r]);
    b.section.footprint.arriving[size_t(r)] = map.apply(b.section.footprint.arriving[size_t(r)]);
  }
  // Nor do they where the sample's throughput holds none of the map's channels.
  const std::array<Rgb, 3>& t = b.section.geometry.throughput;
  if (t[0] == Rgb(0.0) && t[1] == Rgb(0.0) && t[2] == Rgb(0.0)) return;
  depositSection(b, Rgb(ctx.dispersion->lightScale), ctx, tally);
}

// The dispersed sections of one triangle (issue 14, beyond paper 4.3: Shinya's dispersion image
// solid, wavelength as one more beam parameter). Sample w's section and sample w + 1's, where
// both are coherent over the triangle, bound a beam over (light-image point, wavelength): the
// wavelengths between them are deposited by sub-beams interpolated linearly between the two
// sections (positions, throughputs, wavefronts) over intervals evenly spaced in the index, each
// with the colour map of its own wavelength interval and placed at the flux-weighted index of
// that interval (a narrow line lands at its own index, not at the interval's middle), as many as
// keep neighbouring sub-beams within kSubBeamSpacingVoxels. Where a neighbour is missing (a
// boundary between the two samples' paths: total internal reflection of some wavelengths, a
// silhouette), each sample deposits its own section for its half of the interval. Either way
// every wavelength of the range is deposited exactly once, so the colour maps add up to the
// light's colour.
void rasterizeSpectralSections(const std::array<BeamCorner, 3>& v, const CornerPaths& corners,
                               const std::vector<const MergedSection*>& list, const TriangleContext& ctx, BeamTally& tally) {
  const std::vector<double>& nm = ctx.dispersion->wavelengthsNm;
  const int count = int(nm.size());
  const SectionPointerList byPrefix(list, &sectionPointerCodes);
  auto find = [&](const std::vector<uint32_t>& prefix) -> const MergedSection* {
    const MergedSection* const* m = byPrefix.find(prefix);
    return m ? *m : nullptr;
  };
  for (const MergedSection* m : list) {
    const int w = prefixWavelength(m->prefix);
    BuiltSection a;
    if (!buildMergedSection(v, corners, *m, ctx, a)) continue;
    // The half-interval below, unless sample w - 1 pairs with this one there.
    if (w > 0) {
      const MergedSection* below = ctx.dispersion->spreadWavelengths ? find(withWavelength(m->prefix, w - 1)) : nullptr;
      if (!below || !coherentOver(corners, below->prefix)) depositSpectral(a, 0.5 * (nm[size_t(w - 1)] + nm[size_t(w)]), nm[size_t(w)], ctx, tally);
    }
    if (w + 1 >= count) continue;
    const MergedSection* above = ctx.dispersion->spreadWavelengths ? find(withWavelength(m->prefix, w + 1)) : nullptr;
    BuiltSection b;
    if (!above || !buildMergedSection(v, corners, *above, ctx, b)) {
      depositSpectral(a, nm[size_t(w)], 0.5 * (nm[size_t(w)] + nm[size_t(w + 1)]), ctx, tally);
      continue;
    }
    double spread = 0.0;  // voxels, the farthest the two sections' corners are apart
    for (int r = 0; r < 3; ++r)
      spread = std::max({spread, (a.section.geometry.start[r] - b.section.geometry.start[r]).length(),
                         (a.section.geometry.end[r] - b.section.geometry.end[r]).length()});
    spread /= ctx.voxelSize;
    const int subBeams = std::clamp(int(std::ceil(spread / kSubBeamSpacingVoxels)), 1, kMaxSubBeams);
    // The sections move almost linearly with the index of the glass where the beam split (a
    // prism's deviation is linear in n to first order; n is far from linear in the wavelength:
    // Cauchy's 1/l^2): the sub-beams are interpolated, and spaced, evenly in that index, each
    // with the wavelengths whose index lies in its interval.
    const double l0 = nm[size_t(w)], l1 = nm[size_t(w + 1)];
    const Material* glass = splitMaterial(ctx.tracer.scene(), m->prefix);
    const double n0 = glass ? glass->iorAt(l0) : 0.0, n1 = glass ? glass->iorAt(l1) : 0.0;
    const bool byIndex = glass && std::abs(n1 - n0) > 1e-12;
    auto wavelengthAt = [&](double f) {  // the wavelength in [l0, l1] at fraction f of the index step
      if (f <= 0.0) return l0;
      if (f >= 1.0) return l1;
      if (!byIndex) return l0 + (l1 - l0) * f;
      const double target = n0 + (n1 - n0) * f;
      double a = l0, b = l1;  // n is monotone between neighbouring samples (normal dispersion)
      for (int it = 0; it < 36; ++it) {  // 2^-36 of the interval
        const double mid = 0.5 * (a + b);
        ((glass->iorAt(mid) - target) * (n1 - n0) < 0.0 ? a : b) = mid;
      }
      return 0.5 * (a + b);
    };
    auto fractionAt = [&](double nm) {  // where wavelength nm lies in the index step, 0..1
      return byIndex ? (glass->iorAt(nm) - n0) / (n1 - n0) : (nm - l0) / (l1 - l0);
    };
    double lo = l0;  // the sub-beam's wavelengths [lo, hi]
    for (int j = 0; j < subBeams; ++j) {
      const double hi = wavelengthAt(double(j + 1) / subBeams);
      // The sub-beam sits where its wavelengths' flux does (issue 31): the middle of its index
      // interval for a flat spectrum, a narrow line's own index where one falls inside it.
      const double f = std::clamp(ctx.dispersion->response.fluxWeightedMean(lo, hi, fractionAt), double(j) / subBeams,
                                  double(j + 1) / subBeams);
      // Its throughputs stay those of the interval's middle, as the samples' wavelength shares
      // were made for (a white light's sub-beams add up to white).
      const double fm = (j + 0.5) / subBeams;
      BuiltSection s = a;
      SectionGeometry& g = s.section.geometry;
      const SectionGeometry &ga = a.section.geometry, &gb = b.section.geometry;
      ReceiverFootprint& fp = s.section.footprint;
      const ReceiverFootprint &fa = a.section.footprint, &fb = b.section.footprint;
      // a + (b - a) f: where the two samples' sections coincide (glass that splits the rays but
      // does not disperse) every sub-beam is exactly on them, so equal deposits land in equal
      // voxels whatever f is (a + (b - a) f is a in every bit when b == a; a (1 - f) + b f is not).
      auto lerp = [f](const auto& x, const auto& y) { return x + (y - x) * f; };
      for (int r = 0; r < 3; ++r) {
        g.start[r] = lerp(ga.start[r], gb.start[r]);
        g.end[r] = lerp(ga.end[r], gb.end[r]);
        g.throughput[r] = ga.throughput[r] * (1.0 - fm) + gb.throughput[r] * fm;
        g.fluxFactor[r] = lerp(ga.fluxFactor[r], gb.fluxFactor[r]);
        g.curvatureTrace[r] = lerp(ga.curvatureTrace[r], gb.curvatureTrace[r]);
        g.curvatureDet[r] = lerp(ga.curvatureDet[r], gb.curvatureDet[r]);
        fp.hits[size_t(r)] = lerp(fa.hits[size_t(r)], fb.hits[size_t(r)]);
        fp.arriving[size_t(r)] = fa.arriving[size_t(r)] * (1.0 - fm) + fb.arriving[size_t(r)] * fm;
      }
      depositSpectral(s, lo, hi, ctx, tally);
      lo = hi;
    }
  }
}

// Rasterizes merged sections over triangle v: the wavelength-blind ones one by one, the dispersed
// ones together (rasterizeSpectralSections).
void rasterizeSections(const std::array<BeamCorner, 3>& v, const std::vector<const MergedSection*>& list,
                       const TriangleContext& ctx, BeamTally& tally) {
  const CornerPaths corners(v);
  bool spectral = false;
  for (const MergedSection* m : list) {
    if (ctx.dispersion && prefixWavelength(m->prefix) >= 0) spectral = true;
    else rasterizeMergedSection(v, corners, *m, ctx, tally);
  }
  if (!spectral) return;
  std::vector<const MergedSection*> dispersed;
  for (const MergedSection* m : list)
    if (prefixWavelength(m->prefix) >= 0) dispersed.push_back(m);
  rasterizeSpectralSections(v, corners, dispersed, ctx, tally);
}

// Whether two rays' trees hold the same owned object paths (the paths `filter` gives the
// triangle): rays on the same side of every path boundary.
bool samePathSet(const std::vector<LightPath>& x, const std::vector<LightPath>& y, const BranchFilter& filter) {
  const PathLookup inX(x), inY(y);
  for (const LightPath& p : x)
    if (filter.owns(p) && !inY.same(p)) return false;
  for (const LightPath& p : y)
    if (filter.owns(p) && !inX.same(p)) return false;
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
  BeamCorner trace(const Vec3& coordinate, const TriangleContext& ctx, BeamTally& tally) {
    traced.push_back(std::make_unique<std::vector<LightPath>>());
    ctx.emitter.trace(ctx.tracer, coordinate, ctx.trace, *traced.back());
    ++tally.edgeRays;
    return {coordinate, traced.back().get()};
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
  for (int e = 0; e < 3; ++e) mid[e] = out.trace(ctx.emitter.midpoint(v[e].coordinate, v[(e + 1) % 3].coordinate), ctx, tally);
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
    const BeamCorner mid = out.trace(ctx.emitter.midpoint(inside.coordinate, outside.coordinate), ctx, tally);
    (samePathSet(*mid.paths, *from.paths, filter) ? inside : outside) = mid;
  }
}

// The edge-refinement level given to the two slivers of clipAtBoundary: leaves whose incoherent
// power is reported as lost instead of going along their corner rays (depositIncoherentRays). A
// sliver is 2^-boundary_bisections of an edge wide, so its power is negligible, but a ray would
// put all of it in the voxels along one line at the outline, where the planar-mirror property
// test sees it (measurements: docs/design-measurements.md, "Boundary slivers").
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
void depositIncoherentRays(const std::array<BeamCorner, 3>& v, const CornerPaths& corners, const MergedSections& coherent,
                           const TriangleContext& ctx, const BranchFilter& filter, double solidAngle, BeamTally& tally) {
  if (filter.coarse) return;
  const Rgb iOmegaThird = ctx.intensity * (solidAngle / 3.0);
  const SectionList coherentSections(coherent, &sectionCodes);
  std::vector<std::vector<uint32_t>> done;  // this corner's prefixes deposited
  GrowingPrefixIndex doneIndex;
  auto isDone = [&](const std::vector<uint32_t>& prefix) {
    return doneIndex.contains(prefix, done.size(), [&](size_t i) -> const std::vector<uint32_t>& { return done[i]; });
  };
  auto markDone = [&](std::vector<uint32_t>&& prefix) { done.push_back(std::move(prefix)); };
  for (int r = 0; r < 3; ++r) {
    done.clear();
    doneIndex.clear();
    for (const LightPath& p : *v[r].paths) {
      if (corners[(r + 1) % 3].same(p) && corners[(r + 2) % 3].same(p)) continue;
      const bool terminalDiffuse = p.terminal() == PathEvent::DiffuseReceiver;
      for (size_t k = 0; k + 1 < p.nodes.size(); ++k) {
        if (!filter.rasterizes(p, k)) continue;
        std::vector<uint32_t> prefix(p.objectPath.begin(), p.objectPath.begin() + k + 1);
        if (coherentSections.find(prefix) || isDone(prefix)) continue;
        const PathNode& from = p.nodes[k];
        const PathNode& to = p.nodes[k + 1];
        RaySegment seg;
        seg.endsOnReceiver = terminalDiffuse && k + 2 == p.nodes.size();
        seg.from = from.position;
        seg.to = seg.endsOnReceiver ? to.position + from.direction * extensionAlongRay(ctx.extension, p.receiverCosine) : to.position;
        const int w = ctx.dispersion ? prefixWavelength(prefix) : -1;
        seg.power = w >= 0 ? spectralEmission(ctx, w, from.throughput) * (solidAngle / 3.0)
                           : iOmegaThird * from.throughput;
        if (w >= 0 && seg.power == Rgb(0.0)) {  // a wavelength the light does not emit: nothing to deposit
          markDone(std::move(prefix));
          continue;
        }
        thread_local OpticalDepthTable rayDepth;
        seg.region = nodeRegion(ctx.tracer.scene(), p, k);
        if (seg.region.density && seg.region.attenuates()) {
          const double len = (seg.to - seg.from).length();
          seg.region.density->tabulate(seg.from, (seg.to - seg.from) / len, len, seg.region.densityStep, rayDepth);
          seg.depth = &rayDepth;
        }
        seg.branchThroughput = meanComponent(criterionThroughput(p, k));
        if (seg.endsOnReceiver) {  // what arrives (attenuated in media)
          seg.receiverShape = codeShape(p.objectPath.back());
          seg.receiverPrimitive = p.receiverPrimitive;
          seg.hit = to.position;
          seg.arrivingPower = w >= 0 ? spectralEmission(ctx, w, to.throughput) * (solidAngle / 3.0) : iOmegaThird * to.throughput;
        }
        ctx.sink.add(seg);
        markDone(std::move(prefix));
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
// halves the dropped solid angle per level. Clipping, against splitting in four everywhere, makes
// far fewer beams at about the same error (measurements: docs/design-measurements.md, "Edge
// refinement by clipping").
//
// Every power figure (beam power, incoherent and cut power) is taken at the leaves of that
// subtree, as if each leaf were rasterized alone. The sections are merged upward instead: a
// section coherent at every leaf under a node is rasterized once over that node's triangle with
// the leaves' summed power, so only the paths that change along the silhouette are cut into the
// small triangles (a glass sphere's refracted beams beside its reflected ones' boundary keep one
// beam, not one per leaf). Returns the sections coherent over the whole triangle; the caller
// rasterizes them.
MergedBeams refineTriangle(const std::array<BeamCorner, 3>& v, const TriangleContext& ctx, int edgeLevels,
                           const BranchFilter& filter, double imageMeasure, BeamTally& tally) {
  const double solidAngle = ctx.emitter.measure(v[0].coordinate, v[1].coordinate, v[2].coordinate);
  const double iOmegaMean = meanComponent(ctx.intensity * solidAngle);
  // The power of a path's throughput t over the triangle (W). In dispersive scenes per channel
  // (the reflection shared by the wavelengths has a reflectance per channel, and the samples'
  // colour maps weigh channels differently), so that a split conserves the tallied power.
  auto powerOf = [&](const LightPath& p, const Rgb& t) {
    if (!ctx.dispersion) return iOmegaMean * meanComponent(t);
    const int w = prefixWavelength(p.objectPath);
    if (w >= 0) return solidAngle * meanComponent(spectralEmission(ctx, w, t));
    return solidAngle * meanComponent(ctx.intensity * t);
  };
  auto power = [&](const LightPath& p) { return powerOf(p, p.nodes.back().throughput); };

  // A vertex's path that another vertex lacks cannot form a beam (paper 5.2): its third of the
  // triangle's power is lost unless edge refinement recovers it. Only the paths this triangle
  // owns count (a claimed weak branch belongs to its cell's coarse fan, and is coherent there).
  double incoherentThroughput = 0.0, incoherentSpectral = 0.0;
  const CornerPaths corners(v);
  for (int r = 0; r < 3; ++r)
    for (const LightPath& p : *v[r].paths)
      if (filter.owns(p) && (!corners[(r + 1) % 3].same(p) || !corners[(r + 2) % 3].same(p))) {
        incoherentThroughput += meanComponent(criterionThroughputAtEnd(p)) *
                                (ctx.dispersion ? spectralShare(ctx, prefixWavelength(p.objectPath)) : 1.0);
        if (ctx.dispersion) incoherentSpectral += powerOf(p, criterionThroughputAtEnd(p));
      }
  // The incoherent power (W): a third of the triangle's for each such path.
  const double incoherentW = ctx.dispersion ? incoherentSpectral / 3.0 : iOmegaMean * incoherentThroughput / 3.0;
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
      below[c] = refineTriangle(split.children[c], ctx, split.levels[c], filter, imageMeasure, tally);
    std::vector<SectionList> sectionsBelow;
    std::vector<BeamList> beamsBelow;
    sectionsBelow.reserve(n), beamsBelow.reserve(n);
    for (size_t c = 0; c < n; ++c)
      sectionsBelow.emplace_back(below[c].sections, &sectionCodes), beamsBelow.emplace_back(below[c].beams, &beamCodes);
    for (const MergedSection& m : below[0].sections) {
      if (m.subBeams) continue;
      Rgb sum = m.power;
      bool everywhere = true;
      for (size_t c = 1; c < n && everywhere; ++c) {
        const MergedSection* mc = sectionsBelow[c].find(m.prefix);
        if (mc && !mc->subBeams) sum += mc->power;
        else everywhere = false;
      }
      if (everywhere) merged.sections.push_back({m.prefix, sum});
    }
    for (const auto& q : below[0].beams) {
      bool everywhere = true;
      for (size_t c = 1; c < n && everywhere; ++c) everywhere = beamsBelow[c].find(q) != nullptr;
      if (everywhere) merged.beams.push_back(q);
    }
    const SectionList mergedSections(merged.sections, &sectionCodes);
    const BeamList mergedBeams(merged.beams, &beamCodes);
    for (size_t c = 0; c < n; ++c) {
      if (!ctx.dispersion) {  // no dispersion: section by section, as always
        const CornerPaths childCorners(split.children[c]);
        for (const MergedSection& m : below[c].sections)
          if (!m.subBeams && !mergedSections.find(m.prefix)) rasterizeMergedSection(split.children[c], childCorners, m, ctx, tally);
      } else {
        std::vector<const MergedSection*> own;
        for (const MergedSection& m : below[c].sections)
          if (!m.subBeams && !mergedSections.find(m.prefix)) own.push_back(&m);
        rasterizeSections(split.children[c], own, ctx, tally);
      }
      for (const auto& q : below[c].beams)
        if (!mergedBeams.find(q)) {
          ++tally.beams;
          if (filter.coarse) ++tally.coarseBeams;
        }
    }
    return merged;
  }
  tally.incoherentPower += incoherentW;
  tally.incoherentPerLight[ctx.light] += incoherentW;

  std::vector<size_t> integrated;  // the sections whose power is integrated, and their prefixes
  std::vector<SectionPrefix> integratedPrefixes;
  std::vector<uint8_t> integratedShape;  // whether it may become sub-beams
  std::vector<uint8_t> integratedPowerOnly;  // whether it is integrated for its power only
  // The power-only integration of weak branches (throughput_quadrature.h) where a quadrature ray
  // is cheap: its rays trace every path of the tree, hundreds in nested glass. Paths are counted
  // as if the light had one wavelength (those of the first sample), so that glass that splits the
  // rays without dispersing them bakes as the same glass unsplit.
  auto blindPaths = [](const std::vector<LightPath>& paths) {
    return size_t(std::count_if(paths.begin(), paths.end(), [](const LightPath& p) { return prefixWavelength(p.objectPath) <= 0; }));
  };
  const bool powerOnlyAffordable =
      std::max({blindPaths(*v[0].paths), blindPaths(*v[1].paths), blindPaths(*v[2].paths)}) <= size_t(ctx.quadrature.powerOnlyMaxPaths);
  // A leaf. The paths of one ray form a tree: paths that share an object-path prefix share its
  // sections (the chord inside a glass sphere is the prefix of both the refract-out and the
  // reflect-inside paths); each section is listed once.
  GrowingPrefixIndex sectionIndex;  // merged.sections, as they are found
  auto listed = [&](const std::vector<uint32_t>& prefix) {
    return sectionIndex.contains(prefix, merged.sections.size(), [&](size_t i) -> const std::vector<uint32_t>& {
      return merged.sections[i].prefix;
    });
  };
  for (const LightPath& a : *v[0].paths) {
    const LightPath* b = corners[1].same(a);
    const LightPath* c = b ? corners[2].same(a) : nullptr;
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
      if (listed(prefix)) continue;
      const Rgb scale = filter.coarse ? filter.scale(prefix) : Rgb(1.0);
      ThroughputIntegration need =
          filter.coarse || ctx.quadrature.maxDepth <= 0
              ? ThroughputIntegration::None
              : needsIntegration({a.nodes[k].throughput, b->nodes[k].throughput, c->nodes[k].throughput},
                                 solidAngle / imageMeasure, ctx.quadrature);
      if (need == ThroughputIntegration::Power && !powerOnlyAffordable) need = ThroughputIntegration::None;
      if (need != ThroughputIntegration::None) {
        integrated.push_back(merged.sections.size());
        integratedPrefixes.push_back(prefix);
        integratedShape.push_back(need == ThroughputIntegration::SubBeams && ctx.quadrature.subBeams);
        integratedPowerOnly.push_back(need == ThroughputIntegration::Power);
      }
      merged.sections.push_back({std::move(prefix), (a.nodes[k].throughput + b->nodes[k].throughput + c->nodes[k].throughput) *
                                               (solidAngle / 3.0) * scale});
    }
  }
  // A dispersed section's wavelengths are integrated together (throughput_quadrature.h), and
  // become sub-beams together: one spectrum over each sub-beam (rasterizeSpectralSections).
  std::vector<size_t> familyOf;  // per merged section: the first section of its wavelengths' family
  if (ctx.dispersion && !integrated.empty()) {
    familyOf = wavelengthFamilies(merged.sections.size(), [&](size_t i) -> const SectionPrefix& { return merged.sections[i].prefix; });
    std::vector<uint8_t> isIntegrated(merged.sections.size(), 0), familyIntegrated(merged.sections.size(), 0),
        familyShape(merged.sections.size(), 0);
    for (size_t n = 0; n < integrated.size(); ++n) {
      isIntegrated[integrated[n]] = 1;
      familyIntegrated[familyOf[integrated[n]]] = 1;
      familyShape[familyOf[integrated[n]]] |= integratedShape[n];
    }
    for (size_t idx = 0; idx < merged.sections.size(); ++idx) {
      const std::vector<uint32_t>& prefix = merged.sections[idx].prefix;
      if (prefixWavelength(prefix) < 0 || !familyIntegrated[familyOf[idx]] || isIntegrated[idx]) continue;
      integrated.push_back(idx), integratedPrefixes.push_back(prefix), integratedShape.push_back(0), integratedPowerOnly.push_back(0);
    }
    for (size_t n = 0; n < integrated.size(); ++n)
      if (prefixWavelength(integratedPrefixes[n]) >= 0) integratedShape[n] = familyShape[familyOf[integrated[n]]];
  }
  // Beam power by integration where the throughput varies across the triangle
  // (throughput_quadrature.h): the sections carry I * integral of T, over their own rays where T
  // is close to linear, as the quadrature's sub-beams where it is not.
  if (!integrated.empty()) {
    const ThroughputIntegral integral = integrateThroughput(v, integratedPrefixes, imageMeasure, ctx.emitter, ctx.tracer,
                                                            ctx.trace, ctx.quadrature, integratedPowerOnly,
                                                            tally.quadratureRays);
    std::vector<uint8_t> done(integrated.size(), 0);
    for (size_t n = 0; n < integrated.size(); ++n) {
      MergedSection& m = merged.sections[integrated[n]];
      m.power = integral.power[n];
      if (done[n] || !integratedShape[n] || integral.subBeams[n].empty()) continue;
      if (prefixWavelength(m.prefix) < 0 || !ctx.dispersion) {
        m.subBeams = true;
        for (const QuadratureBeam& sub : integral.subBeams[n]) {
          const CornerPaths subCorners(sub.corners);
          rasterizeMergedSection(sub.corners, subCorners, MergedSection{m.prefix, sub.power}, ctx, tally);
          ++tally.subBeams;
        }
        continue;
      }
      // The wavelengths of a dispersed section: the same sub-beams (they were split together),
      // each deposited as one spectrum.
      std::vector<size_t> family;
      for (size_t o = n; o < integrated.size(); ++o)
        if (prefixWavelength(integratedPrefixes[o]) >= 0 && familyOf[integrated[o]] == familyOf[integrated[n]]) family.push_back(o);
      bool aligned = true;
      for (size_t o : family) aligned = aligned && integral.subBeams[o].size() == integral.subBeams[n].size();
      for (size_t o : family) done[o] = 1;
      if (!aligned) continue;  // (not expected: the group decides every split together)
      for (size_t o : family) merged.sections[integrated[o]].subBeams = true;
      for (size_t j = 0; j < integral.subBeams[n].size(); ++j) {
        const QuadratureBeam& sub = integral.subBeams[n][j];
        std::vector<MergedSection> parts;
        for (size_t o : family) parts.push_back({integratedPrefixes[o], integral.subBeams[o][j].power});
        std::vector<const MergedSection*> list;
        for (const MergedSection& part : parts) list.push_back(&part);
        rasterizeSpectralSections(sub.corners, CornerPaths(sub.corners), list, ctx, tally);
        ++tally.subBeams;
      }
    }
  }
  if (incoherentThroughput > 0.0 && edgeLevels != kSliver)
    depositIncoherentRays(v, corners, merged.sections, ctx, filter, solidAngle, tally);
  else if (incoherentThroughput > 0.0) {
    tally.lostPower += incoherentW;
  }
  return merged;
}

}  // namespace

// Rasterizes every beam of one light-image triangle (refineTriangle).
void rasterizeTriangle(const std::array<BeamCorner, 3>& v, const TriangleContext& ctx, int edgeLevels,
                       const BranchFilter& filter, BeamTally& tally) {
  const double imageMeasure = ctx.emitter.measure(v[0].coordinate, v[1].coordinate, v[2].coordinate);
  const MergedBeams merged = refineTriangle(v, ctx, edgeLevels, filter, imageMeasure, tally);
  if (!ctx.dispersion) {  // no dispersion: section by section, as always
    const CornerPaths corners(v);
    for (const MergedSection& m : merged.sections)
      if (!m.subBeams) rasterizeMergedSection(v, corners, m, ctx, tally);
  } else {
    std::vector<const MergedSection*> all;
    for (const MergedSection& m : merged.sections)
      if (!m.subBeams) all.push_back(&m);
    rasterizeSections(v, all, ctx, tally);
  }
  tally.beams += merged.beams.size();
  if (filter.coarse) tally.coarseBeams += merged.beams.size();
}

}  // namespace caustic::bake
