// Frames (issue 29 item 1; scene/gltf_animation.h, bake/frames.h, bake/frame_sequence.h):
// sampling glTF animation channels against closed forms (LINEAR between keys, clamped before and
// after them, STEP, rotation by slerp); a node's transform at a frame is that of a static glTF
// whose node carries the sampled translation, rotation and scale; the frames of a sequence are
// byte-identical to each frame baked alone, with the frame number and time in the metadata;
// frame-path substitution and the refusals of --frames; bad animations are errors naming the
// file and the JSON pointer.
#include "gltf_test_scene.h"
#include "temp_folder.h"

#include "bake/bake_command_line.h"
#include "bake/frame_sequence.h"
#include "bake/frames.h"

#include "scene/errors.h"
#include "scene/gltf_animation.h"
#include "scene/gltf_units.h"
#include "scene/scene_gltf.h"
#include "expect_contains.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <unistd.h>

namespace caustic {
namespace {

namespace fs = std::filesystem;
using gltf::AnimatedProperty;
using gltf::AnimationChannel;
using gltf::Interpolation;

AnimationChannel channel(AnimatedProperty property, Interpolation interpolation, std::vector<double> times,
                         std::vector<std::array<double, 4>> values) {
  AnimationChannel c;
  c.property = property;
  c.interpolation = interpolation;
  c.times = std::move(times);
  c.values = std::move(values);
  return c;
}

// The unit quaternion (x, y, z, w) of a rotation by `angle` about the unit `axis`.
std::array<double, 4> axisAngle(const Vec3& axis, double angle) {
  const double s = std::sin(0.5 * angle);
  return {axis.x() * s, axis.y() * s, axis.z() * s, std::cos(0.5 * angle)};
}

void expectNear4(const std::array<double, 4>& expected, const std::array<double, 4>& actual, double tolerance,
                 const std::string& what) {
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(expected[i], actual[i], tolerance) << what << " component " << i;
}

TEST(GltfAnimation, LinearTranslationBetweenKeysAndClampedOutsideThem) {
  const AnimationChannel c = channel(AnimatedProperty::Translation, Interpolation::Linear, {1.0, 3.0, 4.0},
                                     {{0.0, 0.0, 0.0, 0.0}, {2.0, 4.0, -6.0, 0.0}, {2.0, 5.0, -6.0, 0.0}});
  expectNear4({1.0, 2.0, -3.0, 0.0}, gltf::sampleChannel(c, 2.0), 1e-15, "midway between keys 0 and 1");
  expectNear4({0.5, 1.0, -1.5, 0.0}, gltf::sampleChannel(c, 1.5), 1e-15, "a quarter of the way");
  expectNear4({2.0, 4.75, -6.0, 0.0}, gltf::sampleChannel(c, 3.75), 1e-15, "between keys 1 and 2");
  EXPECT_EQ(gltf::sampleChannel(c, 3.0), c.values[1]) << "at a key: its value exactly";
  EXPECT_EQ(gltf::sampleChannel(c, 0.25), c.values[0]) << "before the first key: the first value";
  EXPECT_EQ(gltf::sampleChannel(c, 0.0), c.values[0]);
  EXPECT_EQ(gltf::sampleChannel(c, 9.0), c.values[2]) << "after the last key: the last value";
}

TEST(GltfAnimation, StepHoldsTheValueOfTheKeyAtOrBefore) {
  const AnimationChannel c = channel(AnimatedProperty::Scale, Interpolation::Step, {0.5, 1.0},
                                     {{1.0, 1.0, 1.0, 0.0}, {2.0, 3.0, 4.0, 0.0}});
  EXPECT_EQ(gltf::sampleChannel(c, 0.1), c.values[0]);
  EXPECT_EQ(gltf::sampleChannel(c, 0.75), c.values[0]);
  EXPECT_EQ(gltf::sampleChannel(c, 0.999999), c.values[0]);
  EXPECT_EQ(gltf::sampleChannel(c, 1.0), c.values[1]);
  EXPECT_EQ(gltf::sampleChannel(c, 7.0), c.values[1]);
}

TEST(GltfAnimation, RotationIsSlerpAlongTheShorterArc) {
  // Keys q0 and q1 a rotation by 2.4 rad about an axis off every coordinate axis apart: slerp at u
  // is q0 followed by the rotation by 2.4 u about that axis (closed form, glTF 2.0 Appendix C).
  const Vec3 axis = normalized(Vec3(0.3, -0.8, 0.52));
  const double angle = 2.4;
  const std::array<double, 4> q0 = axisAngle(axis, 0.0), q1 = axisAngle(axis, angle);
  const AnimationChannel c = channel(AnimatedProperty::Rotation, Interpolation::Linear, {0.0, 2.0}, {q0, q1});
  for (const double u : {0.1, 0.25, 0.5, 0.9}) {
    expectNear4(axisAngle(axis, u * angle), gltf::sampleChannel(c, 2.0 * u), 1e-14, "u = " + std::to_string(u));
  }
  // -q1 is the same rotation: the shorter arc gives the same quaternion (up to sign), not the
  // long way round.
  const std::array<double, 4> minusQ1 = {-q1[0], -q1[1], -q1[2], -q1[3]};
  const AnimationChannel flipped = channel(AnimatedProperty::Rotation, Interpolation::Linear, {0.0, 2.0}, {q0, minusQ1});
  expectNear4(axisAngle(axis, 0.5 * angle), gltf::sampleChannel(flipped, 1.0), 1e-14, "negated end key");
  // Off the identity: q0 a quarter turn about +x, q1 that followed by 1 rad about the axis; slerp
  // interpolates the relative rotation, so the result is axisAngle(axis, u) * q0.
  const std::array<double, 4> a = axisAngle(Vec3(1.0, 0.0, 0.0), 0.5 * M_PI);
  const auto multiply = [](const std::array<double, 4>& p, const std::array<double, 4>& q) {  // p * q, (x, y, z, w)
    return std::array<double, 4>{p[3] * q[0] + p[0] * q[3] + p[1] * q[2] - p[2] * q[1],
                                 p[3] * q[1] - p[0] * q[2] + p[1] * q[3] + p[2] * q[0],
                                 p[3] * q[2] + p[0] * q[1] - p[1] * q[0] + p[2] * q[3],
                                 p[3] * q[3] - p[0] * q[0] - p[1] * q[1] - p[2] * q[2]};
  };
  const AnimationChannel offset =
      channel(AnimatedProperty::Rotation, Interpolation::Linear, {1.0, 2.0}, {a, multiply(axisAngle(axis, 1.0), a)});
  expectNear4(multiply(axisAngle(axis, 0.3), a), gltf::sampleChannel(offset, 1.3), 1e-14, "relative rotation");
}

// ---------------------------------------------------------------------------------------------
// A glTF with a floor, a mirror (node 1) and a point light (node 2), and animation channels on
// nodes given as (node, path, interpolation, times, values: 3 or 4 floats per time).

struct GltfChannel {
  int node;
  std::string path, interpolation;
  std::vector<float> times, values;
  int components;  // of values: 3 or 4
};

const std::vector<test::GltfQuad> kQuads = {
    {{-2.0f, 0.0f, 2.0f}, {4.0f, 0.0f, 0.0f}, {0.0f, 0.0f, -4.0f}},     // floor
    {{-0.25f, 0.5f, -0.125f}, {0.5f, 0.0f, 0.0f}, {0.0f, 0.5f, 0.25f}},  // mirror
};

const char* kMaterials =
    R"({"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1.0], "metallicFactor": 0.0}},
       {"name": "mirror", "pbrMetallicRoughness": {"metallicFactor": 1.0, "roughnessFactor": 0.0}})";

