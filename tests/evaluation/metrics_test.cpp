#include <nyqvol/core/image.h>
#include <nyqvol/evaluation/metrics.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <stdexcept>

using namespace nyqvol;

namespace {

/// The perturbed channel is stored as the float 0.51f, up to half an ulp (3e-8) from 0.51: a
/// relative 3e-6 of the 0.01 difference, which the hand computation assumes exact.
constexpr double kFloatStoreEpsilon = 1e-5;
/// The same relative error in dB: 10 log10(1 + 3e-6) is about 1.3e-5 dB (twice that for PSNR).
constexpr double kFloatStoreDbMargin = 1e-4;
/// Sums in double over a few hundred float values: far below any visible difference.
constexpr double kSumMargin = 1e-9;

constexpr double kInf = std::numeric_limits<double>::infinity();

Image filled(int w, int h, glm::vec4 value) {
  Image img(w, h);
  for (int row = 0; row < h; ++row)
    for (int col = 0; col < w; ++col) img.at(col, row) = value;
  return img;
}

/// A premultiplied pattern with varied values, so that no symmetry hides a wrong index.
Image pattern(int w, int h) {
  Image img(w, h);
  for (int row = 0; row < h; ++row)
    for (int col = 0; col < w; ++col) {
      const float a = float(col + 1) / float(w);
      const float s = float(row) / float(h - 1);
      img.at(col, row) = glm::vec4(a * s, a * (1.0f - s), a * 0.25f, a);
    }
  return img;
}

/// Rec. 709 luminance of a linear colour: how bright a pixel of the error image looks.
double luminance(const glm::vec4& c) { return 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b; }

}  // namespace

TEST_CASE("an image compared with itself has infinite SNR and PSNR and no error", "[metrics]") {
  const Image img = pattern(16, 9);
  const ImageErrors e = compareImages(img, img);
  CHECK(e.snr == kInf);
  CHECK(e.psnr == kInf);
  CHECK_FALSE(std::isnan(e.snr));
  CHECK_FALSE(std::isnan(e.psnr));
  CHECK(e.rmse == 0.0);
  CHECK(e.maxAbsError == 0.0);
  CHECK(paperSnr(img, img) == kInf);
}

TEST_CASE("SNR, PSNR, RMSE and largest error match a hand computation for a known perturbation", "[metrics]") {
  // 4x4 pixels, every channel 0.5: ||x||^2 = 64 * 0.25 = 16, so ||x|| = 4.
  const Image truth = filled(4, 4, glm::vec4(0.5f));
  Image test = truth;
  // k = 4 pixels get +0.01 in R: ||x - y||^2 = 4e-4, ||x - y|| = 0.02.
  const int k = 4;
  for (int i = 0; i < k; ++i) test.at(i, i % 4).r += 0.01f;

  const double expectedSnr = 10.0 * std::log10(4.0 / 0.02);        // 23.0103 dB
  const double mse = 4e-4 / 64.0;                                  // 6.25e-6 over 64 channel values
  const double expectedPsnr = 10.0 * std::log10(0.5 * 0.5 / mse);  // peak 0.5: 46.0206 dB
  const double expectedRmse = std::sqrt(mse);                      // 0.0025

  const ImageErrors e = compareImages(truth, test);
  CHECK(e.snr == Approx(expectedSnr).margin(kFloatStoreDbMargin));
  CHECK(e.snr == Approx(23.0103).margin(kFloatStoreDbMargin));
  CHECK(e.psnr == Approx(expectedPsnr).margin(2 * kFloatStoreDbMargin));
  CHECK(e.rmse == Approx(expectedRmse).epsilon(kFloatStoreEpsilon));
  CHECK(e.maxAbsError == Approx(0.01).epsilon(kFloatStoreEpsilon));
  CHECK(paperSnr(truth, test) == Approx(e.snr).margin(kSumMargin));
}

TEST_CASE("the paper's SNR is a ratio of norms, so doubling the error costs 3 dB, not 6", "[metrics]") {
  const Image truth = pattern(8, 8);
  Image once = truth, twice = truth;
  once.at(3, 5).g += 0.125f;  // exact in float: the comparison below is pure arithmetic
  twice.at(3, 5).g += 0.25f;
  const double drop = paperSnr(truth, once) - paperSnr(truth, twice);
  CHECK(drop == Approx(10.0 * std::log10(2.0)).margin(kSumMargin));
}

TEST_CASE("the truth is the reference: swapping the images changes the SNR", "[metrics]") {
  const Image bright = filled(2, 2, glm::vec4(1.0f));
  const Image dim = filled(2, 2, glm::vec4(0.5f));
  // ||x|| / ||x - y|| is 2/1 with the bright truth and 1/1 with the dim one.
  CHECK(paperSnr(bright, dim) == Approx(10.0 * std::log10(2.0)).margin(kSumMargin));
  CHECK(paperSnr(dim, bright) == Approx(0.0).margin(kSumMargin));
}

TEST_CASE("an all-zero truth gives minus infinity against a nonzero test and plus infinity against zero", "[metrics]") {
  const Image zero(3, 3);
  const Image grey = filled(3, 3, glm::vec4(0.1f));
  const ImageErrors e = compareImages(zero, grey);
  CHECK(e.snr == -kInf);
  // A zero truth has no peak: PSNR uses 1, so MSE 0.01 gives 20 dB.
  CHECK(e.psnr == Approx(20.0).margin(kFloatStoreDbMargin));
  CHECK(e.rmse == Approx(0.1).epsilon(kFloatStoreEpsilon));
  CHECK(paperSnr(zero, grey) == -kInf);

  const ImageErrors same = compareImages(zero, Image(3, 3));
  CHECK(same.snr == kInf);
  CHECK(same.psnr == kInf);
  CHECK(same.rmse == 0.0);
}

