#include "frames.h"

#include "scene/errors.h"

#include <cctype>
#include <cstdlib>

namespace caustic::bake {
namespace {

// Where the file name starts in `path` (after the last '/').
std::size_t fileNameStart(const std::string& path) {
  const auto slash = path.find_last_of('/');
  return slash == std::string::npos ? 0 : slash + 1;
}

// The runs of '#' in [from, end) of `s`: (position, length) of each.
std::vector<std::pair<std::size_t, std::size_t>> hashRuns(const std::string& s, std::size_t from) {
  std::vector<std::pair<std::size_t, std::size_t>> runs;
  for (std::size_t i = from; i < s.size();) {
    if (s[i] != '#') {
      ++i;
      continue;
    }
    std::size_t j = i;
    while (j < s.size() && s[j] == '#') ++j;
    runs.push_back({i, j - i});
    i = j;
  }
  return runs;
}

// A decimal integer in [0, kMaxFrameNumber] filling all of `text`.
bool parseFrameNumber(const std::string& text, int& out) {
  if (text.empty() || text.size() > 8) return false;
  for (char c : text)
    if (!std::isdigit(static_cast<unsigned char>(c))) return false;
  out = std::atoi(text.c_str());
  return out <= kMaxFrameNumber;
}

}  // namespace

std::vector<int> FrameRange::numbers() const {
  std::vector<int> out;
  for (long long f = first; f <= last; f += step) out.push_back(int(f));
  return out;
}

FrameRange parseFrameRange(const std::string& text) {
  const std::string usage = "--frames '" + text + "': expected A-B or A-B:STEP, frame numbers 0 <= A <= B <= " +
                            std::to_string(kMaxFrameNumber) + " and a step >= 1 (e.g. 1-240, 1-240:10, 12-12 for frame 12 alone)";
  FrameRange r;
  const auto colon = text.find(':');
  const std::string range = text.substr(0, colon);
  const auto dash = range.find('-');
  if (dash == std::string::npos || !parseFrameNumber(range.substr(0, dash), r.first) ||
      !parseFrameNumber(range.substr(dash + 1), r.last) || r.first > r.last)
    throw InputError(usage);
  if (colon != std::string::npos && (!parseFrameNumber(text.substr(colon + 1), r.step) || r.step < 1)) throw InputError(usage);
  return r;
}

bool hasFrameToken(const std::string& path) { return !hashRuns(path, fileNameStart(path)).empty(); }

void checkFramePattern(const std::string& option, const std::string& path) {
  const auto runs = hashRuns(path, fileNameStart(path));
  if (runs.empty())
    throw InputError(option + " '" + path + "': with --frames every output path needs the frame token #### in its file name "
                              "(e.g. OUT.####.vdb: #### is the frame number, zero-padded to four digits), so that each "
                              "frame writes its own file");
  if (runs.size() > 1)
    throw InputError(option + " '" + path + "': the file name has " + std::to_string(runs.size()) +
                     " runs of '#'; expected one frame token (####)");
}

std::string framePath(const std::string& pattern, int frame) {
  const auto runs = hashRuns(pattern, fileNameStart(pattern));
  if (runs.empty()) return pattern;
  const auto [at, width] = runs.back();
  std::string number = std::to_string(frame);
  if (number.size() < width) number.insert(0, width - number.size(), '0');
  return pattern.substr(0, at) + number + pattern.substr(at + width);
}

SplitStem splitFrameToken(const std::string& stem) {
  const auto runs = hashRuns(stem, 0);
  if (runs.empty()) return {stem, ""};
  auto [at, width] = runs.back();
  const auto separator = [](char c) { return c == '.' || c == '_' || c == '-'; };
  std::size_t from = at, to = at + width;
  if (from > 0 && separator(stem[from - 1])) --from;
  else if (to < stem.size() && separator(stem[to])) ++to;
  return {stem.substr(0, from) + stem.substr(to), std::string(width, '#')};
}

}  // namespace caustic::bake
