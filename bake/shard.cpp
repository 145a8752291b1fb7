// Shards of a bake: the option and the balanced task ranges; see shard.h.
#include "shard.h"

#include "scene/errors.h"

#include <charconv>

namespace caustic::bake {
namespace {

bool parseCount(const std::string& s, int& out) {
  if (s.empty() || s.size() > 6) return false;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && end == s.data() + s.size();
}

}  // namespace

ShardSpec parseShardSpec(const std::string& text, const std::string& option) {
  ShardSpec spec;
  const auto slash = text.find('/');
  if (slash == std::string::npos || !parseCount(text.substr(0, slash), spec.index) ||
      !parseCount(text.substr(slash + 1), spec.count) || spec.count < 1 || spec.count > kMaxShards || spec.index < 1 ||
      spec.index > spec.count)
    throw InputError(option + " '" + text + "': expected K/N, shard K of N with 1 <= K <= N <= " + std::to_string(kMaxShards) +
                     " (e.g. 1/4 .. 4/4; a Slurm array task: --shard $((SLURM_ARRAY_TASK_ID + 1))/4)");
  return spec;
}

TaskRange shardTaskRange(const std::vector<uint64_t>& weights, const ShardSpec& spec) {
  // Prefix sums in unsigned __int128: weights * N cannot overflow.
  using Wide = unsigned __int128;
  Wide total = 0;
  for (uint64_t w : weights) total += Wide(w) + 1;
  const auto startOf = [&](int k) {  // the first task whose preceding weight * N >= (k - 1) * total
    if (k > spec.count) return weights.size();
    const Wide target = Wide(unsigned(k - 1)) * total;
    Wide before = 0;
    for (size_t t = 0; t < weights.size(); ++t) {
      if (before * Wide(unsigned(spec.count)) >= target) return t;
      before += Wide(weights[t]) + 1;
    }
    return weights.size();
  };
  return {startOf(spec.index), startOf(spec.index + 1)};
}

}  // namespace caustic::bake
