// Baking: light image -> supporting rays -> beams -> rasterized sections (paper sections 2, 3).
//
// For every light and every cube face that sees a specular object, the vertex rays of active
// cells are traced once and cached; each cell is split into two light-image triangles and every
// object path shared by a triangle's three rays is one beam (paper section 2). Beams end on the
// first diffuse surface, and the terminal section is extended past it (paper Fig. 8) so a lookup
// at the surface is not biased by the voxels behind it. Light-image triangles whose rays disagree
// on the path are not rasterized (paper section 5.2); their power is reported.
#include "baker.h"

#include "light_image.h"
#include "light_paths.h"
#include "process_memory.h"
#include "receiver_band.h"
#include "progress.h"
#include "section_raster.h"

#include "scene/errors.h"

#include <openvdb/tools/Composite.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <sstream>

namespace caustic::bake {
namespace {

// Bytes per active voxel summed over the three grids (float + 2 x Vec3f) for the dense estimate.
constexpr double kBytesPerVoxel = 4.0 + 12.0 + 12.0;

// The traced vertex rays of one cube face of one light.
struct FaceTrace {
  int light = 0;
  int face = 0;
  FaceMask mask;
  std::vector<std::vector<LightPath>> vertexPaths;  // (N+1)^2, empty for inactive vertices
  std::vector<std::array<int, 2>> activeCells;
  size_t vertexIndex(int i, int j) const { return size_t(j) * (mask.resolution + 1) + i; }
};

Bounds unionBounds(Bounds a, const Bounds& b) {
  if (b.empty()) return a;
  if (a.empty()) return b;
  return {minComponent(a.min, b.min), maxComponent(a.max, b.max)};
}

FaceTrace traceFace(const Scene& scene, const RayTracer& tracer, int lightIndex, int faceIndex,
                    const PathTraceSettings& settings, Progress& progress) {
  FaceTrace ft;
  ft.light = lightIndex;
  ft.face = faceIndex;
  const int n = scene.bake.lightImageResolution;
  const Vec3& lightPos = scene.lights[lightIndex].position;
  const CubeFace& face = cubeFaces()[faceIndex];
  ft.mask = specularCellMask(scene, lightPos, face, n);
  if (ft.mask.activeCells == 0) return ft;
  std::vector<uint8_t> vertexActive(size_t(n + 1) * (n + 1), 0);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      if (ft.mask.cell(i, j)) {
        ft.activeCells.push_back({i, j});
        for (int c = 0; c < 4; ++c) vertexActive[ft.vertexIndex(i + (c & 1), j + (c >> 1))] = 1;
      }
  ft.vertexPaths.resize(vertexActive.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, vertexActive.size(), 64), [&](const auto& r) {
    for (size_t v = r.begin(); v != r.end(); ++v) {
      if (!vertexActive[v]) continue;
      const int i = int(v % (n + 1)), j = int(v / (n + 1));
      traceSupportingRay(tracer, lightPos, faceVertexDirection(face, n, i, j), settings, ft.vertexPaths[v]);
    }
    progress.advance(r.size());
  });
  return ft;
}

// Bounds of every node of every specular path (escape nodes excluded), grown by the receiver
// extension: "automatic from where beams go".
Bounds beamBounds(const std::vector<FaceTrace>& faces, double extension) {
  Bounds b;
  for (const FaceTrace& ft : faces)
    for (const auto& paths : ft.vertexPaths)
      for (const LightPath& path : paths)
        for (size_t k = 0; k < path.nodes.size(); ++k) {
          if (k + 1 == path.nodes.size() && path.terminal() == PathEvent::Escape) continue;
          Vec3 p = path.nodes[k].position;
          Bounds nb{p, p};
          if (k + 1 == path.nodes.size() && path.terminal() == PathEvent::DiffuseReceiver)
            nb = unionBounds(nb, {minComponent(p, p + path.nodes[k].direction * extension),
                                  maxComponent(p, p + path.nodes[k].direction * extension)});
          b = unionBounds(b, nb);
        }
  return b;
}

struct BeamTally {
  uint64_t beams = 0, sections = 0;
  double specularPower = 0.0, incoherentPower = 0.0;
  RasterCounters raster;
};

// Rasterizes every beam of light-image triangle (va, vb, vc) of one face.
void rasterizeTriangle(const FaceTrace& ft, const std::array<size_t, 3>& vertex,
                       const std::array<Vec3, 3>& directions, const Rgb& intensity,
                       const RasterGrid& grid, double extension, GridAccumulator& acc, BeamTally& tally) {
  const double solidAngle = sphericalTriangleSolidAngle(directions[0], directions[1], directions[2]);
  const Rgb iOmega = intensity * solidAngle;
  const double iOmegaMean = meanComponent(iOmega);
  const auto& pa = ft.vertexPaths[vertex[0]];
  const auto& pb = ft.vertexPaths[vertex[1]];
  const auto& pc = ft.vertexPaths[vertex[2]];
  auto find = [](const std::vector<LightPath>& paths, const LightPath& p) -> const LightPath* {
    for (const LightPath& q : paths)
      if (q.sameObjectPath(p)) return &q;
    return nullptr;
  };
  auto power = [&](const LightPath& p) { return iOmegaMean * meanComponent(p.nodes.back().throughput); };
  for (const LightPath& a : pa) {
    const LightPath* b = find(pb, a);
    const LightPath* c = b ? find(pc, a) : nullptr;
    if (!c) {
      tally.incoherentPower += power(a) / 3.0;
      continue;
    }
    ++tally.beams;
    tally.specularPower += (power(a) + power(*b) + power(*c)) / 3.0;
    const std::array<const LightPath*, 3> rays = {&a, b, c};
    const size_t nodeCount = a.nodes.size();
    for (size_t k = 0; k + 1 < nodeCount; ++k) {
      SectionGeometry sec;
      const bool terminalDiffuse = k + 2 == nodeCount && a.terminal() == PathEvent::DiffuseReceiver;
      for (int r = 0; r < 3; ++r) {
        const PathNode& from = rays[r]->nodes[k];
        const PathNode& to = rays[r]->nodes[k + 1];
        sec.start[r] = from.position;
        sec.end[r] = terminalDiffuse ? to.position + from.direction * extension : to.position;
        sec.throughput[r] = from.throughput;
      }
      rasterizeSection(sec, iOmega, grid, acc, tally.raster);
      ++tally.sections;
    }
  }
  // Paths of b and c that a lacks are lost too.
  for (const auto* list : {&pb, &pc})
    for (const LightPath& p : *list)
      if (!find(pa, p) || !find(list == &pb ? pc : pb, p)) tally.incoherentPower += power(p) / 3.0;
}

// Index bounds of world bounds `b` at voxel size h. Throws ResourceError, with the estimate,
// when the grid could need more than `limitGiB` (dense upper bound) or leaves OpenVDB's range.
// `where` names the scene file and place for the message.
openvdb::CoordBBox indexBoundsThatFit(const Bounds& b, double h, double limitGiB, const std::string& where) {
  const Vec3 lo = b.min / h, hi = b.max / h;
  const double range = double(1 << 30);
  for (int axis = 0; axis < 3; ++axis)
    if (std::abs(lo[axis]) > range || std::abs(hi[axis]) > range)
      throw ResourceError(where + ": grid bounds / voxel size exceed OpenVDB's index range (2^30 voxels per axis)");
  const Vec3 extent = hi - lo;
  const double voxels = std::max(1.0, extent.x()) * std::max(1.0, extent.y()) * std::max(1.0, extent.z());
  const double bytes = voxels * kBytesPerVoxel;
  if (bytes > limitGiB * 1073741824.0) {
    std::ostringstream msg;
    msg.precision(3);
    msg << where << ": the grid is too large: " << voxels << " voxels (" << extent.x() << " x " << extent.y() << " x "
        << extent.z() << ") need up to " << bytes / 1073741824.0 << " GiB when dense, over the limit of "
        << limitGiB << " GiB (bake.memory_limit_gib); increase bake.voxel_size or shrink bake.bounds";
    throw ResourceError(msg.str());
  }
  return openvdb::CoordBBox(
      openvdb::Coord(int(std::ceil(lo.x())), int(std::ceil(lo.y())), int(std::ceil(lo.z()))),
      openvdb::Coord(int(std::floor(hi.x())), int(std::floor(hi.y())), int(std::floor(hi.z()))));
}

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
  const int n = settings.lightImageResolution;

