#include <nyqvol/data/volume.h>
#include <nyqvol/theory/local_bandwidth.h>
#include <nyqvol/theory/nyquist.h>
#include <nyqvol/theory/spectrum.h>

#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

using namespace nyqvol;

namespace {

TfPoint point(double value, double extinction, glm::vec3 color = glm::vec3(1.0f)) { return {value, color, extinction}; }

/// Zero below 100, a ramp up to 200, constant above.
TransferFunction ramp() {
  return TransferFunction({point(0, 0), point(100, 0), point(200, 1), point(255, 1)}, {0, 255}, "ramp");
}

/// A narrow tent of extinction (8 values wide at the base) at 128; zero elsewhere.
TransferFunction peak() {
  return TransferFunction({point(0, 0), point(124, 0), point(128, 1), point(132, 0), point(255, 0)}, {0, 255}, "peak");
}

}  // namespace

TEST_CASE("v_g over an interval is 0 inside a linear piece and positive across a kink", "[local_bandwidth]") {
  const RangeBandwidth table(ramp());
  CHECK(table.lo() == 0.0);
  CHECK(table.hi() == 255.0);
  // Inside the ramp (bins from about 101 to 199): linear, nothing beyond f's own band.
  CHECK(table.over(120.0, 130.0) == 0.0);
  CHECK(table.over(120.0, 140.0) == 0.0);
  // Where tau is 0 throughout: linear too (and constant). The window is the narrowest that holds
  // the interval (here bins 0..63), so the kink at 100 stays out of it.
  CHECK(table.over(10.0, 40.0) == 0.0);
  // A wider interval takes a window of 128 bins, which reaches the kink: the answer is a bound
  // over a neighbourhood, never below the interval's own content.
  CHECK(table.over(10.0, 60.0) > 0.0);
  // Across the kink at 100: a V after the chord, of width about the window's.
  const double kink = table.over(95.0, 105.0);
  CHECK(kink > 0.0);
  // A narrower interval around the kink gives a narrower window and a higher frequency.
  CHECK(table.over(99.0, 101.0) > kink);
  // The whole range: the table's largest window.
  CHECK(table.over(0.0, 255.0) == table.maxBandwidth());
  // Beyond the points g is constant.
  CHECK(table.over(300.0, 400.0) == 0.0);
  CHECK(table.over(-50.0, -10.0) == 0.0);
  // Order of the ends does not matter.
  CHECK(table.over(105.0, 95.0) == kink);
}

TEST_CASE("v_g over an interval holding a narrow peak is about the function's global v_g", "[local_bandwidth]") {
  const TransferFunction tf = peak();
  const RangeBandwidth table(tf);
  const double global = transferFunctionBandwidth(tf);
  const double local = table.over(100.0, 160.0);
  INFO("global " << global << " local " << local);
  // The window holds the whole tent and zeros around it: the tent's spectrum, as globally; the
  // finite window and its sampling move the 99% point by a little.
  CHECK(local == Approx(global).epsilon(0.25));
  // Far from the peak tau is 0: nothing (windows of 64 bins, clear of the peak).
  CHECK(table.over(10.0, 40.0) == 0.0);
  CHECK(table.over(200.0, 240.0) == 0.0);
}

