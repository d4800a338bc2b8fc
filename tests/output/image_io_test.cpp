#include <nyqvol/core/image.h>
#include <nyqvol/core/io.h>
#include <nyqvol/output/image_io.h>

#include <catch2/catch.hpp>

#include "support/images.h"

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
using nyqvol::test::pattern;

namespace {

/// 8-bit sRGB quantisation seen in linear light: half a code (0.5/255) times the largest slope of
/// the decoding curve (2.4/1.055 ~ 2.28 at 1) is 0.0045, plus half an alpha code (0.002) that
/// the premultiplication carries into the colour.
constexpr double kPng8BitTolerance = 0.007;
/// Flat colours through JPEG at quality 95 with chroma subsampling: a few codes.
constexpr double kJpegTolerance = 0.02;

/// An empty folder of its own for each test case (ctest runs cases in parallel processes).
fs::path freshFolder(const std::string& name) { return test::freshFolder("image_io_test", name); }

std::vector<std::string> listFolder(const fs::path& dir) { return test::folderEntries(dir); }

}  // namespace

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
  SECTION("unsupported extension") { REQUIRE_THROWS_AS(writeImage(img, dir / "a.bmp"), InputError); }
  SECTION("missing folder") { REQUIRE_THROWS_AS(writeImage(img, dir / "missing" / "a.png"), InputError); }
  SECTION("empty image") { REQUIRE_THROWS_AS(writeImage(Image(), dir / "a.png"), std::invalid_argument); }
  SECTION("an image too wide for JPEG") {
    // libjpeg stops at 65500 columns, and its error handler would end the process: the library
    // must refuse first.
    REQUIRE_THROWS_AS(writeImage(Image(65520, 1), dir / "wide.jpg"), InputError);
    REQUIRE_THROWS_WITH(writeImage(Image(65520, 1), dir / "wide.jpg"),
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
