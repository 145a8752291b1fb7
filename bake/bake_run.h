// One caustic-bake run from its command line: the checks of every output before any work, the
// scene, the bake, the outputs written and committed together (bake_outputs.h), and what is
// reported on stderr. A still is one run; a frame sequence (frame_sequence.h) is one run per frame.
#pragma once
#include "bake_command_line.h"

#include <functional>
#include <memory>
#include <set>
#include <string>

namespace caustic::bake {

// How a run bakes its scene (final, settings applied): a still bake (bakeStill: a tracer and
// bakeCaustics) or the next frame of an incremental sequence (incremental_bake.h).
using SceneBake = std::function<BakeResult(std::shared_ptr<const Scene> scene, const BakeOptions& options)>;
BakeResult bakeStill(std::shared_ptr<const Scene> scene, const BakeOptions& options);

// Bakes `command` (validated; under --frames, the command of one frame: BakeCommandLine::atFrame)
// and commits its outputs, all or none. With a `frame` the scene is loaded at that frame
// (scene_file.h) and the grids carry its number and time. glTF warnings already in
// `printedWarnings` are not printed again. Throws what the library throws (main reports it).
void bakeAndWrite(const BakeCommandLine& command, const SceneFrame* frame = nullptr,
                  std::set<std::string>* printedWarnings = nullptr, const SceneBake& bake = bakeStill);

}  // namespace caustic::bake