std::string floats(const std::vector<float>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), 4 * v.size());
}

// `mirrorNode`: the mirror node's members after "mesh" (its rest TRS); `animations` replaces the
// animations array when given.
std::string animatedGltf(const std::vector<GltfChannel>& channels, const std::string& mirrorNode = "",
                         const std::string& animationsOverride = "") {
  std::string bin = test::quadBuffer(kQuads);  // 2 x 48 bytes of positions, 12 of indices
  std::string views = R"({"buffer": 0, "byteOffset": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 48},
                         {"buffer": 0, "byteOffset": 96, "byteLength": 12})";
  std::string accessors = R"({"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"},
                             {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
                             {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"})";
  std::string animChannels, samplers;
  int view = 3;
  for (std::size_t c = 0; c < channels.size(); ++c) {
    const GltfChannel& ch = channels[c];
    for (const std::vector<float>* data : {&ch.times, &ch.values}) {
      views += ", {\"buffer\": 0, \"byteOffset\": " + std::to_string(bin.size()) + ", \"byteLength\": " +
               std::to_string(4 * data->size()) + "}";
      bin += floats(*data);
    }
    accessors += ", {\"bufferView\": " + std::to_string(view) + ", \"componentType\": 5126, \"count\": " +
                 std::to_string(ch.times.size()) + ", \"type\": \"SCALAR\"}";
    accessors += ", {\"bufferView\": " + std::to_string(view + 1) + ", \"componentType\": 5126, \"count\": " +
                 std::to_string(ch.values.size() / std::size_t(ch.components)) + ", \"type\": \"VEC" +
                 std::to_string(ch.components) + "\"}";
    animChannels += std::string(c ? ", " : "") + "{\"sampler\": " + std::to_string(c) + ", \"target\": {\"node\": " +
                    std::to_string(ch.node) + ", \"path\": \"" + ch.path + "\"}}";
    samplers += std::string(c ? ", " : "") + "{\"input\": " + std::to_string(view) + ", \"output\": " +
                std::to_string(view + 1) + ", \"interpolation\": \"" + ch.interpolation + "\"}";
    view += 2;
  }
  const std::string animations = !animationsOverride.empty() ? animationsOverride
                                 : channels.empty()          ? std::string()
                                                             : "[{\"channels\": [" + animChannels + "], \"samplers\": [" + samplers + "]}]";
  return std::string(R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 1, 2]}],
    "extensionsUsed": ["KHR_lights_punctual"],
    "nodes": [{"mesh": 0, "name": "Floor"}, {"mesh": 1, "name": "Mirror")") +
         mirrorNode + R"(},
              {"name": "Light", "translation": [0.0, 1.25, 1.5], "extensions": {"KHR_lights_punctual": {"light": 0}}}],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 2, "material": 0}]},
               {"primitives": [{"attributes": {"POSITION": 1}, "indices": 2, "material": 1}]}],
    "materials": [)" +
         kMaterials + "], \"accessors\": [" + accessors + "], \"bufferViews\": [" + views + "], \"buffers\": [{\"byteLength\": " +
         std::to_string(bin.size()) + ", \"uri\": " + test::dataUri(bin) + "}]" +
         (animations.empty() ? "" : ", \"animations\": " + animations) +
         R"(, "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 683.0}]}}})";
}

