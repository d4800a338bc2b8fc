#include <nyqvol/data/vdb_grid.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/theory/nyquist.h>
#include <nyqvol/theory/transfer_function.h>

#include <tbb/task_arena.h>
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <iomanip>
#include <iostream>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

using namespace nyqvol;
using Catch::Matchers::Contains;

namespace {

constexpr double kPi = 3.14159265358979323846;

/// The brief's accuracy for recovering a known frequency. An aligned cosine comes out
/// (1 - fraction) of a bin low (linear interpolation inside its bin), 0.25% at the coarsest use.
constexpr double kFrequencyRelative = 0.01;
/// The FFT (kissfft radix or Bluestein) against direct O(n^2) cosine sums, both in double: the
/// powers agree to ~1e-14 of the total; the interpolated bin divides by one bin's power, which
/// for these white-noise signals is >= 1/(20 n) of the total.
constexpr double kAgainstReference = 1e-9;
/// A cosine whose power sits in one bin: the other bins hold round-off (~1e-30 of it).
constexpr double kSingleBinRelative = 1e-9;
/// The same double computations on data that differ only in how many equal lines are summed,
/// or in which order chunks of lines are added: a few ulps of a sum of ~1000 terms.
constexpr double kSummationOrder = 1e-12;
/// A transfer function evaluated in float (operator()) instead of double: values and outputs
/// round to 6e-8 relative, which moves a 0.99 bandwidth by far less than this.
constexpr double kFloatEvaluation = 1e-4;

/// cos(2 pi v x) at n points spread evenly over [0, length], both ends included.
std::vector<double> sampledCosine(double v, double length, int n) {
  std::vector<double> s(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) s[std::size_t(i)] = std::cos(2.0 * kPi * v * length * i / double(n - 1));
  return s;
}

/// The documented definition, done the slow obvious way: one-sided power of bins 0..n-1 of the
/// mean-removed whole-sample mirror (period L = 2(n-1)) by direct cosine sums (the mirror is
/// even, so its DFT is real), scaled by 1/L^2; the interior bins count their negative twin.
std::vector<double> referencePower(const std::vector<double>& x) {
  const std::size_t n = x.size();
  const std::size_t period = 2 * (n - 1);
  double mean = 0.0;
  for (double xi : x) mean += xi;
  mean /= double(n);
  std::vector<double> ext(period);
  for (std::size_t j = 0; j < n; ++j) ext[j] = x[j] - mean;
  for (std::size_t j = 1; j + 1 < n; ++j) ext[period - j] = x[j] - mean;
  std::vector<double> cosTable(period);
  for (std::size_t m = 0; m < period; ++m) cosTable[m] = std::cos(2.0 * kPi * double(m) / double(period));
  std::vector<double> power(n);
  for (std::size_t k = 0; k < n; ++k) {
    double sum = 0.0;
    for (std::size_t j = 0; j < period; ++j) sum += ext[j] * cosTable[(j * k) % period];
    const double twins = (k == 0 || k == n - 1) ? 1.0 : 2.0;
    power[k] = twins * sum * sum / (double(period) * double(period));
  }
  return power;
}

/// Smallest fractional bin b with the bins up to b holding `fraction` of the non-DC power, bin k
/// spreading its power evenly over (k-1, k].
double referenceBin(const std::vector<double>& power, double fraction) {
  double total = 0.0;
  for (std::size_t k = 1; k < power.size(); ++k) total += power[k];
  double cumulative = 0.0;
  for (std::size_t k = 1; k < power.size(); ++k) {
    if (cumulative + power[k] >= fraction * total) return double(k - 1) + (fraction * total - cumulative) / power[k];
    cumulative += power[k];
  }
  return double(power.size() - 1);
}

std::vector<double> randomSignal(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::vector<double> s(n);
  for (double& x : s) x = uniform(rng);
  return s;
}

/// Piecewise-linear extinction through (value, extinction) pairs, colour white, domain [0, 255].
TransferFunction extinctionTf(const std::vector<std::pair<double, double>>& knots, std::string name) {
  std::vector<TfPoint> points;
  for (const auto& [value, extinction] : knots) points.push_back({value, glm::vec3(1.0f), extinction});
  return TransferFunction(std::move(points), {0.0, 255.0}, std::move(name));
}

/// A tent of half-width w (two ramps of width w: the narrowest piecewise-linear bump) at 110.
TransferFunction tentTf(double w) {
  return extinctionTf({{0.0, 0.0}, {110.0 - w, 0.0}, {110.0, 1.0}, {110.0 + w, 0.0}, {255.0, 0.0}}, "tent");
}

/// A trapezoid: ramps of width w at 100 and 100 + plateau + w.
TransferFunction trapezoidTf(double w, double plateau) {
  return extinctionTf({{0.0, 0.0},
                       {100.0, 0.0},
                       {100.0 + w, 1.0},
                       {100.0 + w + plateau, 1.0},
                       {100.0 + 2.0 * w + plateau, 0.0},
                       {255.0, 0.0}},
                      "trapezoid");
}

double tfBandwidth(const TransferFunction& tf, double fraction, int samples = 8192) {
  BandwidthOptions options;
  options.energyFraction = fraction;
  options.samples = samples;
  return transferFunctionBandwidth(tf, options);
}

/// A dense volume whose value depends on one coordinate (axis) only.
Volume alongAxis(glm::ivec3 dims, int axis, double (*f)(int)) {
  std::vector<float> values(std::size_t(dims.x) * dims.y * dims.z);
  std::size_t i = 0;
  for (int z = 0; z < dims.z; ++z)
    for (int y = 0; y < dims.y; ++y)
      for (int x = 0; x < dims.x; ++x) values[i++] = float(f(glm::ivec3(x, y, z)[axis]));
  return makeDenseVolume(dims, values, "along axis");
}

/// Cosine of 1/8 cycle per voxel: 8 whole periods over 65 voxels (indices 0..64), so the line
/// ends on maxima and its mirror is the same cosine; the mirror's period is 128 voxels.
constexpr double kVoxelCosine = 0.125;
double voxelCosine(int i) { return std::cos(2.0 * kPi * kVoxelCosine * i); }
double voxelRamp(int i) { return 0.5 * i; }

}  // namespace

