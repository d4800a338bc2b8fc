#include <nyqvol/theory/nyquist.h>
#include <nyqvol/theory/preintegration.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace nyqvol {

namespace {

std::string fmt(double x) { return std::to_string(x); }

void requirePositiveFinite(double x, const char* what) {
  if (!(x > 0.0) || !std::isfinite(x))
    throw std::invalid_argument(std::string(what) + " " + fmt(x) + ": must be positive and finite");
}

void requireFinite(double x, const char* what) {
  if (!std::isfinite(x)) throw std::invalid_argument(std::string(what) + " " + fmt(x) + ": must be finite");
}

/// Eq. 26 for f linear from front to back: n equal sub-steps, each a constant segment at its
/// midpoint value (second order, as in the ray caster), composited front to back with the exact
/// constant-segment formula. Accumulated in double so that the 4096-step cap and the tests'
/// 10000-step references lose nothing to rounding; the table stores float.
glm::vec4 integrate(const TransferFunction& tf, double front, double back, double length, int n) {
  const double h = length / double(n);
  const double dvalue = (back - front) / double(n);
  double r = 0.0, g = 0.0, b = 0.0, transmittance = 1.0;
  for (int s = 0; s < n; ++s) {
    const TfSample k = tf(static_cast<float>(front + (double(s) + 0.5) * dvalue));
    const double alpha = -std::expm1(-double(k.extinction) * h);  // 1 - exp(-tau h), exact for small tau h
    const double w = transmittance * alpha;
    r += w * double(k.color.r);
    g += w * double(k.color.g);
    b += w * double(k.color.b);
    transmittance *= 1.0 - alpha;
  }
  return {float(r), float(g), float(b), float(1.0 - transmittance)};
}

}  // namespace