TEST_CASE("constantOver is exact for piecewise-linear functions", "[local_bandwidth]") {
  const RangeBandwidth r(ramp());
  CHECK(r.constantOver(0.0, 100.0));     // tau 0 throughout
  CHECK(r.constantOver(200.0, 255.0));   // tau 1, white
  CHECK(r.constantOver(210.0, 1000.0));  // beyond the last point
  CHECK_FALSE(r.constantOver(99.0, 101.0));
  CHECK_FALSE(r.constantOver(150.0, 150.5));
  CHECK(r.constantOver(150.0, 150.0));  // one value
  CHECK_FALSE(r.constantOver(std::numeric_limits<double>::quiet_NaN(), 1.0));

  // tau 0 with a colour that changes: the integrand is 0, constant.
  const TransferFunction colours({point(0, 0, {1, 0, 0}), point(100, 0, {0, 0, 1}), point(200, 1, {0, 0, 1})}, {0, 255},
                                 "colours");
  const RangeBandwidth c(colours);
  CHECK(c.constantOver(0.0, 100.0));
  CHECK_FALSE(c.constantOver(0.0, 100.5));

  // A step (two points at one value) inside the interval: the left side counts.
  const TransferFunction step({point(0, 1), point(50, 1), point(100, 1), point(100, 2), point(255, 2)}, {0, 255},
                              "step");
  const RangeBandwidth s(step);
  CHECK(s.constantOver(0.0, 99.0));
  CHECK_FALSE(s.constantOver(90.0, 110.0));
  CHECK(s.constantOver(100.0, 200.0));
  // A peak that returns to the same value at both ends is not constant.
  const RangeBandwidth p(peak());
  CHECK_FALSE(p.constantOver(100.0, 160.0));
  CHECK(p.constantOver(140.0, 255.0));
}

TEST_CASE("RangeBandwidth rejects bad options", "[local_bandwidth]") {
  RangeBandwidthOptions o;
  o.bins = 100;  // not a power of two
  CHECK_THROWS_AS(RangeBandwidth(ramp(), o), std::invalid_argument);
  o = {};
  o.energyFraction = 1.0;
  CHECK_THROWS_AS(RangeBandwidth(ramp(), o), std::invalid_argument);
  o = {};
  o.samplesPerBin = 2;
  CHECK_THROWS_AS(RangeBandwidth(ramp(), o), std::invalid_argument);
}

TEST_CASE("the composite step takes the larger of the data's band and v_g(I) m", "[nyquist]") {
  const double inf = std::numeric_limits<double>::infinity();
  // Constant over the range: one exact segment.
  CHECK(compositeStep(0.3, 5.0, 10.0, true, 2.0, 0.01, 4.0) == inf);
  CHECK(compositeFrequency(0.3, 5.0, 10.0, true) == 0.0);
  // Linear over the range (v_g(I) = 0): f's own band, 1 / (2 q v_f).
  CHECK(compositeFrequency(0.25, 0.0, 10.0, false) == 0.25);
  CHECK(compositeStep(0.25, 0.0, 10.0, false, 1.0, 0.01, 4.0) == Approx(2.0));
  // A kink or peak: v_g(I) m when it is larger (eq. 13 with the local v_g).
  CHECK(compositeFrequency(0.1, 0.05, 10.0, false) == Approx(0.5));
  CHECK(compositeStep(0.1, 0.05, 10.0, false, 2.0, 0.01, 4.0) == Approx(0.5));
  // Clamped to [min step, W]; W where nothing varies at all.
  CHECK(compositeStep(0.0, 0.0, 0.0, false, 2.0, 0.01, 4.0) == 4.0);
  CHECK(compositeStep(0.01, 0.0, 0.0, false, 2.0, 0.01, 4.0) == 4.0);
  CHECK(compositeStep(0.1, 1e6, 1e6, false, 2.0, 0.01, 4.0) == 0.01);
  CHECK_THROWS_AS(compositeStep(-0.1, 0.0, 0.0, false, 2.0, 0.01, 4.0), std::invalid_argument);
  CHECK_THROWS_AS(compositeStep(0.1, std::nan(""), 0.0, false, 2.0, 0.01, 4.0), std::invalid_argument);
  CHECK_THROWS_AS(compositeStep(0.1, 0.0, 0.0, false, 0.0, 0.01, 4.0), std::invalid_argument);
}

// --- The composite bound against measured spectra of h = g(f) ---------------------------------

