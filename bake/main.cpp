// caustic-bake: bakes the specular light flux of a scene's lights into a sparse OpenVDB
// file. Wires the command line (bake_command_line.h), the library and the outputs
// (bake_outputs.h) together, and is the only place that catches exceptions.
#include "bake_command_line.h"
#include "bake_outputs.h"
#include "bake_report.h"
#include "baker.h"
#include "process_memory.h"
#include "spectral_response.h"

#include "scene/cli_main.h"
#include "scene/errors.h"
#include "scene/scene_file.h"

#include <CLI/CLI.hpp>

#include <filesystem>
#include <iostream>

namespace {

// What a run prints when it succeeded: warnings always, the summary unless --quiet.
void report(const caustic::bake::BakeCommandLine& command, const caustic::Scene& scene,
            const caustic::bake::BakeResult& result, const std::vector<std::string>& written) {
  // An empty bake is not an error (a scene can be lit only directly), but it is never silent.
  if (const std::string why = caustic::bake::emptyGridReason(scene, result.stats); !why.empty())
    std::cerr << "caustic-bake: warning: " << command.scenePath << ": the grids are empty: " << why << "\n";
  for (const auto& m : result.lightmaps)
    if (const std::string why = caustic::bake::lightmapWarning(m); !why.empty())
      std::cerr << "caustic-bake: warning: " << m.path << ": " << why << "\n";
  if (command.options.quiet) return;
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(command.outPath, ec);
  std::cerr << caustic::bake::formatSummary(result.stats, ec ? 0 : bytes);
  for (const auto& m : result.lightmaps)
    std::cerr << "lightmap of " << m.receiver << ": " << m.powerW << " W on " << m.surfaceArea << " m^2\n";
  for (const std::string& path : written) std::cerr << "wrote " << path << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "caustic-bake: trace light beams from the lights (point, spot, sun) of SCENE (.json, or glTF 2.0 .gltf/.glb) through perfect\n"
      "reflections and refractions and write the caustic flux (fluence, RGB fluence and flux\n"
      "vector, W/m^2) into a sparse OpenVDB file. See docs/scene-format.md and docs/grid-format.md."};
  caustic::bake::BakeCommandLine command;
  command.addOptions(app);
  if (const int status = caustic::parseCommandLine(app, argc, argv, "caustic-bake"); status >= 0) return status;

  return caustic::runReportingErrors("caustic-bake", [&]() -> int {
    // Every output path is checked before any work, against the scene and settings files first and
    // then against every file the scene read (meshes, glTF buffers and images, density grids): a
    // bake never fails late on an output, nor writes over one of its inputs.
    std::vector<caustic::PlannedOutput> outputs = command.validate();
    caustic::checkOutputPaths(outputs, {command.scenePath, command.overrides.settingsPath});
    caustic::Scene scene = caustic::loadSceneFile(command.scenePath, "caustic-bake");
    caustic::applyBakeOverrides(scene, command.overrides);
    caustic::checkOutputPaths(outputs, scene.inputFiles);
    command.applyTo(scene);
    // Every output goes to a temporary file beside it; all are renamed into place together at the
    // end, so a failure (a full disk, a signal) leaves every existing file as it was.
    caustic::bake::BakeOutputs staged(command, scene.lights.size(), outputs, scene.inputFiles);
    caustic::bake::checkDispersionAtSamples(scene);  // the settings are final: the very wavelengths sampled

    const caustic::RayTracer tracer(scene);
    caustic::bake::BakeResult result;
    try {
      result = caustic::bake::bakeCaustics(scene, tracer, command.options);
    } catch (const caustic::bake::WorkingSetError& e) {
      throw caustic::ResourceError(command.scenePath + ": " + e.what());
    }
    caustic::bake::checkFinitePower(scene, result.stats);  // a NaN power is an error, never a skip
    staged.write(result, scene);
    staged.commit();
    report(command, scene, result, staged.paths());
    return caustic::kExitOk;
  });
}