  Bounds world = scene.geometryBounds();
  for (const PointLight& l : scene.lights) world = unionBounds(world, {l.position, l.position});
  if (!settings.autoBounds) world = unionBounds(world, settings.bounds);
  PathTraceSettings traceSettings;
  traceSettings.maxSpecularEvents = settings.maxSpecularEvents;
  traceSettings.escapeDistance = 2.0 * std::max(1e-300, (world.max - world.min).length());

  // Explicit bounds are checked before any work is done.
  if (!settings.autoBounds) indexBoundsThatFit(settings.bounds, h, settings.memoryLimitGiB, scene.sourcePath + ": /bake/bounds");

  // 1. Trace the vertex rays of every face that sees a specular object.
  std::vector<FaceTrace> faces;
  {
    Progress progress("caustic-bake: tracing", uint64_t(scene.lights.size()) * 6 * (n + 1) * (n + 1),
                      !options.quiet);
    for (size_t l = 0; l < scene.lights.size(); ++l)
      for (int f = 0; f < 6; ++f) {
        FaceTrace ft = traceFace(scene, tracer, int(l), f, traceSettings, progress);
        if (!ft.activeCells.empty()) faces.push_back(std::move(ft));
        else progress.advance(uint64_t(n + 1) * (n + 1));
      }
  }

