#include <nyqvol/theory/local_bandwidth.h>
#include <nyqvol/theory/spectrum.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

namespace nyqvol {

namespace {

/// The four integrand channels at v: tau, k_r tau, k_g tau, k_b tau (docs/conventions.md).
std::array<double, 4> channels(const TransferFunction& tf, double v) {
  const TfSampleD s = tf.evaluateDouble(v);
  return {s.extinction, s.color.r * s.extinction, s.color.g * s.extinction, s.color.b * s.extinction};
}

/// Below this fraction of a channel's largest value, what is left after the chord is rounding.
constexpr double kLinearTolerance = 1e-9;

}  // namespace

namespace {

/// Windows of `width` bins start every stride(width) bins: a quarter of the width (1 below 4), so
/// a run of n bins fits in a window of the narrowest width w with n <= w - stride + 1.
int strideOf(int width) { return std::max(1, width / 4); }

/// The bandwidth of one channel over a window: the smallest frequency l above which the part of
/// g left after its chord carries at most (1 - fraction) of g's whole non-DC energy over the
/// window. The chord (a linear piece) passes on f's own band only, which the composite bound
/// counts separately, so its energy counts as lying below any frequency.
double windowBandwidth(std::vector<double>& x, double spacing, double fraction, double tolerance) {
  const std::size_t n = x.size();
  double mean = 0.0;
  for (double v : x) mean += v;
  mean /= double(n);
  double total = 0.0;
  for (double v : x) total += (v - mean) * (v - mean);
  total /= double(n);
  const double x0 = x.front(), x1 = x.back();
  double largest = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    x[i] -= x0 + (x1 - x0) * (double(i) / double(n - 1));
    largest = std::max(largest, std::abs(x[i]));
  }
  if (!(largest > tolerance)) return 0.0;
  const PowerSpectrum p = powerSpectrum(x, spacing, Boundary::Windowed);
  const double budget = (1.0 - fraction) * total;
  // Scan down from the top: tail = power above bin k. Bin k spreads over ((k-1), k] bin widths.
  double tail = 0.0;
  for (std::size_t k = p.power.size(); k-- > 1;) {
    if (tail + p.power[k] > budget) {
      const double inside = (budget - tail) / p.power[k];  // the fraction of bin k that may lie above
      return (double(k) - inside) * p.binWidth;
    }
    tail += p.power[k];
  }
  return 0.0;
}

}  // namespace

