// Photon baseline: projection-map emission, specular tracing with Russian roulette at dielectrics,
// track-length deposition (see photon_tracer.h).
#include "photon_tracer.h"

#include "bake/grid_accumulator.h"
#include "bake/bake_lights.h"
#include "bake/grid_bounds.h"
#include "bake/volume_sink.h"
#include "bake/light_paths.h"
#include "bake/process_memory.h"
#include "bake/light_emitter.h"
#include "bake/receiver_band.h"
#include "scene/medium.h"
#include "bake/section_raster.h"
#include "bake/spectral_response.h"
#include "bake/track_length.h"

#include "scene/errors.h"
#include "scene/optics.h"

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_reduce.h>
#include <tbb/partitioner.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <vector>

namespace caustic::bench {
namespace {

// Work blocks: a power of two B of them, with at least kMinPhotonsPerBlock photons each and at most
// kMaxBlocks, so the partition depends on the photon count only. Block j traces the photons whose
// index within their light is j modulo B: under the (Owen-scrambled) van der Corput first
// coordinate those fill one stripe of width 1/B in the cone's cos(theta), so each block's grids
// cover a ring of the caustic rather than all of it, and merging costs about one grid, not B.
constexpr uint64_t kMinPhotonsPerBlock = 4096;
constexpr uint64_t kMaxBlocks = 64;
// Bounding spheres are grown by this fraction so that rounding cannot clip a silhouette.
constexpr double kConeMargin = 1e-6;

// ---- low-discrepancy points --------------------------------------------------------------------

uint64_t splitmix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

uint32_t reverseBits(uint32_t x) {
  x = ((x >> 1) & 0x55555555u) | ((x & 0x55555555u) << 1);
  x = ((x >> 2) & 0x33333333u) | ((x & 0x33333333u) << 2);
  x = ((x >> 4) & 0x0f0f0f0fu) | ((x & 0x0f0f0f0fu) << 4);
  x = ((x >> 8) & 0x00ff00ffu) | ((x & 0x00ff00ffu) << 8);
  return (x >> 16) | (x << 16);
}

// Nested uniform (Owen) scrambling of a 0.32 fixed-point value, Burley 2020 ("Practical
// hash-based Owen scrambling", JCGT 9(4)), Laine-Karras style permutation.
uint32_t owenScramble(uint32_t x, uint32_t seed) {
  x = reverseBits(x);
  x += seed;
  x ^= x * 0x6c50b47cu;
  x ^= x * 0xb82f1e52u;
  x ^= x * 0xc7afe638u;
  x ^= x * 0x8d22f6e6u;
  return reverseBits(x);
}

// The first two Sobol dimensions as 0.32 fixed point: van der Corput and the Pascal-matrix
// dimension (Kollig and Keller 2002).
uint32_t sobolDim0(uint32_t i) { return reverseBits(i); }
uint32_t sobolDim1(uint32_t i) {
  uint32_t r = 0;
  for (uint32_t v = 1u << 31; i; i >>= 1, v ^= v >> 1)
    if (i & 1u) r ^= v;
  return r;
}

double toUnit(uint32_t x) { return (double(x) + 0.5) * (1.0 / 4294967296.0); }  // in (0, 1)

// ---- emission cones ----------------------------------------------------------------------------

struct Cone {
  Vec3 axis, t, b;   // orthonormal frame around the axis
  double cosHalfAngle = 1.0;
  double solidAngle = 0.0;  // 2 pi (1 - cos)
};

struct LightEmission {
  Vec3 position;
  Rgb intensity;
  std::vector<Cone> cones;
  std::vector<double> cdf;      // cumulative solid angle fraction, cdf.back() == 1
  double solidAngle = 0.0;      // sum over the cones
  uint64_t firstPhoton = 0, photonCount = 0;
  uint32_t scramble0 = 0, scramble1 = 0;
  MediumStack startMedia;       // the dielectrics around the light (scene/medium.h)
  Light light;                  // a spot's falloff weights its photons
  // Dispersion (issue 14): the light's deposit maps (bake/spectral_response.h); null without.
  std::shared_ptr<const bake::SpectralResponse> spectral;

