#include <nyqvol/core/numeric.h>
#include <nyqvol/theory/transfer_function_2d.h>

#include "theory/fft.h"
#include "theory/transfer_function_2d_layers.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstddef>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

// The spectral analysis of a 2D transfer function: the power spectra of its four channels
// (BandwidthCache), directional quantiles of them and the eq. 21 frequencies built on those.
// FFTs: detail::Dft (fft.h), as in bandwidth.cpp.

namespace nyqvol {

namespace {

using Complex = std::complex<double>;

/// Quantile grid cells per spreading width (see directionalBandwidth()).
constexpr int kCellsPerSpread = 8;
/// A ramp rises by 1 over the spreading width: slope per unit energy, per cell.
constexpr double kSlope = 1.0 / kCellsPerSpread;
/// Slack on eq21FrequencyBound() for round-off: energies are sums of ~10^6 bins in a different
/// order per direction (~1e-13 relative), so the bound asks for 1e-9 more energy fraction than
/// the proof needs and adds 1e-9 relative to the result for the rounding of the positions (~1e-15).
/// Both are far below any physical meaning.
constexpr double kBoundFractionSlack = 1e-9;
constexpr double kBoundRoundingSlack = 1e-9;

/// Samples of tau and k_c tau (what the emission-absorption integrand sees) on the n x n raster
/// over D = vd x gd, exactly (no primitive raster), value index fastest.
std::array<std::vector<double>, 4> sampleChannels(const TfLayers2D& layers, const std::array<double, 2>& vd,
                                                  const std::array<double, 2>& gd, std::size_t n) {
  const double hv = (vd[1] - vd[0]) / double(n - 1);
  const double hg = (gd[1] - gd[0]) / double(n - 1);
  std::array<std::vector<double>, 4> signal;
  for (auto& s : signal) s.resize(n * n);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n), [&](const tbb::blocked_range<std::size_t>& rows) {
    for (std::size_t j = rows.begin(); j != rows.end(); ++j) {
      const double g = j + 1 == n ? gd[1] : gd[0] + double(j) * hg;
      for (std::size_t i = 0; i < n; ++i) {
        const double v = i + 1 == n ? vd[1] : vd[0] + double(i) * hv;
        const detail::SampleD s = detail::evaluateLayers(layers, vd, gd, v, g);
        signal[0][i + n * j] = s.tau;
        for (int k = 0; k < 3; ++k) signal[1 + k][i + n * j] = s.emission[k];
      }
    }
  });
  return signal;
}

/// Mean square of the whole-sample symmetric extension of x (n x n, interior samples appear twice
/// per axis): the reference against which non-DC power is negligible, as in 1D.
double mirroredMeanSquare(const std::vector<double>& x, std::size_t n) {
  const std::size_t period = 2 * (n - 1);
  double reference = 0.0;
  for (std::size_t j = 0; j < n; ++j) {
    const double wj = (j == 0 || j + 1 == n) ? 1.0 : 2.0;
    for (std::size_t i = 0; i < n; ++i) {
      const double wi = (i == 0 || i + 1 == n) ? 1.0 : 2.0;
      reference += wi * wj * x[i + n * j] * x[i + n * j];
    }
  }
  return reference / (double(period) * double(period));
}

