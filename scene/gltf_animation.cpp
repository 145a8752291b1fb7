#include "gltf_animation.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace caustic::gltf {
namespace {

// Quaternions closer than this (1 - |a.b|) are interpolated linearly: sin(angle) would be
// below ~1e-6 and the slerp weights lose their digits.
constexpr double kSlerpLinearBelow = 1e-12;

std::string seconds(double t) {
  std::ostringstream s;
  s.precision(9);
  s << t << " s";
  return s.str();
}

const char* propertyName(AnimatedProperty p) {
  return p == AnimatedProperty::Translation ? "translation" : p == AnimatedProperty::Rotation ? "rotation" : "scale";
}

// One sampler's keys for a property, read once per (sampler, property).
struct SamplerKeys {
  Interpolation interpolation = Interpolation::Linear;
  std::vector<double> times;
  std::vector<std::array<double, 4>> values;
};

SamplerKeys readSampler(const tinygltf::Model& model, const tinygltf::AnimationSampler& sampler, AnimatedProperty property,
                        const std::string& at, const GltfReader& reader) {
  SamplerKeys keys;
  if (sampler.interpolation == "LINEAR") {
    keys.interpolation = Interpolation::Linear;
  } else if (sampler.interpolation == "STEP") {
    keys.interpolation = Interpolation::Step;
  } else if (sampler.interpolation == "CUBICSPLINE") {
    reader.fail(at + "/interpolation", "CUBICSPLINE interpolation is not supported (LINEAR and STEP are); re-export the "
                                       "animation sampled with linear keys (Blender: Animation > Always Sample Animations)");
  } else {
    reader.fail(at + "/interpolation", "expected \"LINEAR\", \"STEP\" or \"CUBICSPLINE\", got \"" + sampler.interpolation + "\"");
  }
  keys.times = readScalarAccessor(model, sampler.input, at + "/input", reader);
  const std::string accessor = " (accessor " + std::to_string(sampler.input) + ")";
  if (!(keys.times[0] >= 0.0))
    reader.fail(at + "/input", "key time 0 is " + seconds(keys.times[0]) + accessor + "; key times are >= 0 (glTF 2.0 spec 3.11)");
  for (std::size_t i = 1; i < keys.times.size(); ++i)
    if (!(keys.times[i] > keys.times[i - 1]))
      reader.fail(at + "/input", "key time " + std::to_string(i) + " (" + seconds(keys.times[i]) + ") is not after key time " +
                                     std::to_string(i - 1) + " (" + seconds(keys.times[i - 1]) + ")" + accessor +
                                     ": key times must be strictly increasing (glTF 2.0 spec 3.11)");
  const std::string outputAt = at + "/output";
  if (property == AnimatedProperty::Rotation) {
    keys.values = readRotationAccessor(model, sampler.output, outputAt, reader);
  } else {
    for (const Vec3& v : readVec3Accessor(model, sampler.output, outputAt, reader)) keys.values.push_back({v.x(), v.y(), v.z(), 0.0});
  }
  if (keys.values.size() != keys.times.size())
    reader.fail(outputAt, std::to_string(keys.values.size()) + " values (accessor " + std::to_string(sampler.output) + ") for " +
                              std::to_string(keys.times.size()) + " key times" + accessor +
                              ": a LINEAR or STEP sampler has one value per key time");
  if (property == AnimatedProperty::Rotation) {
    for (std::size_t i = 0; i < keys.values.size(); ++i) {
      auto& q = keys.values[i];
      const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
      if (!(n > 0.0) || !std::isfinite(n))
        reader.fail(outputAt, "value " + std::to_string(i) + " is not a rotation (a quaternion of length 0)");
      for (double& c : q) c /= n;
    }
  }
  return keys;
}

}  // namespace

