#include <nyqvol/data/volume.h>
#include <nyqvol/theory/spectrum.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <vector>

using namespace nyqvol;

namespace {

constexpr double kPi = 3.14159265358979323846;

/// Reference values of Ai (DLMF / Abramowitz & Stegun table 10.11, 15 digits).
constexpr double kAi0 = 0.355028053887817;
constexpr double kAi1 = 0.135292416312881;
constexpr double kAiMinus1 = 0.535560883292352;
constexpr double kAi2 = 0.0349241304232744;
constexpr double kAiMinus2 = 0.227407428201528;
constexpr double kAi5 = 1.08344428136074e-4;
constexpr double kAiMinus5 = 0.350761009024114;
/// The references carry 15 significant digits; the series and libstdc++'s Bessel functions are
/// good to ~1e-14 relative, so 1e-12 leaves room for either without hiding a wrong formula.
constexpr double kAiryRelative = 1e-12;

/// The paper's Fig. 4 signal: one sinusoid spanning [0, 1] (the range the pi v_f v_g bound
/// assumes), one cycle per unit over four periods.
AnalyticSignal singleSinusoid() {
  AnalyticSignal f;
  f.offset = 0.5;
  f.sinusoids = {{0.5, 1.0, 0.0}};
  return f;
}

/// The Fig. 1 kind of mixture: the same low frequency plus a ten times higher one of small
/// amplitude. Its 1.4% share of f's energy is above the 1% that the 99% v_f leaves out, so v_f sees
/// the high frequency, while it adds only 1.2/2.2 of max|f'|.
AnalyticSignal mixture() {
  AnalyticSignal f;
  f.sinusoids = {{1.0, 1.0, 0.0}, {0.12, 10.0, 0.0}};
  return f;
}

/// The Fig. 2(a) signal: one Gaussian, B(0, 1, x).
AnalyticSignal gaussianBump() {
  AnalyticSignal f;
  f.gaussians = {{1.0, 0.0, 1.0}};
  return f;
}

}  // namespace

TEST_CASE("Airy Ai matches tabulated values on both sides of zero", "[spectrum]") {
  CHECK(airyAi(0.0) == Approx(kAi0).epsilon(kAiryRelative));
  CHECK(airyAi(1.0) == Approx(kAi1).epsilon(kAiryRelative));
  CHECK(airyAi(-1.0) == Approx(kAiMinus1).epsilon(kAiryRelative));
  CHECK(airyAi(2.0) == Approx(kAi2).epsilon(kAiryRelative));
  CHECK(airyAi(-2.0) == Approx(kAiMinus2).epsilon(kAiryRelative));
  CHECK(airyAi(5.0) == Approx(kAi5).epsilon(kAiryRelative));
  CHECK(airyAi(-5.0) == Approx(kAiMinus5).epsilon(kAiryRelative));
}

TEST_CASE("Airy Ai is continuous where the series hands over to the Bessel forms", "[spectrum]") {
  // Just inside and outside |x| = 1 the two methods must agree to their accuracy; a slope of
  // |Ai'| < 0.3 there moves Ai by < 3e-13 over the 1e-12 step.
  constexpr double kStep = 1e-12;
  constexpr double kContinuity = 1e-12;
  for (double edge : {-1.0, 1.0}) {
    const double inside = airyAi(edge * (1.0 - kStep));
    const double outside = airyAi(edge * (1.0 + kStep));
    CHECK(outside == Approx(inside).margin(kContinuity));
  }
}

TEST_CASE("analytic signal derivatives match finite differences", "[spectrum]") {
  AnalyticSignal f = mixture();
  f.gaussians = {{0.7, 0.3, 0.4}};
  constexpr double kH = 1e-4;
  // A central difference of step h errs by (h^2 / 6) f^(order+2): for the 10-cycle term
  // (2 pi 10 h)^2 / 6 = 7e-5 of its own scale (2 pi 10)^order. Allow 1e-4 of that scale.
  constexpr double kRelative = 1e-4;
  for (double x : {-0.3, 0.1, 0.37}) {
    for (int order = 1; order <= 4; ++order) {
      const double numeric = (f.derivative(x + kH, order - 1) - f.derivative(x - kH, order - 1)) / (2.0 * kH);
      const double scale = std::pow(2.0 * kPi * 10.0, order);  // the largest term's size
      CHECK(f.derivative(x, order) == Approx(numeric).margin(kRelative * scale));
    }
  }
}

