#include <nyqvol/data/max_filter.h>
#include <nyqvol/data/sampler.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/nyquist.h>

#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>

using namespace nyqvol;

namespace {

/// The paper's SNR (§4.1): 10 log10(||x|| / ||x - y||) over all pixels and RGBA channels.
double paperSnr(const Image& truth, const Image& test) {
  double signal = 0.0, noise = 0.0;
  for (std::size_t i = 0; i < truth.pixels().size(); ++i)
    for (int c = 0; c < 4; ++c) {
      const double x = truth.pixels()[i][c], d = x - test.pixels()[i][c];
      signal += x * x;
      noise += d * d;
    }
  return 10.0 * std::log10(std::sqrt(signal) / std::sqrt(noise));
}

bool allFinite(const Image& image) {
  for (const glm::vec4& p : image.pixels())
    for (int c = 0; c < 4; ++c)
      if (!std::isfinite(p[c])) return false;
  return true;
}

TransferFunction smoothTf(double lo, double hi) {
  const double w = hi - lo;
  return TransferFunction({{lo + 0.2 * w, {0.2f, 0.4f, 1.0f}, 0.0},
                           {lo + 0.5 * w, {1.0f, 0.7f, 0.3f}, 0.15},
                           {lo + 0.8 * w, {1.0f, 1.0f, 1.0f}, 0.05}},
                          {lo, hi}, "smooth");
}

/// A nearly band-limited transfer function: a Gaussian bump of extinction and a smooth colour
/// ramp, tabulated finely enough that its kinks carry no visible energy.
TransferFunction gaussianTf(double centre, double width, double lo, double hi) {
  std::vector<TfPoint> points;
  constexpr int kPoints = 513;
  for (int i = 0; i < kPoints; ++i) {
    const double v = lo + (hi - lo) * i / (kPoints - 1);
    const double g = std::exp(-0.5 * std::pow((v - centre) / width, 2.0));
    const float t = float(i) / (kPoints - 1);
    points.push_back({v, {1.0f - 0.6f * t, 0.6f, 0.3f + 0.6f * t}, 0.2 * g});
  }
  return TransferFunction(points, {lo, hi}, "gaussian bump");
}

}  // namespace

TEST_CASE("the global step of a linear ramp is 1/(2 q v_g a) exactly", "[nyquist]") {
  constexpr float kSlope = 0.75f;  // exact in float, so central differences are exact too
  const Volume ramp = makeRamp({33, 5, 5}, {kSlope, 0.0f, 0.0f}, 2.0f);
  const RayCaster caster(ramp, smoothTf(0.0, 26.0));
  CHECK(caster.analysis().maxGradient() == double(kSlope));
  const double vg = caster.analysis().tfBandwidth();
  REQUIRE(vg > 0.0);
  for (const double q : {0.5, 1.0, 2.0, 4.0}) {
    RenderOptions options;
    options.step = GlobalNyquistStep{q};
    const auto r = caster.render(Camera::orthographic({-5, 2, 2}, {0, 2, 2}, {0, 1, 0}, 1.0), 1, 1, options);
    CHECK(r.stats.stepVoxels == 1.0 / (2.0 * q * vg * double(kSlope)));
    CHECK(r.stats.maxGradient == double(kSlope));
    CHECK(r.stats.tfBandwidth == vg);
  }
}

TEST_CASE("the step estimators follow eq. 13 and the Kraus bound", "[nyquist]") {
  CHECK(nyquistStep(0.02, 5.0, 2.0) == Approx(1.0 / (2.0 * 2.0 * 0.1)).epsilon(1e-15));
  CHECK(krausStep(0.02, 0.1, 1.0, 2.0) == Approx(1.0 / (2.0 * 2.0 * M_PI * 0.002)).epsilon(1e-15));
  // data of range R: g's frequency per unit of [0,1]-scaled data is v_g R
  CHECK(krausStep(0.02, 0.1, 255.0, 2.0) == Approx(1.0 / (2.0 * 2.0 * M_PI * 0.002 * 255.0)).epsilon(1e-15));
  CHECK(std::isinf(nyquistStep(0.0, 5.0, 2.0)));
  CHECK(std::isinf(nyquistStep(0.02, 0.0, 2.0)));
  CHECK(std::isinf(krausStep(0.0, 0.3, 1.0, 2.0)));
  CHECK_THROWS_AS(nyquistStep(0.02, 5.0, 0.0), std::invalid_argument);
  CHECK_THROWS_AS(nyquistStep(-1.0, 5.0, 2.0), std::invalid_argument);
  CHECK_THROWS_AS(nyquistStep(0.02, std::nan(""), 2.0), std::invalid_argument);
}

