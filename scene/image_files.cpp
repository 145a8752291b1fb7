#include "scene/image_files.h"

#include "scene/errors.h"
#include "scene/image_check.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfOutputFile.h>
#include <ImfStandardAttributes.h>
#include <ImfStringAttribute.h>
#include <png.h>

#include <cstring>

namespace caustic {

void writeRgbFloatExr(const std::string& path, int width, int height, const float* rgb, const ExrAttributes& attributes) {
  try {
    Imf::Header header(width, height);
    header.compression() = Imf::ZIP_COMPRESSION;
    for (const char* c : {"R", "G", "B"}) header.channels().insert(c, Imf::Channel(Imf::FLOAT));
    for (const auto& [name, value] : attributes.strings) header.insert(name, Imf::StringAttribute(value));
    for (const auto& [name, value] : attributes.floats) header.insert(name, Imf::FloatAttribute(value));
    Imf::OutputFile out(path.c_str(), header);
    Imf::FrameBuffer frame;
    char* base = const_cast<char*>(reinterpret_cast<const char*>(rgb));
    const size_t xStride = 3 * sizeof(float), yStride = xStride * size_t(width);
    frame.insert("R", Imf::Slice(Imf::FLOAT, base, xStride, yStride));
    frame.insert("G", Imf::Slice(Imf::FLOAT, base + sizeof(float), xStride, yStride));
    frame.insert("B", Imf::Slice(Imf::FLOAT, base + 2 * sizeof(float), xStride, yStride));
    out.setFrameBuffer(frame);
    out.writePixels(height);
  } catch (const std::exception& e) {  // Iex::BaseExc: the file name and what failed
    throw OutputError(e.what());
  }
  verifyImageFile(path, width, height);
}

void writeRgb8Png(const std::string& path, int width, int height, const uint8_t* rgb) {
  png_image png;
  std::memset(&png, 0, sizeof png);
  png.version = PNG_IMAGE_VERSION;
  png.width = png_uint_32(width);
  png.height = png_uint_32(height);
  png.format = PNG_FORMAT_RGB;  // 8-bit sRGB
  if (!png_image_write_to_file(&png, path.c_str(), 0, rgb, 0, nullptr))
    throw OutputError(std::string("cannot write the PNG: ") + png.message);
  verifyImageFile(path, width, height);
}

}  // namespace caustic
