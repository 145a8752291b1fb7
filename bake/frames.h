// Frame numbers and the paths of frame sequences, for caustic-bake --frames (issue 29 item 1):
//
// * A range "A-B" or "A-B:STEP": the frames A, A + STEP, ... up to B (0 <= A <= B, STEP >= 1).
// * The frame token of a path: the run of '#' in its file name ("OUT.####.vdb"), replaced by the
//   frame number zero-padded to the run's length, never cut (frame 12: "OUT.0012.vdb"; frame
//   12345: "OUT.12345.vdb"). Four '#' give the names Blender's and Houdini's volume-sequence
//   imports expect (Blender: "Sequence" volumes and image sequences, the number last before the
//   extension; Houdini: $F4). '#' in folder names is taken literally.
#pragma once
#include <string>
#include <vector>

namespace caustic::bake {

inline constexpr int kMaxFrameNumber = 99999999;
inline constexpr double kDefaultFramesPerSecond = 24.0;

struct FrameRange {
  int first = 0, last = 0, step = 1;
  std::vector<int> numbers() const;  // first, first + step, ... <= last
};

// Parses "A-B" or "A-B:STEP" (decimal integers). Throws InputError naming --frames.
FrameRange parseFrameRange(const std::string& text);

// True if the path's file name holds a run of '#'.
bool hasFrameToken(const std::string& path);

// Throws InputError "OPTION: 'PATH' has no #### ..." unless the file name of `path` holds exactly
// one run of '#'.
void checkFramePattern(const std::string& option, const std::string& path);

// `pattern` with its frame token replaced by `frame`, zero-padded to the token's length; `pattern`
// itself when it has none.
std::string framePath(const std::string& pattern, int frame);

// The file name stem of `path` without its frame token and the one separator ('.', '_', '-')
// before or after it ("OUT.####" -> "OUT"), and the token itself ("####"); the stem as it is and
// an empty token when it has none.
struct SplitStem {
  std::string stem, token;
};
SplitStem splitFrameToken(const std::string& stem);

}  // namespace caustic::bake