/// Power of the quadrant bins (a + n b, a, b = 0 .. n-1) of the 2D DFT of x's mirrored extension.
std::vector<double> mirroredPower(const std::vector<double>& x, std::size_t n) {
  const std::size_t period = 2 * (n - 1);
  // Rows: the extension is even along v, so rows j and period-j are equal; transform the n
  // distinct ones and keep bins 0 .. n-1 (the rest are their mirror images).
  std::vector<Complex> rows(n * n);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n), [&](const tbb::blocked_range<std::size_t>& r) {
    detail::Dft dft(period);  // one per task: not thread safe
    std::vector<Complex> in(period), out(period);
    for (std::size_t j = r.begin(); j != r.end(); ++j) {
      // Differences from the first sample: a constant channel becomes exact zeros.
      for (std::size_t i = 0; i < n; ++i) {
        const double d = x[i + n * j] - x[0];
        in[i] = d;
        if (i > 0 && i + 1 < n) in[period - i] = d;
      }
      dft.forward(in.data(), out.data());
      std::copy(out.begin(), out.begin() + std::ptrdiff_t(n), rows.begin() + std::ptrdiff_t(n * j));
    }
  });
  std::vector<double> power(n * n);
  const double scale = 1.0 / (double(period) * double(period) * double(period) * double(period));
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n), [&](const tbb::blocked_range<std::size_t>& r) {
    detail::Dft dft(period);  // one per task: not thread safe
    std::vector<Complex> in(period), out(period);
    for (std::size_t a = r.begin(); a != r.end(); ++a) {
      for (std::size_t j = 0; j < n; ++j) {
        in[j] = rows[a + n * j];
        if (j > 0 && j + 1 < n) in[period - j] = rows[a + n * j];
      }
      dft.forward(in.data(), out.data());
      for (std::size_t b = 0; b < n; ++b) power[a + n * b] = std::norm(out[b]) * scale;
    }
  });
  return power;
}

/// Quadrant bin (a, b) stands for its sign twins (+-a, +-b): 1 for a = 0 or the Nyquist bin, else
/// 2, per axis. The twins project onto two values |a l_v dk_v +- b l_g dk_g|, half each: fills
/// half[a + n b] with half the twins' energy and returns the non-DC total.
double twinHalves(const std::vector<double>& power, std::size_t n, std::vector<double>& half) {
  half.assign(n * n, 0.0);
  double total = 0.0;
  for (std::size_t b = 0; b < n; ++b) {
    const double mb = (b == 0 || b + 1 == n) ? 1.0 : 2.0;
    for (std::size_t a = 0; a < n; ++a) {
      if (a == 0 && b == 0) continue;  // DC
      const double ma = (a == 0 || a + 1 == n) ? 1.0 : 2.0;
      const double e = ma * mb * power[a + n * b];
      half[a + n * b] = 0.5 * e;
      total += e;
    }
  }
  return total;
}

/// The spreading of TransferFunction2D::quantileAlong(): each bin's energy is spread evenly over
/// (s - W, s], W = |l_v| dk_v + |l_g| dk_g, s its projection |k . l|, the part below 0 folded onto
/// 0. Along an axis this is the 1D rule of essentialBin (bin k over (k-1, k]); in general it
/// keeps, per bin, X_l <= |l_v| X_v + |l_g| X_g for the spread positions, on which
/// eq21FrequencyBound() rests. Positions are measured in cells of W / kCellsPerSpread.
struct Spreading {
  std::size_t n;
  double spread;         // W
  double wv, wg;         // cells per bin index along v, g
  std::size_t lastCell;  // s <= this, up to rounding
  std::size_t cells;

  Spreading(std::size_t bins, double binV, double binG, double lv, double lg)
      : n(bins),
        spread(lv * binV + lg * binG),
        wv(kCellsPerSpread * lv * binV / spread),
        wg(kCellsPerSpread * lg * binG / spread),
        lastCell(std::size_t(kCellsPerSpread) * (bins - 1)),
        cells(lastCell + 3) {}

  std::size_t endCell(double s) const { return std::min(std::size_t(s), lastCell); }

  /// Calls f(end position s in cells, energy) for both projections of every non-empty bin.
  template <class F>
  void forEachRamp(const std::vector<double>& half, F&& f) const {
    for (std::size_t b = 0; b < n; ++b) {
      const double pg = double(b) * wg;
      for (std::size_t a = 0; a < n; ++a) {
        const double e = half[a + n * b];
        if (e == 0.0) continue;
        const double pv = double(a) * wv;
        f(pv + pg, e);
        f(std::abs(pv - pg), e);
      }
    }
  }
};