// The channels the tests animate the mirror with: translation (LINEAR), rotation (LINEAR, about
// an axis off every coordinate axis) and scale (STEP).
std::vector<GltfChannel> mirrorChannels() {
  const Vec3 axis = normalized(Vec3(0.3, -0.8, 0.52));
  std::vector<float> rotations;
  for (const double angle : {0.0, 0.9, 2.1}) {
    for (const double c : axisAngle(axis, angle)) rotations.push_back(float(c));
  }
  return {{1, "translation", "LINEAR", {0.0f, 0.5f, 1.0f}, {0.0f, 0.0f, 0.0f, 0.25f, 0.125f, -0.5f, 0.5f, 0.0f, 0.0f}, 3},
          {1, "rotation", "LINEAR", {0.0f, 0.25f, 1.0f}, rotations, 4},
          {1, "scale", "STEP", {0.0f, 0.2f}, {1.0f, 1.0f, 1.0f, 1.5f, 0.75f, 1.25f}, 3}};
}

// The channel as the loader reads it (times and values from floats; rotations normalized).
AnimationChannel asLoaded(const GltfChannel& g) {
  AnimationChannel c;
  c.property = g.path == "translation" ? AnimatedProperty::Translation
               : g.path == "rotation"  ? AnimatedProperty::Rotation
                                       : AnimatedProperty::Scale;
  c.interpolation = g.interpolation == "STEP" ? Interpolation::Step : Interpolation::Linear;
  c.times.assign(g.times.begin(), g.times.end());
  for (std::size_t i = 0; i < g.times.size(); ++i) {
    std::array<double, 4> v{0.0, 0.0, 0.0, 0.0};
    for (int k = 0; k < g.components; ++k) v[k] = g.values[i * g.components + k];
    if (c.property == AnimatedProperty::Rotation) {
      const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3]);
      for (double& x : v) x /= n;
    }
    c.values.push_back(v);
  }
  return c;
}