  int coneCount(const Vec3& d) const {
    int m = 0;
    for (const Cone& c : cones) m += d.dot(c.axis) >= c.cosHalfAngle ? 1 : 0;
    return std::max(m, 1);
  }
};

// Largest stretch of the linear part of an affine transform (an upper bound of its largest
// singular value: the square root of the infinity norm of L^T L, exact for similarity transforms).
double maxStretch(const Mat4& m) {
  double norm = 0.0;
  for (int i = 0; i < 3; ++i) {
    double row = 0.0;
    for (int j = 0; j < 3; ++j) {
      double a = 0.0;  // (L L^T)_ij with rows of L the images of the basis vectors (p' = p M)
      for (int k = 0; k < 3; ++k) a += m(i, k) * m(j, k);
      row += std::abs(a);
    }
    norm = std::max(norm, row);
  }
  return std::sqrt(norm);
}

// A world-space bounding sphere of a shape: exact for spheres and disks under similarity
// transforms, the box centre and farthest vertex for meshes.
void boundingSphere(const Shape& shape, Vec3& centre, double& radius) {
  if (shape.kind == ShapeKind::TriangleMesh) {
    Bounds b = worldBounds(shape);
    centre = (b.min + b.max) * 0.5;
    radius = 0.0;
    for (const Vec3& p : shape.mesh.positions) radius = std::max(radius, (p - centre).length());
  } else {
    centre = shape.objectToWorld.transform(shape.center);
    radius = shape.radius * maxStretch(shape.objectToWorld);
  }
  radius *= 1.0 + kConeMargin;
}

// The cone, from `light`, of each specular shape's bounding sphere (the whole sphere of
// directions when the light is inside it); the baker's light-image mask bounds shapes the same
// way, with the sphere around the world box.
std::vector<Cone> specularCones(const Scene& scene, const Vec3& light) {
  std::vector<Cone> cones;
  for (size_t s = 0; s < scene.shapes.size(); ++s) {
    if (!bake::startsBeams(scene, int(s))) continue;  // interfaces start nothing (issue 32)
    const Shape& shape = scene.shapes[s];
    if (shape.kind == ShapeKind::TriangleMesh && shape.mesh.positions.empty()) continue;
    Vec3 centre;
    double radius = 0.0;
    boundingSphere(shape, centre, radius);
    const Vec3 toCentre = centre - light;
    const double distance = toCentre.length();
    Cone c;
    if (distance <= radius) {
      c.axis = Vec3(0, 0, 1);
      c.cosHalfAngle = -1.0;
    } else {
      c.axis = toCentre / distance;
      c.cosHalfAngle = std::sqrt(std::max(0.0, 1.0 - (radius / distance) * (radius / distance)));
    }
    orthonormalBasis(c.axis, c.t, c.b);
    c.solidAngle = 2.0 * M_PI * (1.0 - c.cosHalfAngle);
    cones.push_back(c);
  }
  return cones;
}

Bounds unionBounds(Bounds a, const Bounds& b) {
  if (b.empty()) return a;
  if (a.empty()) return b;
  return {minComponent(a.min, b.min), maxComponent(a.max, b.max)};
}

// ---- tracing -----------------------------------------------------------------------------------

struct Block {
  bake::VolumeSink volume;  // the baker's volume sink, on the same grid plan
  uint64_t specularPhotons = 0, segments = 0;
  double specularPower = 0.0;
  Block(const bake::GridPlan& plan, bake::FixedPointScale scale) : volume(plan, scale) {}
};

// The value reduced over blocks: null until a block has been traced.
struct BlockRef {
  std::shared_ptr<Block> block;
};

struct PhotonTracer {
  const Scene& scene;
  const RayTracer& rt;
  const std::vector<LightEmission>& lights;
  uint64_t seed;
  double extension;       // receiver extension, world units
  double escapeDistance;  // escaping photons run this far (then clipped by the grid)

