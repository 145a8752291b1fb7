// Adaptive quadrature of a beam section's throughput over its light-image triangle; see
// throughput_quadrature.h.
#include "throughput_quadrature.h"

#include <algorithm>
#include <cmath>
#include <deque>

namespace caustic::bake {

const Rgb* sectionThroughput(const std::vector<LightPath>& paths, const SectionPrefix& prefix) {
  for (const LightPath& p : paths)
    if (p.nodes.size() > prefix.size() && std::equal(prefix.begin(), prefix.end(), p.objectPath.begin()))
      return &p.nodes[prefix.size() - 1].throughput;
  return nullptr;
}

ThroughputIntegration needsIntegration(const std::array<Rgb, 3>& corner, double share,
                                       const ThroughputQuadratureSettings& settings) {
  const double t0 = meanComponent(corner[0]), t1 = meanComponent(corner[1]), t2 = meanComponent(corner[2]);
  const double hi = std::max({t0, t1, t2}), lo = std::min({t0, t1, t2});
  if ((hi - lo) * share > settings.spread) return ThroughputIntegration::SubBeams;
  if (hi - lo > settings.relativeFloor && hi - lo > settings.relativeSpread * hi) return ThroughputIntegration::Power;
  return ThroughputIntegration::None;
}

namespace {

enum Outcome : uint8_t { Done, Deeper, Lacks };  // of a section at one split (Integrator::integrate)

// One ray of the quadrature: its light-image coordinate, its paths and, per section, its
// throughput there.
struct Sample {
  Vec3 coordinate;
  const std::vector<LightPath>* paths = nullptr;
  std::vector<Rgb> throughput;
  std::vector<uint8_t> has;  // whether the ray's tree has the section
};

class Integrator {
 public:
  Integrator(const std::vector<SectionPrefix>& prefixes, const LightEmitter& emitter, const RayTracer& tracer,
             const PathTraceSettings& trace, const ThroughputQuadratureSettings& settings, uint64_t& rays,
             const std::vector<uint8_t>& powerOnly, ThroughputIntegral& out)
      : prefixes_(prefixes), emitter_(emitter), tracer_(tracer), trace_(trace), settings_(settings), rays_(rays), out_(out) {
    depthLimit_.resize(prefixes.size());
    for (size_t i = 0; i < prefixes.size(); ++i)
      depthLimit_[i] = i < powerOnly.size() && powerOnly[i] ? std::min(settings.maxDepth, settings.powerOnlyDepth) : settings.maxDepth;
    group_ = wavelengthFamilies(prefixes);
    groupOutcome_.assign(prefixes.size(), Done);
  }

  const Sample& corner(const BeamCorner& c) {
    Sample& s = samples_.emplace_back();
    s.coordinate = c.coordinate;
    s.paths = c.paths;
    fill(s, *c.paths);
    return s;
  }

  const Sample& traced(const Vec3& coordinate) {
    Sample& s = samples_.emplace_back();
    s.coordinate = coordinate;
    out_.traced.push_back(std::make_unique<std::vector<LightPath>>());
    emitter_.trace(tracer_, coordinate, trace_, *out_.traced.back());
    ++rays_;
    s.paths = out_.traced.back().get();
    fill(s, *s.paths);
    return s;
  }