std::string json17(const std::array<double, 4>& v, int n) {
  std::string out = "[";
  char text[40];
  for (int i = 0; i < n; ++i) {
    std::snprintf(text, sizeof text, "%.17g", v[i]);
    out += std::string(i ? ", " : "") + text;
  }
  return out + "]";
}

TEST(GltfAnimation, AnimatedLightMovesToTheSampledTranslation) {
  // The light node (2) from (0, 1.25, 1.5) to (1, 1.25, 0.5) over 2 s: at frame 36 of 24 fps
  // (1.5 s) three quarters of the way; the scene's +Z-up position is (x, -z, y).
  const std::string json = animatedGltf({{2, "translation", "LINEAR", {0.0f, 2.0f}, {0.0f, 1.25f, 1.5f, 1.0f, 1.25f, 0.5f}, 3}});
  const SceneFrame frame = SceneFrame::at(36, 24.0);
  EXPECT_EQ(frame.timeSeconds, 1.5);
  const Scene s = parseGltfScene(json, "light.gltf", nullptr, &frame);
  ASSERT_EQ(s.lights.size(), 1u);
  EXPECT_NEAR(s.lights[0].position.x(), 0.75, 1e-15);
  EXPECT_NEAR(s.lights[0].position.y(), -0.75, 1e-15);
  EXPECT_NEAR(s.lights[0].position.z(), 1.25, 1e-15);
  ASSERT_TRUE(s.frame.has_value());
  EXPECT_EQ(s.frame->number, 36);
  // Without a frame: the rest pose, with a warning.
  std::vector<std::string> warnings;
  const Scene rest = parseGltfScene(json, "light.gltf", &warnings);
  EXPECT_EQ(rest.lights[0].position, gltf::toSceneAxes(Vec3(0.0, 1.25, 1.5)));
  EXPECT_FALSE(rest.frame.has_value());
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_CONTAINS(warnings[0], "light.gltf: /animations: animations are ignored here");
}

TEST(GltfAnimation, NodeAtAFrameIsTheStaticNodeWithTheSampledTrs) {
  // The mirror's rest TRS is replaced where a channel animates it; the static twin carries the
  // sampled values (17 digits: the same doubles) as its node's translation, rotation and scale.
  const std::vector<GltfChannel> channels = mirrorChannels();
  const std::string animated = animatedGltf(channels, R"(, "translation": [9, 9, 9], "rotation": [0, 1, 0, 0])");
  for (const int f : {0, 5, 7, 17, 30}) {
    const SceneFrame frame = SceneFrame::at(f, 24.0);
    const std::array<double, 4> t = gltf::sampleChannel(asLoaded(channels[0]), frame.timeSeconds);
    const std::array<double, 4> r = gltf::sampleChannel(asLoaded(channels[1]), frame.timeSeconds);
    const std::array<double, 4> s = gltf::sampleChannel(asLoaded(channels[2]), frame.timeSeconds);
    const std::string twin = animatedGltf({}, ", \"translation\": " + json17(t, 3) + ", \"rotation\": " + json17(r, 4) +
                                                  ", \"scale\": " + json17(s, 3));
    const Scene a = parseGltfScene(animated, "animated.gltf", nullptr, &frame);
    const Scene b = parseGltfScene(twin, "static.gltf");
    ASSERT_EQ(a.shapes.size(), 2u);
    ASSERT_EQ(b.shapes.size(), 2u);
    for (std::size_t k = 0; k < 2; ++k) {
      EXPECT_EQ(a.shapes[k].mesh.positions, b.shapes[k].mesh.positions) << "frame " << f << " shape " << k;
      EXPECT_EQ(a.shapes[k].mesh.triangles, b.shapes[k].mesh.triangles) << "frame " << f << " shape " << k;
      EXPECT_TRUE(a.shapes[k].objectToWorld == b.shapes[k].objectToWorld) << "frame " << f << " shape " << k;
    }
    EXPECT_EQ(a.lights[0].position, b.lights[0].position);
    // The mirror did move away from its rest pose (the comparison is not of two rest poses).
    EXPECT_NE(a.shapes[1].mesh.positions, parseGltfScene(animated, "animated.gltf").shapes[1].mesh.positions);
  }
}

