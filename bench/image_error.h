// Error metrics between two rendered images (issue "Run time against error", part 3: "the same
// for rendered images against a reference render"). Both images must have the same size; the
// sums run over every pixel and every RGB channel, with a the test and b the reference value:
//     relative L1   = sum |a - b| / sum |b|
//     relative RMSE = sqrt(sum (a - b)^2 / sum b^2)
//     relative max  = max |a - b| / max |b|
//     bias          = sum a / sum b - 1
// tools/bench renders every run's grid and the reference grid with caustic-render --no-direct (the
// same camera rays, so the images differ only by the grids they look up) and compares them here.
#pragma once
#include <cstdint>
#include <string>

namespace caustic::bench {

struct ImageError {
  uint64_t pixels = 0;
  double relL1 = 0.0;
  double relRmse = 0.0;
  double relMax = 0.0;
  double testSum = 0.0;
  double referenceSum = 0.0;
  double relBias() const { return referenceSum != 0.0 ? (testSum - referenceSum) / referenceSum : 0.0; }
};

// Reads both images (any format OpenImageIO reads; caustic-render writes linear float OpenEXR)
// and compares their first three channels. Throws InputError naming the file when an image cannot
// be read, has fewer than three channels, holds a NaN or Inf, or when the sizes differ.
ImageError compareImages(const std::string& testPath, const std::string& referencePath);

}  // namespace caustic::bench