TEST_CASE("essential bandwidth of a cosine with extrema at both ends is its frequency", "[nyquist]") {
  constexpr double kLength = 1.0;
  // 2 v length a whole number: the ends are extrema, the mirror is the same cosine, one bin holds
  // all its energy. n = 1001 takes kissfft's radix path (half-period 1000), n = 4098 Bluestein's
  // (half-period 4097 = 17 * 241).
  for (const double v : {2.0, 5.5, 17.0, 40.5}) {
    for (const int n : {1001, 4098}) {
      CAPTURE(v, n);
      const double spacing = kLength / (n - 1);
      const double b = essentialBandwidth(sampledCosine(v, kLength, n), spacing, kDefaultEnergyFraction);
      CHECK(b == Approx(v).epsilon(kFrequencyRelative));
      // Exactly (bin - 1 + fraction) bins: all power in the bin, spread over (bin-1, bin].
      const double bin = 1.0 / (2.0 * kLength);
      CHECK(b == Approx(v - (1.0 - kDefaultEnergyFraction) * bin).epsilon(kSingleBinRelative));
    }
  }
}

TEST_CASE("an off-grid cosine overshoots by no more than the leakage of its end kinks", "[nyquist]") {
  // A cosine cut at a phase that is not an extremum has a kink in its mirror. Near its own bin
  // a = 2 v length the mirror's coefficients fall as |sin(pi a)| / (pi |k - a|), so the power
  // beyond D bins above a is about sin^2(pi a) / (pi^2 D): the (1 - f) point lies at most
  // D = 1 / (pi^2 (1 - f)) ~ 10 bins above a (one more for the bin the fraction is found in).
  // This is what dataBandwidth() sees on lines that end mid-slope: a safe overestimate.
  constexpr double kLength = 1.0;
  constexpr double kV = 100.25;  // a = 200.5: the worst phase, sin^2(pi a) = 1
  const int n = 4097;
  const double b = essentialBandwidth(sampledCosine(kV, kLength, n), kLength / (n - 1), kDefaultEnergyFraction);
  const double bin = 1.0 / (2.0 * kLength);
  const double leakageBins = 1.0 / (kPi * kPi * (1.0 - kDefaultEnergyFraction)) + 1.0;
  std::cout << "off-grid cosine v = " << kV << ": essential bandwidth " << b << " (bound " << kV + leakageBins * bin
            << ")\n";
  CHECK(b > kV);
  CHECK(b < kV + leakageBins * bin);
}

TEST_CASE("a constant signal has essential bandwidth exactly zero", "[nyquist]") {
  CHECK(essentialBandwidth(std::vector<double>(100, 0.7), 1.0, 0.99) == 0.0);
  CHECK(essentialBandwidth(std::vector<double>(100, 0.0), 1.0, 0.99) == 0.0);
  CHECK(essentialBandwidth(std::vector<double>(2, -3.0), 0.5, 0.5) == 0.0);
  CHECK(essentialBandwidth(std::vector<double>(8192, 1.0e6 + 0.1), 0.01, 0.9999) == 0.0);
}