/// Where one channel's cumulative energy E(t) reaches its target.
struct Crossing {
  bool atZero = true;    // E(0) already reaches the target
  std::size_t cell = 0;  // else E(cell) < target <= E(cell + 1)
  double value = 0.0;    // E(cell)
  double slope = 0.0;    // E'(cell+)  before the events inside the cell
  double target = 0.0;
};

/// Pass 1: E is piecewise linear with slope changes (events) at s - W (+) and s (-); accumulating
/// them per cell makes E exact at the cell boundaries and finds the cell where E crosses target.
Crossing findCrossingCell(const Spreading& grid, const std::vector<double>& half, double target) {
  const std::size_t cells = grid.cells;
  std::vector<double> dSlope(cells, 0.0), dValue(cells, 0.0);
  double value0 = 0.0;  // E(0)
  double slope0 = 0.0;  // E'(0+) from ramps that start below 0
  grid.forEachRamp(half, [&](double s, double energy) {
    const double sigma = energy * kSlope;
    const std::size_t j = grid.endCell(s);
    const double frac = double(j + 1) - s;
    dSlope[j + 1] -= sigma;
    dValue[j + 1] -= sigma * frac;
    if (j >= std::size_t(kCellsPerSpread)) {
      dSlope[j + 1 - kCellsPerSpread] += sigma;
      dValue[j + 1 - kCellsPerSpread] += sigma * frac;
    } else {
      value0 += sigma * (double(kCellsPerSpread) - s);
      slope0 += sigma;
    }
  });
  Crossing x;
  x.target = target;
  if (!(value0 < x.target)) return x;
  x.atZero = false;
  double e0 = value0;
  double slope = slope0;
  x.cell = cells - 2;  // round-off fallback: the end of the grid
  for (std::size_t m = 0; m + 1 < cells; ++m) {
    const double e1 = e0 + slope + dValue[m + 1];
    if (e1 >= x.target) {
      x.cell = m;
      x.value = e0;
      x.slope = slope;
      break;
    }
    slope += dSlope[m + 1];
    e0 = e1;
  }
  return x;
}

/// Pass 2: collects the events inside the crossing cell and solves for the crossing exactly, in
/// cells (along an axis the events sit on cell boundaries and pass 1 is already exact).
double solveInCell(const Spreading& grid, const std::vector<double>& half, const Crossing& x) {
  const double lo = double(x.cell);
  const double hi = lo + 1.0;
  std::vector<std::pair<double, double>> events;  // (position, slope change) inside the cell
  grid.forEachRamp(half, [&](double s, double energy) {
    const double sigma = energy * kSlope;
    const std::size_t j = grid.endCell(s);
    if (j == x.cell) events.emplace_back(s, -sigma);
    if (j >= std::size_t(kCellsPerSpread) && j - kCellsPerSpread == x.cell)
      events.emplace_back(s - kCellsPerSpread, sigma);
  });
  std::sort(events.begin(), events.end());
  double t = lo;
  double e = x.value;
  double slope = x.slope;
  for (const auto& [position, change] : events) {
    const double next = e + slope * (position - t);
    if (next >= x.target && slope > 0.0) return t + (x.target - e) / slope;
    e = next;
    t = position;
    slope += change;
  }
  return slope > 0.0 ? std::min(hi, t + (x.target - e) / slope) : hi;
}

void requireMaxima(const char* function, double m1, double m2) {
  for (const double m : {m1, m2})
    if (!(m >= 0.0) || !std::isfinite(m))
      throw std::invalid_argument(std::string(function) + ": derivative maxima must be finite and >= 0 (got " +
                                  formatNumber(m1) + ", " + formatNumber(m2) + ")");
}

void requireDirections(const char* function, int directions) {
  if (directions < 1)
    throw std::invalid_argument(std::string(function) + ": directions must be at least 1 (got " +
                                std::to_string(directions) + ")");
}