namespace {

constexpr double kCellVoxels = 8.0;  // the renderer's macro-cell length, voxels

/// The composite bound along a sampled profile, as the renderer reads it per macro-cell: per run
/// of 8 voxels, I = f's range over the run widened by a voxel each side (the cell's trilinear
/// footprint), m = max|f'| there; the largest compositeFrequency() over the runs.
double compositeAlong(const SampledSignal& f, const RangeBandwidth& table, double vf) {
  const std::size_t n = f.values.size();
  const std::size_t run = std::size_t(std::lround(kCellVoxels / f.spacing));
  const std::size_t margin = std::size_t(std::lround(1.0 / f.spacing));
  double bound = 0.0;
  for (std::size_t start = 0; start < n; start += run) {
    const std::size_t lo = start > margin ? start - margin : 0, hi = std::min(n, start + run + margin);
    double vmin = f.values[lo], vmax = vmin, m = 0.0;
    for (std::size_t i = lo; i < hi; ++i) {
      vmin = std::min(vmin, f.values[i]);
      vmax = std::max(vmax, f.values[i]);
      m = std::max(m, std::abs(f.slopes[i]));
    }
    const bool constant = table.constantOver(vmin, vmax);
    bound = std::max(bound, compositeFrequency(vf, constant ? 0.0 : table.over(vmin, vmax), m, constant));
  }
  return bound;
}

/// For each integrand channel of tf: h = g(f)'s share of non-DC energy above the composite bound.
/// Channels where h is constant along the profile are left out.
std::vector<double> energiesAbove(const SampledSignal& f, const TransferFunction& tf, double vf, double& bound) {
  const RangeBandwidth table(tf);
  bound = compositeAlong(f, table, vf);
  std::vector<double> above;
  for (TfChannel channel :
       {TfChannel::Extinction, TfChannel::EmissionRed, TfChannel::EmissionGreen, TfChannel::EmissionBlue}) {
    std::vector<double> h(f.values.size());
    for (std::size_t i = 0; i < h.size(); ++i) h[i] = evaluateCurve(TfCurve{tf, channel}, f.values[i]);
    const PowerSpectrum p = powerSpectrum(h, f.spacing, f.boundary);
    double energy = 0.0;
    for (std::size_t k = 1; k < p.power.size(); ++k) energy += p.power[k];
    if (!(energy > 1e-20 * std::max(p.meanSquare, 1e-300))) continue;
    above.push_back(energyAbove(p, bound));
  }
  return above;
}

/// 99%: the fraction v_f and v_g are measured at; the bound is stated for the same fraction.
constexpr double kAllowedAbove = 1.0 - kDefaultEnergyFraction;

std::vector<std::string> families(const std::string& preset) { return {preset, preset + "_sharp", preset + "_banded"}; }

TransferFunction preset(const std::string& name) {
  return TransferFunction::load(std::string(NYQVOL_TEST_DATA_DIR) + "/tf/" + name + ".json");
}

void checkProfile(const SampledSignal& f, const std::string& what, const std::string& presetName, double vf) {
  for (const std::string& name : families(presetName)) {
    double bound = 0.0;
    const std::vector<double> above = energiesAbove(f, preset(name), vf, bound);
    for (double e : above) {
      INFO(what << ", " << name << ": composite bound " << bound << " cycles/voxel, h's energy above it " << e);
      CHECK(e <= kAllowedAbove);
    }
  }
}

}  // namespace

