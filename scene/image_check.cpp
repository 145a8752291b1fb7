// Reading an image back (image_check.h) with OpenEXR and libpng directly: the file's first bytes
// say which (the temporary names the outputs are staged under need not end in .exr or .png).
#include "image_check.h"

#include "errors.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <png.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <vector>

namespace caustic {
namespace {

void checkSize(int width, int height, int expectedWidth, int expectedHeight) {
  if ((expectedWidth >= 0 && width != expectedWidth) || (expectedHeight >= 0 && height != expectedHeight))
    throw OutputError("the file written reads back as " + std::to_string(width) + "x" + std::to_string(height) +
                      ", not " + std::to_string(expectedWidth) + "x" + std::to_string(expectedHeight));
}

void verifyExr(const std::string& path, int expectedWidth, int expectedHeight) {
  try {
    Imf::InputFile in(path.c_str());
    const Imath::Box2i window = in.header().dataWindow();
    const int width = window.max.x - window.min.x + 1, height = window.max.y - window.min.y + 1;
    checkSize(width, height, expectedWidth, expectedHeight);
    // Decoded a band of rows at a time (whole compressed chunks: row by row, an EXR's 16-row zip
    // chunks were decoded once per row), in bounded memory whatever the image's size.
    constexpr int kRowsPerRead = 64;
    std::vector<std::string> channels;
    for (auto c = in.header().channels().begin(); c != in.header().channels().end(); ++c) channels.emplace_back(c.name());
    if (channels.empty()) throw OutputError("the file written reads back with no channels");
    const size_t stride = channels.size();
    std::vector<float> rows(size_t(width) * stride * size_t(std::min(kRowsPerRead, height)));
    for (int y = window.min.y; y <= window.max.y; y += kRowsPerRead) {
      const int yEnd = std::min(window.max.y, y + kRowsPerRead - 1);
      // The frame buffer's origin is placed so that pixel (min.x, y) lands at rows[0].
      char* base = reinterpret_cast<char*>(rows.data()) -
                   (ptrdiff_t(window.min.x) + ptrdiff_t(y) * width) * ptrdiff_t(stride * sizeof(float));
      Imf::FrameBuffer frame;
      for (size_t c = 0; c < stride; ++c)
        frame.insert(channels[c], Imf::Slice(Imf::FLOAT, base + c * sizeof(float), stride * sizeof(float),
                                             size_t(width) * stride * sizeof(float)));
      in.setFrameBuffer(frame);
      in.readPixels(y, yEnd);
    }
  } catch (const OutputError&) {
    throw;
  } catch (const std::exception& e) {
    throw OutputError(std::string("the file written cannot be read back: ") + e.what());
  }
}

void verifyPng(const std::string& path, int expectedWidth, int expectedHeight) {
  png_image image;
  std::memset(&image, 0, sizeof image);
  image.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&image, path.c_str()))
    throw OutputError(std::string("the file written cannot be read back: ") + image.message);
  const int width = int(image.width), height = int(image.height);
  if ((expectedWidth >= 0 && width != expectedWidth) || (expectedHeight >= 0 && height != expectedHeight)) {
    png_image_free(&image);
    checkSize(width, height, expectedWidth, expectedHeight);
  }
  image.format = PNG_FORMAT_RGBA;
  std::vector<png_byte> pixels(PNG_IMAGE_SIZE(image));
  if (!png_image_finish_read(&image, nullptr, pixels.data(), 0, nullptr))
    throw OutputError(std::string("the file written cannot be read back: ") + image.message);
}

}  // namespace

void verifyImageFile(const std::string& path, int expectedWidth, int expectedHeight) {
  unsigned char magic[8] = {};
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw OutputError("the file written cannot be read back: cannot open it");
    in.read(reinterpret_cast<char*>(magic), sizeof magic);
    if (in.gcount() < 4) throw OutputError("the file written cannot be read back: truncated (" + std::to_string(in.gcount()) + " bytes)");
  }
  static const unsigned char kExr[4] = {0x76, 0x2f, 0x31, 0x01};
  static const unsigned char kPng[8] = {0x89, 'P', 'N', 'G', 0x0d, 0x0a, 0x1a, 0x0a};
  if (std::memcmp(magic, kExr, 4) == 0) return verifyExr(path, expectedWidth, expectedHeight);
  if (std::memcmp(magic, kPng, 8) == 0) return verifyPng(path, expectedWidth, expectedHeight);
  throw OutputError("the file written cannot be read back: neither an OpenEXR nor a PNG file");
}

}  // namespace caustic
