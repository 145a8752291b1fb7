// Regions and their media (scene/medium.h).
#include "medium.h"

#include "ray_tracer.h"

#include <algorithm>
#include <utility>
#include <vector>

namespace caustic {

MediumProperties regionMedium(const Scene& scene, int shape) {
  const int medium = shape < 0 ? scene.sceneMedium : scene.shapes[size_t(shape)].medium;
  if (medium >= 0) {
    const Medium& m = scene.media[size_t(medium)];
    return {m.absorption, m.scattering, m.g, m.density.get(), m.densityStep};
  }
  MediumProperties p;
  if (shape >= 0) p.absorption = scene.materialOf(shape).absorption();  // absorbing glass (clear: 0)
  return p;
}

bool sceneHasScatteringMedia(const Scene& scene) {
  for (int i = 0; i < int(scene.media.size()); ++i) {
    if (scene.media[size_t(i)].scattering == Rgb(0.0)) continue;
    if (scene.sceneMedium == i) return true;
    for (const Shape& s : scene.shapes)
      if (s.medium == i) return true;
  }
  return false;
}

bool sceneHasAttenuatingRegions(const Scene& scene) {
  if (!scene.media.empty()) return true;
  for (const Material& m : scene.materials)
    if (m.absorbs()) return true;
  return false;
}

MediumStack mediumStackAt(const RayTracer& tracer, const Vec3& p) {
  const Scene& scene = tracer.scene();
  MediumStack stack;
  bool anyDielectric = false;
  for (const Material& m : scene.materials) anyDielectric = anyDielectric || m.kind == MaterialKind::Dielectric;
  if (!anyDielectric) return stack;
  // A direction unlikely to run along an edge or a face of axis-aligned geometry.
  const Vec3 dir = normalized(Vec3(0.5773502691896258, 0.5163977794943222, 0.6324555320336759));
  std::vector<std::pair<int, double>> crossings;  // (shape, distance of its first crossing)
  std::vector<int> count(scene.shapes.size(), 0);
  Vec3 origin = p;
  double travelled = 0.0;
  for (int step = 0; step < 100000; ++step) {
    const auto hit = tracer.intersect(origin, dir, tracer.epsilonAt(origin));
    if (!hit) break;
    travelled += hit->t;
    if (scene.materialOf(hit->shape).kind == MaterialKind::Dielectric) {
      if (count[size_t(hit->shape)]++ == 0) crossings.emplace_back(hit->shape, travelled);
    }
    origin = hit->position;
  }
  // Inside: an odd number of crossings. Innermost last: the first one crossed on the way out.
  std::sort(crossings.begin(), crossings.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
  for (const auto& [shape, distance] : crossings)
    if (count[size_t(shape)] % 2 == 1) stack.enter(shape);
  return stack;
}

}  // namespace caustic
