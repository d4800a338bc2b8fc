#include <nyqvol/theory/nyquist.h>
#include <nyqvol/theory/preintegration.h>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

using namespace nyqvol;

namespace {

/// Entries are integrated in double and stored as float: agreement to a few float ulps of 1.
constexpr double kFloatStorage = 2e-6;
/// Sub-steps of the slow reference: the midpoint rule's error scales as 1/n^2, so 10000 steps put
/// it orders of magnitude below the table's own error at the default q = 4.
constexpr int kFineSteps = 10000;

/// The tooth preset's shape (data/tf/tooth.json), built here so the test needs no data folder.
TransferFunction toothTf() {
  return TransferFunction({{0, {0.0f, 0.0f, 0.0f}, 0.0},
                           {105, {0.9f, 0.3f, 0.2f}, 0.0},
                           {125, {0.9f, 0.35f, 0.25f}, 0.03},
                           {140, {0.9f, 0.7f, 0.5f}, 0.005},
                           {160, {0.95f, 0.85f, 0.65f}, 0.035},
                           {190, {0.95f, 0.9f, 0.75f}, 0.01},
                           {215, {0.75f, 0.85f, 1.0f}, 0.04},
                           {255, {0.9f, 0.95f, 1.0f}, 0.08}},
                          {0, 255}, "tooth-like");
}

/// The headsq preset's shape (data/tf/headsq.json) over its 12-bit range [0, 3926].
TransferFunction headsqTf() {
  return TransferFunction({{0, {0.0f, 0.0f, 0.0f}, 0.0},
                           {450, {0.9f, 0.55f, 0.45f}, 0.0},
                           {600, {0.9f, 0.6f, 0.5f}, 0.04},
                           {800, {0.9f, 0.7f, 0.6f}, 0.0},
                           {1250, {1.0f, 0.95f, 0.85f}, 0.0},
                           {1500, {1.0f, 0.95f, 0.85f}, 0.15},
                           {3926, {1.0f, 1.0f, 1.0f}, 0.6}},
                          {0, 3926}, "headsq-like");
}

/// Dense red at low values, dense blue at high ones: which end comes first decides the colour.
TransferFunction redToBlueTf() {
  return TransferFunction({{0, {1.0f, 0.0f, 0.0f}, 1.0}, {100, {0.0f, 0.0f, 1.0f}, 1.0}}, {0, 100}, "red to blue");
}

double maxAbsDifference(const glm::vec4& a, const glm::vec4& b) {
  double m = 0.0;
  for (int c = 0; c < 4; ++c) m = std::max(m, std::abs(double(a[c]) - double(b[c])));
  return m;
}

/// Largest difference over all entries between the table and the fine-step march of each segment.
double maxNodeError(const TransferFunction& tf, const PreintegrationTable& table) {
  double worst = 0.0;
  for (int i = 0; i < table.resolution(); ++i)
    for (int j = 0; j < table.resolution(); ++j) {
      const glm::vec4 fine =
          integrateSegment(tf, table.nodeValue(i), table.nodeValue(j), table.segmentVoxels(), kFineSteps);
      worst = std::max(worst, maxAbsDifference(table.entry(i, j), fine));
    }
  return worst;
}

}  // namespace

TEST_CASE("a constant transfer function's table is the closed form in every entry", "[preintegration]") {
  const glm::vec3 k{0.8f, 0.4f, 0.2f};
  constexpr double kTau = 0.3, kLength = 1.5;
  const TransferFunction tf({{50, k, kTau}}, {0, 100}, "constant");
  PreintegrationOptions options;
  options.resolution = 17;
  const PreintegrationTable table(tf, kLength, options);

  CHECK(table.tfBandwidth() == 0.0);
  CHECK(std::isinf(table.valueStep()));
  // v_g = 0: one sub-step per entry is exact.
  CHECK(table.integrationSteps() == std::size_t(17 * 17));
  const double alpha = 1.0 - std::exp(-kTau * kLength);
  for (int i = 0; i < table.resolution(); ++i)
    for (int j = 0; j < table.resolution(); ++j) {
      const glm::vec4 e = table.entry(i, j);
      CHECK(e.a == Approx(alpha).epsilon(kFloatStorage));
      for (int c = 0; c < 3; ++c) CHECK(e[c] == Approx(k[c] * alpha).epsilon(kFloatStorage));
    }
  // Lookups anywhere, including between nodes, see the same constant.
  CHECK(table(33.3f, 71.9f).a == Approx(alpha).epsilon(kFloatStorage));
}

