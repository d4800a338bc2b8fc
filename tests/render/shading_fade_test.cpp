// The shading fade's threshold (docs/shading.md): from the volume's noise by default
// (VolumeAnalysis::noiseSigma(), noiseGradientThreshold()), so that a smooth field is lit as
// Lambert says, or as ShadingOptions::gradientThreshold or the transfer function's
// "gradient_threshold" sets it.
#include <nyqvol/core/io.h>
#include <nyqvol/data/sampler.h>
#include <nyqvol/output/stats_json.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/render/shading.h>
#include <nyqvol/render/volume_analysis.h>

#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

using namespace nyqvol;

namespace {

constexpr int kN = 64;
const glm::dvec3 kCentre(31.5);
/// The shell's radius, and |grad f| per voxel as a fraction of the data range.
constexpr double kRadius = 20.0;
constexpr double kSlope = 0.016;

std::size_t at(int x, int y, int z) { return (std::size_t(z) * kN + std::size_t(y)) * kN + std::size_t(x); }

/// A smooth radial field, f = kSlope |x - c| (1.6% of the range per voxel, as simulation data
/// often are), voxel (0, 0, 0) raised to make the range exactly 1 (it lies in no interior voxel's
/// stencil and far from the shell).
Volume radialField() {
  std::vector<float> v(std::size_t(kN) * kN * kN);
  for (int z = 0; z < kN; ++z)
    for (int y = 0; y < kN; ++y)
      for (int x = 0; x < kN; ++x) v[at(x, y, z)] = float(kSlope * glm::length(glm::dvec3(x, y, z) - kCentre));
  v[at(0, 0, 0)] = float(kSlope * glm::length(glm::dvec3(0.5)) + 1.0);
  return makeDenseVolume({kN, kN, kN}, v, "radial");
}

/// A thin opaque white shell around |x - c| = kRadius (to kRadius + 0.5 on its outer side).
TransferFunction shell() {
  const double v = kSlope * kRadius, w = 0.5 * kSlope;
  return TransferFunction({{0.0, {1, 1, 1}, 0.0},
                           {v - w, {1, 1, 1}, 0.0},
                           {v, {1, 1, 1}, 20.0},
                           {v + w, {1, 1, 1}, 0.0},
                           {2.0, {1, 1, 1}, 0.0}},
                          {0.0, 2.0}, "shell");
}
/// Where the shell's opacity gathers: the middle of its outer half.
constexpr double kSurface = kRadius + 0.25;

/// Diffuse only under a headlight: the shaded colour over the unshaded one is |n.l|.
RenderOptions diffuseOptions(Integrator integrator) {
  RenderOptions o;
  o.step = UniformStep{0.05};
  o.engine.integrator = integrator;
  o.shading.enabled = true;
  o.shading.material = Material{0.0, 1.0, 0.0, 10.0};
  o.earlyExitThreshold = 0.0;
  return o;
}

/// Orthographic along -z, kPixels across at half a voxel each: pixel kMiddle + 2 rho looks at
/// distance rho from the centre.
constexpr int kPixels = 97, kMiddle = 48;
Camera frontCamera() { return Camera::orthographic(kCentre + glm::dvec3(0, 0, 80), kCentre, {0, 1, 0}, 0.5 * kPixels); }

/// The shaded red over the unshaded red at distance rho from the centre, per image.
double litFraction(const Image& shaded, const Image& unshaded, double rho) {
  const int col = kMiddle + int(std::lround(2.0 * rho));
  REQUIRE(unshaded.at(col, kMiddle).a > 0.9f);
  return double(shaded.at(col, kMiddle).r) / double(unshaded.at(col, kMiddle).r);
}

/// White noise of sigma around 100 on a gentle ramp (which the estimate does not see).
Volume whiteNoise(double sigma, bool rounded) {
  std::mt19937 random(7);
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<float> v(std::size_t(kN) * kN * kN);
  for (int z = 0; z < kN; ++z)
    for (int y = 0; y < kN; ++y)
      for (int x = 0; x < kN; ++x) {
        const double f = 100.0 + 0.5 * x + noise(random);
        v[at(x, y, z)] = float(rounded ? std::round(f) : f);
      }
  return makeDenseVolume({kN, kN, kN}, v, "noise");
}

double shadingThresholdOf(const RayCaster& caster, const RenderOptions& options) {
  return caster.render(frontCamera(), 8, 8, options).stats.shadingThreshold;
}

}  // namespace

