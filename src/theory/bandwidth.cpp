#include <nyqvol/core/numeric.h>
#include <nyqvol/data/sampler.h>
#include <nyqvol/theory/nyquist.h>

#include "theory/fft.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

// FFTs: detail::Dft (fft.h), shared with spectrum.cpp and transfer_function_2d_bandwidth.cpp.

namespace nyqvol {

namespace {

/// Lines of a volume axis are split into this many chunks whatever the thread count, each summed
/// in order and the chunks combined in order, so dataBandwidth() is bit-for-bit deterministic.
/// 128 chunks give TBB ~8 per thread on 16 cores.
constexpr std::size_t kLineChunks = 128;

/// One-sided power spectrum of the even extension of n >= 2 samples.
///
/// The extension is the whole-sample symmetric one, x0 x1 .. x(n-1) x(n-2) .. x1, of period
/// L = 2(n-1) samples: the samples are point values on a closed interval whose ends are samples
/// (voxel centres at 0 and n-1; a transfer function sampled at lo and hi), so reflecting about
/// the end samples is the periodic continuation of the even extension of the underlying
/// function. A cosine with extrema at both ends then lands in one bin exactly; the half-sample
/// extension (period 2n) would repeat the end samples and smear it. Its DFT is the DCT-I.
/// Bin k (k = 0 .. n-1) is the frequency k / L cycles per sample.
/// @note Not thread safe (detail::Dft's scratch buffers): one object per task.
class MirroredPowerSpectrum {
 public:
  using Complex = std::complex<double>;

  /// The extension is real, so its transform is a real-input one (detail::Dft::forwardReal(): a
  /// complex FFT of length n-1 where the length is smooth, else Bluestein).
  explicit MirroredPowerSpectrum(std::size_t n) : mN(n), mL(2 * (n - 1)), mExtended(mL), mDft(mL), mOut(n) {}

  /// Bins of the one-sided spectrum (= the number of samples).
  std::size_t bins() const { return mN; }
  /// Period of the extension in samples.
  std::size_t period() const { return mL; }

  /// Removes the mean of x[0..n-1], mirrors, transforms and adds the one-sided power of bins
  /// 0..n-1 to power[0..n-1], scaled so that they sum to the mean square of the mean-removed
  /// extension (Parseval). Each positive frequency counts with its negative twin; bin 0 (what
  /// is left of the DC) and the Nyquist bin n-1 have none.
  /// @return the mean square of the extension before the mean was removed: the reference against
  ///         which non-DC power is negligible.
  double accumulate(const double* x, double* power) {
    const double meanSquare = extend(x, mExtended.data());
    const std::size_t half = mN - 1;
    const double scale = 1.0 / (double(mL) * double(mL));
    mDft.forwardReal(mExtended.data(), mOut.data());  // bins 0 .. L/2 = n-1
    for (std::size_t k = 0; k <= half; ++k) {
      const double twins = (k == 0 || k == half) ? 1.0 : 2.0;
      power[k] += twins * std::norm(mOut[k]) * scale;
    }
    return meanSquare;
  }

  /// Whether accumulatePair() is cheaper than two accumulate() calls: where the period needs
  /// Bluestein, which does not halve for a real input, one complex transform of x + i y does the
  /// work of two. (Where kissfft takes the period directly, accumulate() already transforms a
  /// real line as a complex one of half the length.)
  bool pairs() const { return !mDft.direct(); }

  /// accumulate(x, power) then accumulate(y, power), through one complex transform Z of the two
  /// extensions as x + i y: X_k = (Z_k + conj Z_{L-k}) / 2, Y_k = (Z_k - conj Z_{L-k}) / 2i. The
  /// power is added bin by bin in the order the two calls would add it; it equals theirs to
  /// rounding (not bit for bit: the transform differs). @return both mean squares.
  std::pair<double, double> accumulatePair(const double* x, const double* y, double* power) {
    if (mPairIn.empty()) {
      mPairIn.resize(mL);
      mPairOut.resize(mL);
      mSecond.resize(mL);
    }
    const double meanX = extend(x, mExtended.data());
    const double meanY = extend(y, mSecond.data());
    for (std::size_t j = 0; j < mL; ++j) mPairIn[j] = Complex(mExtended[j], mSecond[j]);
    mDft.forward(mPairIn.data(), mPairOut.data());
    const std::size_t half = mN - 1;
    const double scale = 1.0 / (double(mL) * double(mL));
    for (std::size_t k = 0; k <= half; ++k) {
      const double twins = (k == 0 || k == half) ? 1.0 : 2.0;
      const Complex a = mPairOut[k], b = std::conj(mPairOut[k == 0 ? 0 : mL - k]);
      power[k] += twins * (std::norm(a + b) * 0.25) * scale;
      power[k] += twins * (std::norm(a - b) * 0.25) * scale;
    }
    return {meanX, meanY};
  }

