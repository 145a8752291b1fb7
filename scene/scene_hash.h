// A hash of what a scene holds that changes its baked caustics: the lights, the materials and the
// shapes (mesh vertices and triangles included), not the camera, the render settings, the names,
// nor the bake settings (voxel size and bounds are compared on their own, docs/grid-format.md;
// quality settings such as light_image_max_level change the grids' accuracy, not their scene).
// caustic-bake writes it into the .vdb (caustic_scene_hash) and caustic-render compares it with the
// scene it is given (issue 12, item 10). FNV-1a, 64 bits, over the values' bytes in a fixed order:
// the same on every run and thread count, and independent of whitespace, key order and file paths.
#pragma once
#include "scene.h"

#include <cstddef>
#include <cstdint>
#include <string>

namespace caustic {

// "fnv1a64:" followed by 16 lower-case hex digits.
std::string sceneContentHash(const Scene& scene);

// For comparing two frames of an animation (an incremental bake, issue 29 item 2): one shape
// with its material and medium, and everything the scene hash covers except the shapes
// themselves (their count included). 64-bit FNV-1a values, as sceneContentHash's.
uint64_t shapeContentHash(const Scene& scene, size_t shape);
uint64_t sceneContentHashWithoutShapes(const Scene& scene);

}  // namespace caustic
