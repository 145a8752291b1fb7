// caustic-bake: bakes the specular light flux of a scene's point lights into a sparse OpenVDB
// file. Parses options, calls the library, and is the only place that catches exceptions.
#include "bake_report.h"
#include "baker.h"

#include "scene/errors.h"
#include "scene/scene_json.h"

#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{
      "caustic-bake: trace light beams from the point lights of SCENE.json through perfect\n"
      "reflections and refractions and write the caustic flux (fluence, RGB fluence and flux\n"
      "vector, W/m^2) into a sparse OpenVDB file. See docs/scene-format.md and docs/grid-format.md."};
  std::string scenePath, outPath, statsPath;
  caustic::bake::BakeOptions options;
  app.add_option("scene", scenePath, "scene description (JSON)")->required();
  app.add_option("-o,--output", outPath, "output .vdb file")->required();
  app.add_option("--stats", statsPath, "also write the bake statistics as JSON to this file");
  app.add_option("--light-image", options.lightImagePicture,
                 "also write the subdivided light image as a PNG (cube faces +x -x +y / -y +z -z; "
                 "brighter: finer cells; dark edges: cell borders)");
  double tolerance = -1.0;
  app.add_option("--tolerance", tolerance,
                 "refine the light image until the triangle-area and wavefront flux densities agree to this "
                 "fraction at every beam's receiver, or the maximum level is reached (overrides bake.tolerance; "
                 "the summary says which)")
      ->check(CLI::NonNegativeNumber);
  std::string fluxModel;
  app.add_option("--flux-model", fluxModel, "flux density of smooth beams (overrides bake.flux_model)")
      ->check(CLI::IsMember({"triangle-area", "wavefront"}));
  app.add_flag("--error-grid", options.modelErrorGrid,
               "also write the grid flux_model_error: |wavefront - triangle-area| flux density per voxel, "
               "the a-posteriori error estimate (W/m^2)");
  app.add_flag("-q,--quiet", options.quiet, "no progress line and no summary");
  app.add_option("--threads", options.threads, "worker threads (0: all cores)")->check(CLI::NonNegativeNumber);
  CLI11_PARSE(app, argc, argv);

  try {
    const std::filesystem::path outFolder = std::filesystem::path(outPath).parent_path();
    if (!outFolder.empty() && !std::filesystem::is_directory(outFolder))
      throw caustic::OutputError(outPath + ": cannot write: folder '" + outFolder.string() + "' does not exist");
    caustic::Scene scene = caustic::loadScene(scenePath);
    if (tolerance >= 0.0) scene.bake.tolerance = tolerance;
    if (!fluxModel.empty())
      scene.bake.fluxModel = fluxModel == "wavefront" ? caustic::FluxModel::Wavefront : caustic::FluxModel::TriangleArea;
    const caustic::RayTracer tracer(scene);
    const auto result = caustic::bake::bakeCaustics(scene, tracer, options);
    caustic::bake::writeCausticsVdb(result, scene, outPath);
    if (!statsPath.empty()) {
      try {
        caustic::bake::writeJsonFile(caustic::bake::statsToJson(result.stats), statsPath);
      } catch (...) {
        std::error_code ec;
        std::filesystem::remove(outPath, ec);  // nothing half-written: no .vdb without its stats
        throw;
      }
    }
    if (!options.quiet) {
      std::error_code ec;
      const auto bytes = std::filesystem::file_size(outPath, ec);
      std::cerr << caustic::bake::formatSummary(result.stats, ec ? 0 : bytes);
      std::cerr << "wrote " << outPath << "\n";
    }
    return 0;
  } catch (const caustic::InputError& e) {  // bad scene or options
    std::cerr << "caustic-bake: error: " << e.what() << "\n";
    return 1;
  } catch (const caustic::ResourceError& e) {  // settings the machine cannot satisfy
    std::cerr << "caustic-bake: error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "caustic-bake: error: " << e.what() << "\n";
    return 2;
  }
}