TEST_CASE("sampled at the composite bound, h keeps 99% of its energy on synthetic profiles", "[local_bandwidth]") {
  // Sinusoid mixtures with a noise floor (20 small terms up to 0.45 cycles per voxel), in the
  // tooth presets' value range.
  AnalyticSignal mixture;
  mixture.offset = 150.0;
  mixture.sinusoids = {{60.0, 0.02, 0.3}, {20.0, 0.07, 1.1}};
  for (int k = 0; k < 20; ++k) mixture.sinusoids.push_back({1.5, 0.1 + 0.0175 * k, 0.7 * k});
  const SampledSignal fm = sampleSignal(mixture, 0.0, 256.0, 4097, Boundary::Windowed);
  checkProfile(fm, "sinusoid mixture", "tooth", signalBandwidth(fm.values, fm.spacing, fm.boundary, 0.99));

  // Gaussian blobs on a background.
  AnalyticSignal blobs;
  blobs.offset = 80.0;
  blobs.gaussians = {{140.0, 40.0, 6.0}, {90.0, 100.0, 10.0}, {160.0, 170.0, 3.0}, {60.0, 210.0, 8.0}};
  const SampledSignal fb = sampleSignal(blobs, 0.0, 256.0, 4097, Boundary::Windowed);
  checkProfile(fb, "Gaussian blobs", "hipip", signalBandwidth(fb.values, fb.spacing, fb.boundary, 0.99));

  // Marschner–Lobb, through the centre and along a diagonal.
  const Volume ml = makeMarschnerLobb(41);
  const double vf = dataBandwidth(ml);
  checkProfile(sampleRayProfile(ml, {-1.0, 20.0, 20.0}, {1.0, 0.0, 0.0}, 1.0 / 16.0).signal, "Marschner-Lobb x",
               "marschner_lobb", vf);
  checkProfile(sampleRayProfile(ml, {0.0, 0.0, 0.0}, {1.0, 1.0, 1.0}, 1.0 / 16.0).signal, "Marschner-Lobb diagonal",
               "marschner_lobb", vf);
}

TEST_CASE("sampled at the composite bound, h keeps 99% of its energy on rays through every bundled volume",
          "[local_bandwidth]") {
  struct Case {
    std::string file, preset;
  };
  for (const Case& c : {Case{"tooth_103x94x161_uint8.raw", "tooth"}, Case{"hipip_64x64x64_uint8.raw", "hipip"},
                        Case{"neghip_64x64x64_uint8.raw", "neghip"}, Case{"nucleon_41x41x41_uint8.raw", "nucleon"},
                        Case{"headsq.nhdr", "headsq"}, Case{"wdas_cloud_sixteenth.vdb", "wdas_cloud"}}) {
    const Volume v = loadVolume(std::string(NYQVOL_TEST_DATA_DIR) + "/" + c.file);
    const double vf = dataBandwidth(v);
    const glm::dvec3 lo = glm::dvec3(v.indexMin()), hi = glm::dvec3(v.indexMin() + v.dims() - 1);
    const glm::dvec3 centre = 0.5 * (lo + hi);
    // Along x through the centre, and along the box diagonal.
    checkProfile(sampleRayProfile(v, {lo.x - 1.0, centre.y, centre.z}, {1.0, 0.0, 0.0}, 1.0 / 16.0).signal,
                 c.file + " x", c.preset, vf);
    checkProfile(sampleRayProfile(v, lo - 0.5, hi - lo, 1.0 / 16.0).signal, c.file + " diagonal", c.preset, vf);
  }
}

TEST_CASE("without its v_g(I) m term the composite bound misses a sharp transfer function's energy",
          "[local_bandwidth]") {
  // The control for the two tests above: f's own band alone leaves much of h above it.
  const Volume v = loadVolume(std::string(NYQVOL_TEST_DATA_DIR) + "/tooth_103x94x161_uint8.raw");
  const SampledSignal f = sampleRayProfile(v, {-1.0, 47.0, 110.0}, {1.0, 0.0, 0.0}, 1.0 / 16.0).signal;
  const double vf = dataBandwidth(v);
  std::vector<double> h(f.values.size());
  const TransferFunction tf = preset("tooth_sharp");
  for (std::size_t i = 0; i < h.size(); ++i) h[i] = evaluateCurve(TfCurve{tf, TfChannel::Extinction}, f.values[i]);
  const PowerSpectrum p = powerSpectrum(h, f.spacing, f.boundary);
  double bound = 0.0;
  energiesAbove(f, tf, vf, bound);
  INFO("v_f " << vf << " composite " << bound);
  CHECK(energyAbove(p, vf) > 10.0 * kAllowedAbove);
  CHECK(energyAbove(p, bound) <= kAllowedAbove);
  CHECK(bound > 5.0 * vf);
}
