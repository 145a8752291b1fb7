// caustic-bake: bakes the specular light flux of a scene's lights into a sparse OpenVDB
// file. Wires the command line (bake_command_line.h) to one bake (bake_run.h) or a frame sequence
// (frame_sequence.h), and is the only place that catches exceptions.
#include "bake_command_line.h"
#include "bake_run.h"
#include "frame_sequence.h"

#include "scene/cli_main.h"

#include <CLI/CLI.hpp>

int main(int argc, char** argv) {
  CLI::App app{
      "caustic-bake: trace light beams from the lights (point, spot, sun) of SCENE (.json, or glTF 2.0 .gltf/.glb) through perfect\n"
      "reflections and refractions and write the caustic flux (fluence, RGB fluence and flux\n"
      "vector, W/m^2) into a sparse OpenVDB file; with --frames, one file per frame of an animation.\n"
      "See docs/scene-format.md and docs/grid-format.md."};
  caustic::bake::BakeCommandLine command;
  command.addOptions(app);
  if (const int status = caustic::parseCommandLine(app, argc, argv, "caustic-bake"); status >= 0) return status;

  return caustic::runReportingErrors("caustic-bake", [&]() -> int {
    command.validate();  // every option, and under --frames the frame token of every output path
    if (command.frames) caustic::bake::bakeFrameSequence(command);
    else caustic::bake::bakeAndWrite(command);
    return caustic::kExitOk;
  });
}