std::vector<AnimationChannel> readAnimationChannels(const tinygltf::Model& model, GltfReader& reader) {
  std::vector<AnimationChannel> channels;
  std::map<std::pair<int, AnimatedProperty>, std::string> targeted;  // -> the channel's pointer
  for (std::size_t a = 0; a < model.animations.size(); ++a) {
    const tinygltf::Animation& animation = model.animations[a];
    const std::string animationAt = "/animations/" + std::to_string(a);
    for (std::size_t c = 0; c < animation.channels.size(); ++c) {
      const tinygltf::AnimationChannel& ch = animation.channels[c];
      const std::string at = animationAt + "/channels/" + std::to_string(c);
      if (ch.target_path == "weights") {
        reader.warn("morph animation", at + "/target/path", "animations of morph target weights are ignored");
        continue;
      }
      AnimatedProperty property;
      if (ch.target_path == "translation") property = AnimatedProperty::Translation;
      else if (ch.target_path == "rotation") property = AnimatedProperty::Rotation;
      else if (ch.target_path == "scale") property = AnimatedProperty::Scale;
      else
        reader.fail(at + "/target/path", "expected \"translation\", \"rotation\", \"scale\" or \"weights\", got \"" +
                                             ch.target_path + "\"");
      if (ch.target_node < 0) {
        reader.warn("untargeted animation", at + "/target", "animation channels without a target node are ignored");
        continue;
      }
      if (std::size_t(ch.target_node) >= model.nodes.size())
        reader.fail(at + "/target/node", "node index " + std::to_string(ch.target_node) + " is out of range (the file has " +
                                             std::to_string(model.nodes.size()) + " nodes)");
      if (!model.nodes[std::size_t(ch.target_node)].matrix.empty())
        reader.fail(at + "/target/node", "node " + std::to_string(ch.target_node) +
                                             " has a matrix; an animated node must give translation, rotation and scale "
                                             "instead (glTF 2.0 spec 3.11)");
      if (ch.sampler < 0 || std::size_t(ch.sampler) >= animation.samplers.size())
        reader.fail(at + "/sampler", "sampler index " + std::to_string(ch.sampler) + " is out of range (the animation has " +
                                         std::to_string(animation.samplers.size()) + " samplers)");
      const auto [it, fresh] = targeted.insert({{ch.target_node, property}, at});
      if (!fresh)
        reader.fail(at + "/target", "targets the " + std::string(propertyName(property)) + " of node " +
                                        std::to_string(ch.target_node) + ", as " + it->second +
                                        " does; the file's animations play together, so each node property may have one channel");
      const std::string samplerAt = animationAt + "/samplers/" + std::to_string(ch.sampler);
      SamplerKeys keys = readSampler(model, animation.samplers[std::size_t(ch.sampler)], property, samplerAt, reader);
      AnimationChannel channel;
      channel.node = ch.target_node;
      channel.property = property;
      channel.interpolation = keys.interpolation;
      channel.times = std::move(keys.times);
      channel.values = std::move(keys.values);
      channel.pointer = at;
      channels.push_back(std::move(channel));
    }
  }
  return channels;
}

std::array<double, 4> slerp(const std::array<double, 4>& a, const std::array<double, 4>& b, double u) {
  double d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
  const double sign = d < 0.0 ? -1.0 : 1.0;  // the shorter arc: q and -q are the same rotation
  d = std::min(std::abs(d), 1.0);
  double wa = 1.0 - u, wb = u;
  if (1.0 - d > kSlerpLinearBelow) {
    const double angle = std::acos(d), s = std::sin(angle);
    wa = std::sin((1.0 - u) * angle) / s;
    wb = std::sin(u * angle) / s;
  }
  std::array<double, 4> q;
  for (int i = 0; i < 4; ++i) q[i] = wa * a[i] + sign * wb * b[i];
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (double& c : q) c /= n;
  return q;
}

std::array<double, 4> sampleChannel(const AnimationChannel& channel, double timeSeconds) {
  const std::vector<double>& t = channel.times;
  if (!(timeSeconds > t.front())) return channel.values.front();
  if (timeSeconds >= t.back()) return channel.values.back();
  // t[k] <= time < t[k + 1]
  const std::size_t k = std::size_t(std::upper_bound(t.begin(), t.end(), timeSeconds) - t.begin()) - 1;
  const std::array<double, 4>& a = channel.values[k];
  if (channel.interpolation == Interpolation::Step) return a;
  const std::array<double, 4>& b = channel.values[k + 1];
  const double u = (timeSeconds - t[k]) / (t[k + 1] - t[k]);
  if (channel.property == AnimatedProperty::Rotation) return slerp(a, b, u);
  std::array<double, 4> v;
  for (int i = 0; i < 4; ++i) v[i] = (1.0 - u) * a[i] + u * b[i];
  return v;
}

NodePoses sampleAnimations(const std::vector<AnimationChannel>& channels, double timeSeconds) {
  NodePoses poses;
  for (const AnimationChannel& channel : channels) {
    const std::array<double, 4> v = sampleChannel(channel, timeSeconds);
    AnimatedTrs& trs = poses[channel.node];
    if (channel.property == AnimatedProperty::Translation) trs.translation = Vec3(v[0], v[1], v[2]);
    else if (channel.property == AnimatedProperty::Scale) trs.scale = Vec3(v[0], v[1], v[2]);
    else trs.rotation = v;
  }
  return poses;
}

}  // namespace caustic::gltf
