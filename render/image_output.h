// The rendered image and its files: linear float RGB OpenEXR (the product, radiance in
// W/(sr m^2) per band) and an optional 8-bit sRGB PNG preview with exposure applied.
// Linear data stays linear until the file boundary. Both writers go through a temporary file in
// the destination folder that is read back, fsync'ed and renamed into place, so a failure leaves
// no partial file and the old file untouched (scene/atomic_write.h).
#pragma once
#include "scene/atomic_write.h"

#include <string>
#include <vector>

namespace caustic::render {

// Row-major, top row first, 3 floats (R, G, B) per pixel: rgb[3 * (y * width + x) + c].
struct Image {
  int width = 0;
  int height = 0;
  std::vector<float> rgb;

  Image() = default;
  Image(int w, int h) : width(w), height(h), rgb(size_t(w) * size_t(h) * 3, 0.0f) {}
  float* pixel(int x, int y) { return &rgb[3 * (size_t(y) * size_t(width) + size_t(x))]; }
  const float* pixel(int x, int y) const {
    return &rgb[3 * (size_t(y) * size_t(width) + size_t(x))];
  }
};

// Writes a linear float RGB EXR (ZIP compression). Throws OutputError naming the file.
void writeExr(const Image& image, const std::string& path);

// Writes an 8-bit sRGB PNG: each linear value is scaled by 2^exposureStops, clipped to [0, 1]
// (NaN reads as 0) and sRGB-encoded. Throws OutputError naming the file.
void writePng(const Image& image, const std::string& path, double exposureStops);

// The same, into the temporary file of `staged` (not committed), so that several outputs of one
// run are renamed into place together.
void writeExr(const Image& image, StagedOutput& staged);
void writePng(const Image& image, StagedOutput& staged, double exposureStops);

// The sRGB transfer function on a linear value already clipped to [0, 1].
double linearToSrgb(double linear);

}  // namespace caustic::render