  // 2. Grid bounds, and refusal of grids that cannot fit.
  Bounds bounds = settings.autoBounds ? beamBounds(faces, extension) : settings.bounds;
  if (settings.autoBounds && !bounds.empty())
    bounds = {bounds.min - Vec3(2.0 * h), bounds.max + Vec3(2.0 * h)};
  BakeResult result;
  result.stats.voxelSize = h;
  result.stats.gridBounds = bounds;
  RasterGrid grid;
  grid.voxelSize = h;
  if (!bounds.empty()) grid.indexBounds = indexBoundsThatFit(bounds, h, settings.memoryLimitGiB,
                                          scene.sourcePath + (settings.autoBounds ? ": /bake/bounds (auto)" : ": /bake/bounds"));

  // 3. Rasterize beams: parallel over active cells, one accumulator per thread, no locks.
  struct CellTask {
    int face;
    std::array<int, 2> cell;
  };
  std::vector<CellTask> tasks;
  for (size_t f = 0; f < faces.size(); ++f)
    for (const auto& c : faces[f].activeCells) tasks.push_back({int(f), c});
  for (const PointLight& l : scene.lights) result.stats.emittedPowerW += 4.0 * M_PI * meanComponent(l.intensityRgb());

  // Narrow band: without participating media only the voxels around diffuse receivers are used.
  openvdb::MaskGrid::Ptr band;
  if (settings.narrowBandVoxels > 0.0 && !grid.indexBounds.empty()) {
    band = receiverBandMask(scene, h, settings.narrowBandVoxels, grid.indexBounds);
    grid.band = band.get();
    result.stats.bandVoxels = band->activeVoxelCount();
  }
  tbb::enumerable_thread_specific<GridAccumulator> accumulators([&] { return GridAccumulator(band.get()); });
  tbb::enumerable_thread_specific<BeamTally> tallies;
  if (!grid.indexBounds.empty()) {
    Progress progress("caustic-bake: rasterizing", tasks.size(), !options.quiet);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, tasks.size(), 4), [&](const auto& r) {
      GridAccumulator& acc = accumulators.local();
      BeamTally& tally = tallies.local();
      for (size_t t = r.begin(); t != r.end(); ++t) {
        const FaceTrace& ft = faces[tasks[t].face];
        const CubeFace& face = cubeFaces()[ft.face];
        const Rgb intensity = scene.lights[ft.light].intensityRgb();
        const int i = tasks[t].cell[0], j = tasks[t].cell[1];
        const size_t v00 = ft.vertexIndex(i, j), v10 = ft.vertexIndex(i + 1, j);
        const size_t v01 = ft.vertexIndex(i, j + 1), v11 = ft.vertexIndex(i + 1, j + 1);
        const Vec3 d00 = faceVertexDirection(face, n, i, j), d10 = faceVertexDirection(face, n, i + 1, j);
        const Vec3 d01 = faceVertexDirection(face, n, i, j + 1), d11 = faceVertexDirection(face, n, i + 1, j + 1);
        rasterizeTriangle(ft, {v00, v10, v11}, {d00, d10, d11}, intensity, grid, extension, acc, tally);
        rasterizeTriangle(ft, {v00, v11, v01}, {d00, d11, d01}, intensity, grid, extension, acc, tally);
      }
      progress.advance(r.size());
    });
  }

  // 4. Merge the per-thread grids.
  result.fluence = openvdb::FloatGrid::create(0.0f);
  result.fluenceRgb = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
  result.flux = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
  for (GridAccumulator& acc : accumulators) {
    openvdb::tools::compSum(*result.fluence, *acc.fluence);
    openvdb::tools::compSum(*result.fluenceRgb, *acc.fluenceRgb);
    openvdb::tools::compSum(*result.flux, *acc.flux);
  }
  for (const BeamTally& t : tallies) {
    result.stats.beams += t.beams;
    result.stats.sections += t.sections;
    result.stats.voxelSamples += t.raster.voxelSamples;
    result.stats.degenerateSections += t.raster.degenerateSections;
    result.stats.nonFiniteSamples += t.raster.nonFiniteSamples;
    result.stats.specularPowerW += t.specularPower;
    result.stats.incoherentPowerW += t.incoherentPower;
  }
  result.stats.faces = faces.size();
  uint64_t tracedVertices = 0;
  for (const FaceTrace& ft : faces) {
    std::vector<uint8_t> seen(ft.vertexPaths.size(), 0);
    for (const auto& c : ft.activeCells)
      for (int k = 0; k < 4; ++k) seen[ft.vertexIndex(c[0] + (k & 1), c[1] + (k >> 1))] = 1;
    for (uint8_t s : seen) tracedVertices += s;
  }
  result.stats.vertexRays = tracedVertices;

  const auto transform = openvdb::math::Transform::createLinearTransform(h);
  result.fluence->setTransform(transform);
  result.fluenceRgb->setTransform(transform);
  result.flux->setTransform(transform);
  result.stats.activeVoxels = result.fluence->activeVoxelCount();
  result.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  result.stats.peakRssBytes = peakResidentBytes();
  return result;
}

}  // namespace caustic::bake
