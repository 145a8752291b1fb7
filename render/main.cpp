// caustic-render: renders a scene with direct light and the caustics baked by caustic-bake into
// a linear EXR (and optionally an sRGB PNG). Thin: parses and validates options, calls the
// library, and is the only place that catches exceptions and picks the exit code
// (0 success, 1 bad input, 2 other failures).
#include "render/caustic_lookup.h"
#include "render/image_output.h"
#include "render/renderer.h"
#include "scene/atomic_write.h"
#include "scene/errors.h"
#include "scene/ray_tracer.h"
#include "scene/scene_json.h"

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
    "point lights (with shadow rays) plus the caustics that caustic-bake stored in a sparse "
    "OpenVDB file, looked up with the surface normal; perfect mirrors and glass are followed "
    "by eye rays. The result is a linear float RGB OpenEXR (radiance, W/(sr m^2) per band) and, "
    "on request, an 8-bit sRGB PNG preview with the scene's exposure. The caustics file must "
    "come from the same scene; --no-direct and --no-caustics show each part alone.";

constexpr const char* kFooter =
    "Exit status: 0 on success, 1 for bad input (options, scene or caustics file, two outputs on "
    "one path), 2 for other failures (e.g. an image that cannot be written: the existing file is "
    "then left untouched), 128 + N when killed by signal N (no temporary file is left).";

struct Args {
  std::string scenePath;
  std::string causticsPath;
  std::string exrPath;
  std::string pngPath;
  bool noDirect = false;
  bool noCaustics = false;
  int spp = 0;
  int width = 0;
  int height = 0;
  int threads = 0;
  double exposure = 0.0;
  bool exposureGiven = false;
  bool quiet = false;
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
}

int run(const Args& a) {
  using namespace caustic;
  const auto start = std::chrono::steady_clock::now();
  validate(a);
  // Every output path is checked before any work, so that no run fails late on one of them.
  std::vector<PlannedOutput> outputs{{"-o", a.exrPath}};
  if (!a.pngPath.empty()) outputs.push_back({"--png", a.pngPath});
  checkOutputPaths(outputs, {a.scenePath, a.noCaustics ? std::string() : a.causticsPath});
  Scene scene = loadScene(a.scenePath);
  applyImageSize(a, scene.camera);
  if (a.exposureGiven) scene.render.exposure = a.exposure;

  const RayTracer tracer(scene);
  std::unique_ptr<render::CausticLookup> lookup;
  if (!a.noCaustics) lookup = std::make_unique<render::CausticLookup>(a.causticsPath);

  render::RenderOptions options;
  options.direct = !a.noDirect;
  options.caustics = !a.noCaustics;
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
    std::printf(" (%dx%d, %d spp%s%s); render %.2f s, total %.2f s\n", stats.width, stats.height,
                stats.samplesPerPixel, a.noDirect ? ", no direct light" : "",
                a.noCaustics ? ", no caustics" : "", stats.seconds, total);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  CLI::App app(kDescription, "caustic-render");
  app.footer(kFooter);
  app.add_option("scene", a.scenePath, "Scene description (JSON)")->required();
  app.add_option("--caustics", a.causticsPath,
                 "Caustics file written by caustic-bake (.vdb); required unless --no-caustics");
  app.add_option("-o,--output", a.exrPath, "Linear float RGB image to write (.exr)")->required();
  app.add_option("--png", a.pngPath, "Also write an 8-bit sRGB preview (.png)");
  app.add_flag("--no-direct", a.noDirect, "Leave out direct light from the point lights");
  app.add_flag("--no-caustics", a.noCaustics, "Leave out the baked caustics (no .vdb needed)");
  app.add_option("--spp", a.spp, "Samples per pixel (default: the scene's render setting)")
      ->check(CLI::Range(1, 1 << 16));
  app.add_option("--width", a.width, "Image width in pixels, overriding the scene camera")
      ->check(CLI::Range(1, 1 << 16));
  app.add_option("--height", a.height, "Image height in pixels, overriding the scene camera")
      ->check(CLI::Range(1, 1 << 16));
  CLI::Option* exposure =
      app.add_option("--exposure", a.exposure, "PNG exposure in stops (default: the scene's)");
  app.add_option("--threads", a.threads, "Worker threads (default 0: all cores)")
      ->check(CLI::Range(0, 4096));
  app.add_flag("-q,--quiet", a.quiet, "No progress line or summary");

  try {
    app.parse(argc, argv);
    a.exposureGiven = exposure->count() > 0;
  } catch (const CLI::Success& e) {  // --help
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "caustic-render: error: " << e.what() << "\nRun with --help for more information.\n";
    return 1;
  }

  try {
    return run(a);
  } catch (const caustic::InputError& e) {
    std::cerr << "caustic-render: error: " << e.what() << "\n";
    return 1;
  } catch (const caustic::OutputError& e) {
    std::cerr << "caustic-render: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "caustic-render: error: " << e.what() << "\n";
    return 2;
  }
}
