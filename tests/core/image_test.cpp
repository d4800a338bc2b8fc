#include <nyqvol/core/image.h>
#include <nyqvol/output/image_io.h>
#include <nyqvol/core/io.h>

#include <catch2/catch.hpp>

#include "support/files.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace nyqvol;

namespace {

/// 8-bit sRGB quantisation seen in linear light: half a code (0.5/255) times the largest slope of
/// the decoding curve (2.4/1.055 ~ 2.28 at 1) is 0.0045, plus half an alpha code (0.002) that
/// the premultiplication carries into the colour.
constexpr double kPng8BitTolerance = 0.007;
/// Flat colours through JPEG at quality 95 with chroma subsampling: a few codes.
constexpr double kJpegTolerance = 0.02;
/// The two sRGB curves are evaluated in float with pow(): a few float ulps.
constexpr double kSrgbInverseEpsilon = 1e-5;
constexpr double kSrgbInverseMargin = 1e-7;

/// An empty folder of its own for each test case (ctest runs cases in parallel processes).
fs::path freshFolder(const std::string& name) { return test::freshFolder("image_test", name); }

std::vector<std::string> listFolder(const fs::path& dir) { return test::folderEntries(dir); }

/// A premultiplied test pattern: alpha ramps across, colour <= alpha in every channel, with a
/// transparent column at the left.
Image pattern(int w, int h) {
  Image img(w, h);
  for (int row = 0; row < h; ++row)
    for (int col = 0; col < w; ++col) {
      const float a = float(col) / float(w - 1);
      const float s = float(row) / float(h - 1);
      img.at(col, row) = glm::vec4(a * s, a * (1.0f - s), a * 0.5f, a);
    }
  return img;
}

}  // namespace

TEST_CASE("a new image is black, transparent and stored row-major", "[image]") {
  Image img(3, 2);
  CHECK(img.width() == 3);
  CHECK(img.height() == 2);
  REQUIRE(img.pixels().size() == 6);
  for (const glm::vec4& p : img.pixels()) CHECK(p == glm::vec4(0.0f));
  img.at(2, 1) = glm::vec4(1, 2, 3, 4);
  CHECK(img.data()[(1 * 3 + 2) * 4 + 0] == 1.0f);
  CHECK(img.data()[(1 * 3 + 2) * 4 + 3] == 4.0f);
}

TEST_CASE("an image rejects a zero, negative or overflowing size", "[image]") {
  REQUIRE_THROWS_AS(Image(0, 512), std::invalid_argument);
  REQUIRE_THROWS_WITH(Image(0, 512), "image size 0x512: width and height must be at least 1");
  REQUIRE_THROWS_AS(Image(512, 0), std::invalid_argument);
  REQUIRE_THROWS_AS(Image(-4, 4), std::invalid_argument);
  REQUIRE_THROWS_AS(Image(65536, 65536), std::invalid_argument);
  REQUIRE_THROWS_AS(Image(std::numeric_limits<int>::max(), std::numeric_limits<int>::max()), std::invalid_argument);
}

TEST_CASE("image equality is exact, bit for bit", "[image]") {
  const Image a = pattern(8, 4);
  Image b = a;
  CHECK(a == b);
  b.at(3, 2).g = std::nextafter(b.at(3, 2).g, 2.0f);
  CHECK(a != b);
  CHECK(a != pattern(4, 8));
  CHECK(Image() == Image());
  Image n1(1, 1), n2(1, 1);
  n1.at(0, 0).r = n2.at(0, 0).r = std::numeric_limits<float>::quiet_NaN();
  CHECK(n1 == n2);  // the same NaN: bitwise, unlike float ==
  n2.at(0, 0).g = -0.0f;
  CHECK(n1 != n2);  // -0 is not +0 bitwise
}

