// Reading an image file (OpenEXR or PNG) back after writing it: an image library may not notice
// that its last buffered writes failed (a full disk), so the image outputs are decoded once, a
// band of rows at a time, before they are renamed into place (scene/atomic_write.h).
#pragma once
#include <string>

namespace caustic {

// Decodes every scanline of the image at `path` and checks its size; throws OutputError with the
// image library's message when the file is truncated or unreadable.
void verifyImageFile(const std::string& path, int expectedWidth = -1, int expectedHeight = -1);

}  // namespace caustic