TEST_CASE("a smooth radial shell is lit as Lambert says at 0, 0.5, 0.6 and 0.8 of its radius", "[shading_fade]") {
  const RayCaster caster(radialField(), shell());
  for (Integrator integrator : {Integrator::Fast, Integrator::Reference}) {
    RenderOptions o = diffuseOptions(integrator);
    const auto shaded = caster.render(frontCamera(), kPixels, kPixels, o);
    o.shading.enabled = false;
    const auto unshaded = caster.render(frontCamera(), kPixels, kPixels, o);
    REQUIRE(shaded.stats.shaded);
    // The threshold from the noise lies far below the field's gradient: no fade on the shell.
    CHECK(shaded.stats.shadingThreshold < 0.1 * kSlope);
    for (double fraction : {0.0, 0.5, 0.6, 0.8}) {
      const double rho = fraction * kRadius;
      const double lambert = std::sqrt(1.0 - (rho / kSurface) * (rho / kSurface));
      const double lit = litFraction(shaded.image, unshaded.image, rho);
      INFO("integrator " << int(integrator) << " at " << fraction << " of the radius: " << lit << ", Lambert "
                         << lambert);
      CHECK(lit == Approx(lambert).epsilon(0.02));
    }
  }
}

TEST_CASE("the noise estimate of white noise is its sigma within 10 percent", "[shading_fade]") {
  for (double sigma : {0.5, 3.0, 20.0}) {
    INFO("sigma " << sigma);
    const VolumeAnalysis analysis(whiteNoise(sigma, false), shell());
    CHECK(analysis.noiseSigma() == Approx(sigma).epsilon(0.1));
  }
  // Integer storage: the noise and the rounding, each of sigma^2 and 1/12.
  const VolumeAnalysis rounded(whiteNoise(3.0, true), shell());
  REQUIRE(rounded.denseStorage() == VoxelStorage::UInt8);
  CHECK(rounded.noiseSigma() == Approx(std::sqrt(9.0 + 1.0 / 12.0)).epsilon(0.1));
}

TEST_CASE("the noise estimate of a smooth field is about 0 and at most the rounding of integer storage",
          "[shading_fade]") {
  const VolumeAnalysis smooth(radialField(), shell());
  // Only the curvature is left (r = -lap f / 6 = -kSlope / (3 |x - c|)): a few percent of the
  // gradient at most.
  CHECK(smooth.noiseSigma() < 0.05 * kSlope);
  CHECK(noiseGradientThreshold(smooth.noiseSigma()) < 0.1 * kSlope);
  // The same field stored as integers 0 to 250: the rounding alone, about 1 / sqrt(12).
  std::vector<float> v(std::size_t(kN) * kN * kN);
  for (int z = 0; z < kN; ++z)
    for (int y = 0; y < kN; ++y)
      for (int x = 0; x < kN; ++x) v[at(x, y, z)] = float(std::round(4.0 * glm::length(glm::dvec3(x, y, z) - kCentre)));
  const VolumeAnalysis integer(makeDenseVolume({kN, kN, kN}, v, "radial8"), shell());
  REQUIRE(integer.denseStorage() == VoxelStorage::UInt8);
  CHECK(integer.noiseSigma() >= 1.0 / std::sqrt(12.0));
  // (The residuals of integers are multiples of 1/6 and their median falls on one, here 1/3.)
  CHECK(integer.noiseSigma() < 2.0 / std::sqrt(12.0));
  // A constant volume has no noise.
  const VolumeAnalysis constant(makeDenseVolume({8, 8, 8}, std::vector<float>(512, 0.5f), "flat"), shell());
  CHECK(constant.noiseSigma() == 0.0);
}