TEST_CASE("the windowed power spectrum gives essentialBandwidth's answer", "[spectrum]") {
  const SampledSignal f = sampleSignal(gaussianBump(), -6.0, 12.0, 777, Boundary::Windowed);  // 776 = 8 * 97
  const PowerSpectrum s = powerSpectrum(f.values, f.spacing, Boundary::Windowed);
  // Both sum the same bins in the same order; only the FFT paths differ (~1e-15).
  constexpr double kSameRule = 1e-9;
  for (double fraction : {0.9, 0.99, 0.999})
    CHECK(spectrumBandwidth(s, fraction) ==
          Approx(essentialBandwidth(f.values, f.spacing, fraction)).epsilon(kSameRule));
}

TEST_CASE("a periodic sinusoid's power lies in one bin and sums to its mean square", "[spectrum]") {
  // 1021 samples is prime: the Bluestein path.
  const SampledSignal f = sampleSignal(singleSinusoid(), 0.0, 4.0, 1021, Boundary::Periodic);
  const PowerSpectrum s = powerSpectrum(f.values, f.spacing, Boundary::Periodic);
  constexpr double kExactish = 1e-14;  // 1 / (1021 * (4 / 1021)) up to two roundings
  REQUIRE(s.binWidth == Approx(0.25).epsilon(kExactish));
  const double total = std::accumulate(s.power.begin() + 1, s.power.end(), 0.0);
  constexpr double kParseval = 1e-12;                // double FFT round-off
  CHECK(total == Approx(0.125).epsilon(kParseval));  // mean square of 0.5 sin
  CHECK(s.power[4] / total == Approx(1.0).epsilon(kParseval));
}

TEST_CASE("for a single sinusoid both bounds agree and the measured bandwidth is within 10% of them", "[spectrum]") {
  const SampledSignal f = sampleSignal(singleSinusoid(), 0.0, 4.0, 4096, Boundary::Periodic);
  const TransferCurve g = CosineCurve{8.0};
  const CompositionReport r = analyzeComposition(f, g);
  INFO("eq13 " << r.eq13Bandwidth << " kraus " << r.krausBandwidth << " measured " << r.measuredBandwidths[0] << " "
               << r.measuredBandwidths[1] << " vf " << r.dataBandwidth << " vg " << r.tfBandwidth);
  // v_f and v_g are each measured at 99% with bin interpolation: a line on bin k reads as
  // k - 0.01 bins, 0.25% low for v_f (bin 4), 0.06% for v_g (bin 16).
  constexpr double kBoundsAgree = 0.005;
  CHECK(r.krausBandwidth == Approx(r.eq13Bandwidth).epsilon(kBoundsAgree));
  // v_g = 8 read as 7.995 (the 99% rule on bin 16 of 16 periods); max|f'| = pi exactly.
  constexpr double kVgRule = 1e-3;
  CHECK(r.eq13Bandwidth == Approx(8.0 * kPi).epsilon(kVgRule));
  // The criterion: h = g(f) is essentially band-limited at the bound (Carson's rule).
  constexpr double kMeasuredWithin = 0.10;
  CHECK(r.measuredBandwidths[0] == Approx(r.eq13Bandwidth).epsilon(kMeasuredWithin));
  CHECK(r.measuredBandwidths[0] == Approx(r.krausBandwidth).epsilon(kMeasuredWithin));
  CHECK(r.eq13Samples == r.krausSamples);
}

