#include <nyqvol/evaluation/metrics.h>
#include <nyqvol/output/colormap.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace nyqvol {

namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr const char* kChannelNames = "RGBA";

std::string sizeText(const Image& image) {
  return std::to_string(image.width()) + "x" + std::to_string(image.height());
}

void checkSameSize(const char* what, const Image& truth, const Image& test) {
  if (truth.width() != test.width() || truth.height() != test.height())
    throw std::invalid_argument(std::string(what) + ": truth is " + sizeText(truth) + " but test is " + sizeText(test) +
                                "; the images must have the same size");
}

/// A NaN or infinity would silently turn every metric into NaN and hide the broken render.
void checkFinite(const char* what, const char* which, const Image& image, std::size_t index, int channel) {
  const int col = static_cast<int>(index % static_cast<std::size_t>(image.width()));
  const int row = static_cast<int>(index / static_cast<std::size_t>(image.width()));
  const float value = image.pixels()[index][channel];
  if (!std::isfinite(value))
    throw std::invalid_argument(std::string(what) + ": " + which + " pixel (" + std::to_string(col) + "," +
                                std::to_string(row) + ") channel " + kChannelNames[channel] + " is " +
                                (std::isnan(value) ? "nan" : "infinite") + "; images must be finite");
}

/// Squared norms and extremes, all in double: float sums over a 1024^2 RGBA image would lose
/// about 6 of their 7 digits.
struct Sums {
  double truthSquared = 0.0;
  double errorSquared = 0.0;
  double maxAbsError = 0.0;
  double truthMax = -kInfinity;
  std::size_t count = 0;
};

Sums accumulate(const char* what, const Image& truth, const Image& test) {
  checkSameSize(what, truth, test);
  Sums sums;
  const std::vector<glm::vec4>& x = truth.pixels();
  const std::vector<glm::vec4>& y = test.pixels();
  for (std::size_t i = 0; i < x.size(); ++i) {
    for (int c = 0; c < 4; ++c) {
      const double xv = x[i][c];
      const double yv = y[i][c];
      if (!std::isfinite(xv)) checkFinite(what, "truth", truth, i, c);
      if (!std::isfinite(yv)) checkFinite(what, "test", test, i, c);
      const double d = xv - yv;
      sums.truthSquared += xv * xv;
      sums.errorSquared += d * d;
      sums.maxAbsError = std::max(sums.maxAbsError, std::abs(d));
      sums.truthMax = std::max(sums.truthMax, xv);
    }
  }
  sums.count = x.size() * 4;
  return sums;
}

double snrFrom(const Sums& sums) {
  if (sums.errorSquared == 0.0) return kInfinity;
  if (sums.truthSquared == 0.0) return -kInfinity;
  // 10 log10(||x|| / ||x-y||) = 5 log10(||x||^2 / ||x-y||^2): no square roots needed.
  return 5.0 * std::log10(sums.truthSquared / sums.errorSquared);
}

}  // namespace

ImageErrors compareImages(const Image& truth, const Image& test) {
  const Sums sums = accumulate("compareImages", truth, test);
  ImageErrors errors;
  errors.snr = snrFrom(sums);
  errors.maxAbsError = sums.maxAbsError;
  if (sums.count == 0 || sums.errorSquared == 0.0) {
    // Two empty images have no pixel that differs: treat them as equal rather than divide by 0.
    errors.psnr = kInfinity;
    errors.rmse = 0.0;
    return errors;
  }
  const double mse = sums.errorSquared / double(sums.count);
  const double peak = sums.truthMax > 0.0 ? sums.truthMax : 1.0;
  errors.rmse = std::sqrt(mse);
  errors.psnr = 10.0 * std::log10(peak * peak / mse);
  return errors;
}

double paperSnr(const Image& truth, const Image& test) { return snrFrom(accumulate("paperSnr", truth, test)); }

Image errorImage(const Image& truth, const Image& test, double scale) {
  checkSameSize("errorImage", truth, test);
  if (!(scale >= 0.0))
    throw std::invalid_argument("errorImage: scale " + std::to_string(scale) +
                                " must be >= 0 (0 = the image's own largest error)");
  if (truth.pixels().empty()) return Image();

  const std::vector<glm::vec4>& x = truth.pixels();
  const std::vector<glm::vec4>& y = test.pixels();
  std::vector<double> perPixel(x.size());
  double largest = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    double e = 0.0;
    for (int c = 0; c < 4; ++c) {
      const double xv = x[i][c];
      const double yv = y[i][c];
      if (!std::isfinite(xv)) checkFinite("errorImage", "truth", truth, i, c);
      if (!std::isfinite(yv)) checkFinite("errorImage", "test", test, i, c);
      e = std::max(e, std::abs(xv - yv));
    }
    perPixel[i] = e;
    largest = std::max(largest, e);
  }
  if (scale == 0.0) scale = largest > 0.0 ? 1.0 / largest : 0.0;

  Image picture(truth.width(), truth.height());
  float* out = picture.data();
  for (std::size_t i = 0; i < perPixel.size(); ++i) {
    // A shared scale of 1/0 (a set whose largest error is 0) is infinite: any error is then full
    // scale and no error stays black, instead of 0 * inf = NaN.
    const double t = perPixel[i] == 0.0 ? 0.0 : std::isinf(scale) ? 1.0 : perPixel[i] * scale;
    const glm::vec4 colour(magmaColour(t), 1.0f);
    for (int c = 0; c < 4; ++c) out[i * 4 + c] = colour[c];
  }
  return picture;
}

}  // namespace nyqvol
