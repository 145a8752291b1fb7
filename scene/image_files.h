// Image files through OpenEXR and libpng directly, for the baker's and the renderer's outputs:
// linear float RGB OpenEXR (ZIP compression) and 8-bit RGB PNG, each read back once written (an
// image library may not notice that its last buffered writes failed: image_check.h). Not
// OpenImageIO: its ~260 libraries' relocations and static initializers cost every program that
// links it about half a second of start-up (docs/design-measurements.md, "Image output without
// OpenImageIO"). Writers take the path they write (a staged output's temporary file:
// atomic_write.h); staging and renaming are the caller's.
#pragma once
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace caustic {

// Header attributes of an EXR beyond its channels and compression.
struct ExrAttributes {
  std::vector<std::pair<std::string, std::string>> strings;
  std::vector<std::pair<std::string, float>> floats;
};

// Writes width x height pixels of 3 floats (R, G, B), row-major, top row first, to `path`, then
// reads the file back. Throws OutputError with the library's message.
void writeRgbFloatExr(const std::string& path, int width, int height, const float* rgb, const ExrAttributes& attributes);

// Writes width x height pixels of 3 bytes (R, G, B; sRGB-encoded), row-major, top row first, to
// `path`, then reads the file back. Throws OutputError with the library's message.
void writeRgb8Png(const std::string& path, int width, int height, const uint8_t* rgb);

}  // namespace caustic
