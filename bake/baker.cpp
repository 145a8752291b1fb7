// Baking: light image -> supporting rays -> beams -> rasterized sections (paper sections 2, 3).
//
// For every light, the adaptive light image (adaptive_light_image.h, paper 2.1) traces each vertex
// ray once and tiles the faces that see specular objects with triangles; every object path shared
// by a triangle's three rays is one beam (paper section 2). Beams end on the
// first diffuse surface, and the terminal section is extended past it (paper Fig. 8) so a lookup
// at the surface is not biased by the voxels behind it. Light-image triangles whose rays disagree
// on the path are not rasterized (paper section 5.2); their power is reported.
#include "baker.h"

#include "adaptive_light_image.h"
#include "light_image.h"
#include "light_paths.h"
#include "process_memory.h"
#include "receiver_band.h"
#include "progress.h"
#include "section_raster.h"

#include "scene/errors.h"

#include <openvdb/tools/Composite.h>
#include <tbb/global_control.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <sstream>

namespace caustic::bake {
namespace {

// Bytes per active voxel summed over the three grids (float + 2 x Vec3f) for the dense estimate.
constexpr double kBytesPerVoxel = 4.0 + 12.0 + 12.0;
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
            b.grow(p + path.nodes[k].direction * extension);
          }
        }
  return b;
}

struct BeamTally {
  uint64_t beams = 0, sections = 0;
  double specularPower = 0.0, incoherentPower = 0.0;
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

// Rasterizes every beam of one light-image triangle: each object path its three rays share.
void rasterizeTriangle(const std::array<const LightImageVertex*, 3>& v, int light, const Rgb& intensity,
                       const RasterGrid& grid, double extension, GridAccumulator& acc, BeamTally& tally) {
  const double solidAngle = sphericalTriangleSolidAngle(v[0]->direction, v[1]->direction, v[2]->direction);
  const Rgb iOmega = intensity * solidAngle;
  const double iOmegaMean = meanComponent(iOmega);
  auto find = [](const std::vector<LightPath>& paths, const LightPath& p) -> const LightPath* {
    for (const LightPath& q : paths)
      if (q.sameObjectPath(p)) return &q;
    return nullptr;
  };
  auto power = [&](const LightPath& p) { return iOmegaMean * meanComponent(p.nodes.back().throughput); };
  // A vertex's path that another vertex lacks cannot form a beam (paper 5.2): its third of the
  // triangle's power is lost, and reported.
  for (int r = 0; r < 3; ++r)
    for (const LightPath& p : v[r]->paths)
      if (!find(v[(r + 1) % 3]->paths, p) || !find(v[(r + 2) % 3]->paths, p)) {
        tally.incoherentPower += power(p) / 3.0;
        tally.incoherentPerLight[light] += power(p) / 3.0;
      }
  // The paths of one ray form a tree: paths that share an object-path prefix share its sections
  // (the chord inside a glass sphere is the prefix of both the refract-out and the reflect-inside
  // paths). Each section is rasterized once, by the first beam whose path has that prefix.
  std::vector<std::vector<uint32_t>> rasterizedPrefixes;
  auto firstWithPrefix = [&](const LightPath& p, size_t k) {  // prefix: codes of nodes 0..k
    for (const auto& q : rasterizedPrefixes)
      if (q.size() == k + 1 && std::equal(q.begin(), q.end(), p.objectPath.begin())) return false;
    rasterizedPrefixes.emplace_back(p.objectPath.begin(), p.objectPath.begin() + k + 1);
    return true;
  };
  for (const LightPath& a : v[0]->paths) {
    const LightPath* b = find(v[1]->paths, a);
    const LightPath* c = b ? find(v[2]->paths, a) : nullptr;
    if (!c) continue;
    ++tally.beams;
    tally.specularPower += (power(a) + power(*b) + power(*c)) / 3.0;
    const std::array<const LightPath*, 3> rays = {&a, b, c};
    const size_t nodeCount = a.nodes.size();
    for (size_t k = 0; k + 1 < nodeCount; ++k) {
      if (!firstWithPrefix(a, k)) continue;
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
      for (int r = 0; r < 3; ++r)
        tally.trackLengthPower += iOmegaMean / 3.0 * meanComponent(sec.throughput[r]) *
                                  segmentLengthInBox(sec.start[r], sec.end[r], grid.worldBox);
    }
  }
}

// Deterministic parallel rasterization: tbb::parallel_deterministic_reduce with a fixed grain
// splits and joins the same way for any thread count, so the float sums, and the grids, are
// bit-identical across runs and thread counts.
struct RasterBody {
  const std::vector<LightImage>& images;
  const std::vector<std::array<uint32_t, 2>>& tasks;  // (light, triangle)
  const Scene& scene;
  const RasterGrid& grid;
  double extension;
  Progress& progress;
  GridAccumulator acc;
  BeamTally tally;