TEST_CASE("the default threshold is a multiple of the noise gradient and the render reports it", "[shading_fade]") {
  const RayCaster caster(whiteNoise(3.0, false), shell());
  const double t = shadingThresholdOf(caster, diffuseOptions(Integrator::Fast));
  CHECK(t == Approx(kNoiseFadeMultiple * caster.analysis().noiseSigma() / std::sqrt(2.0)));
  CHECK(t == Approx(kNoiseFadeMultiple * 3.0 / std::sqrt(2.0)).epsilon(0.1));
  RenderStats stats;
  stats.shadingThreshold = t;
  CHECK(statsJson(stats).at("shading_threshold").get<double>() == t);
  RenderOptions unshaded = diffuseOptions(Integrator::Fast);
  unshaded.shading.enabled = false;
  CHECK(shadingThresholdOf(caster, unshaded) == 0.0);
}

TEST_CASE("the option and the transfer function's gradient_threshold set the threshold as a fraction of the range",
          "[shading_fade]") {
  const Volume field = radialField();  // data range 1
  const RayCaster plain(field, shell());
  RenderOptions o = diffuseOptions(Integrator::Reference);
  o.shading.gradientThreshold = 0.01;
  CHECK(shadingThresholdOf(plain, o) == Approx(0.01));
  // The old default: the fade is still under way on the shell, 0.87 of the colour where Lambert says 0.8.
  const auto faded = plain.render(frontCamera(), kPixels, kPixels, o);
  o.shading.enabled = false;
  const auto unshaded = plain.render(frontCamera(), kPixels, kPixels, o);
  CHECK(litFraction(faded.image, unshaded.image, 0.6 * kRadius) > 0.85);

  const std::string json = R"({"points": [{"value": 0, "color": [1,1,1], "extinction": 0},
                                          {"value": 0.32, "color": [1,1,1], "extinction": 20},
                                          {"value": 0.4, "color": [1,1,1], "extinction": 0}],
                               "shading": {"ambient": 0, "diffuse": 1, "specular": 0, "gradient_threshold": 0.02}})";
  const TransferFunction tf = TransferFunction::parse(json, "fade.json");
  REQUIRE(tf.gradientThreshold());
  CHECK(*tf.gradientThreshold() == 0.02);
  CHECK(TransferFunction::parse(tf.toJson(), "round trip").gradientThreshold() == tf.gradientThreshold());
  const RayCaster own(field, tf);
  RenderOptions d = diffuseOptions(Integrator::Fast);
  d.shading.material.reset();
  CHECK(shadingThresholdOf(own, d) == Approx(0.02));
  d.shading.gradientThreshold = 0.005;  // the option wins
  CHECK(shadingThresholdOf(own, d) == Approx(0.005));
  d.shading.gradientThreshold = 0.0;  // no fade at all
  CHECK(shadingThresholdOf(own, d) == 0.0);
}

TEST_CASE("a negative or non-finite gradient threshold is refused with its name", "[shading_fade]") {
  const RayCaster caster(radialField(), shell());
  for (double bad : {-0.01, std::numeric_limits<double>::infinity(), std::numeric_limits<double>::quiet_NaN()}) {
    RenderOptions o = diffuseOptions(Integrator::Fast);
    o.shading.gradientThreshold = bad;
    REQUIRE_THROWS_WITH(caster.render(frontCamera(), 8, 8, o),
                        Catch::Contains("shading gradient threshold") && Catch::Contains("must be finite and >= 0"));
  }
  const auto parse = [](const std::string& value) {
    return TransferFunction::parse(R"({"points": [{"value": 0, "color": [1,1,1], "extinction": 1}],
                                       "shading": {"gradient_threshold": )" +
                                       value + "}}",
                                   "bad.json");
  };
  REQUIRE_THROWS_AS(parse("-0.5"), InputError);
  REQUIRE_THROWS_WITH(
      parse("-0.5"),
      Catch::Contains("bad.json") && Catch::Contains("shading gradient_threshold -0.5: must be a finite number >= 0"));
  REQUIRE_THROWS_WITH(parse("\"high\""), Catch::Contains("bad.json") && Catch::Contains("gradient_threshold"));
  REQUIRE_THROWS_WITH(TransferFunction(shell()).withGradientThreshold(-1.0),
                      Catch::Contains("shading gradient_threshold -1: must be a finite number >= 0"));
}
