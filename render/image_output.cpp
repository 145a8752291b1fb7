// Image files through OpenEXR and libpng directly: linear float EXR and 8-bit sRGB PNG, each
// written to a temporary file in the destination folder, read back (an image library may miss a
// failed last write on a full disk), fsync'ed and renamed into place. Every error is passed on
// with the file name. (OpenImageIO, which the baker uses, would cost the renderer a noticeable
// start-up, its many libraries' relocations and static initializers, against the time of a fog
// render; measurements: docs/design-measurements.md, "Image output without OpenImageIO".)
#include "render/image_output.h"

#include "scene/errors.h"
#include "scene/image_check.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfOutputFile.h>
#include <ImfStandardAttributes.h>
#include <ImfStringAttribute.h>
#include <png.h>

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
  const std::string& path = staged.path();
  checkImage(image, path);
  staged.writeFile([&](const std::string& tmp) {
    try {
      Imf::Header header(image.width, image.height);
      header.compression() = Imf::ZIP_COMPRESSION;
      for (const char* c : {"R", "G", "B"}) header.channels().insert(c, Imf::Channel(Imf::FLOAT));
      header.insert("Software", Imf::StringAttribute("caustic-render"));
      Imf::OutputFile out(tmp.c_str(), header);
      Imf::FrameBuffer frame;
      char* base = const_cast<char*>(reinterpret_cast<const char*>(image.rgb.data()));
      const size_t xStride = 3 * sizeof(float), yStride = xStride * size_t(image.width);
      frame.insert("R", Imf::Slice(Imf::FLOAT, base, xStride, yStride));
      frame.insert("G", Imf::Slice(Imf::FLOAT, base + sizeof(float), xStride, yStride));
      frame.insert("B", Imf::Slice(Imf::FLOAT, base + 2 * sizeof(float), xStride, yStride));
      out.setFrameBuffer(frame);
      out.writePixels(image.height);
    } catch (const std::exception& e) {  // Iex::BaseExc: the file name and what failed
      throw OutputError(e.what());
    }
    verifyImageFile(tmp, image.width, image.height);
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
  staged.writeFile([&](const std::string& tmp) {
    png_image png;
    std::memset(&png, 0, sizeof png);
    png.version = PNG_IMAGE_VERSION;
    png.width = png_uint_32(image.width);
    png.height = png_uint_32(image.height);
    png.format = PNG_FORMAT_RGB;  // 8-bit sRGB
    if (!png_image_write_to_file(&png, tmp.c_str(), 0, bytes.data(), 0, nullptr))
      throw OutputError(std::string("cannot write the PNG: ") + png.message);
    verifyImageFile(tmp, image.width, image.height);
  });
}

}  // namespace caustic::render
