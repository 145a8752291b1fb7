// The grid plan; see grid_plan.h.
#include "grid_plan.h"

#include "receiver_band.h"

namespace caustic::bake {

Bounds sceneExtent(const Scene& scene) {
  Bounds world = Bounds::none();
  world.grow(scene.geometryBounds());
  for (const Light& l : scene.lights)
    if (!l.isDirectional()) world.grow(l.position);
  if (!scene.bake.autoBounds) world.grow(scene.bake.bounds);
  return world;
}

namespace {

std::string boundsPlace(const Scene& scene) {
  return scene.sourcePath + (scene.bake.autoBounds ? ": /bake/bounds (auto)" : ": /bake/bounds");
}

// The world bounds of the grid: bake.bounds, or the lit region (with every scattering region,
// which beams light throughout) padded by kAutoBoundsPadVoxels.
Bounds planBounds(const Scene& scene, const Bounds& lit) {
  const BakeSettings& settings = scene.bake;
  if (!settings.autoBounds) return settings.bounds;
  Bounds b = lit;
  b.grow(scatteringRegionBounds(scene, sceneExtent(scene)));
  if (!b.hasPoints()) return Bounds{};
  const Vec3 pad(kAutoBoundsPadVoxels * settings.voxelSize);
  return {b.min - pad, b.max + pad};
}

}  // namespace

void checkExplicitBoundsFit(const Scene& scene) {
  const BakeSettings& settings = scene.bake;
  if (!settings.autoBounds) indexBoundsThatFit(settings.bounds, settings.voxelSize, settings.memoryLimitGiB, boundsPlace(scene));
}

GridPlan planGrids(const Scene& scene, const RayTracer& tracer, const Bounds& lit, const GridPlanOptions& options) {
  const BakeSettings& settings = scene.bake;
  const double h = settings.voxelSize;
  GridPlan plan;
  plan.voxelSize = h;
  plan.transform = openvdb::math::Transform::createLinearTransform(h);
  plan.bounds = planBounds(scene, lit);
  RasterGrid& grid = plan.fine;
  grid.voxelSize = h;
  grid.model = settings.fluxModel;
  grid.modelErrorGrid = options.modelErrorGrid;
  if (plan.bounds.empty()) return plan;
  grid.indexBounds = indexBoundsThatFit(plan.bounds, h, settings.memoryLimitGiB, boundsPlace(scene));
  grid.worldBox = voxelCoverage(grid.indexBounds, h);

  // Media: inside scattering regions the whole volume is stored; the extinction grid.
  plan.media = mediumVoxels(scene, tracer, h, grid.indexBounds);
  const bool band = settings.narrowBandVoxels > 0.0;
  if (band && !plan.media.airScatters) {
    // The receiver band, with a bounded scattering medium's voxels.
    plan.band = receiverBandMask(scene, h, settings.narrowBandVoxels, grid.indexBounds);
    if (plan.media.scattering) plan.band->tree().topologyUnion(plan.media.scattering->tree());
    grid.band = plan.band.get();
    grid.bandBounds = plan.band->evalActiveVoxelBoundingBox();
  }
  if (band && plan.media.airScatters) {
    // Clear glass in a fog: its sections need only what they need without media, the band.
    plan.clearBand = receiverBandMask(scene, h, settings.narrowBandVoxels, grid.indexBounds);
    plan.clearGrid = voxelBandGrid(grid, *plan.clearBand);
  }
  if (options.weakMedia && settings.weakMediaCoarsening > 1 && (plan.media.airScatters || plan.media.scattering)) {
    plan.weakMedia = weakMediaGrid(grid, settings.weakMediaCoarsening, kMediaWeakBranchThroughput);
    plan.weakMediaTransform = openvdb::math::Transform::createLinearTransform(plan.weakMedia->grid.voxelSize);
  }
  if (plan.media.extinction) plan.media.extinction->setTransform(plan.transform);
  return plan;
}

}  // namespace caustic::bake