TEST(GltfAnimation, DerivedVoxelSizeIsTheRestPoseAtEveryFrame) {
  const std::string json = animatedGltf(mirrorChannels());
  const Scene rest = parseGltfScene(json, "a.gltf");
  for (const int f : {0, 12, 24}) {
    const SceneFrame frame = SceneFrame::at(f, 24.0);
    EXPECT_EQ(parseGltfScene(json, "a.gltf", nullptr, &frame).bake.voxelSize, rest.bake.voxelSize) << "frame " << f;
  }
}

// ---------------------------------------------------------------------------------------------
// Bad animations: errors naming the file and the JSON pointer (only when frames are asked for;
// a still keeps ignoring animations).

std::string frameErrorOf(const std::string& json) {
  const SceneFrame frame = SceneFrame::at(1, 24.0);
  try {
    parseGltfScene(json, "bad.gltf", nullptr, &frame);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(GltfAnimationErrors, NameTheFileAndThePointer) {
  const std::vector<float> xyz2 = {0, 0, 0, 1, 1, 1};
  // Three times, two values.
  EXPECT_CONTAINS(frameErrorOf(animatedGltf({{1, "translation", "LINEAR", {0.0f, 1.0f, 2.0f}, xyz2, 3}})),
                  "bad.gltf: /animations/0/samplers/0/output: 2 values (accessor 4) for 3 key times (accessor 3)");
  // Decreasing and repeated times.
  EXPECT_CONTAINS(frameErrorOf(animatedGltf({{1, "translation", "LINEAR", {1.0f, 0.5f}, xyz2, 3}})),
                  "bad.gltf: /animations/0/samplers/0/input: key time 1 (0.5 s) is not after key time 0 (1 s)");
  EXPECT_CONTAINS(frameErrorOf(animatedGltf({{1, "scale", "STEP", {0.5f, 0.5f}, xyz2, 3}})),
                  "bad.gltf: /animations/0/samplers/0/input: key time 1 (0.5 s) is not after key time 0 (0.5 s)");
  EXPECT_CONTAINS(frameErrorOf(animatedGltf({{1, "translation", "LINEAR", {-1.0f, 0.5f}, xyz2, 3}})),
                  "bad.gltf: /animations/0/samplers/0/input: key time 0 is -1 s");
  // A VEC3 output for a rotation, a VEC4 one for a translation.
  EXPECT_CONTAINS(frameErrorOf(animatedGltf({{1, "rotation", "LINEAR", {0.0f, 1.0f}, xyz2, 3}})),
                  "bad.gltf: /accessors/4: expected a VEC4 accessor of FLOAT, or of normalized BYTE");
  EXPECT_CONTAINS(frameErrorOf(animatedGltf({{1, "translation", "LINEAR", {0.0f, 1.0f}, {0, 0, 0, 1, 0, 0, 0, 1}, 4}})),
                  "bad.gltf: /accessors/4: expected a VEC3 accessor of FLOAT");
  EXPECT_CONTAINS(frameErrorOf(animatedGltf({{1, "rotation", "LINEAR", {0.0f, 1.0f}, {0, 0, 0, 1, 0, 0, 0, 0}, 4}})),
                  "bad.gltf: /animations/0/samplers/0/output: value 1 is not a rotation");
  EXPECT_CONTAINS(frameErrorOf(animatedGltf({{1, "translation", "CUBICSPLINE", {0.0f, 1.0f}, xyz2, 3}})),
                  "bad.gltf: /animations/0/samplers/0/interpolation: CUBICSPLINE interpolation is not supported");
  EXPECT_CONTAINS(frameErrorOf(animatedGltf({{1, "translation", "SMOOTH", {0.0f, 1.0f}, xyz2, 3}})),
                  "bad.gltf: /animations/0/samplers/0/interpolation: expected \"LINEAR\", \"STEP\" or \"CUBICSPLINE\"");
  EXPECT_CONTAINS(frameErrorOf(animatedGltf({{7, "translation", "LINEAR", {0.0f, 1.0f}, xyz2, 3}})),
                  "bad.gltf: /animations/0/channels/0/target/node: node index 7 is out of range");
  EXPECT_CONTAINS(frameErrorOf(animatedGltf({{1, "translation", "LINEAR", {0.0f, 1.0f}, xyz2, 3},
                                             {1, "translation", "STEP", {0.0f, 1.0f}, xyz2, 3}})),
                  "bad.gltf: /animations/0/channels/1/target: targets the translation of node 1, as /animations/0/channels/0 does");
  EXPECT_CONTAINS(frameErrorOf(animatedGltf({{1, "translation", "LINEAR", {0.0f, 1.0f}, xyz2, 3}},
                                            R"(, "matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1])")),
                  "bad.gltf: /animations/0/channels/0/target/node: node 1 has a matrix");
  EXPECT_CONTAINS(frameErrorOf(animatedGltf({{1, "translation", "LINEAR", {0.0f, 1.0f}, xyz2, 3}}, "",
                                            R"([{"channels": [{"sampler": 3, "target": {"node": 1, "path": "translation"}}],
                                                 "samplers": [{"input": 3, "output": 4}]}])")),
                  "bad.gltf: /animations/0/channels/0/sampler: sampler index 3 is out of range");
  // An accessor that does not fit its buffer view: the bounds checks of every accessor read.
  std::string overrun = animatedGltf({{1, "translation", "LINEAR", {0.0f, 1.0f}, xyz2, 3}});
  const std::string count = "\"count\": 2, \"type\": \"VEC3\"";
  ASSERT_NE(overrun.find(count), std::string::npos);
  overrun.replace(overrun.find(count), count.size(), "\"count\": 3, \"type\": \"VEC3\"");
  EXPECT_CONTAINS(frameErrorOf(overrun), "bad.gltf: /accessors/4/count: 3 elements from byte 0 do not fit");
  // Without a frame the same files load (rest pose, a warning): stills are unchanged.
  EXPECT_NO_THROW(parseGltfScene(animatedGltf({{1, "translation", "CUBICSPLINE", {1.0f, 0.5f}, xyz2, 3}}), "bad.gltf"));
}

// ---------------------------------------------------------------------------------------------
// Frame numbers and paths.

TEST(FramePaths, TheTokenIsTheZeroPaddedFrameNumber) {
  EXPECT_EQ(bake::framePath("out/caustics.####.vdb", 12), "out/caustics.0012.vdb");
  EXPECT_EQ(bake::framePath("out/caustics.####.vdb", 0), "out/caustics.0000.vdb");
  EXPECT_EQ(bake::framePath("out/caustics.####.vdb", 12345), "out/caustics.12345.vdb") << "never cut";
  EXPECT_EQ(bake::framePath("shot#2/c_##.vdb", 3), "shot#2/c_03.vdb") << "'#' in folders is literal";
  EXPECT_EQ(bake::framePath("still.vdb", 3), "still.vdb");
  EXPECT_TRUE(bake::hasFrameToken("a/b.####.json"));
  EXPECT_FALSE(bake::hasFrameToken("a#/b.json"));
  EXPECT_NO_THROW(bake::checkFramePattern("-o", "x.####.vdb"));
  try {
    bake::checkFramePattern("-o", "out.vdb");
    ADD_FAILURE() << "a path without #### was accepted";
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), "-o 'out.vdb': with --frames every output path needs the frame token ####");
  }
  EXPECT_THROW(bake::checkFramePattern("-o", "a.##.b.##.vdb"), InputError);
  const bake::SplitStem split = bake::splitFrameToken("shot.####");
  EXPECT_EQ(split.stem, "shot");
  EXPECT_EQ(split.token, "####");
}