  // The integral over triangle `tri` (measure `omega`) of each listed section, added to
  // out.power; `estimate[j]` is the level above's estimate for section list[j] (its corner rule).
  // Below the first level (depth >= 1: the section's T was not linear over the whole triangle),
  // the parts where the quadrature ends are kept as its sub-beams.
  void integrate(const std::array<const Sample*, 3>& tri, double omega, const std::vector<size_t>& list,
                 const std::vector<Rgb>& estimate, const std::vector<double>& budget, int depth) {
    std::vector<Rgb>& result = out_.power;
    const bool keep = depth >= 1;
    auto beamOf = [](const std::array<const Sample*, 3>& t, const Rgb& power) {
      return QuadratureBeam{{BeamCorner{t[0]->coordinate, t[0]->paths}, BeamCorner{t[1]->coordinate, t[1]->paths},
                             BeamCorner{t[2]->coordinate, t[2]->paths}},
                            power};
    };
    if (depth >= settings_.maxDepth) {
      for (size_t j = 0; j < list.size(); ++j) {
        result[list[j]] += estimate[j];
        if (keep) out_.subBeams[list[j]].push_back(beamOf(tri, estimate[j]));
      }
      return;
    }
    const Sample* a = tri[0];
    const Sample* b = tri[1];
    const Sample* c = tri[2];
    const Sample* m0 = &traced(emitter_.midpoint(a->coordinate, b->coordinate));
    const Sample* m1 = &traced(emitter_.midpoint(b->coordinate, c->coordinate));
    const Sample* m2 = &traced(emitter_.midpoint(c->coordinate, a->coordinate));
    const std::array<std::array<const Sample*, 3>, 4> children = {
        {{a, m0, m2}, {m0, b, m1}, {m2, m1, c}, {m0, m1, m2}}};
    std::array<double, 4> measure;
    for (int q = 0; q < 4; ++q)
      measure[q] = emitter_.measure(children[q][0]->coordinate, children[q][1]->coordinate, children[q][2]->coordinate);
    // Each section's outcome here: a boundary inside (keep the estimate above), deeper, or done.
    // A dispersed section's wavelengths decide together (the most refined outcome of any of them
    // is theirs), so that their sub-beams are the same triangles, deposited as one spectrum.
    std::vector<Outcome> outcome(list.size(), Done);
    std::vector<std::array<Rgb, 4>> parts(list.size());
    std::vector<Rgb> composites(list.size(), Rgb(0.0));
    for (size_t j = 0; j < list.size(); ++j) {
      const size_t i = list[j];
      if (!m0->has[i] || !m1->has[i] || !m2->has[i]) {
        outcome[j] = Lacks;
        continue;
      }
      for (int q = 0; q < 4; ++q) {
        const auto& t = children[q];
        parts[j][q] = (t[0]->throughput[i] + t[1]->throughput[i] + t[2]->throughput[i]) * (measure[q] / 3.0);
        composites[j] += parts[j][q];
      }
      const Rgb change = composites[j] - estimate[j];
      const double largest = std::max({std::abs(change.r()), std::abs(change.g()), std::abs(change.b())});
      if (largest > budget[i] && depth + 1 < depthLimit_[i]) outcome[j] = Deeper;
    }
    for (size_t j = 0; j < list.size(); ++j) groupOutcome_[group_[list[j]]] = std::max(groupOutcome_[group_[list[j]]], outcome[j]);
    for (size_t j = 0; j < list.size(); ++j) outcome[j] = groupOutcome_[group_[list[j]]];
    for (size_t j = 0; j < list.size(); ++j) groupOutcome_[group_[list[j]]] = Done;
    std::vector<size_t> deeper;
    std::array<std::vector<Rgb>, 4> childEstimate;
    for (size_t j = 0; j < list.size(); ++j) {
      const size_t i = list[j];
      if (outcome[j] == Lacks) {  // a boundary inside: keep the estimate above
        result[i] += estimate[j];
        if (keep) out_.subBeams[i].push_back(beamOf(tri, estimate[j]));
        continue;
      }
      const std::array<Rgb, 4>& part = parts[j];
      const Rgb& composite = composites[j];
      if (outcome[j] == Deeper) {
        deeper.push_back(i);
        for (int q = 0; q < 4; ++q) childEstimate[q].push_back(part[q]);
        continue;
      }
      const Rgb change = composite - estimate[j];
      // Richardson: the corner rule's error is second order, a quarter per split. Held to the
      // range of the throughputs seen, so an extrapolation never leaves what T can be.
      Rgb extrapolated = composite + change / 3.0;
      for (int ch = 0; ch < 3; ++ch) {
        double lo = 1e300, hi = -1e300;
        for (const Sample* s : {a, b, c, m0, m1, m2}) {
          lo = std::min(lo, s->throughput[i][ch]);
          hi = std::max(hi, s->throughput[i][ch]);
        }
        extrapolated[ch] = std::clamp(extrapolated[ch], lo * omega, hi * omega);
      }
      result[i] += extrapolated;
      if (keep) {  // the four children, each with its part of the extrapolated integral
        Rgb ratio(0.0);
        for (int ch = 0; ch < 3; ++ch) ratio[ch] = composite[ch] > 0.0 ? extrapolated[ch] / composite[ch] : 0.0;
        for (int q = 0; q < 4; ++q) out_.subBeams[i].push_back(beamOf(children[q], part[q] * ratio));
      }
    }
    if (deeper.empty()) return;
    for (int q = 0; q < 4; ++q) integrate(children[q], measure[q], deeper, childEstimate[q], budget, depth + 1);
  }

 private:
  void fill(Sample& s, const std::vector<LightPath>& paths) const {
    s.throughput.assign(prefixes_.size(), Rgb(0.0));
    s.has.assign(prefixes_.size(), 0);
    for (size_t i = 0; i < prefixes_.size(); ++i)
      if (const Rgb* t = sectionThroughput(paths, prefixes_[i])) s.throughput[i] = *t, s.has[i] = 1;
  }

  const std::vector<SectionPrefix>& prefixes_;
  const LightEmitter& emitter_;
  const RayTracer& tracer_;
  const PathTraceSettings& trace_;
  const ThroughputQuadratureSettings& settings_;
  uint64_t& rays_;
  ThroughputIntegral& out_;
  std::vector<int> depthLimit_;  // per section: the splits it may take
  std::vector<size_t> group_;   // per section: the first section of its wavelengths' family
  std::vector<Outcome> groupOutcome_;  // per group, while one split decides (Done between)
  std::deque<Sample> samples_;  // stable addresses
};

}  // namespace

ThroughputIntegral integrateThroughput(const std::array<BeamCorner, 3>& v, const std::vector<SectionPrefix>& prefixes,
                                       double imageMeasure, const LightEmitter& emitter, const RayTracer& tracer,
                                       const PathTraceSettings& trace, const ThroughputQuadratureSettings& settings,
                                       const std::vector<uint8_t>& powerOnly, uint64_t& rays) {
  ThroughputIntegral out;
  out.power.assign(prefixes.size(), Rgb(0.0));
  out.subBeams.resize(prefixes.size());
  Integrator integrator(prefixes, emitter, tracer, trace, settings, rays, powerOnly, out);
  const std::array<const Sample*, 3> tri = {&integrator.corner(v[0]), &integrator.corner(v[1]), &integrator.corner(v[2])};
  const double omega = emitter.measure(v[0].coordinate, v[1].coordinate, v[2].coordinate);
  std::vector<size_t> list;
  std::vector<Rgb> estimate;
  std::vector<double> budget(prefixes.size(), 0.0);
  for (size_t i = 0; i < prefixes.size(); ++i) {
    const Rgb q = (tri[0]->throughput[i] + tri[1]->throughput[i] + tri[2]->throughput[i]) * (omega / 3.0);
    list.push_back(i);
    estimate.push_back(q);
    budget[i] = settings.tolerance * maxComponent(q) * std::sqrt(imageMeasure / omega);
  }
  integrator.integrate(tri, omega, list, estimate, budget, 0);
  return out;
}

}  // namespace caustic::bake
