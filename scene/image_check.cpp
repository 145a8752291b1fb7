#include "image_check.h"

#include "errors.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <vector>

namespace caustic {

void verifyImageFile(const std::string& path, int expectedWidth, int expectedHeight) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) throw OutputError("the file written cannot be read back: " + OIIO::geterror());
  const OIIO::ImageSpec spec = in->spec();
  if ((expectedWidth >= 0 && spec.width != expectedWidth) || (expectedHeight >= 0 && spec.height != expectedHeight)) {
    in->close();
    throw OutputError("the file written reads back as " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                      ", not " + std::to_string(expectedWidth) + "x" + std::to_string(expectedHeight));
  }
  // Decoded a band of rows at a time (whole compressed chunks: row by row, an EXR's 16-row zip
  // chunks were decoded once per row), in bounded memory whatever the image's size.
  constexpr int kRowsPerRead = 64;
  const size_t rowValues = size_t(std::max(1, spec.width)) * size_t(std::max(1, spec.nchannels));
  std::vector<float> rows(rowValues * size_t(std::min(kRowsPerRead, std::max(1, spec.height))));
  for (int y = spec.y; y < spec.y + spec.height; y += kRowsPerRead) {
    const int yEnd = std::min(spec.y + spec.height, y + kRowsPerRead);
    if (!in->read_scanlines(0, 0, y, yEnd, spec.z, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, rows.data())) {
      const std::string message = in->geterror();
      in->close();
      throw OutputError("the file written cannot be read back (rows " + std::to_string(y) + " to " +
                        std::to_string(yEnd - 1) + "): " + (message.empty() ? std::string("truncated") : message));
    }
  }
  in->close();
}

}  // namespace caustic