TEST_CASE("the adaptive step stays within [min step, W] for any gradient", "[nyquist]") {
  for (const double window : {1.0, 4.0, 17.0})
    for (const double m : {0.0, 1e-30, 1e-3, 0.5, 3.0, 1e6, 1e20, 1e300, std::numeric_limits<double>::infinity()}) {
      const double s = adaptiveStep(0.01, m, 2.0, 0.01, window);
      INFO("W " << window << " m " << m);
      CHECK(s >= 0.01);
      CHECK(s <= window);
    }
  CHECK(adaptiveStep(0.01, 0.0, 2.0, 0.01, 4.0) == 4.0);    // m = 0 gives W
  CHECK(adaptiveStep(0.0, 7.0, 2.0, 0.01, 4.0) == 4.0);     // v_g = 0 gives W
  CHECK(adaptiveStep(0.01, 1e20, 2.0, 0.01, 4.0) == 0.01);  // huge gradient gives the minimum
}

TEST_CASE("two cell-max lookups bound max|f'| over every adaptive step on random fields", "[nyquist]") {
  std::mt19937 rng(11);
  const glm::ivec3 dims(13, 11, 9);
  std::vector<float> values(std::size_t(dims.x) * dims.y * dims.z);
  std::uniform_real_distribution<float> u(0.0f, 100.0f);
  for (float& v : values) v = u(rng);
  const Volume volume = makeDenseVolume(dims, values, "random");
  const auto gradient = gradientMagnitudeGrid(volume);
  const auto gacc = gradient->getConstAccessor();
  const glm::ivec3 lo(0), hi = dims - 1;
  const openvdb::CoordBBox box(openvdb::Coord(0), openvdb::Coord(hi.x, hi.y, hi.z));
  std::uniform_real_distribution<double> ux(0.0, hi.x), uy(0.0, hi.y), uz(0.0, hi.z), ud(-1.0, 1.0);
  for (const int window : {1, 2, 3, 4, 6}) {
    const auto filtered = maxFilter(*gradient, box, adaptiveFilterWindow(window));
    const CellMaxSampler lookup(*filtered, lo, hi);
    for (int trial = 0; trial < 300; ++trial) {
      const glm::dvec3 p(ux(rng), uy(rng), uz(rng));
      glm::dvec3 d(ud(rng), ud(rng), ud(rng));
      if (glm::length(d) < 1e-3) continue;
      d = glm::normalize(d);
      const auto span = clipRayToBox(p, d, glm::dvec3(lo), glm::dvec3(hi));
      REQUIRE(span);
      // The march's rule, with a tf bandwidth that makes steps of all lengths up to W.
      const double vg = 1.0 / (2.0 * 2.0 * 100.0) * std::exp(ud(rng) * 3.0);
      const double guess = adaptiveStep(vg, lookup.cellMax(p), 2.0, 0.01, window);
      const double m = lookup.cellMax(p + d * (0.5 * std::min(guess, span->second)));
      const double s = std::min({guess, adaptiveStep(vg, m, 2.0, 0.01, window), span->second});
      // Brute force: every voxel of every cell the segment [p, p + s d] passes through.
      float truth = 0.0f;
      constexpr int kProbes = 4000;
      for (int k = 0; k <= kProbes; ++k) {
        const glm::dvec3 q = p + d * (s * k / kProbes);
        glm::ivec3 c0;
        for (int a = 0; a < 3; ++a) c0[a] = std::clamp(int(std::floor(q[a])), lo[a], std::max(hi[a] - 1, lo[a]));
        for (int corner = 0; corner < 8; ++corner) {
          const openvdb::Coord c(std::min(c0.x + (corner & 1), hi.x), std::min(c0.y + ((corner >> 1) & 1), hi.y),
                                 std::min(c0.z + ((corner >> 2) & 1), hi.z));
          truth = std::max(truth, gacc.getValue(c));
        }
      }
      INFO("W " << window << " trial " << trial << " step " << s);
      REQUIRE(double(truth) <= m);
    }
  }
}