TEST_CASE("the sRGB curves invert each other", "[image]") {
  for (int i = 0; i <= 1000; ++i) {
    const float x = float(i) / 1000.0f;
    INFO("x = " << x);
    CHECK(srgbToLinear(linearToSrgb(x)) == Approx(x).epsilon(kSrgbInverseEpsilon).margin(kSrgbInverseMargin));
    CHECK(linearToSrgb(srgbToLinear(x)) == Approx(x).epsilon(kSrgbInverseEpsilon).margin(kSrgbInverseMargin));
  }
  CHECK(linearToSrgb(0.0f) == 0.0f);
  CHECK(linearToSrgb(1.0f) == 1.0f);
  CHECK(srgbToLinear(0.5f) == Approx(0.21404114).epsilon(kSrgbInverseEpsilon));
  CHECK(linearToSrgb(0.0031308f) == Approx(0.04045).epsilon(kSrgbInverseEpsilon));
  CHECK(linearToSrgb(0.18f) == Approx(0.46135613).epsilon(kSrgbInverseEpsilon));
  // Encoding clamps to the displayable range.
  CHECK(linearToSrgb(-1.0f) == 0.0f);
  CHECK(linearToSrgb(3.0f) == 1.0f);
  CHECK(linearToSrgb(std::numeric_limits<float>::quiet_NaN()) == 0.0f);
}

TEST_CASE("exr files round-trip bit exactly", "[image]") {
  const fs::path dir = freshFolder("exr");
  Image img = pattern(37, 21);
  img.at(5, 5) = glm::vec4(12.5f, -0.25f, 1e-30f, 0.75f);  // HDR, negative and denormal-adjacent values
  writeImage(img, dir / "a.exr");
  CHECK(readImage(dir / "a.exr") == img);
  CHECK(listFolder(dir) == std::vector<std::string>{"a.exr"});
}

TEST_CASE("float tiff files round-trip bit exactly", "[image]") {
  const fs::path dir = freshFolder("tif");
  const Image img = pattern(19, 11);
  writeImage(img, dir / "a.tif");
  CHECK(readImage(dir / "a.tif") == img);
  writeImage(img, dir / "b.TIFF");
  CHECK(readImage(dir / "b.TIFF") == img);
}

TEST_CASE("png files round-trip within 8-bit sRGB quantisation", "[image]") {
  const fs::path dir = freshFolder("png");
  Image img = pattern(33, 17);
  img.at(10, 3) = glm::vec4(0.25f, 0.0f, 0.05f, 0.5f);
  writeImage(img, dir / "a.png");
  const Image back = readImage(dir / "a.png");
  REQUIRE(back.width() == img.width());
  REQUIRE(back.height() == img.height());
  for (int row = 0; row < img.height(); ++row)
    for (int col = 0; col < img.width(); ++col)
      for (int c = 0; c < 4; ++c) {
        INFO("pixel (" << col << ", " << row << ") channel " << c);
        CHECK(back.at(col, row)[c] == Approx(img.at(col, row)[c]).epsilon(0.0).margin(kPng8BitTolerance));
      }
  // Fully transparent pixels come back as exact zeros (premultiplied black).
  CHECK(back.at(0, 5) == glm::vec4(0.0f));
  // Opaque pixels keep their alpha exactly.
  CHECK(back.at(img.width() - 1, 0).a == 1.0f);
}

TEST_CASE("png stores unassociated alpha, so a half-covered pixel keeps its colour", "[image]") {
  // A pixel of linear colour 1 at alpha 0.25 must read back as premultiplied 0.25: dividing twice
  // (or in sRGB) would give a different value, and not dividing would darken it.
  const fs::path dir = freshFolder("png_alpha");
  Image img(2, 1);
  img.at(0, 0) = glm::vec4(0.25f, 0.125f, 0.0f, 0.25f);
  img.at(1, 0) = glm::vec4(0.01f, 0.01f, 0.01f, 0.02f);
  writeImage(img, dir / "a.png");
  const Image back = readImage(dir / "a.png");
  for (int col = 0; col < 2; ++col)
    for (int c = 0; c < 4; ++c) {
      INFO("pixel " << col << " channel " << c);
      CHECK(back.at(col, 0)[c] == Approx(img.at(col, 0)[c]).epsilon(0.0).margin(kPng8BitTolerance));
    }
}