TEST_CASE("the reference integral converges to the closed form for linear colour at constant extinction",
          "[preintegration]") {
  // C = integral_0^L k(x) tau exp(-tau x) dx with k linear in x from k0 to k1:
  // k0 (1 - e^{-tau L}) + (k1 - k0) / L * (1 - e^{-tau L} (1 + tau L)) / tau.
  constexpr double kTau = 0.7, kLength = 2.0;
  const TransferFunction tf({{0, {0.1f, 0.9f, 0.5f}, kTau}, {100, {0.9f, 0.2f, 0.5f}, kTau}}, {0, 100}, "ramp");
  const glm::vec4 r = integrateSegment(tf, 0.0, 100.0, kLength, kFineSteps);
  const double e = std::exp(-kTau * kLength);
  const double k0[3] = {0.1, 0.9, 0.5}, k1[3] = {0.9, 0.2, 0.5};
  // Colours are stored as float in the transfer function: their rounding (~3e-8) is the floor.
  constexpr double kClosedForm = 1e-6;
  for (int c = 0; c < 3; ++c) {
    const double expected = k0[c] * (1.0 - e) + (k1[c] - k0[c]) / kLength * (1.0 - e * (1.0 + kTau * kLength)) / kTau;
    CHECK(r[c] == Approx(expected).margin(kClosedForm));
  }
  CHECK(r.a == Approx(1.0 - e).margin(kClosedForm));
}

TEST_CASE("linear extinction with constant colour is exact with any number of sub-steps", "[preintegration]") {
  // The midpoint rule integrates a linear tau exactly, and with constant colour C = k (1 - T).
  const TransferFunction tf({{0, {0.5f, 0.25f, 1.0f}, 0.0}, {10, {0.5f, 0.25f, 1.0f}, 0.4}}, {0, 10}, "tau ramp");
  constexpr double kLength = 3.0;
  const double alpha = 1.0 - std::exp(-kLength * (0.04 + 0.36) / 2.0);  // from v = 1 to v = 9
  for (const int n : {1, 2, 7, 100}) {
    const glm::vec4 r = integrateSegment(tf, 1.0, 9.0, kLength, n);
    CHECK(r.a == Approx(alpha).epsilon(kFloatStorage));
    CHECK(r.b == Approx(alpha).epsilon(kFloatStorage));
    CHECK(r.g == Approx(0.25 * alpha).epsilon(kFloatStorage));
  }
}

TEST_CASE("every entry is the reference integral with the table's own sub-step count", "[preintegration]") {
  // Bit for bit: each entry depends on (i, j) alone, so threads and partitions cannot change it.
  const TransferFunction tf = toothTf();
  PreintegrationOptions options;
  options.resolution = 48;
  const PreintegrationTable table(tf, 1.0, options);
  const PreintegrationTable again(tf, 1.0, options);
  REQUIRE(table.valueStep() ==
          Approx(1.0 / (2.0 * options.oversampling * transferFunctionBandwidth(tf))).epsilon(1e-15));
  std::size_t steps = 0;
  bool allEqual = true;
  for (int i = 0; i < table.resolution(); ++i)
    for (int j = 0; j < table.resolution(); ++j) {
      const double front = table.nodeValue(i), back = table.nodeValue(j);
      const int n = table.subStepsFor(front, back);
      CHECK(n == std::max(1, int(std::ceil(std::abs(back - front) / table.valueStep()))));
      steps += std::size_t(n);
      const glm::vec4 e = table.entry(i, j);
      allEqual = allEqual && e == integrateSegment(tf, front, back, 1.0, n) && e == again.entry(i, j);
    }
  CHECK(allEqual);
  CHECK(table.integrationSteps() == steps);
  CHECK(table.nodeValue(0) == 0.0);
  CHECK(table.nodeValue(table.resolution() - 1) == 255.0);
}