TEST_CASE("for a mixture with a weak high frequency pi v_f v_g is several times v_g max|f'|", "[spectrum]") {
  const SampledSignal f = normalizedToUnitRange(sampleSignal(mixture(), 0.0, 4.0, 8192, Boundary::Periodic));
  const TransferCurve g = CosineCurve{8.0};
  const CompositionReport r = analyzeComposition(f, g);
  INFO("eq13 " << r.eq13Bandwidth << " kraus " << r.krausBandwidth << " measured " << r.measuredBandwidths[0] << " "
               << r.measuredBandwidths[1] << " vf " << r.dataBandwidth << " vg " << r.tfBandwidth << " maxf' "
               << r.maxAbsSlope << " above " << energyAbove(r.hSpectrum, 1.25 * r.eq13Bandwidth));
  // The paper's Fig. 1 saves 5x; this mixture's ratio is pi 10 R / (2 pi 2.2) ~ 4.6 with R ~ 2.
  constexpr double kSeveralTimes = 3.0;
  CHECK(r.krausBandwidth > kSeveralTimes * r.eq13Bandwidth);
  // Eq. 13 is an essential bound: what lies beyond it is the Airy tail and the sidebands of the
  // weak tone; 25% above it nearly all of h's energy is in.
  constexpr double kBeyondMargin = 1.25;
  constexpr double kEnergyBeyond = 0.01;
  CHECK(energyAbove(r.hSpectrum, kBeyondMargin * r.eq13Bandwidth) < kEnergyBeyond);
  CHECK(r.krausSamples > kSeveralTimes * r.eq13Samples);
}

TEST_CASE("P(k,l) of a linear f = a x is concentrated on the line k = a l", "[spectrum]") {
  // §3.2: P = delta(l a - k). On a period L with a l L whole, exp(i 2 pi l a x) is periodic and
  // the DFT puts the whole row on bin a l L.
  constexpr double kSlope = 0.5, kLength = 32.0;
  AnalyticSignal f;
  f.sinusoids = {};
  SampledSignal s = sampleSignal(f, 0.0, kLength, 512, Boundary::Periodic);
  for (std::size_t j = 0; j < s.values.size(); ++j) {
    s.values[j] = kSlope * (s.start + double(j) * s.spacing);
    s.slopes[j] = kSlope;
  }
  const FrequencyMap map = frequencyMap(s, 8.0, 129);  // l steps of 1/8: a l L = 2 r, whole
  // All but rounding: the remaining bins hold ~1e-28 of the row's energy.
  constexpr double kOnLine = 1.0 - 1e-12;
  for (int r = 0; r < map.lRows; ++r) {
    const double l = map.l(r);
    const int c = int(std::lround(kSlope * l / map.kSpacing)) + map.kBins / 2;
    REQUIRE(c >= 0);
    REQUIRE(c < map.kBins);
    double row = 0.0;
    for (int cc = 0; cc < map.kBins; ++cc) row += map.at(cc, r) * map.at(cc, r);
    CHECK(map.at(c, r) * map.at(c, r) / row > kOnLine);
    // The delta's weight: |P| = L on the line (the integral of |exp(i 0)| over the period).
    constexpr double kDeltaWeight = 1e-12;  // a sum of 512 unit phasors times dx, in double
    CHECK(map.at(c, r) == Approx(kLength).epsilon(kDeltaWeight));
  }
}

TEST_CASE("the wedge of P(k,l) lies between the slopes of max f' and min f'", "[spectrum]") {
  const SampledSignal f = sampleSignal(gaussianBump(), -8.0, 16.0, 1024, Boundary::Periodic);
  // lMax max|f'| = 32 * 0.61 = 19.4 plus the Airy tail stays below the 32 cycles of Nyquist.
  const FrequencyMap map = frequencyMap(f, 32.0, 257);
  // The extremes of f' = -x exp(-x^2/2) at x = -+1, on a grid of 1/64: f'' = 0 there, so a
  // half-step miss costs only f''' (dx/2)^2 / 2 ~ 4e-5 relative.
  constexpr double kGridExtreme = 1e-4;
  CHECK(map.maxSlope == Approx(std::exp(-0.5)).epsilon(kGridExtreme));
  CHECK(map.minSlope == Approx(-std::exp(-0.5)).epsilon(kGridExtreme));
  // Stationary phase needs a large kappa (§3.4): leave out the disc kappa < 2 cycles, where the
  // phase 2 pi kappa (f sin - x cos) turns by less than ~4 pi over the bump's width.
  constexpr double kMinRadius = 2.0;
  // The sharp wedge: what lies beyond it is the Airy tail of eq. 17 (t > 0), ~1.2% here.
  constexpr double kOutsideSharpWedge = 0.02;
  CHECK(energyOutsideWedge(map, f, kMinRadius, 0.0) < kOutsideSharpWedge);
  // Two Airy units further out Ai(t)^2 has fallen to Ai(2)^2 / Ai(-1)^2 ~ 0.4%, and the tail's
  // integral beyond is smaller still: 1e-3 of the map's energy (6e-5 measured) leaves room for the
  // next order of the expansion without admitting a misplaced wedge, which leaves ~50% outside.
  constexpr double kAiryMargin = 2.0;
  constexpr double kOutsideAiryWedge = 1e-3;
  CHECK(energyOutsideWedge(map, f, kMinRadius, kAiryMargin) < kOutsideAiryWedge);
}