  RasterBody(const std::vector<LightImage>& i, const std::vector<std::array<uint32_t, 2>>& t, const Scene& s,
             const RasterGrid& g, double e, Progress& p)
      : images(i), tasks(t), scene(s), grid(g), extension(e), progress(p), acc(g.band) {
    tally.incoherentPerLight.assign(s.lights.size(), 0.0);
  }
  RasterBody(RasterBody& o, tbb::split)
      : images(o.images), tasks(o.tasks), scene(o.scene), grid(o.grid), extension(o.extension),
        progress(o.progress), acc(o.grid.band) {
    tally.incoherentPerLight.assign(scene.lights.size(), 0.0);
  }
  void operator()(const tbb::blocked_range<size_t>& r) {
    for (size_t t = r.begin(); t != r.end(); ++t) {
      const LightImage& image = images[tasks[t][0]];
      const LightImageTriangle& tri = image.triangles[tasks[t][1]];
      rasterizeTriangle({&image.vertices[tri.vertex[0]], &image.vertices[tri.vertex[1]], &image.vertices[tri.vertex[2]]},
                        int(tasks[t][0]), scene.lights[tasks[t][0]].intensityRgb(), grid, extension, acc, tally);
    }
    progress.advance(r.size());
  }
  void join(RasterBody& o) {
    openvdb::tools::compSum(*acc.fluence, *o.acc.fluence);
    openvdb::tools::compSum(*acc.fluenceRgb, *o.acc.fluenceRgb);
    openvdb::tools::compSum(*acc.flux, *o.acc.flux);
    tally.beams += o.tally.beams;
    tally.sections += o.tally.sections;
    tally.specularPower += o.tally.specularPower;
    tally.incoherentPower += o.tally.incoherentPower;
    tally.trackLengthPower += o.tally.trackLengthPower;
    for (size_t l = 0; l < tally.incoherentPerLight.size(); ++l) tally.incoherentPerLight[l] += o.tally.incoherentPerLight[l];
    tally.raster.voxelSamples += o.tally.raster.voxelSamples;
    tally.raster.degenerateSections += o.tally.raster.degenerateSections;
    tally.raster.nonFiniteSamples += o.tally.raster.nonFiniteSamples;
  }
};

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
  refine.maxBeamWidth = settings.maxBeamWidthVoxels * h;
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
  result.stats.gridBounds = bounds;
  RasterGrid grid;
  grid.voxelSize = h;
  if (!bounds.empty()) {
    grid.indexBounds = indexBoundsThatFit(bounds, h, settings.memoryLimitGiB,
                                          scene.sourcePath + (settings.autoBounds ? ": /bake/bounds (auto)" : ": /bake/bounds"));
    // The region the voxels cover: voxel i spans [(i - 1/2) h, (i + 1/2) h].
    grid.worldBox = {Vec3(grid.indexBounds.min().x() - 0.5, grid.indexBounds.min().y() - 0.5, grid.indexBounds.min().z() - 0.5) * h,
                     Vec3(grid.indexBounds.max().x() + 0.5, grid.indexBounds.max().y() + 0.5, grid.indexBounds.max().z() + 0.5) * h};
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
    result.stats.bandVoxels = band->activeVoxelCount();
  }
  Progress progress("caustic-bake: rasterizing", tasks.size(), !options.quiet && !grid.indexBounds.empty());
  RasterBody body(images, tasks, scene, grid, extension, progress);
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
  result.stats.beams = body.tally.beams;
  result.stats.sections = body.tally.sections;
  result.stats.voxelSamples = body.tally.raster.voxelSamples;
  result.stats.degenerateSections = body.tally.raster.degenerateSections;
  result.stats.nonFiniteSamples = body.tally.raster.nonFiniteSamples;
  result.stats.specularPowerW = body.tally.specularPower;
  result.stats.incoherentPowerW = body.tally.incoherentPower;
  result.stats.trackLengthPowerWm = body.tally.trackLengthPower;
  for (const LightImage& image : images) {
    result.stats.vertexRays += image.vertices.size();
    result.stats.lightImageTriangles += image.triangles.size();
    result.stats.cappedLeaves += image.cappedLeaves;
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
  result.stats.activeVoxels = result.fluence->activeVoxelCount();
  result.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  result.stats.peakRssBytes = peakResidentBytes();
  return result;
}

}  // namespace caustic::bake
