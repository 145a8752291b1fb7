// The rendered image's files: linear float EXR and 8-bit sRGB PNG (scene/image_files.h), each
// written to a temporary file in the destination folder, read back, fsync'ed and renamed into
// place. Every error is passed on with the file name.
#include "render/image_output.h"

#include "scene/errors.h"
#include "scene/image_files.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>

namespace caustic::render {
namespace {

void checkImage(const Image& image, const std::string& path) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgb.size() != size_t(image.width) * size_t(image.height) * 3) {
    throw OutputError(path + ": cannot write an empty or inconsistent image (" +
                      std::to_string(image.width) + "x" + std::to_string(image.height) + ", " +
                      std::to_string(image.rgb.size()) + " values)");
  }
}

}  // namespace

double linearToSrgb(double linear) {
  return linear <= 0.0031308 ? 12.92 * linear : 1.055 * std::pow(linear, 1.0 / 2.4) - 0.055;
}

void writeExr(const Image& image, const std::string& path) {
  StagedOutput staged(path, "image");
  writeExr(image, staged);
  staged.commit();
}

void writePng(const Image& image, const std::string& path, double exposureStops) {
  StagedOutput staged(path, "image");
  writePng(image, staged, exposureStops);
  staged.commit();
}

void writeExr(const Image& image, StagedOutput& staged) {
  checkImage(image, staged.path());
  staged.writeFile([&](const std::string& tmp) {
    writeRgbFloatExr(tmp, image.width, image.height, image.rgb.data(), {{{"Software", "caustic-render"}}, {}});
  });
}

void writePng(const Image& image, StagedOutput& staged, double exposureStops) {
  const std::string& path = staged.path();
  checkImage(image, path);
  if (!std::isfinite(exposureStops)) {
    throw OutputError(path + ": exposure must be a finite number of stops");
  }
  const double scale = std::exp2(exposureStops);
  std::vector<uint8_t> bytes(image.rgb.size());
  for (size_t i = 0; i < image.rgb.size(); ++i) {
    double v = double(image.rgb[i]) * scale;
    v = std::isnan(v) ? 0.0 : std::clamp(v, 0.0, 1.0);  // clip tonemap
    bytes[i] = uint8_t(std::lround(255.0 * linearToSrgb(v)));
  }
  staged.writeFile([&](const std::string& tmp) { writeRgb8Png(tmp, image.width, image.height, bytes.data()); });
}

}  // namespace caustic::render
