// caustic-bake --frames A-B[:STEP] (issue 29 item 1): one bake per frame, in order, each exactly
// the bake of that frame alone (--frames N-N): frame f's scene is the glTF file's animations
// sampled at t = f / fps (or the sequence's file for f), its outputs the paths with #### replaced
// by f (frames.h), its grids tagged with the frame and time (docs/grid-format.md). Unless
// --no-incremental, a frame re-traces only the light-image tiles whose rays met what changed
// since the previous frame (the seed paper's section 5.1, "Incremental Update of Light Beams";
// incremental_bake.h), with the same grids bit for bit.
//
// Every frame's outputs are checked before the first frame is baked (folders, clashes between any
// two outputs of any frames, with the scene files too; a numbered sequence's scene files must
// exist), then each frame's are committed together like a still's (bake_outputs.h): a failure at
// frame k leaves frame k's files as they were, and the frames before it written.
#pragma once
#include "bake_command_line.h"

namespace caustic::bake {

// `command` validated, with command.frames set. Throws what bakeAndWrite throws, after a line on
// stderr naming the frame that failed and the frames already written.
void bakeFrameSequence(const BakeCommandLine& command);

// The checks made before the first frame (above). Throws InputError or OutputError.
void checkFrameSequencePaths(const BakeCommandLine& command);

}  // namespace caustic::bake
