// Test helper: data/scenes/glass_sphere.json at 32 base cells and the given refinement levels and
// weak-branch threshold (test_weak_branches*.cpp).
#pragma once
#include "scene/scene_json.h"

#include <string>

namespace caustic::test {

inline Scene glassSphere(int maxLevel, double weakBranchThroughput) {
  Scene scene = loadScene(std::string(CAUSTICS_DATA_DIR) + "/scenes/glass_sphere.json");
  scene.bake.lightImageResolution = 32;
  scene.bake.lightImageMaxLevel = maxLevel;
  scene.bake.weakBranchThroughput = weakBranchThroughput;
  return scene;
}

}  // namespace caustic::test