  // Russian roulette variate for event `event` of photon `photon`.
  double roulette(uint64_t photon, int event) const {
    const uint64_t x = splitmix64(splitmix64(seed ^ 0x5851f42d4c957f2dull) ^ (photon * 64 + uint64_t(event)));
    return double(x >> 11) * (1.0 / 9007199254740992.0);
  }

  void deposit(const Vec3& p0, const Vec3& p1, const Rgb& power, const MediumProperties& region, Block& out) const {
    // A heterogeneous region: the density integral along the track, tabulated.
    thread_local OpticalDepthTable depth;
    bake::RaySegment segment;
    segment.from = p0;
    segment.to = p1;
    segment.power = power;
    segment.region = region;
    if (region.density && region.attenuates()) {
      const double len = (p1 - p0).length();
      region.density->tabulate(p0, (p1 - p0) / len, len, region.densityStep, depth);
      segment.depth = &depth;
    }
    out.volume.add(segment);
    ++out.segments;
  }

  void trace(const LightEmission& light, uint64_t globalIndex, Block& out) const {
    const uint32_t i = uint32_t(globalIndex - light.firstPhoton);
    double u0 = toUnit(owenScramble(sobolDim0(i), light.scramble0));
    const double u1 = toUnit(owenScramble(sobolDim1(i), light.scramble1));
    // The first coordinate picks the cone by solid angle and is rescaled within it.
    size_t k = 0;
    while (k + 1 < light.cones.size() && u0 >= light.cdf[k]) ++k;
    const double lo = k == 0 ? 0.0 : light.cdf[k - 1];
    u0 = std::clamp((u0 - lo) / std::max(1e-300, light.cdf[k] - lo), 0.0, 1.0);
    const Cone& cone = light.cones[k];
    const double cosTheta = 1.0 - u0 * (1.0 - cone.cosHalfAngle);
    const double sinTheta = std::sqrt(std::max(0.0, 1.0 - cosTheta * cosTheta));
    const double azimuth = 2.0 * M_PI * u1;
    Vec3 dir = normalized(cone.t * (std::cos(azimuth) * sinTheta) + cone.b * (std::sin(azimuth) * sinTheta) +
                          cone.axis * cosTheta);
    // A spot's falloff (glTF's, Light::spotFactor) weights the photon, as the baker's rays.
    const double photonWeight = light.light.spotFactor(dir) * light.solidAngle / (double(light.photonCount) * light.coneCount(dir));
    const Rgb power = light.intensity * photonWeight;

    Vec3 origin = light.position;
    Rgb throughput(1.0);
    Rgb photonPower = power;
    // Dispersion (issue 14): every photon carries a wavelength, uniform over the bake's range; at
    // its first dispersive refraction its power becomes that wavelength's (the light's deposit
    // map per nm times the range: the baker's maps integrated over the range, on average), and
    // from there on it refracts with that wavelength's index, as the baker's split rays do.
    double wavelength = -1.0;
    bool spectralPhoton = false;
    if (light.spectral) {
      const uint64_t x = splitmix64(splitmix64(seed ^ 0x2545f4914f6cdd1dull) ^ globalIndex);
      wavelength = light.spectral->minNm() + (light.spectral->maxNm() - light.spectral->minNm()) * toUnit(uint32_t(x >> 32));
    }
    MediumStack media = light.startMedia;  // the dielectrics the photon is inside (scene/medium.h)
    const int maxEvents = scene.bake.maxSpecularEvents;
    const bool skipInterfaces = !scene.bake.storeDirectLightInMedia;
    int crossings = 0;
    for (int events = 0;; ++events) {
      const bool direct = events == 0;  // the segment from the light: direct light, not deposited
      const auto hit = rt.intersect(origin, dir, rt.epsilonAt(origin));
      // As the baker's paths (bake/light_paths.cpp): the segment's deposit carries the power it
      // starts with, falling by Beer-Lambert along it in media and absorbing glass (the deposit
      // integrates the attenuation exactly), and what arrives is attenuated over its length.
      const MediumProperties region = regionMedium(scene, media.region());
      if (!hit) {
        if (!direct) deposit(origin, origin + dir * escapeDistance, photonPower * throughput, region, out);
        return;
      }
      const Material& material = scene.materialOf(hit->shape);
      const Rgb arriving = region.attenuates() ? throughput * region.transmittance(origin, dir, hit->t) : throughput;
      if (material.kind == MaterialKind::Diffuse) {
        if (!direct)
          deposit(origin, hit->position + dir * bake::extensionAlongRay(extension, dir.dot(hit->geometricNormal)),
                  photonPower * throughput, region, out);
        return;
      }
      // Issue 32, as the baker's paths: before the first real specular event an index-matched
      // boundary only changes the region (the photon stays direct light and deposits nothing).
      if (direct && skipInterfaces && material.indexMatched()) {
        if (++crossings > 64) return;  // as bake/light_paths.cpp's kMaxDirectCrossings
        throughput = arriving;
        media.cross(hit->shape, dir.dot(hit->geometricNormal) < 0.0);
        origin = hit->position;
        --events;  // not an event: the loop's ++events brings it back to 0
        continue;
      }
      if (!direct) deposit(origin, hit->position, photonPower * throughput, region, out);
      throughput = arriving;
      if (events >= maxEvents) return;  // absorbed at the specular hit, as the baker's paths

      // The baker's optics (bake/light_paths.cpp): shading normal for directions and Fresnel,
      // kept on the lit side of the geometric surface.
      const Vec3& n = hit->shadingNormal;
      if (material.kind == MaterialKind::Mirror) {
        dir = reflectShaded(dir, n, hit->geometricNormal);
        throughput = throughput * material.reflectance;
      } else {
        const double ior = wavelength > 0.0 ? material.iorAt(wavelength) : material.ior;
        const DielectricSplit split = splitAtDielectric(dir, hit->geometricNormal, n, ior);
        // Russian roulette with the Fresnel probability: unit weights, unbiased.
        if (!split.refracted || roulette(globalIndex, events) < split.reflectance) {
          dir = split.reflected;
        } else {
          dir = *split.refracted;
          media.cross(hit->shape, split.entering);
          if (material.dispersive() && light.spectral && !spectralPhoton) {
            const double range = light.spectral->maxNm() - light.spectral->minNm();
            // power * throughput (per channel) becomes intensity * weight * range * map(l) t.
            throughput = light.spectral->density(wavelength).apply(throughput) * (range * light.light.intensity * photonWeight);
            photonPower = Rgb(1.0);
            spectralPhoton = true;
          }
        }
      }
      if (direct) {
        ++out.specularPhotons;
        out.specularPower += meanComponent(photonPower * throughput);
      }
      origin = hit->position;
    }
  }
};

// Light l's emission: the cones of the specular shapes seen from it (a spot's own cone where it
// is narrower), their sampling CDF and the light's scrambles.
LightEmission emissionOf(const Scene& scene, const RayTracer& tracer, size_t l, uint64_t seed) {
  const Light& pl = scene.lights[l];
  LightEmission e;
  e.light = pl;
  e.position = pl.position;
  e.intensity = pl.intensityRgb();
  e.cones = specularCones(scene, pl.position);
  // A spot narrower than a shape's cone emits only inside its own cone: that cone covers every
  // direction both lit and toward the shape, so photons there are unbiased (their weight is the
  // falloff over the cones holding them) and none is spent where the falloff is 0.
  if (pl.type == LightType::Spot) {
    Cone spot;
    spot.axis = pl.direction;
    spot.cosHalfAngle = std::cos(pl.outerConeRadians);
    orthonormalBasis(spot.axis, spot.t, spot.b);
    spot.solidAngle = 2.0 * M_PI * (1.0 - spot.cosHalfAngle);
    for (Cone& c : e.cones)
      if (spot.cosHalfAngle > c.cosHalfAngle) c = spot;
  }
  e.startMedia = mediumStackAt(tracer, pl.position);
  if (bake::sceneIsDispersive(scene))
    e.spectral = std::make_shared<const bake::SpectralResponse>(pl, scene.bake.wavelengthMinNm, scene.bake.wavelengthMaxNm);
  for (const Cone& c : e.cones) e.solidAngle += c.solidAngle;
  if (e.cones.empty() || !(e.solidAngle > 0.0)) return e;
  double acc = 0.0;
  for (const Cone& c : e.cones) e.cdf.push_back((acc += c.solidAngle) / e.solidAngle);
  e.cdf.back() = 1.0;
  const uint64_t s = splitmix64(seed * 0x9e3779b97f4a7c15ull + l);
  e.scramble0 = uint32_t(splitmix64(s ^ 1));
  e.scramble1 = uint32_t(splitmix64(s ^ 2));
  return e;
}

// Shares the n photons among the lights in proportion to I * Omega (the last takes the rest) and
// drops the lights that get none.
void assignPhotons(std::vector<LightEmission>& lights, uint64_t n) {
  double totalWeight = 0.0;
  for (const LightEmission& e : lights) totalWeight += meanComponent(e.intensity) * e.solidAngle;
  uint64_t assigned = 0;
  for (size_t l = 0; l < lights.size(); ++l) {
    LightEmission& e = lights[l];
    uint64_t count = l + 1 == lights.size()
        ? n - assigned
        : uint64_t(std::llround(double(n) * meanComponent(e.intensity) * e.solidAngle / totalWeight));
    count = std::min(count, n - assigned);
    e.firstPhoton = assigned;
    e.photonCount = count;
    assigned += count;
  }
  std::vector<LightEmission> used;
  for (LightEmission& e : lights)
    if (e.photonCount > 0) used.push_back(std::move(e));
  lights.swap(used);
}

}  // namespace

bake::GridPlan benchGridPlan(const Scene& scene, const RayTracer& tracer) {
  Bounds lit = Bounds::none();
  if (scene.bake.autoBounds) {
    const bake::BakeLights lights(scene, tracer);
    lit = bake::beamBounds(bake::buildLightImages(scene, tracer, lights, nullptr));
  }
  return bake::planGrids(scene, tracer, lit, {false, false});
}

bake::BakeResult bakePhotons(const Scene& scene, const RayTracer& tracer, const PhotonOptions& options,
                             PhotonStats* photonStats) {
  const auto t0 = std::chrono::steady_clock::now();
  if (options.photonCount == 0 || options.photonCount > kMaxPhotons)
    throw InputError("photon count must be between 1 and 2^32, got " + std::to_string(options.photonCount));
  bake::checkDispersionAtSamples(scene);  // as the baker: the index at every sampled wavelength
  std::unique_ptr<tbb::global_control> threadLimit;
  if (options.threads > 0)
    threadLimit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                        size_t(options.threads));
  const BakeSettings& settings = scene.bake;
  const double h = settings.voxelSize;
  const double extension = settings.receiverExtension * h;
  const bake::GridPlan plan = benchGridPlan(scene, tracer);
  const Bounds& bounds = plan.bounds;
  bake::BakeResult result;
  result.stats.voxelSize = h;
  result.stats.gridBounds = bounds;
  if (plan.band) result.stats.bandVoxels = plan.band->activeVoxelCount();