TEST_CASE("jpg files are composited over black and read back opaque", "[image]") {
  const fs::path dir = freshFolder("jpg");
  Image img(16, 16);
  for (int row = 0; row < 16; ++row)
    for (int col = 0; col < 16; ++col) img.at(col, row) = glm::vec4(0.2f, 0.4f, 0.1f, 0.5f);
  writeImage(img, dir / "a.jpg");
  writeImage(img, dir / "b.JPEG");
  for (const char* name : {"a.jpg", "b.JPEG"}) {
    const Image back = readImage(dir / name);
    REQUIRE(back.width() == 16);
    for (const glm::vec4& p : back.pixels()) {
      CHECK(p.r == Approx(0.2).epsilon(0.0).margin(kJpegTolerance));
      CHECK(p.g == Approx(0.4).epsilon(0.0).margin(kJpegTolerance));
      CHECK(p.b == Approx(0.1).epsilon(0.0).margin(kJpegTolerance));
      CHECK(p.a == 1.0f);
    }
  }
}

TEST_CASE("checkImageOutputPath rejects unsupported extensions and missing folders", "[image]") {
  const fs::path dir = freshFolder("check");
  for (const char* ok : {"a.exr", "a.png", "a.jpg", "a.jpeg", "a.tif", "a.tiff", "A.PNG", "b.Exr"})
    CHECK_NOTHROW(checkImageOutputPath(dir / ok));
  REQUIRE_THROWS_AS(checkImageOutputPath(dir / "a.bmp"), InputError);
  REQUIRE_THROWS_WITH(checkImageOutputPath(dir / "a.bmp"),
                      Catch::Contains("a.bmp") && Catch::Contains(".exr") && Catch::Contains(".tiff"));
  REQUIRE_THROWS_AS(checkImageOutputPath(dir / "noextension"), InputError);
  REQUIRE_THROWS_AS(checkImageOutputPath(dir / "missing" / "a.png"), InputError);
  REQUIRE_THROWS_WITH(checkImageOutputPath(dir / "missing" / "a.png"), Catch::Contains("does not exist"));
}

TEST_CASE("a failed image write leaves no file in the folder", "[image]") {
  const fs::path dir = freshFolder("failed_write");
  const Image img = pattern(4, 4);
  SECTION("unsupported extension") {
    REQUIRE_THROWS_AS(writeImage(img, dir / "a.bmp"), InputError);
  }
  SECTION("missing folder") {
    REQUIRE_THROWS_AS(writeImage(img, dir / "missing" / "a.png"), InputError);
  }
  SECTION("empty image") {
    REQUIRE_THROWS_AS(writeImage(Image(), dir / "a.png"), std::invalid_argument);
  }
  SECTION("an image too wide for JPEG") {
    // libjpeg stops at 65500 columns, and its error handler would end the process: the library
    // must refuse first.
    REQUIRE_THROWS_AS(writeImage(Image(70000, 1), dir / "wide.jpg"), InputError);
    REQUIRE_THROWS_WITH(writeImage(Image(70000, 1), dir / "wide.jpg"),
                        Catch::StartsWith("'" + (dir / "wide.jpg").string() + "': "));
  }
  CHECK(listFolder(dir).empty());
}

TEST_CASE("readImage reports missing and unreadable files by path", "[image]") {
  const fs::path dir = freshFolder("read_errors");
  REQUIRE_THROWS_AS(readImage(dir / "missing.exr"), InputError);
  REQUIRE_THROWS_WITH(readImage(dir / "missing.exr"), Catch::Contains("missing.exr"));
  writeTextFile(dir / "text.png", "this is not a png");
  REQUIRE_THROWS_AS(readImage(dir / "text.png"), InputError);
  REQUIRE_THROWS_WITH(readImage(dir / "text.png"), Catch::Contains("text.png"));
  REQUIRE_THROWS_AS(readImage(dir), InputError);
}
