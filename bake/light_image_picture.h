// The light image as a picture (--light-image): what the adaptive refinement of paper section 2.1
// did, cell by cell. The baker keeps only what the picture shows (the leaves and their levels);
// the program writes it among its other staged outputs (atomic_write.h).
#pragma once
#include "adaptive_light_image.h"

#include "scene/atomic_write.h"

#include <vector>

namespace caustic::bake {

// The leaf cells of one light image and the levels they are shaded against.
struct LightImagePicture {
  int baseResolution = 1;
  int maxLevel = 1;
  std::vector<LightImageCell> leaves;
};

LightImagePicture pictureOf(const LightImage& image);

// Writes the six faces as one picture (a 3x2 atlas of faces, +x -x +y / -y +z -z): cells shaded by
// level, cell edges drawn, cells whose rays see no specular path dark. Throws OutputError naming
// the output's path.
void writeLightImagePicture(const LightImagePicture& picture, StagedOutput& output, int facePixels = 512);

}  // namespace caustic::bake