TEST_CASE("essential bandwidth matches the direct cosine-sum definition for lengths 2 to 150", "[nyquist]") {
  // Lengths whose half-period n - 1 has a prime factor above 64 (67, 71, ..., 149) go through
  // Bluestein, the others through kissfft's mixed radix: both must give the definition.
  for (std::size_t n = 2; n <= 150; ++n) {
    const std::vector<double> signal = randomSignal(n, unsigned(n));
    const std::vector<double> power = referencePower(signal);
    for (const double fraction : {0.5, 0.9, 0.99}) {
      CAPTURE(n, fraction);
      const double expected = referenceBin(power, fraction) / double(2 * (n - 1));
      CHECK(essentialBandwidth(signal, 1.0, fraction) == Approx(expected).epsilon(kAgainstReference));
    }
  }
}

TEST_CASE("essential bandwidth matches the definition at the default transfer-function sampling", "[nyquist]") {
  // 8192 samples: half-period 8191 is prime, the Bluestein path at its largest common size.
  const std::vector<double> signal = randomSignal(8192, 7u);
  const std::vector<double> power = referencePower(signal);
  const double expected = referenceBin(power, 0.99) / double(2 * 8191) / 0.25;
  CHECK(essentialBandwidth(signal, 0.25, 0.99) == Approx(expected).epsilon(kAgainstReference));
}