/// (|l_v|, |l_g|) at the angle j pi / directions, the axes exactly (so that they share the cache
/// entries of axisBandwidths()).
std::pair<double, double> halfCircleDirection(int j, int directions) {
  const double theta = kPi * double(j) / double(directions);
  const bool vAxis = j == 0;
  const bool gAxis = 2 * j == directions;
  const double lv = vAxis ? 1.0 : gAxis ? 0.0 : std::abs(std::cos(theta));
  const double lg = vAxis ? 0.0 : gAxis ? 1.0 : std::abs(std::sin(theta));
  return {lv, lg};
}

}  // namespace

const TransferFunction2D::BandwidthCache& TransferFunction2D::cache() const {
  BandwidthCache& c = *mCache;
  // Isolated: while this thread waits inside the nested parallel loops it must not pick up an
  // outer task (say another direction of eq21Frequency) that would re-enter call_once.
  std::call_once(c.once, [&] {
    tbb::this_task_arena::isolate([&] {
      const std::size_t n = std::size_t(kBandwidthSamples);
      const std::size_t period = 2 * (n - 1);
      const double hv = (mValueDomain[1] - mValueDomain[0]) / double(n - 1);
      const double hg = (mGradientDomain[1] - mGradientDomain[0]) / double(n - 1);
      c.n = int(n);
      c.binV = 1.0 / (double(period) * hv);
      c.binG = 1.0 / (double(period) * hg);
      const std::array<std::vector<double>, 4> signal = sampleChannels(mLayers, mValueDomain, mGradientDomain, n);
      for (int ch = 0; ch < 4; ++ch) {
        const double reference = mirroredMeanSquare(signal[ch], n);
        std::vector<double>& half = c.half[ch];
        const double total = twinHalves(mirroredPower(signal[ch], n), n, half);
        c.total[ch] = total;
        c.active[ch] = total > kNegligiblePower * reference;
        if (!c.active[ch]) std::vector<double>().swap(half);
      }
    });
  });
  return c;
}

double TransferFunction2D::quantileAlong(double lv, double lg, double energyFraction) const {
  const BandwidthCache& c = cache();
  const std::array<double, 3> key{lv, lg, energyFraction};
  {
    std::lock_guard<std::mutex> lock(mCache->mutex);
    const auto it = mCache->quantiles.find(key);
    if (it != mCache->quantiles.end()) return it->second;
  }

  // The spreading rule of Spreading; pass 1 per channel (findCrossingCell), then pass 2
  // (solveInCell) for the channels that can give the maximum.
  const Spreading grid(std::size_t(c.n), c.binV, c.binG, lv, lg);
  std::array<Crossing, 4> crossing{};
  std::size_t highestCell = 0;
  for (int ch = 0; ch < 4; ++ch) {
    if (!c.active[ch]) continue;
    crossing[ch] = findCrossingCell(grid, c.half[ch], energyFraction * c.total[ch]);
    if (!crossing[ch].atZero) highestCell = std::max(highestCell, crossing[ch].cell);
  }

  double best = 0.0;
  for (int ch = 0; ch < 4; ++ch) {
    const Crossing& x = crossing[ch];
    // A channel crossing in a cell below the highest one cannot give the maximum.
    if (!c.active[ch] || x.atZero || x.cell < highestCell) continue;
    const double lo = double(x.cell);
    const double quantile = solveInCell(grid, c.half[ch], x);
    best = std::max(best, std::clamp(quantile, lo, lo + 1.0) * grid.spread / kCellsPerSpread);
  }

  std::lock_guard<std::mutex> lock(mCache->mutex);
  mCache->quantiles.emplace(key, best);
  return best;
}

double TransferFunction2D::directionalBandwidth(glm::dvec2 direction, double energyFraction) const {
  requireFraction("directionalBandwidth: energyFraction", energyFraction);
  const double length = std::hypot(direction.x, direction.y);
  if (!(length > 0.0) || !std::isfinite(length))
    throw std::invalid_argument("directionalBandwidth: direction (" + formatNumber(direction.x) + ", " +
                                formatNumber(direction.y) + ") must be finite and non-zero");
  // The mirrored spectrum is even in each axis, so only |l_v|, |l_g| matter.
  return quantileAlong(std::abs(direction.x) / length, std::abs(direction.y) / length, energyFraction);
}

