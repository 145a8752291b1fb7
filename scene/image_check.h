// Reading an image file back after writing it: an image library may not notice that its last
// buffered writes failed (a full disk), so the image outputs are decoded once, row by row, before
// they are renamed into place (scene/atomic_write.h).
#pragma once
#include <string>

namespace caustic {

// Decodes every scanline of the image at `path` and checks its size; throws OutputError with the
// image library's message when the file is truncated or unreadable.
void verifyImageFile(const std::string& path, int expectedWidth = -1, int expectedHeight = -1);

}  // namespace caustic