TEST(FramePaths, RangesAndTheirRefusals) {
  EXPECT_EQ(bake::parseFrameRange("1-10:3").numbers(), (std::vector<int>{1, 4, 7, 10}));
  EXPECT_EQ(bake::parseFrameRange("12-12").numbers(), (std::vector<int>{12}));
  EXPECT_EQ(bake::parseFrameRange("0-5:2").numbers(), (std::vector<int>{0, 2, 4}));
  for (const char* bad : {"3-1", "1", "a-b", "1-2:0", "-1-3", "1-2:", "1-100000000", ""})
    EXPECT_THROW(bake::parseFrameRange(bad), InputError) << "'" << bad << "'";
}

std::string validateError(bake::BakeCommandLine command) {
  try {
    command.validate();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(FramePaths, FramesRefuseOutputsWithoutTheToken) {
  bake::BakeCommandLine c;
  c.scenePath = "scene.gltf";
  c.outPath = "out.####.vdb";
  c.framesArg = "1-3";
  EXPECT_EQ(validateError(c), "");
  bake::BakeCommandLine withStats = c;
  withStats.statsPath = "stats.json";
  EXPECT_CONTAINS(validateError(withStats), "--stats 'stats.json': with --frames every output path needs the frame token ####");
  bake::BakeCommandLine withNano = c;
  withNano.nanovdbPath = "out.nvdb";
  EXPECT_CONTAINS(validateError(withNano), "--nanovdb 'out.nvdb'");
  bake::BakeCommandLine withLightmap = c;
  withLightmap.lightmapArgs = {"Floor=floor.exr"};
  EXPECT_CONTAINS(validateError(withLightmap), "--lightmap Floor 'floor.exr'");
  bake::BakeCommandLine noToken = c;
  noToken.outPath = "out.vdb";
  EXPECT_CONTAINS(validateError(noToken), "-o 'out.vdb'");
  bake::BakeCommandLine native = c;
  native.scenePath = "scene.json";
  EXPECT_CONTAINS(validateError(native), "--frames: SCENE 'scene.json' is a native scene, which has no animation");
  bake::BakeCommandLine sequence = native;
  sequence.scenePath = "scene.####.json";
  EXPECT_EQ(validateError(sequence), "");
  // A lightmap's default path keeps the frame number last (image-sequence imports look there).
  bake::BakeCommandLine defaultLightmap = c;
  defaultLightmap.lightmapArgs = {"Floor/0"};
  defaultLightmap.validate();
  ASSERT_EQ(defaultLightmap.options.lightmaps.size(), 1u);
  EXPECT_EQ(defaultLightmap.options.lightmaps[0].path, "out.lightmap.Floor_0.####.exr");
  EXPECT_EQ(defaultLightmap.atFrame(7).options.lightmaps[0].path, "out.lightmap.Floor_0.0007.exr");
  EXPECT_EQ(defaultLightmap.atFrame(7).outPath, "out.0007.vdb");
  EXPECT_EQ(sequence.atFrame(7).scenePath, "scene.0007.json");
}

// ---------------------------------------------------------------------------------------------
// A sequence is its frames baked alone.

using testing::fileBytes;
using testing::TempFolder;

TEST(FrameSequence, FramesAreByteIdenticalToEachFrameBakedAlone) {
  const TempFolder dir("caustic_frames");
  ASSERT_FALSE(dir.path().empty());
  {
    std::ofstream settings(dir / "settings.json");
    settings << R"({"voxel_size": 0.04, "light_image_resolution": 16, "edge_refine_levels": 1, "max_specular_events": 8})";
  }
  bake::BakeCommandLine base;
  base.scenePath = std::string(CAUSTICS_DATA_DIR) + "/scenes/glass_sphere_moving.gltf";
  base.overrides.settingsPath = dir / "settings.json";
  base.options.quiet = true;
  base.options.threads = 2;

  bake::BakeCommandLine sequence = base;
  sequence.outPath = dir / "seq.####.vdb";
  sequence.statsPath = dir / "seq.####.json";
  sequence.framesArg = "1-3";
  sequence.validate();
  bake::bakeFrameSequence(sequence);

  for (const int f : {1, 2, 3}) {
    bake::BakeCommandLine alone = base;
    alone.outPath = dir / "alone.####.vdb";
    alone.framesArg = std::to_string(f) + "-" + std::to_string(f);
    alone.validate();
    bake::bakeFrameSequence(alone);
    const std::string name = bake::framePath("####", f);
    const std::string a = fileBytes(dir / ("seq." + name + ".vdb")), b = fileBytes(dir / ("alone." + name + ".vdb"));
    ASSERT_GT(a.size(), 1000u) << "frame " << f;
    EXPECT_TRUE(a == b) << "frame " << f << ": the sequence's file differs from the frame baked alone";
    EXPECT_TRUE(fs::exists(dir / ("seq." + name + ".json"))) << "frame " << f;

    openvdb::initialize();
    openvdb::io::File file(dir / ("seq." + name + ".vdb"));
    file.open();
    const openvdb::MetaMap::Ptr meta = file.getMetadata();
    EXPECT_EQ(meta->metaValue<int32_t>("caustic_frame"), f);
    EXPECT_EQ(meta->metaValue<double>("caustic_frame_time"), f / 24.0);
    EXPECT_EQ(meta->metaValue<double>("caustic_frame_rate"), 24.0);
    openvdb::FloatGrid::Ptr fluence = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("fluence"));
    ASSERT_TRUE(fluence);
    EXPECT_GT(fluence->activeVoxelCount(), 1000u) << "frame " << f << ": the sphere's caustic reaches the floor";
    file.close();
  }
  // The sphere moves: the frames differ (the comparison above is not of three equal bakes).
  EXPECT_FALSE(fileBytes(dir / "seq.0001.vdb") == fileBytes(dir / "seq.0003.vdb"));
}

TEST(FrameSequence, OutputsOfAllFramesAreCheckedBeforeTheFirst) {
  const TempFolder dir("caustic_frames");
  bake::BakeCommandLine c;
  c.scenePath = dir / "s.####.json";
  c.outPath = dir / "o.####.vdb";
  c.framesArg = "1-2";
  c.options.quiet = true;
  c.validate();
  // The sequence's second scene file is missing: nothing is baked.
  std::ofstream(dir / "s.0001.json") << "{}";
  try {
    bake::checkFrameSequencePaths(c);
    ADD_FAILURE() << "a missing scene file of the sequence was accepted";
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), "s.0002.json: cannot open scene file of frame 2");
  }
  // -o naming the scene files themselves.
  std::ofstream(dir / "s.0002.json") << "{}";
  bake::BakeCommandLine over = c;
  over.outPath = dir / "s.####.json";
  over.validate();
  EXPECT_THROW(bake::checkFrameSequencePaths(over), InputError);
  // Two outputs of different frames naming one file: x1#.vdb at frame 0 is x10.vdb, x#.vdb at frame 10.
  bake::BakeCommandLine clash = c;
  clash.scenePath = std::string(CAUSTICS_DATA_DIR) + "/scenes/glass_sphere_moving.gltf";
  clash.outPath = dir / "x#.vdb";
  clash.statsPath = dir / "x1#.vdb";
  clash.framesArg = "0-10";
  clash.validate();
  try {
    bake::checkFrameSequencePaths(clash);
    ADD_FAILURE() << "a clash between frames was accepted";
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), "name the same file");
  }
}

}  // namespace
}  // namespace caustic
