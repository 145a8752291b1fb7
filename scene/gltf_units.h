// Unit, axis and transform conventions of glTF 2.0 turned into the scene model's (scene.h): the
// pieces of scene_gltf.cpp that have closed forms, kept apart so that tests can check them.
//
// * Axes: glTF 2.0 spec, 3.4 "Coordinate System and Units": right-handed, +Y up, metres. The scene
//   model is right-handed with +Z up, so (x, y, z)_gltf -> (x, -z, y): a rotation by +90 degrees
//   about +X (determinant +1, winding and handedness unchanged).
// * Light intensity: KHR_lights_punctual, "Light Types": point-light intensity is in candela
//   (lm/sr). The scene's point lights are in W/sr; with the luminous efficacy of 683 lm/W (the
//   definition of the candela at 540 THz, and the factor Blender's glTF exporter uses in its
//   default "Standard" lighting mode) I[W/sr] = I[cd] / 683. Spot lights likewise; directional
//   lights give illuminance in lux (lm/m^2): E[W/m^2] = E[lx] / 683.
// * Node transforms: glTF 2.0 spec, 3.5.3 "Transformations": a node's local matrix is `matrix`
//   (16 numbers, column-major) or T * R * S from translation, rotation (unit quaternion x, y, z,
//   w) and scale; a node's global transform is its parent's global transform times its local
//   one.
//
// Matrices here are caustic::Mat4 (OpenVDB's row-vector convention, p' = p * M), so the glTF
// product parent * local is written local * parent.
#pragma once
#include "vec.h"

#include <array>

namespace caustic::gltf {

inline constexpr double kLumensPerWatt = 683.0;

inline double candelaToWattsPerSr(double candela) { return candela / kLumensPerWatt; }
// Directional lights (KHR_lights_punctual): illuminance in lux (lm/m^2) to irradiance in W/m^2.
inline double luxToWattsPerSquareMetre(double lux) { return lux / kLumensPerWatt; }

// A glTF position or direction in the scene's +Z-up axes.
inline Vec3 toSceneAxes(const Vec3& p) { return Vec3(p.x(), -p.z(), p.y()); }

// The axis change as a matrix (row-vector convention): p_scene = p_gltf * yUpToZUp().
inline Mat4 yUpToZUp() {
  return Mat4(1.0, 0.0, 0.0, 0.0,   // x_gltf -> +x
              0.0, 0.0, 1.0, 0.0,   // y_gltf -> +z
              0.0, -1.0, 0.0, 0.0,  // z_gltf -> -y
              0.0, 0.0, 0.0, 1.0);
}

// A node's local matrix from glTF's column-major `matrix`.
inline Mat4 matrixFromColumnMajor(const std::array<double, 16>& m) {
  // Column-major A(i, j) = m[4 j + i]; the row-vector matrix is A^T, whose (r, c) is m[4 r + c].
  return Mat4(m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8], m[9], m[10], m[11], m[12], m[13], m[14], m[15]);
}

// A node's local matrix T * R * S (glTF order: scale first, then rotate, then translate).
// `rotation` is the quaternion (x, y, z, w); it is normalised here (the spec requires unit
// quaternions; exporters write them rounded).
inline Mat4 matrixFromTrs(const Vec3& translation, const std::array<double, 4>& rotation, const Vec3& scale) {
  double x = rotation[0], y = rotation[1], z = rotation[2], w = rotation[3];
  const double n = std::sqrt(x * x + y * y + z * z + w * w);
  if (n > 0.0) x /= n, y /= n, z /= n, w /= n;
  // Column-vector rotation matrix R(i, j); the row-vector matrix holds R(j, i) at (i, j).
  const double r00 = 1 - 2 * (y * y + z * z), r01 = 2 * (x * y - z * w), r02 = 2 * (x * z + y * w);
  const double r10 = 2 * (x * y + z * w), r11 = 1 - 2 * (x * x + z * z), r12 = 2 * (y * z - x * w);
  const double r20 = 2 * (x * z - y * w), r21 = 2 * (y * z + x * w), r22 = 1 - 2 * (x * x + y * y);
  const double sx = scale.x(), sy = scale.y(), sz = scale.z();
  return Mat4(r00 * sx, r10 * sx, r20 * sx, 0.0,  //
              r01 * sy, r11 * sy, r21 * sy, 0.0,  //
              r02 * sz, r12 * sz, r22 * sz, 0.0,  //
              translation.x(), translation.y(), translation.z(), 1.0);
}

// The global transform of a node whose parent's global transform is `parentGlobal`.
inline Mat4 composeNode(const Mat4& parentGlobal, const Mat4& local) { return local * parentGlobal; }

}  // namespace caustic::gltf