TEST_CASE("table entries match a fine-step march of the same linear segment", "[preintegration]") {
  // q = 4 puts 8 midpoint samples in each bandwidth period of the function; the midpoint rule's
  // error is second order in dv, its constant set by the kinks of the piecewise-linear function
  // and growing with the optical depth of the segment. Tolerances: about 2x the worst entry
  // measured on this 40 x 40 table (3.3e-4 at L = 1, 1.3e-3 at L = 4).
  struct Case {
    double lengthVoxels, tolerance;
  };
  constexpr Case kCases[] = {{1.0, 7e-4}, {4.0, 2.5e-3}};
  const TransferFunction tf = toothTf();
  PreintegrationOptions options;
  options.resolution = 40;
  for (const Case& c : kCases) {
    const PreintegrationTable table(tf, c.lengthVoxels, options);
    const double worst = maxNodeError(tf, table);
    INFO("segment " << c.lengthVoxels << " voxels: worst entry differs by " << worst);
    CHECK(worst < c.tolerance);
  }
}

TEST_CASE("raising the oversampling shrinks the table's error at second order", "[preintegration]") {
  // The bandwidth-derived step (§4.2) is what controls the table's accuracy. From q = 2 to q = 8
  // dv shrinks 4x: a second-order rule gains 16x, a first-order one 4x. ceil() of the step counts
  // makes short segments ragged (measured 13x), so ask for 8x: clearly better than first order.
  constexpr double kMinGain = 8.0;
  const TransferFunction tf = toothTf();
  PreintegrationOptions options;
  options.resolution = 24;
  options.oversampling = 2.0;
  const double coarse = maxNodeError(tf, PreintegrationTable(tf, 4.0, options));
  options.oversampling = 8.0;
  const double fine = maxNodeError(tf, PreintegrationTable(tf, 4.0, options));
  INFO("errors at q = 2 and q = 8: " << coarse << ", " << fine);
  CHECK(coarse > kMinGain * fine);
}

TEST_CASE("between nodes the bilinear lookup stays close to a fine-step march", "[preintegration]") {
  // The lookup's error is the entries' integration error (3.3e-4 at L = 1, above) plus bilinear
  // interpolation's, which is second order in the node spacing h (1 value here) except along the
  // function's kinks, where the entries have kinks too and it is first order. Measured worst over
  // 2000 random pairs: 5.7e-4; the tolerance leaves ~2.5x.
  constexpr double kBilinearTolerance = 1.5e-3;
  const TransferFunction tf = toothTf();
  const PreintegrationTable table(tf, 1.0);
  std::mt19937 rng(20060901);
  std::uniform_real_distribution<float> value(0.0f, 255.0f);
  double worst = 0.0;
  for (int s = 0; s < 2000; ++s) {
    const float front = value(rng), back = value(rng);
    worst = std::max(worst, maxAbsDifference(table(front, back), integrateSegment(tf, front, back, 1.0, kFineSteps)));
  }
  INFO("worst lookup differs by " << worst);
  CHECK(worst < kBilinearTolerance);
  // At a node the lookup is the entry (the weights are 0 and 1 up to rounding of the index).
  CHECK(maxAbsDifference(table(float(table.nodeValue(100)), float(table.nodeValue(37))), table.entry(100, 37)) <
        kFloatStorage);
}