TEST_CASE("adaptive sampling needs 3x fewer samples than global Nyquist where only a small region is steep",
          "[nyquist]") {
  // Smooth everywhere (a gentle wave around 20, max|f'| ~ 0.07) except one thin steep front
  // (a tanh step from 20 to 60 over ~2 voxels, max|f'| ~ 15) that every ray crosses.
  // Measured, not tuned away: the relation holds while the smooth part is smooth enough that
  // steps of W = 4 integrate it to ~1e-4 (the paper's SNR is 10 log10 of a norm ratio, so 44 dB
  // is a relative error of 4e-5). With a wave amplitude of 1 (instead of 0.5) adaptive is 1.9 dB
  // below global, with 3 it is 7.3 dB below (36.8 vs 44.1), at 4.4x fewer samples in each case.
  constexpr double kWaveAmplitude = 0.5;
  const glm::ivec3 dims(24, 24, 64);
  std::vector<float> values(std::size_t(dims.x) * dims.y * dims.z);
  std::size_t i = 0;
  for (int z = 0; z < dims.z; ++z)
    for (int y = 0; y < dims.y; ++y)
      for (int x = 0; x < dims.x; ++x)
        values[i++] = float(20.0 + kWaveAmplitude * std::sin(2.0 * M_PI * (x + 0.7 * z) / 48.0) +
                            20.0 * (1.0 + std::tanh((z - 40.0) / 1.0)));
  const Volume volume = makeDenseVolume(dims, values, "front");
  // A band-limited g, as the theory assumes. (With a piecewise-linear g the kinks make the
  // midpoint rule's error grow with the step squared, not with the criterion: docs/sampling.md.)
  const RayCaster caster(volume, gaussianTf(30.0, 8.0, 0.0, 70.0));
  const Camera camera = Camera::orthographic({11.5, 11.5, -40.0}, {13.0, 12.5, 32.0}, {0, 1, 0}, 20.0);
  // The paper's rule on the reference integrator (the §4.1 max filter around each segment).
  RenderOptions truth;
  truth.step = UniformStep{1.0 / 16.0};
  truth.engine.integrator = Integrator::Reference;
  RenderOptions global;
  global.step = GlobalNyquistStep{2.0};
  global.engine.integrator = Integrator::Reference;
  RenderOptions adaptive;
  adaptive.step = AdaptiveStep{2.0, 4, kDefaultMinStepVoxels, AdaptiveBound::Paper};
  adaptive.engine.integrator = Integrator::Reference;
  constexpr int kSize = 32;
  const auto t = caster.render(camera, kSize, kSize, truth);
  const auto g = caster.render(camera, kSize, kSize, global);
  const auto a = caster.render(camera, kSize, kSize, adaptive);
  const double snrGlobal = paperSnr(t.image, g.image), snrAdaptive = paperSnr(t.image, a.image);
  INFO("global: step " << g.stats.stepVoxels << ", " << g.stats.samples << " samples, SNR " << snrGlobal);
  INFO("adaptive: mean step " << a.stats.meanStepVoxels << ", " << a.stats.samples << " samples, SNR " << snrAdaptive);
  CHECK(double(g.stats.samples) >= 3.0 * double(a.stats.samples));
  CHECK(snrAdaptive >= snrGlobal - 1.0);
  // The fast path bounds m per 8-voxel macro-cell (one voxel of margin) rather than around each
  // segment: a coarser bound, so more samples where the steep region is narrow. Measured here:
  // 2.86x fewer than global at the same SNR; the claim it keeps is 2.5x.
  adaptive.engine.integrator = Integrator::Fast;
  const auto f = caster.render(camera, kSize, kSize, adaptive);
  const double snrFast = paperSnr(t.image, f.image);
  INFO("fast adaptive: mean step " << f.stats.meanStepVoxels << ", " << f.stats.samples << " samples, SNR " << snrFast);
  CHECK(f.stats.integrator == "fast");
  CHECK(double(g.stats.samples) >= 2.5 * double(f.stats.samples));
  CHECK(snrFast >= snrGlobal - 1.0);
  CHECK(a.stats.smallestStepVoxels >= 0.01);
  CHECK(a.stats.meanStepVoxels <= 4.0);
  // The composite bound (the default) also samples f's own band where g varies: measured 2.34x
  // fewer samples than global, 0.9 dB below it.
  adaptive.step = AdaptiveStep{2.0, 4};
  const auto c = caster.render(camera, kSize, kSize, adaptive);
  const double snrComposite = paperSnr(t.image, c.image);
  INFO("composite: mean step " << c.stats.meanStepVoxels << ", " << c.stats.samples << " samples, SNR "
                               << snrComposite);
  CHECK(c.stats.adaptiveBound == "composite");
  CHECK(double(g.stats.samples) >= 2.0 * double(c.stats.samples));
  CHECK(snrComposite >= snrGlobal - 1.0);
}