 private:
  /// The mean-removed even extension of x[0..n-1] into out[0..L-1]; returns the mean square of
  /// the extension before the mean was removed.
  double extend(const double* x, double* out) const {
    const std::size_t n = mN;
    // Differences from x[0] first: a constant signal then becomes exact zeros, whatever rounding
    // the mean of n equal values would have.
    double meanSquare = 0.0;
    double meanOffset = 0.0;
    for (std::size_t j = 0; j < n; ++j) {
      const double weight = (j == 0 || j == n - 1) ? 1.0 : 2.0;  // interior samples appear twice
      meanSquare += weight * x[j] * x[j];
      meanOffset += x[j] - x[0];
    }
    meanSquare /= double(mL);
    meanOffset /= double(n);
    for (std::size_t j = 0; j < n; ++j) {
      const double d = (x[j] - x[0]) - meanOffset;
      out[j] = d;
      if (j > 0 && j < n - 1) out[mL - j] = d;
    }
    return meanSquare;
  }

  std::size_t mN;
  std::size_t mL;
  std::vector<double> mExtended;
  detail::Dft mDft;
  std::vector<Complex> mOut;
  // accumulatePair()'s buffers, made on its first call.
  std::vector<double> mSecond;
  std::vector<Complex> mPairIn, mPairOut;
};

/// The essential bandwidth of a one-sided power spectrum, in bins: the smallest b such that the
/// bins up to b hold energyFraction of the non-DC power (power[0], the DC, is left out).
/// Bin k is taken to spread its power evenly over (k-1, k], so b is interpolated linearly in the
/// bin that crosses the fraction: b is continuous and non-decreasing in energyFraction, never
/// above the plain "first bin that reaches it", and at most one bin below it. A cosine on bin k
/// gives b = k - 1 + energyFraction.
/// @param referencePower the signal's mean square with DC, in the units of power.
/// @return 0 when the non-DC power is negligible against referencePower (a constant signal).
double essentialBin(const std::vector<double>& power, double energyFraction, double referencePower) {
  double total = 0.0;
  for (std::size_t k = 1; k < power.size(); ++k) total += power[k];
  if (!(total > kNegligiblePower * referencePower)) return 0.0;
  const double target = energyFraction * total;
  double cumulative = 0.0;
  for (std::size_t k = 1; k < power.size(); ++k) {
    const double next = cumulative + power[k];
    // power[k] > 0 here: cumulative < target (the previous bin did not return) <= next.
    if (next >= target) return double(k - 1) + (target - cumulative) / power[k];
    cumulative = next;
  }
  // The last partial sum is total itself (same order of additions), and target < total.
  return double(power.size() - 1);
}

/// Essential bandwidth of one signal of spectrum.bins() samples, in cycles per unit of spacing.
double bandwidthOf(MirroredPowerSpectrum& spectrum, const double* signal, double spacing, double energyFraction) {
  std::vector<double> power(spectrum.bins(), 0.0);
  const double reference = spectrum.accumulate(signal, power.data());
  return essentialBin(power, energyFraction, reference) / (double(spectrum.period()) * spacing);
}

}  // namespace

double essentialBandwidth(const std::vector<double>& signal, double sampleSpacing, double energyFraction) {
  if (signal.size() < 2)
    throw std::invalid_argument("essentialBandwidth: signal needs at least 2 samples (got " +
                                std::to_string(signal.size()) + ")");
  if (!(sampleSpacing > 0.0) || !std::isfinite(sampleSpacing))
    throw std::invalid_argument("essentialBandwidth: sampleSpacing must be finite and > 0 (got " +
                                formatShort(sampleSpacing) + ")");
  requireFraction("essentialBandwidth: energyFraction", energyFraction);
  const auto bad = std::find_if(signal.begin(), signal.end(), [](double x) { return !std::isfinite(x); });
  if (bad != signal.end())
    throw std::invalid_argument("essentialBandwidth: signal sample " + std::to_string(bad - signal.begin()) + " is " +
                                formatShort(*bad) + " (samples must be finite)");

  MirroredPowerSpectrum spectrum(signal.size());
  return bandwidthOf(spectrum, signal.data(), sampleSpacing, energyFraction);
}

double transferFunctionBandwidth(const TransferFunction& tf, const BandwidthOptions& options) {
  requireFraction("transferFunctionBandwidth: energyFraction", options.energyFraction);
  if (options.samples < 2)
    throw std::invalid_argument("transferFunctionBandwidth: samples must be at least 2 (got " +
                                std::to_string(options.samples) + ")");

  const std::vector<TfPoint>& points = tf.points();
  double lo = std::min(tf.domain()[0], points.front().value);
  double hi = std::max(tf.domain()[1], points.back().value);
  if (!(hi > lo)) {  // cannot happen for a validated function (lo < hi); kept for a unit range
    lo -= 0.5;
    hi += 0.5;
  }

  const std::size_t n = std::size_t(options.samples);
  const double spacing = (hi - lo) / double(n - 1);
  // tau and k_c * tau: what the emission-absorption integrand sees (conventions: emission
  // density k(v) tau(v)).
  std::vector<std::vector<double>> signals(4, std::vector<double>(n));
  for (std::size_t i = 0; i < n; ++i) {
    // The last sample is hi exactly, not lo + (n-1) * spacing with its rounding.
    const double v = i + 1 == n ? hi : lo + double(i) * spacing;
    const TfSampleD s = tf.evaluateDouble(v);
    signals[0][i] = s.extinction;
    for (int c = 0; c < 3; ++c) signals[1 + c][i] = s.color[c] * s.extinction;
  }
  // One plan for the four signals: for the default 8192 samples the half-period 8191 is prime,
  // so the plan is a Bluestein one whose set-up costs as much as a transform.
  MirroredPowerSpectrum spectrum(n);
  double best = 0.0;
  for (const std::vector<double>& signal : signals)
    best = std::max(best, bandwidthOf(spectrum, signal.data(), spacing, options.energyFraction));
  return best;
}

namespace {

/// The sub-lattice of lines dataBandwidth() takes along one axis of an x-fastest array: every
/// s-th line along each of the other two axes, at most maxLines of them.
struct AxisLines {
  std::size_t n = 0;                     ///< samples per line
  std::size_t stride = 0;                ///< between a line's samples
  std::size_t s = 1;                     ///< sub-lattice step along the other two axes
  std::size_t m0 = 0;                    ///< lines along the lower other axis
  std::size_t lines = 0;                 ///< lines taken
  std::size_t stride0 = 0, stride1 = 0;  ///< strides of the other two axes, the lower one first

