// bench/image_error.h: the image metrics of tools/bench against hand-computed values, and the
// errors for images that cannot be compared.
#include "bench/image_error.h"

#include "scene/errors.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

namespace {

std::string writeExr(const std::string& name, int w, int h, const std::vector<float>& rgb) {
  const std::string path = (std::filesystem::temp_directory_path() / ("caustic_image_error_" + name + ".exr")).string();
  auto out = OIIO::ImageOutput::create(path);
  EXPECT_TRUE(out);
  OIIO::ImageSpec spec(w, h, 3, OIIO::TypeDesc::FLOAT);
  EXPECT_TRUE(out->open(path, spec));
  EXPECT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, rgb.data()));
  out->close();
  return path;
}

}  // namespace

TEST(ImageError, MetricsMatchHandComputedValues) {
  // Reference: two pixels (1,1,1) and (3,3,3). Test: one channel of the second pixel off by 1.2.
  const std::string ref = writeExr("ref", 2, 1, {1, 1, 1, 3, 3, 3});
  const std::string test = writeExr("test", 2, 1, {1, 1, 1, 3, 4.2f, 3});
  const caustic::bench::ImageError e = caustic::bench::compareImages(test, ref);
  EXPECT_EQ(e.pixels, 2u);
  // sum|a-b| = 1.2, sum|b| = 12; sum (a-b)^2 = 1.44, sum b^2 = 30; max|a-b| = 1.2, max|b| = 3.
  // Tolerance: float storage of 4.2 (relative 1e-7).
  EXPECT_NEAR(e.relL1, 1.2 / 12.0, 1e-6);
  EXPECT_NEAR(e.relRmse, std::sqrt(1.44 / 30.0), 1e-6);
  EXPECT_NEAR(e.relMax, 1.2 / 3.0, 1e-6);
  EXPECT_NEAR(e.relBias(), 1.2 / 12.0, 1e-6);
  const caustic::bench::ImageError same = caustic::bench::compareImages(ref, ref);
  EXPECT_EQ(same.relL1, 0.0);
  EXPECT_EQ(same.relMax, 0.0);
}

TEST(ImageError, RejectsImagesThatCannotBeCompared) {
  const std::string a = writeExr("a", 2, 1, {1, 1, 1, 1, 1, 1});
  const std::string b = writeExr("b", 1, 2, {1, 1, 1, 1, 1, 1});
  const std::string nan = writeExr("nan", 2, 1, {1, 1, 1, 1, std::nanf(""), 1});
  auto message = [](const std::string& t, const std::string& r) {
    try {
      caustic::bench::compareImages(t, r);
    } catch (const caustic::InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(a, b).find("is 2x1 but"), std::string::npos) << message(a, b);
  EXPECT_NE(message(nan, a).find("pixel (1, 0) channel 1 is not finite"), std::string::npos) << message(nan, a);
  EXPECT_NE(message(a, "/nonexistent/x.exr").find("/nonexistent/x.exr: cannot read"), std::string::npos);
}