TEST_CASE("degenerate inputs give finite images in every mode", "[nyquist]") {
  const Camera camera = Camera::orbit({0, 0, 0}, {9, 9, 9}, 30.0, 20.0, 1.0);
  const std::vector<StepPolicy> policies = {UniformStep{0.5}, GlobalNyquistStep{}, KrausStep{}, AdaptiveStep{2.0, 1},
                                            AdaptiveStep{2.0, 4}};
  SECTION("a constant volume (max|f'| = 0)") {
    const RayCaster caster(makeConstant({10, 10, 10}, 50.0f), smoothTf(0.0, 100.0));
    CHECK(caster.analysis().maxGradient() == 0.0);
    for (const auto& p : policies) {
      RenderOptions o;
      o.step = p;
      const auto r = caster.render(camera, 8, 8, o);
      CHECK(allFinite(r.image));
      CHECK(r.stats.samples > 0);
    }
  }
  SECTION("a constant transfer function (v_g = 0)") {
    const RayCaster caster(makeMarschnerLobb(10), TransferFunction({{0.0, {1, 1, 1}, 0.1}}, {0.0, 1.0}, "c"));
    CHECK(caster.analysis().tfBandwidth() == 0.0);
    for (const auto& p : policies) {
      RenderOptions o;
      o.step = p;
      const auto r = caster.render(camera, 8, 8, o);
      CHECK(allFinite(r.image));
    }
  }
  SECTION("huge gradients (1e20 per voxel)") {
    const RayCaster caster(makeRamp({10, 10, 10}, {1e20f, 0.0f, 0.0f}, 0.0f), smoothTf(0.0, 1e21));
    for (const auto& p : policies) {
      RenderOptions o;
      o.step = p;
      const auto r = caster.render(camera, 4, 4, o);
      CHECK(allFinite(r.image));
      if (!std::holds_alternative<UniformStep>(p) && !std::holds_alternative<KrausStep>(p))
        CHECK(r.stats.smallestStepVoxels >= 0.01);
    }
  }
}

TEST_CASE("jitter is seeded from the pixel: identical across thread counts, different from no jitter", "[nyquist]") {
  const RayCaster caster(makeMarschnerLobb(24), smoothTf(0.0, 1.0));
  const Camera camera = Camera::orbit({0, 0, 0}, {23, 23, 23}, 30.0, 20.0, 1.0);
  for (const StepPolicy& p : std::vector<StepPolicy>{UniformStep{0.7}, AdaptiveStep{2.0, 4}}) {
    RenderOptions o;
    o.step = p;
    o.jitter = true;
    o.execution.threads = 1;
    const auto serial = caster.render(camera, 24, 24, o);
    o.execution.threads = 4;
    CHECK(caster.render(camera, 24, 24, o).image == serial.image);
    o.jitter = false;
    CHECK(caster.render(camera, 24, 24, o).image != serial.image);
  }
}