TEST_CASE("a wedge predicted from the wrong slopes leaves much of P(k,l) outside", "[spectrum]") {
  // The measure above must be able to fail: halve f' in the prediction only.
  SampledSignal f = sampleSignal(gaussianBump(), -8.0, 16.0, 1024, Boundary::Periodic);
  FrequencyMap map = frequencyMap(f, 32.0, 257);
  map.minSlope *= 0.5;
  map.maxSlope *= 0.5;
  constexpr double kMisplacedOutside = 0.1;
  CHECK(energyOutsideWedge(map, f, 2.0, 2.0) > kMisplacedOutside);
}

TEST_CASE("eq. 17 predicts the band-edge profile of P(k,l)", "[spectrum]") {
  const SampledSignal f = sampleSignal(gaussianBump(), -8.0, 16.0, 8192, Boundary::Periodic);
  const BandEdge edge = findBandEdge(f, true);
  CHECK(edge.x == Approx(-1.0).margin(f.spacing));
  // The band edge t in [-2, 2]: Ai's main lobe and the start of its exponential tail.
  constexpr double kAiryWindow = 2.0;
  // Eq. 17 drops the quartic term of the phase; at l = 50 that costs ~1% of the peak (measured
  // 1.0%, 0.64% at l = 100, 0.40% at l = 200): 2% of the peak at every l.
  constexpr double kAiryTolerance = 0.02;
  std::vector<double> worsts;
  for (double l : {50.0, 100.0, 200.0}) {
    const std::vector<std::complex<double>> row = frequencyMapRow(f, l);
    const double kSpacing = 1.0 / f.length();
    double worst = 0.0, peak = 0.0;
    for (std::size_t m = 0; m < row.size() / 2; ++m) {
      const double k = double(m) * kSpacing;
      const double t = airyArgument(edge, k, l);
      if (t < -kAiryWindow || t > kAiryWindow) continue;
      const double predicted = airyMagnitude(edge, k, l);
      peak = std::max(peak, predicted);
      worst = std::max(worst, std::abs(std::abs(row[m]) - predicted));
    }
    INFO("l = " << l << ": largest |P - eq. 17| on |t| <= 2 is " << worst << " of a peak " << peak);
    CHECK(worst < kAiryTolerance * peak);
    worsts.push_back(worst / peak);
  }
  // The neglected quartic term of the phase makes the error fall like l^(-2/3): at least halve it
  // from l = 50 to l = 200 (4^(2/3) = 2.5).
  CHECK(worsts[2] < 0.5 * worsts[0]);
}

TEST_CASE("a frequency-map row is the map's row, for a length with a large prime factor", "[spectrum]") {
  // 1018 = 2 * 509: Bluestein for the map, and the same bins as frequencyMapRow.
  const SampledSignal f = sampleSignal(gaussianBump(), -8.0, 16.0, 1018, Boundary::Periodic);
  const FrequencyMap map = frequencyMap(f, 10.0, 5);
  const std::vector<std::complex<double>> row = frequencyMapRow(f, map.l(3));
  constexpr double kSameTransform = 1e-12;  // relative to the row's largest value ~ the length 16
  for (int c = 0; c < map.kBins; ++c) {
    const int m = (c - map.kBins / 2 + map.kBins) % map.kBins;
    CHECK(map.at(c, 3) == Approx(std::abs(row[std::size_t(m)])).margin(kSameTransform * 16.0));
  }
}

