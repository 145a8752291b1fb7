#include "image_error.h"

#include "scene/errors.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace caustic::bench {
namespace {

struct Image {
  int width = 0, height = 0;
  std::vector<float> rgb;  // width * height * 3
};

Image readRgb(const std::string& path) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) throw InputError(FileLoc(path), "cannot read the image: " + OIIO::geterror());
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.nchannels < 3)
    throw InputError(FileLoc(path), "has " + std::to_string(spec.nchannels) + " channel(s); an RGB image is needed");
  Image img;
  img.width = spec.width;
  img.height = spec.height;
  std::vector<float> all(size_t(spec.width) * spec.height * spec.nchannels);
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, all.data()))
    throw InputError(FileLoc(path), "cannot read the pixels: " + in->geterror());
  img.rgb.resize(size_t(spec.width) * spec.height * 3);
  for (size_t p = 0; p < size_t(spec.width) * spec.height; ++p)
    for (int c = 0; c < 3; ++c) {
      const float v = all[p * spec.nchannels + c];
      if (!std::isfinite(v))
        throw InputError(FileLoc(path), "pixel (" + std::to_string(p % spec.width) + ", " + std::to_string(p / spec.width) +
                         ") channel " + std::to_string(c) + " is not finite");
      img.rgb[p * 3 + c] = v;
    }
  return img;
}

}  // namespace

ImageError compareImages(const std::string& testPath, const std::string& referencePath) {
  const Image a = readRgb(testPath), b = readRgb(referencePath);
  if (a.width != b.width || a.height != b.height)
    throw InputError(FileLoc(testPath), "is " + std::to_string(a.width) + "x" + std::to_string(a.height) + " but " +
                     referencePath + " is " + std::to_string(b.width) + "x" + std::to_string(b.height));
  ImageError e;
  e.pixels = uint64_t(a.width) * a.height;
  double l1 = 0.0, refAbs = 0.0, sq = 0.0, refSq = 0.0, maxDiff = 0.0, refMax = 0.0;
  for (size_t i = 0; i < a.rgb.size(); ++i) {
    const double x = a.rgb[i], y = b.rgb[i], d = std::abs(x - y);
    l1 += d;
    sq += d * d;
    refAbs += std::abs(y);
    refSq += y * y;
    maxDiff = std::max(maxDiff, d);
    refMax = std::max(refMax, std::abs(y));
    e.testSum += x;
    e.referenceSum += y;
  }
  // A black reference: any difference is an infinite relative error, none is zero.
  auto ratio = [](double num, double den) { return den > 0.0 ? num / den : (num > 0.0 ? INFINITY : 0.0); };
  e.relL1 = ratio(l1, refAbs);
  e.relRmse = std::sqrt(ratio(sq, refSq));
  e.relMax = ratio(maxDiff, refMax);
  return e;
}

}  // namespace caustic::bench