  // Lights: photons in proportion to the power they send toward specular objects.
  Bounds world = unionBounds(scene.geometryBounds(), bounds);
  std::vector<LightEmission> lights;
  for (size_t l = 0; l < scene.lights.size(); ++l) {
    const Light& pl = scene.lights[l];
    if (pl.isDirectional())
      throw InputError(FileLoc(scene.sourcePath, "/lights/" + std::to_string(l)),
                       "the photon baseline emits from point and spot lights only (this light is directional)");
    world = unionBounds(world, {pl.position, pl.position});
    result.stats.emittedPowerW += bake::LightEmitter(scene, pl).emittedPowerW();
    LightEmission e = emissionOf(scene, tracer, l, options.seed);
    if (e.cones.empty() || !(e.solidAngle > 0.0) || !(meanComponent(e.intensity) > 0.0)) continue;
    lights.push_back(std::move(e));
  }
  const uint64_t n = options.photonCount;
  assignPhotons(lights, n);
  const double escapeDistance = 2.0 * std::max(1e-300, (world.max - world.min).length());

  PhotonStats ps;
  for (const LightEmission& e : lights) ps.emittedSolidAngleSr += e.solidAngle;
  const uint64_t photons = lights.empty() ? 0 : n;
  uint64_t blocks = 1;
  while (blocks * 2 <= kMaxBlocks && blocks * 2 * kMinPhotonsPerBlock <= photons) blocks *= 2;
  ps.photons = photons;
  ps.blocks = photons ? blocks : 0;