TEST_CASE("essential bandwidth rejects invalid arguments", "[nyquist]") {
  const std::vector<double> ok(16, 1.0);
  REQUIRE_THROWS_AS(essentialBandwidth({}, 1.0, 0.99), std::invalid_argument);
  REQUIRE_THROWS_AS(essentialBandwidth({1.0}, 1.0, 0.99), std::invalid_argument);
  REQUIRE_THROWS_WITH(essentialBandwidth({1.0}, 1.0, 0.99), Contains("at least 2 samples"));
  for (const double spacing :
       {0.0, -1.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    CAPTURE(spacing);
    REQUIRE_THROWS_AS(essentialBandwidth(ok, spacing, 0.99), std::invalid_argument);
    REQUIRE_THROWS_WITH(essentialBandwidth(ok, spacing, 0.99), Contains("sampleSpacing"));
  }
  for (const double fraction : {0.0, 1.0, -0.5, 1.5, std::numeric_limits<double>::quiet_NaN()}) {
    CAPTURE(fraction);
    REQUIRE_THROWS_AS(essentialBandwidth(ok, 1.0, fraction), std::invalid_argument);
    REQUIRE_THROWS_WITH(essentialBandwidth(ok, 1.0, fraction), Contains("energyFraction"));
  }
  std::vector<double> bad = ok;
  bad[3] = std::numeric_limits<double>::infinity();
  REQUIRE_THROWS_AS(essentialBandwidth(bad, 1.0, 0.99), std::invalid_argument);
  REQUIRE_THROWS_WITH(essentialBandwidth(bad, 1.0, 0.99), Contains("sample 3"));
}

TEST_CASE("v_g of a cosine transfer function is its frequency", "[nyquist]") {
  // tau(v) = 0.5 + 0.5 cos(2 pi v0 v) on [0, 255] as 2049 linear pieces; colour 1, so the
  // emission k tau is tau itself. 2 v0 255 is a whole number (51, 102, 20): extrema at both
  // ends. The pieces (8 per unit, 40+ per period) add harmonics with ~(v0 h)^4 ~ 1e-7 of the energy.
  for (const double v0 : {0.1, 0.2, 20.0 / 510.0}) {
    CAPTURE(v0);
    std::vector<TfPoint> points;
    constexpr int kPoints = 2049;
    for (int i = 0; i < kPoints; ++i) {
      const double v = 255.0 * i / (kPoints - 1);
      points.push_back({v, glm::vec3(1.0f), 0.5 + 0.5 * std::cos(2.0 * kPi * v0 * v)});
    }
    const TransferFunction tf(points, {0.0, 255.0}, "cosine");
    CHECK(transferFunctionBandwidth(tf) == Approx(v0).epsilon(kFrequencyRelative));
  }
}

TEST_CASE("v_g of a constant transfer function is exactly zero", "[nyquist]") {
  const TransferFunction single({{40.0, glm::vec3(0.2f, 0.5f, 1.0f), 0.3}}, {0.0, 255.0}, "single");
  CHECK(transferFunctionBandwidth(single) == 0.0);
  const TransferFunction flat({{0.0, glm::vec3(1.0f), 0.05}, {255.0, glm::vec3(1.0f), 0.05}}, {0.0, 255.0}, "flat");
  CHECK(transferFunctionBandwidth(flat) == 0.0);
  // Colour that varies where nothing is emitted or absorbed: k tau = tau = 0 everywhere.
  const TransferFunction dark({{0.0, glm::vec3(0.0f), 0.0}, {255.0, glm::vec3(1.0f), 0.0}}, {0.0, 255.0}, "dark");
  CHECK(transferFunctionBandwidth(dark) == 0.0);
}

// Why the default energy fraction is 0.99.
//
// Transfer functions are piecewise linear: between kinks the second derivative vanishes, so the
// spectrum falls like 1/l^2 and the energy like 1/l^4; the energy beyond L falls like L^-3 and
// the bandwidth that leaves out a fraction eps grows like eps^(-1/3) -- without bound as the
// fraction approaches 1. Each further "9" multiplies v_g (and with it the sample count of
// v_h = v_g max|f'|) by ~10^(1/3) = 2.15 while buying only a tenth of the energy still left out,
// the kinks' thin high-frequency tail. At 0.99 a ramp's main lobe and first side lobes are in
// (the tent: v_g ~ 0.64 / w; a trapezoid: ~0.4 / w), which is what tells a steep ramp from a
// gentle one; 0.9 cuts into the main lobe, 0.999 already pays 2.4x for the tail. 0.99 also sits
// beside the paper's reference point: the earlier pi/2 v_f v_g bound keeps "over 98%" of the
// energy (§3.6, Carson's rule), and §3.3 calls a frequency essential when "most" energy lies below.
TEST_CASE("v_g grows with the energy fraction as the 1/l^4 kink tail predicts", "[nyquist]") {
  constexpr double kW = 10.0;
  const TransferFunction tf = tentTf(kW);
  const std::vector<double> fractions = {0.9, 0.99, 0.999, 0.9999, 0.99999};
  std::vector<double> vg;
  for (double f : fractions) vg.push_back(tfBandwidth(tf, f));

  // The tent is w sinc^2(w l): energy w^2 sinc^4(w l) = w^2 sin^4 / (pi w l)^4, sin^4 averaging
  // 3/8; against the total w / 3 the energy beyond L is 3 / (8 pi^4 (w L)^3), so asymptotically
  // v_g(f) = (3 / (8 pi^4 (1 - f)))^(1/3) / w.
  const auto asymptote = [&](double f) { return std::cbrt(3.0 / (8.0 * std::pow(kPi, 4) * (1.0 - f))) / kW; };
  std::cout << "tent of half-width " << kW << ": v_g (cycles per data unit) by energy fraction\n"
            << "  fraction   v_g        ratio   asymptote\n";
  for (std::size_t i = 0; i < fractions.size(); ++i) {
    std::cout << "  " << std::setw(8) << fractions[i] << "  " << std::setw(9) << std::setprecision(5) << vg[i] << "  "
              << std::setw(6) << std::setprecision(3);
    if (i == 0)
      std::cout << "-";
    else
      std::cout << vg[i] / vg[i - 1];
    std::cout << "  " << std::setprecision(5) << asymptote(fractions[i]) << "\n";
  }
  std::cout << std::setprecision(6);

  for (std::size_t i = 1; i < vg.size(); ++i) CHECK(vg[i] > vg[i - 1]);
  // Per decade of left-out energy the asymptotic factor is 10^(1/3) = 2.15. The tail's sin^4
  // does not average out at once: its cos(2 pi w l) term shifts the tail by ~2 / (pi w L) of
  // itself, 40% at w L = 1.5 (f = 0.999), i.e. +-12% in L and 1.6..2.9 in a ratio of two L.
  // From 0.9 to 0.99 both ends lie inside the main lobe (w L < 1), where no power law holds.
  constexpr double kDecadeMin = 1.6;
  constexpr double kDecadeMax = 3.0;
  for (std::size_t i = 2; i < vg.size(); ++i) {
    CAPTURE(fractions[i]);
    CHECK(vg[i] / vg[i - 1] > kDecadeMin);
    CHECK(vg[i] / vg[i - 1] < kDecadeMax);
  }
  // Past the main lobe the closed form holds to the same oscillation, 2 / (pi w L) / 3 in L,
  // 6% at w L = 3.4 (f = 0.9999); the DC left out of the total adds 2%.
  constexpr double kAsymptoteRelative = 0.1;
  CHECK(vg[3] == Approx(asymptote(fractions[3])).epsilon(kAsymptoteRelative));
  CHECK(vg[4] == Approx(asymptote(fractions[4])).epsilon(kAsymptoteRelative));
}

TEST_CASE("at the default fraction v_g is within a factor 3 of one over the narrowest ramp", "[nyquist]") {
  // The width heuristic 1/w. At 0.99 the estimate lies in [1/(3w), 1/w] as long as the ramps,
  // not a wide plateau, carry the energy: a plateau of width D behaves like a box, whose energy
  // beyond l is 1/(pi^2 D l) of its total, and for D >~ 10 w that holds the 1% before the ramps'
  // roll-off at 1/w does (printed below: v_g w falls toward 0.1; a jump, w -> 0, gives ~10/D).
  constexpr double kW = 10.0;
  constexpr double kWithinFactor = 3.0;
  for (const double plateau : {0.0, 40.0}) {
    CAPTURE(plateau);
    const double vg = plateau == 0.0 ? tfBandwidth(tentTf(kW), kDefaultEnergyFraction)
                                     : tfBandwidth(trapezoidTf(kW, plateau), kDefaultEnergyFraction);
    std::cout << "ramps of width " << kW << ", plateau " << plateau << ": v_g(0.99) = " << vg << ", 1/w = " << 1.0 / kW
              << ", v_g w = " << vg * kW << "\n";
    CHECK(vg <= 1.0 / kW);
    CHECK(vg >= 1.0 / (kWithinFactor * kW));
  }

  // The box limit in closed form: a box of width D on the range R = 255 (mirrored, period 2R)
  // leaves 1/(pi^2 D L) of its energy beyond L, and its DC holds D/R of the energy, which the
  // non-DC total leaves out: v_g = 1 / (pi^2 (1 - f) D (1 - D/R)). Ramps only take energy out of
  // the tail (their factor sinc^2(w l) <= 1), so with ramps v_g stays below it.
  constexpr double kRange = 255.0;
  // The closed form averages sin^2(pi D l) to 1/2 and integrates where the spectrum sums over
  // bins; both are off by ~1/(pi D L) of the tail, 2% at D L = 17, and v_g is proportional to 1/tail.
  constexpr double kBoxRelative = 0.05;
  const auto boxLimit = [&](double d) {
    return 1.0 / (kPi * kPi * (1.0 - kDefaultEnergyFraction) * d * (1.0 - d / kRange));
  };
  for (const double w : {2.0, 0.01}) {
    const double plateau = 100.0;
    const double d = plateau + w;  // between the ramps' midpoints
    const double vg = tfBandwidth(trapezoidTf(w, plateau), kDefaultEnergyFraction, 16384);
    std::cout << "ramps of width " << w << ", plateau " << plateau << ": v_g(0.99) = " << vg << ", v_g w = " << vg * w
              << ", box limit " << boxLimit(d) << "\n";
    if (w < 0.1)
      CHECK(vg == Approx(boxLimit(d)).epsilon(kBoxRelative));
    else
      CHECK(vg < boxLimit(d));
  }
}

TEST_CASE("v_g hardly depends on the number of transfer-function samples", "[nyquist]") {
  // The samples are exact on the piecewise-linear function; 4096 and 16384 differ only in the
  // 1/l^4 tail folded back at their Nyquist frequencies (8 and 32 cycles per unit, >50x v_g).
  constexpr double kSamplesRelative = 0.02;
  for (const double fraction : {0.99, 0.9999}) {
    CAPTURE(fraction);
    const TransferFunction tf = trapezoidTf(10.0, 40.0);
    CHECK(tfBandwidth(tf, fraction, 4096) == Approx(tfBandwidth(tf, fraction, 16384)).epsilon(kSamplesRelative));
  }
}

TEST_CASE("v_g covers points outside the transfer function's domain", "[nyquist]") {
  // The same tent with its domain shrunk to [0, 50]: the points still span [0, 255], so the
  // range sampled, and the result, are the same.
  const TransferFunction inside = tentTf(10.0);
  const TransferFunction outside(inside.points(), {0.0, 50.0}, "narrow domain");
  CHECK(transferFunctionBandwidth(outside) == transferFunctionBandwidth(inside));
}

TEST_CASE("v_g is the largest bandwidth of tau and k tau as the transfer function evaluates them", "[nyquist]") {
  // transferFunctionBandwidth evaluates the points in double; sampling operator() in float must
  // give the same answer, or the two have drifted apart.
  const TransferFunction tf({{0.0, glm::vec3(0.0f, 0.0f, 1.0f), 0.0},
                             {60.0, glm::vec3(1.0f, 0.2f, 0.0f), 0.4},
                             {64.0, glm::vec3(0.3f, 1.0f, 0.0f), 0.1},
                             {64.0, glm::vec3(0.3f, 1.0f, 0.5f), 0.8},  // a step
                             {200.0, glm::vec3(1.0f), 0.2}},
                            {0.0, 255.0}, "mixed");
  constexpr int kSamples = 8192;
  std::vector<std::vector<double>> signals(4, std::vector<double>(kSamples));
  const double spacing = 255.0 / (kSamples - 1);
  for (int i = 0; i < kSamples; ++i) {
    const TfSample s = tf(float(i * spacing));
    signals[0][std::size_t(i)] = s.extinction;
    for (int c = 0; c < 3; ++c) signals[std::size_t(1 + c)][std::size_t(i)] = double(s.color[c]) * s.extinction;
  }
  double expected = 0.0;
  for (const auto& s : signals) expected = std::max(expected, essentialBandwidth(s, spacing, kDefaultEnergyFraction));
  CHECK(transferFunctionBandwidth(tf) == Approx(expected).epsilon(kFloatEvaluation));
}

TEST_CASE("transfer-function bandwidth rejects invalid options", "[nyquist]") {
  const TransferFunction tf = tentTf(10.0);
  for (const int samples : {1, 0, -5}) {
    BandwidthOptions options;
    options.samples = samples;
    CAPTURE(samples);
    REQUIRE_THROWS_AS(transferFunctionBandwidth(tf, options), std::invalid_argument);
    REQUIRE_THROWS_WITH(transferFunctionBandwidth(tf, options), Contains("samples"));
  }
  for (const double fraction : {0.0, 1.0, std::numeric_limits<double>::quiet_NaN()}) {
    BandwidthOptions options;
    options.energyFraction = fraction;
    CAPTURE(fraction);
    REQUIRE_THROWS_AS(transferFunctionBandwidth(tf, options), std::invalid_argument);
    REQUIRE_THROWS_WITH(transferFunctionBandwidth(tf, options), Contains("energyFraction"));
  }
}

TEST_CASE("v_f of a cosine along one axis is its frequency, whatever the other axes", "[nyquist]") {
  // 65 voxels hold 8 whole periods; the mirror's period is 128 voxels, bin 16 is the cosine.
  // Lines along the other axes are constant and contribute nothing.
  const double vx = dataBandwidth(alongAxis({65, 9, 7}, 0, voxelCosine));
  CHECK(vx == Approx(kVoxelCosine).epsilon(kFrequencyRelative));
  CHECK(dataBandwidth(alongAxis({65, 4, 20}, 0, voxelCosine)) == Approx(vx).epsilon(kSummationOrder));
  CHECK(dataBandwidth(alongAxis({65, 1, 1}, 0, voxelCosine)) == Approx(vx).epsilon(kSummationOrder));
  CHECK(dataBandwidth(alongAxis({9, 65, 7}, 1, voxelCosine)) == Approx(vx).epsilon(kSummationOrder));
  CHECK(dataBandwidth(alongAxis({9, 7, 65}, 2, voxelCosine)) == Approx(vx).epsilon(kSummationOrder));
}

TEST_CASE("v_f of a linear ramp is that of its mirror, a triangle wave", "[nyquist]") {
  // Mirroring turns the ramp into a triangle wave (no jump): odd harmonics with energy 1/l^4,
  // the fundamental holding 96/pi^4 = 98.55%, the third 1/81 of that. 0.99 is reached inside
  // the third harmonic's bin: b = 2 + (0.99 - 96/pi^4) / (96 / (81 pi^4)) bins of 1/(2(n-1)).
  // The sampled wave folds its harmonics above the Nyquist bin back; at n = 64 that moves b
  // by 0.3%.
  constexpr double kSampledTriangleRelative = 0.01;
  constexpr int kN = 64;
  const double fundamental = 96.0 / std::pow(kPi, 4);
  const double expected = (2.0 + (0.99 - fundamental) / (fundamental / 81.0)) / (2.0 * (kN - 1));
  const double vx = dataBandwidth(alongAxis({kN, 5, 3}, 0, voxelRamp), 0.99);
  std::cout << "ramp of " << kN << " voxels: v_f = " << vx << " cycles per voxel (triangle wave " << expected << ")\n";
  CHECK(vx == Approx(expected).epsilon(kSampledTriangleRelative));
  CHECK(dataBandwidth(alongAxis({3, 5, kN}, 2, voxelRamp), 0.99) == Approx(vx).epsilon(kSummationOrder));
  // makeRamp stores the same values: offset + gradient * index.
  CHECK(dataBandwidth(makeRamp({kN, 5, 3}, {0.5f, 0.0f, 0.0f}, 0.0f), 0.99) == Approx(vx).epsilon(kSummationOrder));
}

TEST_CASE("v_f of a Gaussian blob is where its Gaussian energy spectrum reaches the fraction", "[nyquist]") {
  // exp(-x^2 / (2 s^2)) has spectrum ~ exp(-2 pi^2 s^2 l^2), energy ~ exp(-4 pi^2 s^2 l^2): a
  // Gaussian in l whose one-sided fraction below l is erf(2 pi s l), so v_f = erfinv(f) / (2 pi s)
  // along every axis (each line is the same profile, scaled). The box holds the blob to 7 s.
  // The mirror's bins are 1/256 cycles per voxel, 1/12 of v_f(0.99): the DC bin left out of the
  // total and reading a bin's power at its upper edge each move the result by under half a bin.
  constexpr double kHalfBinRelative = 0.05;
  constexpr double kSigma = 6.4;
  for (const double fraction : {0.9, 0.99}) {
    CAPTURE(fraction);
    double lo = 0.0;
    double hi = 10.0;
    for (int i = 0; i < 200; ++i) (std::erf(0.5 * (lo + hi)) < fraction ? lo : hi) = 0.5 * (lo + hi);
    const double expected = 0.5 * (lo + hi) / (2.0 * kPi * kSigma);
    const double vf =
        dataBandwidth(makeGaussianBlobs({129, 129, 129}, {{glm::dvec3(50.0, 60.0, 70.0), kSigma, 1.0}}), fraction);
    std::cout << "Gaussian blob sigma " << kSigma << ": v_f(" << fraction << ") = " << vf << " (erfinv: " << expected
              << ")\n";
    CHECK(vf == Approx(expected).epsilon(kHalfBinRelative));
  }
}

TEST_CASE("v_f of Marschner-Lobb 41^3 lies between f_M and its peak local frequency and Nyquist", "[nyquist]") {
  // ML = (1 - sin(pi z/2) + alpha (1 + cos(2 pi f_M cos(pi r/2)))) / (2 (1 + alpha)) on [-1,1]^3,
  // r = |(x, y)|, voxel spacing 2/(n-1) = 0.05. Along z only the slow sin(pi z / 2) varies; along
  // x and y the radial term has local frequency f_M (pi/2) sin(pi r/2), largest at r = 1:
  // f_M pi/2 = 9.42 cycles per unit = 0.471 cycles per voxel, a stationary point of the
  // frequency where energy piles up (the paper's band edge, eq. 13). So v_f(0.99) should exceed
  // f_M = 6 cycles per unit (0.3 cycles per voxel, the figure usually quoted), come close to
  // 0.471 (the lines are cut mid-slope, whose leakage adds a little), and cannot pass 0.5.
  constexpr int kN = 41;
  constexpr double kFm = 6.0;
  const double spacing = 2.0 / (kN - 1);
  const double fmPerVoxel = kFm * spacing;
  const double peakLocal = kFm * kPi / 2.0 * spacing;
  const double vf = dataBandwidth(makeMarschnerLobb(kN, kFm));
  std::cout << "Marschner-Lobb " << kN << "^3: v_f(0.99) = " << vf << " cycles per voxel (f_M: " << fmPerVoxel
            << ", peak local frequency: " << peakLocal << ", Nyquist 0.5)\n";
  // The stationary-phase edge is not sharp (an Airy tail); 5% below it is still past the pile-up.
  constexpr double kBandEdgeRelative = 0.05;
  CHECK(vf > fmPerVoxel);
  CHECK(vf > peakLocal * (1.0 - kBandEdgeRelative));
  CHECK(vf <= 0.5);
}

TEST_CASE("v_f is deterministic and the same serial and threaded", "[nyquist]") {
  const Volume ml = makeMarschnerLobb(41);
  const double first = dataBandwidth(ml);
  CHECK(dataBandwidth(ml) == first);
  double serial = 0.0;
  tbb::task_arena(1).execute([&] { serial = dataBandwidth(ml); });
  CHECK(serial == first);
}

TEST_CASE("v_f matches a brute-force sum of line spectra on a random volume", "[nyquist]") {
  // 68 voxels along x: half-period 67 is prime, so x goes through Bluestein, y and z through
  // kissfft's radix. 20 x 13 = 260 lines along x in 128 chunks of 2 or 3: Bluestein's lines go
  // through accumulatePair() two at a time, with single ones left over.
  const glm::ivec3 dims(68, 20, 13);
  std::vector<float> values(std::size_t(dims.x) * dims.y * dims.z);
  std::mt19937 rng(11u);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  for (float& v : values) v = uniform(rng);
  const auto at = [&](int x, int y, int z) { return double(values[std::size_t(x + dims.x * (y + dims.y * z))]); };

  double expected = 0.0;
  for (int axis = 0; axis < 3; ++axis) {
    const int n = dims[axis];
    const int u = (axis + 1) % 3;
    const int w = (axis + 2) % 3;
    std::vector<double> power(std::size_t(n), 0.0);
    for (int a = 0; a < dims[u]; ++a)
      for (int b = 0; b < dims[w]; ++b) {
        std::vector<double> line(static_cast<std::size_t>(n));
        for (int j = 0; j < n; ++j) {
          glm::ivec3 c;
          c[axis] = j;
          c[u] = a;
          c[w] = b;
          line[std::size_t(j)] = at(c.x, c.y, c.z);
        }
        const std::vector<double> p = referencePower(line);
        for (std::size_t k = 0; k < p.size(); ++k) power[k] += p[k];
      }
    expected = std::max(expected, referenceBin(power, 0.99) / double(2 * (n - 1)));
  }
  CHECK(dataBandwidth(makeDenseVolume(dims, values, "random"), 0.99) == Approx(expected).epsilon(kAgainstReference));
}

TEST_CASE("v_f reads the domain box wherever it sits in index space", "[nyquist]") {
  // The same values in a grid whose domain starts at (-5, 10, 3) give the same v_f.
  const glm::ivec3 dims(20, 12, 9);
  std::vector<float> values(std::size_t(dims.x) * dims.y * dims.z);
  std::mt19937 rng(5u);
  std::uniform_real_distribution<float> uniform(0.1f, 1.0f);
  for (float& v : values) v = uniform(rng);

  initializeOpenVdb();
  const openvdb::Coord lo(-5, 10, 3);
  auto grid = openvdb::FloatGrid::create(0.0f);
  auto acc = grid->getAccessor();
  for (int z = 0; z < dims.z; ++z)
    for (int y = 0; y < dims.y; ++y)
      for (int x = 0; x < dims.x; ++x)
        acc.setValue(lo.offsetBy(x, y, z), values[std::size_t(x + dims.x * (y + dims.y * z))]);
  const openvdb::CoordBBox box(lo, lo.offsetBy(dims.x - 1, dims.y - 1, dims.z - 1));
  const Volume shifted = volumeFromGrid(grid, "shifted", box);
  REQUIRE(shifted.indexMin() == glm::ivec3(-5, 10, 3));
  CHECK(dataBandwidth(shifted) == dataBandwidth(makeDenseVolume(dims, values, "at origin")));
}

TEST_CASE("v_f of a constant volume or a single voxel is exactly zero", "[nyquist]") {
  CHECK(dataBandwidth(makeConstant({16, 9, 5}, 0.25f)) == 0.0);
  CHECK(dataBandwidth(makeConstant({16, 9, 5}, 0.0f)) == 0.0);
  CHECK(dataBandwidth(makeConstant({1, 1, 1}, 3.0f)) == 0.0);
  CHECK(dataBandwidth(makeRamp({1, 1, 1}, {1.0f, 1.0f, 1.0f}, 0.0f)) == 0.0);
}

TEST_CASE("data bandwidth rejects an energy fraction outside (0, 1)", "[nyquist]") {
  const Volume v = makeConstant({4, 4, 4}, 1.0f);
  for (const double fraction : {0.0, 1.0, 2.0, std::numeric_limits<double>::quiet_NaN()}) {
    CAPTURE(fraction);
    REQUIRE_THROWS_AS(dataBandwidth(v, fraction), std::invalid_argument);
    REQUIRE_THROWS_WITH(dataBandwidth(v, fraction), Contains("energyFraction"));
  }
}

TEST_CASE("v_f from a sub-lattice of the lines stays close to v_f from all of them", "[nyquist]") {
  // The bundled tooth (15-17 k lines per axis) and Marschner-Lobb 64^3 (4096), all lines against
  // every 2nd, 3rd and 4th line in each direction (a quarter down to a sixteenth of them).
  const std::string tooth = std::string(NYQVOL_TEST_DATA_DIR) + "/tooth_103x94x161_uint8.raw";
  for (const Volume& v : {loadVolume(tooth), makeMarschnerLobb(64)}) {
    const double all = dataBandwidth(v);
    const glm::ivec3 d = v.dims();
    const std::size_t largest = std::size_t(std::max({d.x * d.y, d.y * d.z, d.x * d.z}));
    CHECK(dataBandwidth(v, kDefaultEnergyFraction, largest) == all);  // all lines fit: the same sum
    for (const std::size_t stride : {2, 3, 4}) {
      const double sub = dataBandwidth(v, kDefaultEnergyFraction, largest / (stride * stride));
      std::cout << v.name() << ": v_f all lines " << all << ", about 1/" << stride * stride << " of them " << sub
                << " (" << 100.0 * (sub / all - 1.0) << "%)\n";
      CHECK(sub == Approx(all).epsilon(0.05));
    }
  }
  REQUIRE_THROWS_AS(dataBandwidth(makeMarschnerLobb(8), kDefaultEnergyFraction, 0), std::invalid_argument);
}