TEST_CASE("comparing images of different sizes throws invalid_argument", "[metrics]") {
  const Image a(4, 3), b(3, 4);
  REQUIRE_THROWS_AS(compareImages(a, b), std::invalid_argument);
  REQUIRE_THROWS_WITH(compareImages(a, b), Catch::Contains("4x3") && Catch::Contains("3x4"));
  REQUIRE_THROWS_AS(paperSnr(a, b), std::invalid_argument);
  REQUIRE_THROWS_AS(errorImage(a, b), std::invalid_argument);
  REQUIRE_THROWS_AS(compareImages(a, Image()), std::invalid_argument);
}

TEST_CASE("comparing an image holding NaN or infinity throws instead of reporting NaN", "[metrics]") {
  const Image good = pattern(4, 4);
  Image bad = good;
  bad.at(2, 1).b = std::numeric_limits<float>::quiet_NaN();
  REQUIRE_THROWS_AS(compareImages(good, bad), std::invalid_argument);
  REQUIRE_THROWS_WITH(compareImages(good, bad), Catch::Contains("(2,1)") && Catch::Contains("nan"));
  REQUIRE_THROWS_AS(paperSnr(bad, good), std::invalid_argument);
  bad.at(2, 1).b = std::numeric_limits<float>::infinity();
  REQUIRE_THROWS_AS(errorImage(good, bad), std::invalid_argument);
}

TEST_CASE("the error image is opaque, black where the images agree and brightest at the largest error", "[metrics]") {
  const Image truth = pattern(5, 4);
  Image test = truth;
  test.at(1, 1).r += 0.05f;
  test.at(3, 2).a -= 0.2f;  // the largest error
  test.at(4, 3).g += 0.1f;

  const Image picture = errorImage(truth, test);
  REQUIRE(picture.width() == 5);
  REQUIRE(picture.height() == 4);
  double brightest = -1.0;
  int brightestCol = -1, brightestRow = -1;
  for (int row = 0; row < 4; ++row)
    for (int col = 0; col < 5; ++col) {
      const glm::vec4 c = picture.at(col, row);
      CHECK(c.a == 1.0f);
      if (truth.at(col, row) == test.at(col, row)) CHECK(glm::vec3(c) == glm::vec3(0.0f));
      if (luminance(c) > brightest) {
        brightest = luminance(c);
        brightestCol = col;
        brightestRow = row;
      }
    }
  CHECK(brightestCol == 3);
  CHECK(brightestRow == 2);
  // Larger errors look brighter: 0.2 > 0.1 > 0.05 > 0.
  CHECK(luminance(picture.at(4, 3)) > luminance(picture.at(1, 1)));
  CHECK(luminance(picture.at(1, 1)) > 0.0);
  // Full scale is light yellow: red and green high, blue lower.
  const glm::vec4 top = picture.at(3, 2);
  CHECK(top.r > 0.9f);
  CHECK(top.g > 0.9f);
  CHECK(top.b < top.g);
}

TEST_CASE("the error ramp grows brighter with the error, from black at zero", "[metrics]") {
  const int n = 33;
  const Image truth(n, 1);
  Image test(n, 1);
  for (int col = 0; col < n; ++col) test.at(col, 0) = glm::vec4(float(col) / float(n - 1), 0, 0, 0);
  const Image picture = errorImage(truth, test);
  CHECK(glm::vec3(picture.at(0, 0)) == glm::vec3(0.0f));
  for (int col = 1; col < n; ++col) CHECK(luminance(picture.at(col, 0)) > luminance(picture.at(col - 1, 0)));
}

TEST_CASE("error images given one scale share it, and scale 0 uses each image's own largest error", "[metrics]") {
  const Image truth(4, 1);
  Image small(4, 1), large(4, 1);
  small.at(0, 0).r = 0.1f;
  large.at(0, 0).r = 0.1f;
  large.at(1, 0).r = 0.4f;
  const double shared = 1.0 / 0.4;  // 1 / the largest error of the set

  const Image smallShared = errorImage(truth, small, shared);
  const Image largeShared = errorImage(truth, large, shared);
  // The same error gets the same colour in both pictures ...
  CHECK(smallShared.at(0, 0) == largeShared.at(0, 0));
  // ... so the small set's worst pixel is dimmer than the large set's.
  CHECK(luminance(smallShared.at(0, 0)) < luminance(largeShared.at(1, 0)));

  // On its own scale, each picture's worst pixel is full scale.
  const Image smallOwn = errorImage(truth, small);
  CHECK(smallOwn.at(0, 0) == errorImage(truth, large).at(1, 0));
  CHECK(luminance(smallOwn.at(0, 0)) > luminance(smallShared.at(0, 0)));

  // Errors beyond the scale saturate rather than wrap or overflow.
  CHECK(errorImage(truth, large, 10.0).at(1, 0) == smallOwn.at(0, 0));
}

TEST_CASE("an error image of equal images is black and opaque", "[metrics]") {
  const Image img = pattern(3, 3);
  for (double scale : {0.0, 1.0, std::numeric_limits<double>::infinity()}) {
    const Image picture = errorImage(img, img, scale);
    for (const glm::vec4& c : picture.pixels()) CHECK(c == glm::vec4(0, 0, 0, 1));
  }
}

TEST_CASE("an error image rejects a negative or NaN scale", "[metrics]") {
  const Image img = pattern(3, 3);
  REQUIRE_THROWS_AS(errorImage(img, img, -1.0), std::invalid_argument);
  REQUIRE_THROWS_WITH(errorImage(img, img, -1.0), Catch::Contains("scale"));
  REQUIRE_THROWS_AS(errorImage(img, img, std::nan("")), std::invalid_argument);
}