  AxisLines(glm::ivec3 dims, int axis, std::size_t maxLinesPerAxis) : n(std::size_t(dims[axis])) {
    const std::size_t nx = std::size_t(dims.x);
    const std::size_t ny = std::size_t(dims.y);
    // The other two axes, the lower one first (fastest in the line numbering), and the stride
    // of the sub-lattice of lines taken.
    const int a0 = axis == 0 ? 1 : 0, a1 = axis == 2 ? 1 : 2;
    const std::size_t n0 = std::size_t(dims[a0]), n1 = std::size_t(dims[a1]);
    const std::size_t maxLines = std::min(maxLinesPerAxis, std::max<std::size_t>(1, kDataBandwidthMaxSamples / n));
    while (((n0 + s - 1) / s) * ((n1 + s - 1) / s) > maxLines) ++s;
    m0 = (n0 + s - 1) / s;
    const std::size_t m1 = (n1 + s - 1) / s;
    lines = m0 * m1;
    stride = axis == 0 ? 1 : axis == 1 ? nx : nx * ny;
    const std::size_t strides[3] = {1, nx, nx * ny};
    stride0 = strides[a0];
    stride1 = strides[a1];
  }
  /// Start of line l of the sub-lattice in the x-fastest array.
  std::size_t lineStart(std::size_t l) const { return (l % m0) * s * stride0 + (l / m0) * s * stride1; }
};

/// One task's spectrum and line buffers over an axis's lines.
struct LineAccumulator {
  MirroredPowerSpectrum spectrum;
  std::vector<double> line, second;

  explicit LineAccumulator(std::size_t n) : spectrum(n), line(n), second(n) {}

