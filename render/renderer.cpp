// Image rendering over 16x16 tiles with tbb::parallel_for; one caustic sampler (ValueAccessors)
// per tile, jittered samples seeded per pixel, a throttled progress line on stderr.
#include "render/renderer.h"

#include "render/camera_rays.h"
#include "render/shade.h"
#include "render/volume_scattering.h"
#include "scene/caustic_grids.h"
#include "scene/errors.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace caustic::render {
namespace {

using Clock = std::chrono::steady_clock;
constexpr double kProgressDelaySeconds = 1.0;       // quiet for renders shorter than this
constexpr double kProgressPeriodSeconds = 0.25;     // at most this often on a terminal
constexpr double kProgressLogPeriodSeconds = 5.0;   // one line per this when stderr is a file

// SplitMix64: a small, well-mixed generator; seeded per pixel.
struct SplitMix64 {
  uint64_t state;
  uint64_t next() {
    uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double uniform() { return double(next() >> 11) * 0x1.0p-53; }  // [0, 1)
};

class Progress {
 public:
  Progress(size_t total, bool quiet)
      : total_(total),
        quiet_(quiet),
        terminal_(::isatty(::fileno(stderr)) != 0),
        start_(Clock::now()) {}
  void tileDone() {
    const size_t done = ++done_;
    if (quiet_) return;
    const double t = seconds();
    if (t < kProgressDelaySeconds) return;
    std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);
    const double period = terminal_ ? kProgressPeriodSeconds : kProgressLogPeriodSeconds;
    if (!lock.owns_lock() || (t - lastPrint_ < period && done != total_)) return;
    if (done <= lastPrintedDone_) return;  // a slower thread with an older count
    lastPrint_ = t;
    lastPrintedDone_ = done;
    std::fprintf(stderr, "%scaustic-render: rendering %3d%% (%zu/%zu tiles, %.1f s)%s",
                 terminal_ ? "\r" : "", int(100.0 * double(done) / double(total_)), done, total_,
                 t, terminal_ ? "" : "\n");
    std::fflush(stderr);
  }
  void finish() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (lastPrintedDone_ == 0) return;  // never printed: a short render stays quiet
    if (lastPrintedDone_ != total_) {
      std::fprintf(stderr, "%scaustic-render: rendering 100%% (%zu/%zu tiles, %.1f s)%s",
                   terminal_ ? "\r" : "", total_, total_, seconds(), terminal_ ? "" : "\n");
    }
    if (terminal_) std::fputc('\n', stderr);
  }
  double seconds() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }

 private:
  size_t total_;
  bool quiet_;
  bool terminal_;
  Clock::time_point start_;
  std::atomic<size_t> done_{0};
  std::mutex mutex_;
  double lastPrint_ = 0.0;
  size_t lastPrintedDone_ = 0;
};

}  // namespace

void RenderOptions::validate() const {
  if (samplesPerPixel < 0) {
    throw InputError("samples per pixel must be >= 1, got " + std::to_string(samplesPerPixel));
  }
  if (threads < 0) throw InputError("threads must be >= 0, got " + std::to_string(threads));
}

void pixelSamples(int x, int y, int count, SamplePoint* out) {
  if (count == 1) {
    out[0] = {x + 0.5, y + 0.5};
    return;
  }
  SplitMix64 rng{kPixelSeed ^ (uint64_t(uint32_t(x)) << 32 | uint64_t(uint32_t(y)))};
  rng.next();
  const int k = int(std::floor(std::sqrt(double(count))));
  for (int i = 0; i < count; ++i) {
    const double jx = rng.uniform();
    const double jy = rng.uniform();
    if (i < k * k) {
      out[i] = {x + (i % k + jx) / k, y + (i / k + jy) / k};
    } else {
      out[i] = {x + jx, y + jy};
    }
  }
}

