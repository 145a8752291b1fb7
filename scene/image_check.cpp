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
  std::vector<float> row(size_t(std::max(1, spec.width)) * size_t(std::max(1, spec.nchannels)));
  for (int y = spec.y; y < spec.y + spec.height; ++y) {
    if (!in->read_scanline(y, spec.z, OIIO::TypeDesc::FLOAT, row.data())) {
      const std::string message = in->geterror();
      in->close();
      throw OutputError("the file written cannot be read back (row " + std::to_string(y) + "): " +
                        (message.empty() ? std::string("truncated") : message));
    }
  }
  in->close();
}

}  // namespace caustic