TEST_CASE("a segment with equal front and back values is the constant-segment formula", "[preintegration]") {
  const TransferFunction tf = toothTf();
  constexpr double kLength = 2.5;
  PreintegrationOptions options;
  options.resolution = 52;  // nodes every 5 values, on and off the function's points
  const PreintegrationTable table(tf, kLength, options);
  for (int k = 0; k < table.resolution(); ++k) {
    const double v = table.nodeValue(k);
    const TfSample s = tf(float(v));
    const double alpha = 1.0 - std::exp(-double(s.extinction) * kLength);
    CHECK(table.subStepsFor(v, v) == 1);
    const glm::vec4 e = table.entry(k, k);
    CHECK(e.a == Approx(alpha).margin(kFloatStorage));
    for (int c = 0; c < 3; ++c) CHECK(e[c] == Approx(s.color[c] * alpha).margin(kFloatStorage));
  }
}

TEST_CASE("reversing a segment keeps its opacity but changes its colour", "[preintegration]") {
  // The optical depth L * mean(tau) does not depend on the direction; what is emitted first is
  // attenuated least, so the colour does.
  const TransferFunction tf = redToBlueTf();
  PreintegrationOptions options;
  options.resolution = 21;
  const PreintegrationTable table(tf, 2.0, options);
  for (int i = 0; i < table.resolution(); ++i)
    for (int j = 0; j < table.resolution(); ++j)
      CHECK(table.entry(i, j).a == Approx(table.entry(j, i).a).margin(kFloatStorage));

  const glm::vec4 redFirst = table(0.0f, 100.0f), blueFirst = table(100.0f, 0.0f);
  // tau = 1 over 2 voxels: the front half's emission dominates by far (about 0.57 vs 0.30).
  constexpr double kClearlyDifferent = 0.2;
  CHECK(redFirst.r - blueFirst.r > kClearlyDifferent);
  CHECK(blueFirst.b - redFirst.b > kClearlyDifferent);
  CHECK(redFirst.r == Approx(blueFirst.b).epsilon(kFloatStorage));  // mirror images of each other
}

TEST_CASE("values outside the table's range clamp to its ends", "[preintegration]") {
  const TransferFunction tf = toothTf();
  PreintegrationOptions options;
  options.resolution = 32;
  const PreintegrationTable table(tf, 1.0, options);
  const int last = table.resolution() - 1;
  CHECK(table(-1000.0f, 1e9f) == table.entry(0, last));
  CHECK(table(300.0f, -5.0f) == table.entry(last, 0));
  CHECK(table(std::numeric_limits<float>::infinity(), 255.0f) == table.entry(last, last));
  CHECK(table(std::numeric_limits<float>::quiet_NaN(), 0.0f) == table.entry(0, 0));  // documented: NaN -> low end
  // The range is the domain widened to hold all points.
  const TransferFunction wide({{-10, {1, 1, 1}, 0.1}, {300, {1, 1, 1}, 0.2}}, {0, 255}, "wide");
  const PreintegrationTable wideTable(wide, 1.0, options);
  CHECK(wideTable.valueMin() == -10.0);
  CHECK(wideTable.valueMax() == 300.0);
}