Image renderImage(const Scene& scene, const RayTracer& tracer, const CausticLookup* lookup,
                  const RenderOptions& options, RenderStats* stats) {
  options.validate();
  if (options.caustics && !lookup) {
    throw std::invalid_argument("renderImage: caustics requested without a CausticLookup");
  }
  const int spp = options.samplesPerPixel > 0 ? options.samplesPerPixel
                                              : std::max(1, scene.render.samplesPerPixel);
  const PinholeCamera camera(scene.camera);
  const int width = camera.width();
  const int height = camera.height();
  // Single scattering only where some region scatters (scene/medium.h); attenuation alone needs
  // no VolumeScattering.
  // Issue 32: the grids say whether they carry the direct light inside bounded media; then
  // shadow rays stop at index-matched boundaries, so that light is not added twice.
  bool directLightStored = options.directLightStored;
  // A file from before the key (it has the baker's other metadata) stored that light.
  if (options.caustics && lookup) {
    const openvdb::MetaMap& meta = lookup->fileMetadata();
    if (auto m = meta.getMetadata<openvdb::BoolMetadata>(grids::kMetaDirectLightStored))
      directLightStored = directLightStored || m->value();
    else if (meta.getMetadata<openvdb::Int32Metadata>(grids::kMetaFormatVersion))
      directLightStored = true;
  }
  std::unique_ptr<VolumeScattering> volume;
  if (options.media && sceneHasScatteringMedia(scene) && (options.direct || options.caustics))
    volume = std::make_unique<VolumeScattering>(
        scene, tracer, options.caustics ? lookup : nullptr,
        VolumeOptions{options.direct, options.caustics, options.denseLeafFraction, !directLightStored});
  const SurfaceShader shader(scene, tracer, ShadeOptions{options.direct, options.caustics, options.media, !directLightStored},
                             volume.get());

  Image image(width, height);
  const int tilesX = (width + kTileSize - 1) / kTileSize;
  const int tilesY = (height + kTileSize - 1) / kTileSize;
  const size_t tileCount = size_t(tilesX) * size_t(tilesY);
  Progress progress(tileCount, options.quiet);
  std::atomic<uint64_t> nonFinite{0};
  std::atomic<uint64_t> depthLimited{0};

  auto renderTile = [&](size_t tile) {
    const int x0 = int(tile % size_t(tilesX)) * kTileSize;
    const int y0 = int(tile / size_t(tilesX)) * kTileSize;
    const int x1 = std::min(width, x0 + kTileSize);
    const int y1 = std::min(height, y0 + kTileSize);
    std::optional<CausticLookup::Sampler> sampler;
    if (options.caustics) sampler.emplace(*lookup);
    std::optional<VolumeScattering::Thread> volumeThread;
    if (volume) volumeThread.emplace(volume->thread(sampler ? &*sampler : nullptr));
    ShadeCounters counters;
    std::vector<SamplePoint> points(static_cast<size_t>(spp));
    for (int y = y0; y < y1; ++y) {
      for (int x = x0; x < x1; ++x) {
        pixelSamples(x, y, spp, points.data());
        Rgb sum(0.0);
        for (int i = 0; i < spp; ++i) {
          const SamplePoint& s = points[size_t(i)];
          if (volumeThread) volumeThread->startSample(x, y, i, spp);
          sum += shader.radiance(camera.rayThrough(s.x, s.y), sampler ? &*sampler : nullptr,
                                 counters, volumeThread ? &*volumeThread : nullptr);
        }
        Rgb mean = sum / double(spp);
        if (!isFinite(mean)) {  // cannot happen after the shader's guard; kept as the last wall
          ++counters.nonFinite;
          mean = Rgb(0.0);
        }
        float* px = image.pixel(x, y);
        for (int c = 0; c < 3; ++c) {
          const float v = float(mean[c]);
          px[c] = std::isfinite(v) ? v : 0.0f;  // overflow of double -> float
        }
      }
    }
    nonFinite += counters.nonFinite + (sampler ? sampler->nonFiniteCount() : 0) +
                 (volumeThread ? volumeThread->nonFiniteCount() : 0);
    depthLimited += counters.depthLimited;
    progress.tileDone();
  };

  tbb::task_arena arena(options.threads > 0 ? options.threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, tileCount, 1),
                      [&](const tbb::blocked_range<size_t>& r) {
                        for (size_t t = r.begin(); t != r.end(); ++t) renderTile(t);
                      });
  });
  progress.finish();

  if (stats) {
    stats->width = width;
    stats->height = height;
    stats->samplesPerPixel = spp;
    stats->samples = uint64_t(width) * uint64_t(height) * uint64_t(spp);
    stats->nonFiniteSamples = nonFinite.load();
    stats->depthLimitedPaths = depthLimited.load();
    stats->seconds = progress.seconds();
  }
  return image;
}

}  // namespace caustic::render
