// glTF 2.0 node animations (spec 3.11 "Animations", Appendix C "Interpolation") sampled at one
// time, for the frames of caustic-bake --frames (issue 29 item 1; the seed paper's section 5.1
// proposes re-tracing only what an animated object touches, which needs the frames first).
//
// * Channels targeting a node's translation, rotation or scale are read; "weights" (morph
//   targets) are ignored with a warning, as morph targets are.
// * Samplers: LINEAR (translation and scale interpolated linearly, rotation by spherical linear
//   interpolation along the shorter arc, Appendix C) and STEP (the value of the key at or before
//   the time). CUBICSPLINE is refused with the sampler's pointer.
// * Before the first key time a channel holds its first value, after the last its last (the
//   spec leaves it to the implementation; this is what Blender and three.js do).
// * Every accessor is read with the bounds checks of gltf_reader.h; the input must be float
//   SCALAR key times, >= 0 and strictly increasing (3.11), with as many output values as times.
//   Errors are InputError "FILE: /json/pointer: ..." naming the sampler's input or output.
// * A node targeted by a channel must not have a `matrix` (3.11: "only TRS properties may be
//   present"), and no two channels may target the same node and property.
#pragma once
#include "gltf_reader.h"
#include "vec.h"

#include <array>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace caustic::gltf {

enum class Interpolation { Linear, Step };
enum class AnimatedProperty { Translation, Rotation, Scale };

// One channel with its sampler's keys: times in seconds (strictly increasing) and one value per
// time (translation and scale: x, y, z in the first three; rotation: the quaternion x, y, z, w,
// normalized).
struct AnimationChannel {
  int node = -1;
  AnimatedProperty property = AnimatedProperty::Translation;
  Interpolation interpolation = Interpolation::Linear;
  std::vector<double> times;
  std::vector<std::array<double, 4>> values;
  std::string pointer;  // "/animations/0/channels/1"
};

// Reads and checks every channel of every animation of `model` (the file's animations all play
// together). Throws InputError naming the file and the JSON pointer.
std::vector<AnimationChannel> readAnimationChannels(const tinygltf::Model& model, GltfReader& reader);

// The spherical linear interpolation from unit quaternion a to b at u in [0, 1] along the shorter
// arc (b is negated when a.b < 0; Appendix C); nearly parallel quaternions are interpolated
// linearly and normalized.
std::array<double, 4> slerp(const std::array<double, 4>& a, const std::array<double, 4>& b, double u);

// The channel's value at `timeSeconds`, clamped to its first and last keys.
std::array<double, 4> sampleChannel(const AnimationChannel& channel, double timeSeconds);

// What the animations set on one node at a time; the properties no channel targets keep the
// node's own.
struct AnimatedTrs {
  std::optional<Vec3> translation, scale;
  std::optional<std::array<double, 4>> rotation;
};
using NodePoses = std::map<int, AnimatedTrs>;

NodePoses sampleAnimations(const std::vector<AnimationChannel>& channels, double timeSeconds);

}  // namespace caustic::gltf