TEST_CASE("invalid pre-integration arguments throw std::invalid_argument", "[preintegration]") {
  const TransferFunction tf = toothTf();
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  PreintegrationOptions small;
  small.resolution = 4;
  for (const double length : {0.0, -1.0, nan, inf})
    REQUIRE_THROWS_AS(PreintegrationTable(tf, length, small), std::invalid_argument);
  for (const int resolution : {-3, 0, 1, kMaxPreintegrationResolution + 1}) {
    PreintegrationOptions o;
    o.resolution = resolution;
    REQUIRE_THROWS_AS(PreintegrationTable(tf, 1.0, o), std::invalid_argument);
  }
  for (const double q : {0.0, -2.0, nan, inf}) {
    PreintegrationOptions o = small;
    o.oversampling = q;
    REQUIRE_THROWS_AS(PreintegrationTable(tf, 1.0, o), std::invalid_argument);
  }
  for (const double vg : {-0.1, nan, inf}) {
    PreintegrationOptions o = small;
    o.tfBandwidth = vg;
    REQUIRE_THROWS_AS(PreintegrationTable(tf, 1.0, o), std::invalid_argument);
  }
  const PreintegrationTable table(tf, 1.0, small);
  REQUIRE_THROWS_AS(table.entry(-1, 0), std::invalid_argument);
  REQUIRE_THROWS_AS(table.entry(0, 4), std::invalid_argument);
  REQUIRE_THROWS_AS(table.nodeValue(4), std::invalid_argument);
  REQUIRE_THROWS_AS(integrateSegment(tf, 0.0, 1.0, 1.0, 0), std::invalid_argument);
  REQUIRE_THROWS_AS(integrateSegment(tf, 0.0, 1.0, 0.0, 10), std::invalid_argument);
  REQUIRE_THROWS_AS(integrateSegment(tf, 0.0, 1.0, nan, 10), std::invalid_argument);
  REQUIRE_THROWS_AS(integrateSegment(tf, nan, 1.0, 1.0, 10), std::invalid_argument);
  REQUIRE_THROWS_AS(integrateSegment(tf, 0.0, inf, 1.0, 10), std::invalid_argument);
  try {
    PreintegrationTable(tf, -2.0, small);
  } catch (const std::invalid_argument& e) {
    CHECK(std::string(e.what()).find("segmentVoxels") != std::string::npos);
  }
}

TEST_CASE("the sub-step count is capped for a near-step transfer function", "[preintegration]") {
  // A v_g override far above anything a function over [0, 255] can have: dv = 1/(2*4*1000) would
  // ask for 2 million steps across the range.
  const TransferFunction tf = toothTf();
  PreintegrationOptions options;
  options.resolution = 2;
  options.tfBandwidth = 1000.0;
  const PreintegrationTable table(tf, 1.0, options);
  CHECK(table.subStepsFor(0.0, 255.0) == kMaxPreintegrationSubSteps);
  CHECK(table.integrationSteps() == std::size_t(2 + 2 * kMaxPreintegrationSubSteps));
}

TEST_CASE("build cost grows with the square of the resolution and with the value range", "[preintegration]") {
  // Not a pass/fail benchmark: it prints what the lead reports (paper §4.2: cost and memory grow
  // quadratically with the number of distinct values). The error column is the worst entry of a
  // 32 x 32 subgrid of nodes against the 10000-step march.
  std::string out =
      "pre-integration tables, L = 1 voxel, q = 4 (TBB default threads)\n"
      "tf            range  v_g       dv      res   memory       steps      steps/entry  seconds  "
      "worst error\n";
  for (const TransferFunction& tf : {toothTf(), headsqTf()}) {
    for (const int resolution : {64, 256, 1024}) {
      PreintegrationOptions options;
      options.resolution = resolution;
      const PreintegrationTable table(tf, 1.0, options);
      double worst = 0.0;
      for (int i = 0; i < resolution; i += resolution / 32)
        for (int j = 0; j < resolution; j += resolution / 32)
          worst = std::max(
              worst, maxAbsDifference(table.entry(i, j),
                                      integrateSegment(tf, table.nodeValue(i), table.nodeValue(j), 1.0, kFineSteps)));
      char line[200];
      std::snprintf(line, sizeof line, "%-12s  %5.0f  %.2e  %6.2f  %4d  %7.2f MiB  %9zu  %11.2f  %7.3f  %.1e\n",
                    tf.name().c_str(), table.valueMax() - table.valueMin(), table.tfBandwidth(), table.valueStep(),
                    resolution, double(table.memoryBytes()) / (1024.0 * 1024.0), table.integrationSteps(),
                    double(table.integrationSteps()) / (double(resolution) * resolution), table.buildSeconds(), worst);
      out += line;
      CHECK(table.memoryBytes() == std::size_t(resolution) * std::size_t(resolution) * sizeof(glm::vec4));
    }
  }
  std::cout << out << std::flush;
  WARN(out);
}