  PhotonTracer pt{scene, tracer, lights, options.seed, extension, escapeDistance};
  // The baker's exact sums (bake/exact_grid_sum.h): the blocks' tree adds up the same whatever its shape.
  const bake::FixedPointScale scale = bake::FixedPointScale::forFluxDensity(result.stats.emittedPowerW, plan.voxelSize);
  BlockRef merged;
  if (photons > 0 && !plan.empty()) {
    merged = tbb::parallel_deterministic_reduce(
        tbb::blocked_range<uint64_t>(0, blocks, 1), BlockRef{},
        [&](const tbb::blocked_range<uint64_t>& r, BlockRef value) {
          if (!value.block) value.block = std::make_shared<Block>(plan, scale);
          Block& out = *value.block;
          for (uint64_t b = r.begin(); b != r.end(); ++b)
            for (const LightEmission& light : lights)
              for (uint64_t p = b; p < light.photonCount; p += blocks) pt.trace(light, light.firstPhoton + p, out);
          return value;
        },
        [](BlockRef a, BlockRef b) {
          if (!a.block) return b;
          if (!b.block) return a;
          a.block->volume.merge(b.block->volume);
          a.block->specularPhotons += b.block->specularPhotons;
          a.block->segments += b.block->segments;
          a.block->specularPower += b.block->specularPower;
          return a;
        },
        tbb::simple_partitioner());
  }

  if (merged.block) {
    const bake::AccumulatedGrids grids = merged.block->volume.finish();
    result.fluence = grids.fluence;
    result.fluenceRgb = grids.fluenceRgb;
    result.flux = grids.flux;
    ps.specularPhotons = merged.block->specularPhotons;
    ps.segments = merged.block->segments;
    result.stats.voxelSamples = merged.block->volume.counters().voxelSamples;
    result.stats.specularPowerW = merged.block->specularPower;
    merged.block.reset();  // the grids live on in `result`
  } else {
    result.fluence = openvdb::FloatGrid::create(0.0f);
    result.fluenceRgb = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
    result.flux = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
  }
  result.fluence->setTransform(plan.transform);
  result.fluenceRgb->setTransform(plan.transform);
  result.flux->setTransform(plan.transform);
  result.stats.vertexRays = ps.photons;
  result.stats.sections = ps.segments;
  result.stats.activeVoxels = result.fluence->activeVoxelCount();
  result.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  result.stats.peakRssBytes = bake::peakResidentBytes();
  if (photonStats) *photonStats = ps;
  return result;
}

}  // namespace caustic::bench