std::array<double, 2> TransferFunction2D::axisBandwidths(double energyFraction) const {
  requireFraction("axisBandwidths: energyFraction", energyFraction);
  return {quantileAlong(1.0, 0.0, energyFraction), quantileAlong(0.0, 1.0, energyFraction)};
}

double TransferFunction2D::eq21Frequency(double maxDvDs, double maxDgDs, int directions) const {
  requireMaxima("eq21Frequency", maxDvDs, maxDgDs);
  requireDirections("eq21Frequency", directions);
  // Angle j pi / n and pi - j pi / n give the same |l_v|, |l_g|: fold to j' = min(j, n - j) in
  // integers so both hit one cache entry.
  const int distinct = directions / 2 + 1;
  cache();  // built before the loop, not inside one of its tasks
  std::vector<double> candidate(std::size_t(distinct), 0.0);
  tbb::parallel_for(tbb::blocked_range<int>(0, distinct, 1), [&](const tbb::blocked_range<int>& r) {
    for (int j = r.begin(); j != r.end(); ++j) {
      const auto [lv, lg] = halfCircleDirection(j, directions);
      const double reach = lv * maxDvDs + lg * maxDgDs;  // >= max_x |l . f'(x)|
      candidate[std::size_t(j)] = reach > 0.0 ? quantileAlong(lv, lg, kDefaultEnergyFraction) * reach : 0.0;
    }
  });
  return *std::max_element(candidate.begin(), candidate.end());
}

double TransferFunction2D::boxFrequency(double maxDvDs, double maxDgDs, int directions) const {
  requireMaxima("boxFrequency", maxDvDs, maxDgDs);
  requireDirections("boxFrequency", directions);
  if (maxDvDs == 0.0 && maxDgDs == 0.0) return 0.0;
  cache();  // built before the loop, not inside one of its tasks
  const int distinct = directions / 2 + 1;
  // Index `distinct` is the corner direction (m1, m2) / |(m1, m2)|.
  std::vector<double> candidate(std::size_t(distinct) + 1, 0.0);
  tbb::parallel_for(tbb::blocked_range<int>(0, distinct + 1, 1), [&](const tbb::blocked_range<int>& r) {
    for (int j = r.begin(); j != r.end(); ++j) {
      double lv, lg;
      if (j == distinct) {
        const double norm = std::hypot(maxDvDs, maxDgDs);
        lv = maxDvDs / norm;
        lg = maxDgDs / norm;
      } else {
        std::tie(lv, lg) = halfCircleDirection(j, directions);
      }
      const double inf = std::numeric_limits<double>::infinity();
      const double reach = std::min(lv > 0.0 ? maxDvDs / lv : inf, lg > 0.0 ? maxDgDs / lg : inf);
      candidate[std::size_t(j)] = reach > 0.0 ? quantileAlong(lv, lg, kDefaultEnergyFraction) * reach : 0.0;
    }
  });
  return *std::max_element(candidate.begin(), candidate.end());
}

double TransferFunction2D::eq21FrequencyBound(double maxDvDs, double maxDgDs) const {
  requireMaxima("eq21FrequencyBound", maxDvDs, maxDgDs);
  const BandwidthCache& c = cache();
  if (std::none_of(c.active.begin(), c.active.end(), [](bool a) { return a; })) return 0.0;
  // The 1 - p beyond v_l split evenly between the two axes, plus a hair so that the energy the
  // proof guarantees at the bound exceeds the target by far more than summation round-off.
  const double fraction = 0.5 * (1.0 + kDefaultEnergyFraction) + kBoundFractionSlack;
  const double a = quantileAlong(1.0, 0.0, fraction);
  const double g = quantileAlong(0.0, 1.0, fraction);
  const double m1 = maxDvDs;
  const double m2 = maxDgDs;
  const double bound = 0.5 * ((a * m1 + g * m2) + std::hypot(a * m1 - g * m2, a * m2 + g * m1));
  return bound * (1.0 + kBoundRoundingSlack);
}

}  // namespace nyqvol
