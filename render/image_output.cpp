// Image files through OpenImageIO: linear float EXR and 8-bit sRGB PNG, each written to a
// temporary file in the destination folder, read back (an image library may miss a failed last
// write on a full disk), fsync'ed and renamed into place. Every OIIO call is checked and its error
// message is passed on with the file name.
#include "render/image_output.h"

#include "scene/errors.h"
#include "scene/image_check.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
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

// Writes `pixels` (format `type`, spec.nchannels per pixel) into the temporary file of `staged`.
void writeThroughTemporary(StagedOutput& staged, const OIIO::ImageSpec& spec, OIIO::TypeDesc type,
                           const void* pixels) {
  staged.writeFile([&](const std::string& tmp) {
    auto out = OIIO::ImageOutput::create(tmp);
    if (!out) throw OutputError("no OpenImageIO writer for this format: " + OIIO::geterror());
    if (!out->open(tmp, spec)) throw OutputError(out->geterror());
    if (!out->write_image(type, pixels)) {
      const std::string message = out->geterror();
      out->close();
      throw OutputError(message);
    }
    if (!out->close()) throw OutputError(out->geterror());
    verifyImageFile(tmp, spec.width, spec.height);
  });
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
  const std::string& path = staged.path();
  checkImage(image, path);
  OIIO::ImageSpec spec(image.width, image.height, 3, OIIO::TypeDesc::FLOAT);
  spec.attribute("compression", "zip");
  spec.attribute("oiio:ColorSpace", "Linear");
  spec.attribute("Software", "caustic-render");
  writeThroughTemporary(staged, spec, OIIO::TypeDesc::FLOAT, image.rgb.data());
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
  OIIO::ImageSpec spec(image.width, image.height, 3, OIIO::TypeDesc::UINT8);
  spec.attribute("oiio:ColorSpace", "sRGB");
  spec.attribute("Software", "caustic-render");
  writeThroughTemporary(staged, spec, OIIO::TypeDesc::UINT8, bytes.data());
}

}  // namespace caustic::render