TEST_CASE("a ray profile through a linear ramp has the ramp's directional slope", "[spectrum]") {
  constexpr float kGradient = 0.5f;  // exact in float: trilinear and differences are exact
  const Volume ramp = makeRamp({16, 12, 10}, {kGradient, 0.0f, 0.0f}, 1.0f);
  const glm::dvec3 direction(3.0, 4.0, 0.0);  // unit direction (0.6, 0.8, 0)
  const RayProfile p = sampleRayProfile(ramp, {-2.0, 0.5, 4.0}, direction, 0.125);
  constexpr double kFloatRamp = 1e-5;  // the grid holds floats ~1..8
  constexpr double kDouble = 1e-12;
  CHECK(p.direction.x == Approx(0.6).epsilon(kDouble));
  CHECK(p.entry.x == Approx(0.0).margin(kDouble));
  for (double slope : p.signal.slopes) CHECK(slope == Approx(0.6 * kGradient).epsilon(kFloatRamp));
  CHECK(p.signal.values.front() == Approx(1.0).epsilon(kFloatRamp));
  CHECK(p.maxGradientMagnitude == Approx(kGradient).epsilon(kFloatRamp));
  CHECK(p.signal.boundary == Boundary::Windowed);
}

TEST_CASE("a transfer-function curve agrees with the transfer function's own lookup", "[spectrum]") {
  const TransferFunction tf = TransferFunction::load(std::string(NYQVOL_TEST_DATA_DIR) + "/tf/tooth.json");
  constexpr double kFloatLookup = 1e-5;  // TransferFunction rounds to float
  for (float v : {0.0f, 110.0f, 132.5f, 170.0f, 250.0f}) {
    const TfSample s = tf(v);
    CHECK(evaluateCurve(TfCurve{tf, TfChannel::Extinction}, v) == Approx(s.extinction).margin(kFloatLookup));
    CHECK(evaluateCurve(TfCurve{tf, TfChannel::EmissionGreen}, v) ==
          Approx(s.color.g * s.extinction).margin(kFloatLookup));
  }
  const CurveDomain d = curveDomain(TfCurve{tf, TfChannel::Extinction});
  CHECK(d.lo == 0.0);
  CHECK(d.hi == 255.0);
}

TEST_CASE("on a tooth profile the measured 99% bandwidth lies below eq. 13, and eq. 13 below pi v_f v_g",
          "[spectrum]") {
  const Volume tooth = loadVolume(std::string(NYQVOL_TEST_DATA_DIR) + "/tooth_103x94x161_uint8.raw");
  const TransferFunction tf = TransferFunction::load(std::string(NYQVOL_TEST_DATA_DIR) + "/tf/tooth.json");
  // The ray of docs/theory.md: along x through the crown (background, enamel, dentin, enamel).
  const RayProfile p = sampleRayProfile(tooth, {-1.0, 47.0, 110.0}, {1.0, 0.0, 0.0}, 1.0 / 16.0);
  const CompositionReport r = analyzeComposition(p.signal, TfCurve{tf, TfChannel::Extinction});
  INFO("v_f " << r.dataBandwidth << " v_g " << r.tfBandwidth << " max|f'| " << r.maxAbsSlope << " eq13 "
              << r.eq13Bandwidth << " kraus " << r.krausBandwidth << " measured " << r.measuredBandwidths[0] << ", "
              << r.measuredBandwidths[1]);
  REQUIRE(p.signal.values.size() == 1633);  // 102 voxels at 1/16
  // An axis-aligned ray is linear between voxel centres: max|f'| is the largest neighbour step.
  constexpr double kExactStep = 1e-9;  // (f1 - f0) / 1 voxel from differences at 1/16: exact but for rounding
  CHECK(r.maxAbsSlope == Approx(53.0).epsilon(kExactStep));
  CHECK(r.measuredBandwidths[0] < r.eq13Bandwidth);
  CHECK(r.eq13Bandwidth < r.krausBandwidth);
  // The kinks of the trilinear profile carry the last 0.1% past eq. 13, but not past the earlier bound.
  CHECK(r.measuredBandwidths[1] > r.eq13Bandwidth);
  CHECK(r.measuredBandwidths[1] < r.krausBandwidth);
}

