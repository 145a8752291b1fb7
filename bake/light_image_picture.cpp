#include "light_image_picture.h"

#include "scene/image_files.h"

#include <algorithm>
#include <cstdint>

namespace caustic::bake {

LightImagePicture pictureOf(const LightImage& image) {
  return {image.settings.baseResolution, std::max(1, image.settings.maxLevel), image.leaves};
}

void writeLightImagePicture(const LightImagePicture& picture, StagedOutput& output, int facePixels) {
  const int width = 3 * facePixels, height = 2 * facePixels;
  std::vector<uint8_t> pixels(size_t(width) * height * 3, 0);
  for (const LightImageCell& cell : picture.leaves) {
    const int ox = (cell.face % 3) * facePixels, oy = (cell.face / 3) * facePixels;
    const double cells = double(picture.baseResolution << cell.level);
    const int x0 = int(cell.i * facePixels / cells), x1 = int((cell.i + 1) * facePixels / cells);
    const int y0 = int(cell.j * facePixels / cells), y1 = int((cell.j + 1) * facePixels / cells);
    const double t = double(cell.level) / picture.maxLevel;
    const uint8_t fill[3] = {uint8_t(60 + 195 * t), uint8_t(90 + 120 * (1 - t)),
                             uint8_t(cell.atMaxLevelIncoherent ? 40 : 200 - 150 * t)};
    for (int y = y0; y < std::max(y1, y0 + 1) && y < facePixels; ++y)
      for (int x = x0; x < std::max(x1, x0 + 1) && x < facePixels; ++x) {
        const bool edge = x == x0 || y == y0;
        uint8_t* p = &pixels[3 * (size_t(oy + facePixels - 1 - y) * width + ox + x)];
        for (int c = 0; c < 3; ++c) p[c] = edge ? uint8_t(fill[c] / 3) : fill[c];
      }
  }
  output.writeFile([&](const std::string& temp) { writeRgb8Png(temp, width, height, pixels.data()); });
}

}  // namespace caustic::bake