  /// Adds the power spectra of lines [first, last) to power and their reference mean squares to
  /// reference, in order.
  template <class T>
  void add(const T* values, const AxisLines& axis, std::size_t first, std::size_t last, double* power,
           double& reference) {
    const std::size_t n = axis.n;
    const auto gather = [&](std::size_t l, std::vector<double>& into) {
      const T* src = values + axis.lineStart(l);
      for (std::size_t j = 0; j < n; ++j) into[j] = double(float(src[j * axis.stride]));
    };
    // Lines pair up within a chunk (fixed, whatever the schedule): the sums stay deterministic.
    for (std::size_t l = first; l < last;) {
      gather(l, line);
      if (spectrum.pairs() && l + 1 < last) {
        gather(l + 1, second);
        const auto [a, b] = spectrum.accumulatePair(line.data(), second.data(), power);
        reference += a;
        reference += b;
        l += 2;
      } else {
        reference += spectrum.accumulate(line.data(), power);
        ++l;
      }
    }
  }
};

/// Essential bandwidth along one axis (n >= 2 samples), in cycles per voxel: the lines' power
/// summed per chunk in parallel, the chunks combined in order.
template <class T>
double axisBandwidth(const T* values, const AxisLines& axis, double energyFraction) {
  const std::size_t n = axis.n;
  const std::size_t lines = axis.lines;
  const std::size_t chunks = std::min(lines, kLineChunks);
  std::vector<std::vector<double>> chunkPower(chunks, std::vector<double>(n, 0.0));
  std::vector<double> chunkReference(chunks, 0.0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, chunks, 1), [&](const tbb::blocked_range<std::size_t>& range) {
    LineAccumulator accumulator(n);
    for (std::size_t c = range.begin(); c != range.end(); ++c)
      accumulator.add(values, axis, c * lines / chunks, (c + 1) * lines / chunks, chunkPower[c].data(),
                      chunkReference[c]);
  });

  std::vector<double> power(n, 0.0);
  double reference = 0.0;
  for (std::size_t c = 0; c < chunks; ++c) {
    for (std::size_t k = 0; k < n; ++k) power[k] += chunkPower[c][k];
    reference += chunkReference[c];
  }
  const double period = double(2 * (n - 1));
  return essentialBin(power, energyFraction, reference) / period;
}

template <class T>
double dataBandwidthOf(const T* values, glm::ivec3 dims, double energyFraction, std::size_t maxLinesPerAxis) {
  requireFraction("dataBandwidth: energyFraction", energyFraction);
  if (dims.x < 1 || dims.y < 1 || dims.z < 1) throw std::invalid_argument("dataBandwidth: dims must be at least 1");
  if (maxLinesPerAxis == 0) throw std::invalid_argument("dataBandwidth: maxLinesPerAxis must be at least 1");

  double best = 0.0;
  for (int axis = 0; axis < 3; ++axis) {
    if (dims[axis] < 2) continue;  // no variation along a single voxel
    best = std::max(best, axisBandwidth(values, AxisLines(dims, axis, maxLinesPerAxis), energyFraction));
  }
  return best;
}

}  // namespace

double dataBandwidth(const float* values, glm::ivec3 dims, double energyFraction, std::size_t maxLinesPerAxis) {
  return dataBandwidthOf(values, dims, energyFraction, maxLinesPerAxis);
}
double dataBandwidth(const std::uint8_t* values, glm::ivec3 dims, double energyFraction, std::size_t maxLinesPerAxis) {
  return dataBandwidthOf(values, dims, energyFraction, maxLinesPerAxis);
}
double dataBandwidth(const std::int8_t* values, glm::ivec3 dims, double energyFraction, std::size_t maxLinesPerAxis) {
  return dataBandwidthOf(values, dims, energyFraction, maxLinesPerAxis);
}
double dataBandwidth(const std::uint16_t* values, glm::ivec3 dims, double energyFraction, std::size_t maxLinesPerAxis) {
  return dataBandwidthOf(values, dims, energyFraction, maxLinesPerAxis);
}
double dataBandwidth(const std::int16_t* values, glm::ivec3 dims, double energyFraction, std::size_t maxLinesPerAxis) {
  return dataBandwidthOf(values, dims, energyFraction, maxLinesPerAxis);
}

double dataBandwidth(const Volume& volume, double energyFraction, std::size_t maxLinesPerAxis) {
  requireFraction("dataBandwidth: energyFraction", energyFraction);
  const DenseGrid dense = denseCopy(volume);
  return dense.visit(
      [&](const auto* values) { return dataBandwidth(values, dense.dims, energyFraction, maxLinesPerAxis); });
}

}  // namespace nyqvol
