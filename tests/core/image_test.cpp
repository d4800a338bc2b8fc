#include <nyqvol/core/image.h>

#include <catch2/catch.hpp>

#include "support/images.h"

#include <cmath>
#include <stdexcept>

using namespace nyqvol;
using nyqvol::test::pattern;

namespace {

/// The two sRGB curves are evaluated in float with pow(): a few float ulps.
constexpr double kSrgbInverseEpsilon = 1e-5;
constexpr double kSrgbInverseMargin = 1e-7;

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
