// caustic-render: renders a scene with direct light and the caustics baked by caustic-bake into
// a linear EXR (and optionally an sRGB PNG). Thin: parses and validates options, calls the
// library, and is the only place that catches exceptions and picks the exit code
// (scene/cli_main.h: 0 success, 1 bad input, 2 other failures).
#include "render/caustic_lookup.h"
#include "render/caustics_match.h"
#include "render/image_output.h"
#include "render/renderer.h"
#include "scene/atomic_write.h"
#include "scene/cli_main.h"
#include "scene/errors.h"
#include "scene/ray_tracer.h"
#include "scene/scene_file.h"

#include <CLI/CLI.hpp>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

namespace {

constexpr const char* kDescription =
    "caustic-render renders the view of a scene's camera: diffuse surfaces lit directly by the "
    "lights (point, spot and directional, with shadow rays) plus the caustics that caustic-bake stored in a sparse "
    "OpenVDB file, looked up with the surface normal; perfect mirrors and glass are followed "
    "by eye rays. The result is a linear float RGB OpenEXR (radiance, W/(sr m^2) per band) and, "
    "on request, an 8-bit sRGB PNG preview with the scene's exposure. The caustics file must "
    "come from the same scene; --no-direct and --no-caustics show each part alone. In participating media "
    "(scene format version 2) eye and shadow rays are attenuated (Beer-Lambert) and the media scatter the "
    "lights' direct light and the baked specular light towards the camera (single scattering); --no-media "
    "renders as if the scene had no media.";

constexpr const char* kFooter =
    "Exit status: 0 on success, 1 for bad input (options, scene or caustics file, a caustics file "
    "baked for another scene without --force, two outputs on one path), 2 for other failures (e.g. "
    "an image that cannot be written: the existing file is then left untouched), 128 + N when "
    "killed by signal N (no temporary file is left).";

// Images larger than this are refused before any work: the renderer holds a float RGB image and
// its EXR and PNG copies, about 30 bytes per pixel (2 GiB at this size).
constexpr long long kMaxRenderPixels = 1LL << 26;  // 8192 x 8192
constexpr int kMaxImageEdge = 32768;              // as the scene's camera (docs/scene-format.md)

struct Args {
  std::string scenePath;
  std::string causticsPath;
  std::string exrPath;
  std::string pngPath;
  bool noDirect = false;
  bool noCaustics = false;
  bool noMedia = false;
  int spp = 0;
  int width = 0;
  int height = 0;
  int threads = 0;
  double exposure = 0.0;
  bool exposureGiven = false;
  bool quiet = false;
  bool force = false;
};

bool endsWithIgnoringCase(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  return std::equal(suffix.rbegin(), suffix.rend(), s.rbegin(), [](char x, char y) {
    return std::tolower(static_cast<unsigned char>(x)) == std::tolower(static_cast<unsigned char>(y));
  });
}

// Checks what CLI11 cannot express; throws InputError.
void validate(const Args& a) {
  if (!a.noCaustics && a.causticsPath.empty()) {
    throw caustic::InputError("--caustics FILE.vdb is required (or pass --no-caustics)");
  }
  if (!endsWithIgnoringCase(a.exrPath, ".exr")) {
    throw caustic::InputError("-o: the image must be an .exr file, got '" + a.exrPath + "'");
  }
  if (!a.pngPath.empty() && !endsWithIgnoringCase(a.pngPath, ".png")) {
    throw caustic::InputError("--png: the preview must be a .png file, got '" + a.pngPath + "'");
  }
  if (a.exposureGiven && !std::isfinite(a.exposure)) {
    throw caustic::InputError("--exposure must be a finite number of stops");
  }
}

// --width/--height override the scene camera; one of them alone keeps the aspect ratio.
void applyImageSize(const Args& a, caustic::Camera& camera) {
  if (a.width > 0 && a.height > 0) {
    camera.width = a.width;
    camera.height = a.height;
  } else if (a.width > 0) {
    camera.height = std::max(1, int(std::lround(double(a.width) * camera.height / camera.width)));
    camera.width = a.width;
  } else if (a.height > 0) {
    camera.width = std::max(1, int(std::lround(double(a.height) * camera.width / camera.height)));
    camera.height = a.height;
  }
  const long long pixels = (long long)camera.width * camera.height;
  if (pixels > kMaxRenderPixels) {
    throw caustic::InputError((a.width > 0 || a.height > 0 ? std::string("--width/--height") : "the scene's /camera") +
                              ": an image of " + std::to_string(camera.width) + " x " + std::to_string(camera.height) +
                              " = " + std::to_string(pixels) + " pixels is over the limit of " +
                              std::to_string(kMaxRenderPixels) + " pixels (8192 x 8192)");
  }
}

int run(const Args& a) {
  using namespace caustic;
  const auto start = std::chrono::steady_clock::now();
  validate(a);
  // Every output path is checked before any work, so that no run fails late on one of them.
  std::vector<PlannedOutput> outputs{{"-o", a.exrPath}};
  if (!a.pngPath.empty()) outputs.push_back({"--png", a.pngPath});
  checkOutputPaths(outputs, {a.scenePath, a.noCaustics ? std::string() : a.causticsPath});
  Scene scene = loadSceneFile(a.scenePath, "caustic-render");
  // And against every file the scene read (meshes, glTF buffers and images, density grids).
  std::vector<std::string> inputs = scene.inputFiles;
  if (!a.noCaustics) inputs.push_back(a.causticsPath);
  checkOutputPaths(outputs, inputs);
  applyImageSize(a, scene.camera);
  if (a.exposureGiven) scene.render.exposure = a.exposure;

  const RayTracer tracer(scene);
  std::unique_ptr<render::CausticLookup> lookup;
  if (!a.noCaustics) {
    lookup = std::make_unique<render::CausticLookup>(a.causticsPath);
    // The caustics must come from this scene: voxel size, bounds and scene hash (docs/grid-format.md).
    const std::vector<std::string> mismatches = render::causticsMismatches(lookup->fileMetadata(), a.causticsPath, scene);
    if (!mismatches.empty() && !a.force) {
      std::string message = a.causticsPath + ": baked for another scene: " + mismatches.front();
      for (size_t i = 1; i < mismatches.size(); ++i) message += "; " + mismatches[i];
      throw InputError(message + "; bake the scene again, or pass --force to render with these caustics anyway");
    }
    for (const std::string& m : mismatches) std::fprintf(stderr, "caustic-render: warning (--force): %s\n", m.c_str());
  }

  render::RenderOptions options;
  options.direct = !a.noDirect;
  options.caustics = !a.noCaustics;
  options.media = !a.noMedia;
  options.samplesPerPixel = a.spp;
  options.threads = a.threads;
  options.quiet = a.quiet;
  render::RenderStats stats;
  const render::Image image = render::renderImage(scene, tracer, lookup.get(), options, &stats);

  // Both images are written to temporary files first and renamed into place together: both or
  // neither, and a failure never touches (or removes) an existing file.
  StagedOutput exr(a.exrPath, "image");
  std::unique_ptr<StagedOutput> png;
  render::writeExr(image, exr);
  if (!a.pngPath.empty()) {
    png = std::make_unique<StagedOutput>(a.pngPath, "image");
    render::writePng(image, *png, scene.render.exposure);
  }
  commitAll({&exr, png.get()});

  if (!a.quiet) {
    const double total =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (stats.nonFiniteSamples > 0) {
      std::fprintf(stderr, "caustic-render: warning: %llu non-finite samples were set to 0\n",
                   static_cast<unsigned long long>(stats.nonFiniteSamples));
    }
    std::printf("caustic-render: wrote %s", a.exrPath.c_str());
    if (!a.pngPath.empty()) std::printf(" and %s", a.pngPath.c_str());
    std::printf(" (%dx%d, %d spp%s%s%s); render %.2f s, total %.2f s\n", stats.width, stats.height,
                stats.samplesPerPixel, a.noDirect ? ", no direct light" : "",
                a.noCaustics ? ", no caustics" : "", a.noMedia ? ", no media" : "", stats.seconds, total);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  CLI::App app(kDescription, "caustic-render");
  app.footer(kFooter);
  app.add_option("scene", a.scenePath, "Scene description (native JSON, or glTF 2.0 .gltf/.glb)")->required();
  app.add_option("--caustics", a.causticsPath,
                 "Caustics file written by caustic-bake (.vdb); required unless --no-caustics");
  app.add_option("-o,--output", a.exrPath, "Linear float RGB image to write (.exr)")->required();
  app.add_option("--png", a.pngPath, "Also write an 8-bit sRGB preview (.png)");
  app.add_flag("--no-direct", a.noDirect,
               "Leave out direct light from the lights (on surfaces and its single scattering in media)");
  app.add_flag("--no-caustics", a.noCaustics,
               "Leave out the baked caustics (on surfaces and their single scattering in media; no .vdb needed)");
  app.add_flag("--no-media", a.noMedia,
               "Render as if the scene had no participating media: no single scattering and no attenuation by "
               "them, so the surfaces show as in clear air (absorbing glass still absorbs)");
  app.add_option("--spp", a.spp, "Samples per pixel (default: the scene's render setting)")
      ->check(CLI::Range(1, 1 << 16));
  app.add_option("--width", a.width, "Image width in pixels, overriding the scene camera")
      ->check(CLI::Range(1, kMaxImageEdge));
  app.add_option("--height", a.height, "Image height in pixels, overriding the scene camera")
      ->check(CLI::Range(1, kMaxImageEdge));
  CLI::Option* exposure =
      app.add_option("--exposure", a.exposure, "PNG exposure in stops (default: the scene's)");
  app.add_option("--threads", a.threads, "Worker threads (default 0: all cores)")
      ->check(CLI::Range(0, 4096));
  app.add_flag("-q,--quiet", a.quiet, "No progress line or summary");
  app.add_flag("--force", a.force,
               "Render with a caustics file whose metadata (voxel size, bounds, scene hash) does not match the "
               "scene: each mismatch becomes a warning instead of an error");

  if (const int status = caustic::parseCommandLine(app, argc, argv, "caustic-render"); status >= 0) return status;
  a.exposureGiven = exposure->count() > 0;
  return caustic::runReportingErrors("caustic-render", [&] { return run(a); });
}