TEST_CASE("spectrum functions reject bad parameters", "[spectrum]") {
  const SampledSignal f = sampleSignal(singleSinusoid(), 0.0, 4.0, 64, Boundary::Periodic);
  REQUIRE_THROWS_AS(sampleSignal(singleSinusoid(), 0.0, 4.0, 3, Boundary::Periodic), std::invalid_argument);
  REQUIRE_THROWS_AS(sampleSignal(singleSinusoid(), 0.0, 0.0, 64, Boundary::Periodic), std::invalid_argument);
  AnalyticSignal flat;
  flat.gaussians = {{1.0, 0.0, 0.0}};
  REQUIRE_THROWS_AS(sampleSignal(flat, 0.0, 4.0, 64, Boundary::Windowed), std::invalid_argument);
  REQUIRE_THROWS_AS(singleSinusoid().derivative(0.0, 5), std::invalid_argument);
  REQUIRE_THROWS_AS(normalizedToUnitRange(sampleSignal(AnalyticSignal{}, 0.0, 1.0, 8, Boundary::Windowed)),
                    std::invalid_argument);
  REQUIRE_THROWS_AS(powerSpectrum({1.0}, 1.0, Boundary::Windowed), std::invalid_argument);
  REQUIRE_THROWS_AS(powerSpectrum({1.0, 2.0, 3.0, 4.0}, 0.0, Boundary::Periodic), std::invalid_argument);
  REQUIRE_THROWS_AS(powerSpectrum({1.0, 2.0, std::nan(""), 4.0}, 1.0, Boundary::Periodic), std::invalid_argument);
  REQUIRE_THROWS_AS(spectrumBandwidth(powerSpectrum(f.values, f.spacing, f.boundary), 1.0), std::invalid_argument);
  REQUIRE_THROWS_AS(evaluateCurve(CosineCurve{0.0}, 0.5), std::invalid_argument);
  REQUIRE_THROWS_AS(curveDomain(GaussianCurve{0.5, -1.0}), std::invalid_argument);
  CompositionOptions bad;
  bad.energyFraction = 0.0;
  REQUIRE_THROWS_AS(analyzeComposition(f, CosineCurve{}, bad), std::invalid_argument);
  bad = {};
  bad.measuredFractions = {0.99, 1.5};
  REQUIRE_THROWS_AS(analyzeComposition(f, CosineCurve{}, bad), std::invalid_argument);
  bad = {};
  bad.oversampling = 0.0;
  REQUIRE_THROWS_AS(analyzeComposition(f, CosineCurve{}, bad), std::invalid_argument);
  REQUIRE_THROWS_AS(frequencyMap(f, 0.0, 16), std::invalid_argument);
  REQUIRE_THROWS_AS(frequencyMap(f, 4.0, 1), std::invalid_argument);
  REQUIRE_THROWS_AS(airyArgument(BandEdge{0.0, 1.0, 0.0}, 1.0, 1.0), std::invalid_argument);
  const Volume ramp = makeRamp({8, 8, 8}, {1.0f, 0.0f, 0.0f}, 0.0f);
  REQUIRE_THROWS_AS(sampleRayProfile(ramp, {0, 0, 0}, {0, 0, 0}, 0.5), std::invalid_argument);
  REQUIRE_THROWS_AS(sampleRayProfile(ramp, {0, 0, 0}, {1, 0, 0}, 0.0), std::invalid_argument);
  REQUIRE_THROWS_AS(sampleRayProfile(ramp, {20, 20, 20}, {1, 0, 0}, 0.5), std::invalid_argument);
  REQUIRE_THROWS_AS(sampleRayProfile(ramp, {0, 0, 0}, {1, 0, 0}, 3.0), std::invalid_argument);
}