PreintegrationTable::PreintegrationTable(const TransferFunction& tf, double segmentVoxels,
                                         const PreintegrationOptions& options)
    : mSegment(segmentVoxels), mResolution(options.resolution) {
  const auto start = std::chrono::steady_clock::now();
  requirePositiveFinite(segmentVoxels, "pre-integration segmentVoxels");
  if (options.resolution < 2 || options.resolution > kMaxPreintegrationResolution)
    throw std::invalid_argument("pre-integration resolution " + std::to_string(options.resolution) +
                                ": must be in [2, " + std::to_string(kMaxPreintegrationResolution) + "]");
  requirePositiveFinite(options.oversampling, "pre-integration oversampling");
  if (options.tfBandwidth && (!(*options.tfBandwidth >= 0.0) || !std::isfinite(*options.tfBandwidth)))
    throw std::invalid_argument("pre-integration tfBandwidth " + fmt(*options.tfBandwidth) +
                                ": must be >= 0 and finite (cycles per data unit)");

  // The same value range as transferFunctionBandwidth(), so v_g describes what the table spans.
  const std::vector<TfPoint>& points = tf.points();
  mLo = std::min(tf.domain()[0], points.front().value);
  mHi = std::max(tf.domain()[1], points.back().value);
  if (!(mHi > mLo)) {  // a validated function has lo < hi; kept so a unit range never divides by 0
    mLo -= 0.5;
    mHi += 0.5;
  }
  mTfBandwidth = options.tfBandwidth ? *options.tfBandwidth : transferFunctionBandwidth(tf);
  // §4.2: in the value domain the f' terms of eq. 13 cancel, so the step depends on v_g alone.
  mValueStep =
      mTfBandwidth > 0.0 ? 1.0 / (2.0 * options.oversampling * mTfBandwidth) : std::numeric_limits<double>::infinity();

  const int res = mResolution;
  mTable.resize(std::size_t(res) * std::size_t(res));
  std::vector<std::size_t> rowSteps(std::size_t(res), 0);
  // Every entry is computed on its own from (i, j) alone, so the result does not depend on the
  // partition or the thread count; the step counts are summed serially afterwards.
  tbb::parallel_for(tbb::blocked_range<int>(0, res), [&](const tbb::blocked_range<int>& rows) {
    for (int i = rows.begin(); i != rows.end(); ++i) {
      const double front = nodeValue(i);
      std::size_t steps = 0;
      for (int j = 0; j < res; ++j) {
        const double back = nodeValue(j);
        const int n = subStepsFor(front, back);
        mTable[std::size_t(i) * std::size_t(res) + std::size_t(j)] = integrate(tf, front, back, mSegment, n);
        steps += std::size_t(n);
      }
      rowSteps[std::size_t(i)] = steps;
    }
  });
  for (const std::size_t s : rowSteps) mSteps += s;
  mBuildSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

double PreintegrationTable::nodeValue(int k) const {
  if (k < 0 || k >= mResolution)
    throw std::invalid_argument("pre-integration node " + std::to_string(k) + ": must be in [0, " +
                                std::to_string(mResolution - 1) + "]");
  // The last node is hi exactly, not lo + (res-1) * spacing with its rounding.
  if (k == mResolution - 1) return mHi;
  return mLo + double(k) * (mHi - mLo) / double(mResolution - 1);
}

int PreintegrationTable::subStepsFor(double front, double back) const {
  const double span = std::abs(back - front);
  if (!std::isfinite(mValueStep) || !(span > 0.0)) return 1;
  // Compared in double before the cast: a tiny dv would overflow int.
  const double n = std::ceil(span / mValueStep);
  return n >= double(kMaxPreintegrationSubSteps) ? kMaxPreintegrationSubSteps : std::max(1, int(n));
}

glm::vec4 PreintegrationTable::entry(int front, int back) const {
  if (front < 0 || front >= mResolution || back < 0 || back >= mResolution)
    throw std::invalid_argument("pre-integration entry (" + std::to_string(front) + ", " + std::to_string(back) +
                                "): indices must be in [0, " + std::to_string(mResolution - 1) + "]");
  return mTable[std::size_t(front) * std::size_t(mResolution) + std::size_t(back)];
}

double PreintegrationTable::toIndex(float v) const {
  const double last = double(mResolution - 1);
  // Written so that NaN falls to the low end instead of reaching the index cast.
  const double x = (double(v) - mLo) * (last / (mHi - mLo));
  return x > 0.0 ? std::min(x, last) : 0.0;
}

bool PreintegrationTable::zeroOver(float lo, float hi) const {
  // operator() weights node floor(x) by 1 - frac(x) and node floor(x) + 1 by frac(x): the nodes
  // with weight above 0 for values in [lo, hi] are floor(x(lo)) .. ceil(x(hi)).
  const int first = int(toIndex(lo));
  const int last = int(std::ceil(toIndex(hi)));
  const auto zero = [&](int i, int j) {
    return !(mTable[std::size_t(i) * std::size_t(mResolution) + std::size_t(j)].w > 0.0f);
  };
  for (int k = first; k <= last; ++k)  // the diagonal first: where tau > 0 at a node it is not 0
    if (!zero(k, k)) return false;
  for (int i = first; i <= last; ++i)
    for (int j = first; j <= last; ++j)
      if (!zero(i, j)) return false;
  return true;
}

glm::vec4 PreintegrationTable::operator()(float front, float back) const {
  const double x = toIndex(front), y = toIndex(back);
  const int i0 = std::min(int(x), mResolution - 2), j0 = std::min(int(y), mResolution - 2);
  const float fx = float(x - i0), fy = float(y - j0);
  const std::size_t row0 = std::size_t(i0) * std::size_t(mResolution), row1 = row0 + std::size_t(mResolution);
  const glm::vec4& a = mTable[row0 + std::size_t(j0)];
  const glm::vec4& b = mTable[row0 + std::size_t(j0) + 1];
  const glm::vec4& c = mTable[row1 + std::size_t(j0)];
  const glm::vec4& d = mTable[row1 + std::size_t(j0) + 1];
  return (1.0f - fx) * ((1.0f - fy) * a + fy * b) + fx * ((1.0f - fy) * c + fy * d);
}

glm::vec4 integrateSegment(const TransferFunction& tf, double front, double back, double lengthVoxels, int subSteps) {
  requireFinite(front, "integrateSegment front value");
  requireFinite(back, "integrateSegment back value");
  requirePositiveFinite(lengthVoxels, "integrateSegment lengthVoxels");
  if (subSteps < 1)
    throw std::invalid_argument("integrateSegment subSteps " + std::to_string(subSteps) + ": must be at least 1");
  return integrate(tf, front, back, lengthVoxels, subSteps);
}

}  // namespace nyqvol