RangeBandwidth::RangeBandwidth(const TransferFunction& tf, const RangeBandwidthOptions& options) : mTf(tf) {
  const auto start = std::chrono::steady_clock::now();
  if (!(options.energyFraction > 0.0 && options.energyFraction < 1.0))
    throw std::invalid_argument("RangeBandwidth: energyFraction " + std::to_string(options.energyFraction) +
                                " must lie in (0, 1)");
  if (options.bins < 2 || options.bins > 4096 || (options.bins & (options.bins - 1)) != 0)
    throw std::invalid_argument("RangeBandwidth: bins " + std::to_string(options.bins) +
                                " must be a power of two from 2 to 4096");
  if (options.samplesPerBin < 4 || options.samplesPerBin > 256)
    throw std::invalid_argument("RangeBandwidth: samplesPerBin " + std::to_string(options.samplesPerBin) +
                                " must be from 4 to 256");
  const std::vector<TfPoint>& points = tf.points();
  mLo = std::min(tf.domain()[0], points.front().value);
  mHi = std::max(tf.domain()[1], points.back().value);
  mBins = options.bins;
  mBinWidth = (mHi - mLo) / double(mBins);
  while ((1 << mLevels) <= mBins) ++mLevels;  // widths 1, 2, 4, .., bins

  // Each channel's largest value: what "linear up to rounding" is measured against.
  std::array<double, 4> scale{};
  for (const TfPoint& p : points) {
    const std::array<double, 4> c = channels(tf, p.value);
    for (int k = 0; k < 4; ++k) scale[k] = std::max(scale[k], std::abs(c[k]));
  }

  for (int s = 0; s < mLevels; ++s) {
    mLevelStart.push_back(mBandwidth.size());
    const int width = 1 << s, stride = strideOf(width);
    const int windows = (mBins - width) / stride + 1;
    const std::size_t n = std::size_t(width) * std::size_t(options.samplesPerBin) + 1;
    std::array<std::vector<double>, 4> signal;
    for (auto& x : signal) x.resize(n);
    for (int j = 0; j < windows; ++j) {
      const double a = mLo + double(j * stride) * mBinWidth;
      const double b = j * stride + width == mBins ? mHi : a + double(width) * mBinWidth;
      const double spacing = (b - a) / double(n - 1);
      for (std::size_t i = 0; i < n; ++i) {
        const std::array<double, 4> c = channels(tf, i + 1 == n ? b : a + double(i) * spacing);
        for (int k = 0; k < 4; ++k) signal[k][i] = c[k];
      }
      double best = 0.0;
      for (int k = 0; k < 4; ++k)
        best = std::max(best, windowBandwidth(signal[k], spacing, options.energyFraction, kLinearTolerance * scale[k]));
      mBandwidth.push_back(best);
    }
  }
  mVariation = variationOver(mLo, mHi);
  mBuildSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

std::size_t RangeBandwidth::windowIndex(int level, int i0) const {
  const int width = 1 << level, stride = strideOf(width);
  const int windows = (mBins - width) / stride + 1;
  return mLevelStart[std::size_t(level)] + std::size_t(std::min(i0 / stride, windows - 1));
}

double RangeBandwidth::over(double a, double b) const {
  if (b < a) std::swap(a, b);
  if (!(b >= mLo) || !(a <= mHi)) return 0.0;  // beyond the points g is constant (NaN: nothing)
  const auto binOf = [&](double v) { return std::clamp(int(std::floor((v - mLo) / mBinWidth)), 0, mBins - 1); };
  const int i0 = binOf(std::max(a, mLo)), i1 = binOf(std::min(b, mHi));
  const int count = i1 - i0 + 1;
  // The narrowest level whose windows hold `count` bins from any start.
  int level = 0;
  while (level + 1 < mLevels && count > (1 << level) - strideOf(1 << level) + 1) ++level;
  return mBandwidth[windowIndex(level, i0)];
}

bool RangeBandwidth::constantOver(double a, double b) const {
  if (b < a) std::swap(a, b);
  if (!(a == a) || !(b == b)) return false;
  const TfSampleD first = mTf.evaluateDouble(a);
  const auto same = [&](double extinction, const glm::dvec3& color) {
    return extinction == first.extinction && color == first.color;
  };
  const TfSampleD last = mTf.evaluateDouble(b);
  // Linear between points: constant when every point after a up to b holds the same values (the
  // points' own values, so the left side of a step at a value inside counts too). Where tau is 0
  // throughout, the integrand is 0 whatever the colour: constant too.
  const std::vector<TfPoint>& points = mTf.points();
  const auto it =
      std::upper_bound(points.begin(), points.end(), a, [](double v, const TfPoint& p) { return v < p.value; });
  bool zero = first.extinction == 0.0 && last.extinction == 0.0;
  bool constant = same(last.extinction, last.color);
  for (auto p = it; p != points.end() && p->value <= b && (zero || constant); ++p) {
    zero = zero && p->extinction == 0.0;
    constant = constant && same(p->extinction, glm::dvec3(p->color));
  }
  return zero || constant;
}

namespace {

/// Running extremes of the four channels over a piecewise-linear function's knots.
struct ChannelRange {
  std::array<double, 4> lo{}, hi{};
  bool any = false;
  double tau = 0.0;
  glm::dvec3 color{0.0};
  void addValue(int k, double v) {
    lo[k] = std::min(lo[k], v);
    hi[k] = std::max(hi[k], v);
  }
  /// Adds a knot (extinction, colour) after the last one: its four channels and, between the
  /// two knots where g is linear, the vertex of each k_c tau parabola, k_c(t) tau(t) with
  /// t* = -(k0 dtau + tau0 dk) / (2 dk dtau).
  void add(double extinction, const glm::dvec3& c) {
    if (!any) {
      lo = hi = {extinction, c.r * extinction, c.g * extinction, c.b * extinction};
      any = true;
    } else {
      const double dtau = extinction - tau;
      for (int k = 0; k < 3; ++k) {
        const double dk = c[k] - color[k];
        if (dk == 0.0 || dtau == 0.0) continue;
        const double t = -(color[k] * dtau + tau * dk) / (2.0 * dk * dtau);
        if (t > 0.0 && t < 1.0) addValue(k + 1, (color[k] + dk * t) * (tau + dtau * t));
      }
      addValue(0, extinction);
      for (int k = 0; k < 3; ++k) addValue(k + 1, c[k] * extinction);
    }
    tau = extinction;
    color = c;
  }
  double largest() const {
    double best = 0.0;
    for (int k = 0; k < 4; ++k) best = std::max(best, hi[k] - lo[k]);
    return best;
  }
};

}  // namespace

double RangeBandwidth::variationOver(double a, double b) const {
  if (b < a) std::swap(a, b);
  if (!(a == a) || !(b == b)) return 0.0;
  ChannelRange range;
  const TfSampleD first = mTf.evaluateDouble(a), last = mTf.evaluateDouble(b);
  range.add(first.extinction, first.color);
  // The points in [a, b], both sides of a step included: their own values (a jump between two
  // points at one value adds its parabola's vertex too: conservative).
  for (const TfPoint& p : mTf.points()) {
    if (p.value < a) continue;
    if (p.value > b) break;
    range.add(p.extinction, glm::dvec3(p.color));
  }
  range.add(last.extinction, last.color);
  return range.largest();
}

double RangeBandwidth::maxBandwidth() const { return mBandwidth.empty() ? 0.0 : mBandwidth.back(); }

}  // namespace nyqvol
