#include <nyqvol/render/shading.h>
#include <nyqvol/theory/shading_bandwidth.h>
#include <nyqvol/theory/spectrum.h>

#include <catch2/catch.hpp>

#include <cmath>
#include <stdexcept>
#include <vector>

using namespace nyqvol;

namespace {

const double kPi = std::acos(-1.0);

/// The 99% bandwidth of |cos theta| from its Fourier series: the coefficients of the even
/// harmonics 2m are 4 / (pi (4 m^2 - 1)) up to sign, so the energy above harmonic K is a sum of
/// 1 / (4 m^2 - 1)^2. Returns the smallest even K whose tail holds at most 1%.
int cosineHarmonics() {
  const auto energy = [](int m) { return 1.0 / ((4.0 * m * m - 1.0) * (4.0 * m * m - 1.0)); };
  double total = 0.0;
  for (int m = 1; m < 100000; ++m) total += energy(m);
  double below = 0.0;
  for (int m = 1;; ++m) {
    below += energy(m);
    if (total - below <= 0.01 * total) return 2 * m;
  }
}

/// A Gaussian blob f = exp(-|x - c|^2 / (2 sigma^2)) and what shading reads of it.
struct Blob {
  glm::dvec3 centre{0.0};
  double sigma = 6.0;
  double value(const glm::dvec3& x) const {
    return std::exp(-glm::dot(x - centre, x - centre) / (2.0 * sigma * sigma));
  }
  glm::dvec3 gradient(const glm::dvec3& x) const { return -value(x) * (x - centre) / (sigma * sigma); }
};

}  // namespace

TEST_CASE("the diffuse term's angular bandwidth is the closed form of |cos theta|'s series", "[shading_bandwidth]") {
  const int k = cosineHarmonics();
  REQUIRE(k == 6);  // harmonics 2 and 4 hold 98.8%, 2 to 6 over 99%
  const Material diffuse{0.3, 0.7, 0.0, 24.0};
  const double v = shadingAngularBandwidth(diffuse);
  // Harmonic j of a 2 pi period is j / (2 pi) cycles per radian; the crossing bin is interpolated
  // over ((K - 1), K], so the bandwidth lies above harmonic K - 2's frequency and at most K's.
  CHECK(v > (k - 2) / (2.0 * kPi));
  CHECK(v <= k / (2.0 * kPi) + 1e-9);
  // The ambient term and the diffuse weight do not change where the energy lies.
  CHECK(shadingAngularBandwidth({0.0, 2.0, 0.0, 24.0}) == Approx(v).epsilon(1e-9));
}

TEST_CASE("the specular lobe's bandwidth grows as the square root of the shininess", "[shading_bandwidth]") {
  // |cos theta|^N ~ exp(-N theta^2 / 2): a Gaussian of width 1 / sqrt(N) radians.
  const double v100 = shadingAngularBandwidth({0.0, 0.0, 1.0, 100.0});
  const double v400 = shadingAngularBandwidth({0.0, 0.0, 1.0, 400.0});
  CHECK(v400 / v100 == Approx(2.0).epsilon(0.1));
  // A sharper highlight only widens the band of the default material.
  CHECK(shadingAngularBandwidth({0.3, 0.7, 0.2, 100.0}) > shadingAngularBandwidth(Material{}));
  CHECK(shadingAngularBandwidth({1.0, 0.0, 0.0, 24.0}) == 0.0);  // ambient alone: constant
  CHECK_THROWS_AS(shadingAngularBandwidth({0.3, -0.1, 0.2, 24.0}), std::invalid_argument);
}

TEST_CASE("the fade's bandwidth scales with one over the threshold", "[shading_bandwidth]") {
  const double v1 = normalWeightBandwidth(1.0);
  CHECK(v1 > 0.25);  // a smooth step one threshold wide on a window of four
  CHECK(v1 < 1.0);
  CHECK(normalWeightBandwidth(4.0) == Approx(v1 / 4.0).epsilon(1e-9));
  // It is the band of the fade the renderer applies (render/shading.h): the same smoothstep.
  std::vector<double> fade;
  for (int j = 0; j <= 4096; ++j) fade.push_back(normalWeight(j * (4.0 / 4096), 1.0));
  CHECK(signalBandwidth(fade, 4.0 / 4096, Boundary::Windowed, 0.99) == Approx(v1).epsilon(1e-9));
  CHECK_THROWS_AS(normalWeightBandwidth(0.0), std::invalid_argument);
  CHECK(shadingFrequency(1.5, 0.5, {2.0, 4.0}) == Approx(5.0));
  CHECK_THROWS_AS(shadingFrequency(1.0, 1.0, {-1.0, 0.0}), std::invalid_argument);
}

TEST_CASE("along rays through a shaded blob the term holds 99% of the shading's energy", "[shading_bandwidth]") {
  // h = S(x): a constant colour shaded (its unshaded integrand is constant, so all the frequency
  // is the shading's). Sampled at 1/64 voxel over 64 voxels; the rates are measured on the ray.
  const Material material{0.25, 0.6, 0.35, 32.0};
  const double angular = shadingAngularBandwidth(material);
  const Blob blob;
  const double threshold = 0.002;  // |grad f| per voxel: the blob's tails fade out
  const double weight = normalWeightBandwidth(threshold);
  constexpr double kSpacing = 1.0 / 64.0;
  constexpr int kSamples = 64 * 64 + 1;
  int checked = 0;
  for (double offset : {0.5, 2.0, 4.0, 7.0}) {
    for (const glm::dvec3 light : {glm::dvec3(0, 0, 1), glm::normalize(glm::dvec3(1, 1, 1))}) {
      const glm::dvec3 l = light, view(0.0, 0.0, 1.0), h = glm::normalize(l + view);
      const glm::dvec3 start(offset, 0.3 * offset, -32.0), dir(0.0, 0.0, 1.0);
      std::vector<double> s(kSamples);
      std::vector<glm::dvec3> normals(kSamples);
      std::vector<double> magnitudes(kSamples);
      for (int j = 0; j < kSamples; ++j) {
        const glm::dvec3 g = blob.gradient(start + dir * (j * kSpacing));
        magnitudes[std::size_t(j)] = glm::length(g);
        normals[std::size_t(j)] = magnitudes[std::size_t(j)] > 0.0 ? g / magnitudes[std::size_t(j)] : glm::dvec3(0.0);
        s[std::size_t(j)] = shadingScale(material, g, glm::dmat3(1.0), threshold, l, h);
      }
      ShadingRates rates;
      for (int j = 1; j < kSamples; ++j) {
        const double a = magnitudes[std::size_t(j - 1)], b = magnitudes[std::size_t(j)];
        if (std::max(a, b) >= threshold) {
          const double c = std::clamp(glm::dot(normals[std::size_t(j - 1)], normals[std::size_t(j)]), -1.0, 1.0);
          rates.turn = std::max(rates.turn, std::acos(c) / kSpacing);
        }
        if (std::max(a, b) >= threshold && std::min(a, b) <= 2.0 * threshold)
          rates.gradient = std::max(rates.gradient, std::abs(b - a) / kSpacing);
      }
      const double bound = shadingFrequency(angular, weight, rates);
      const PowerSpectrum spectrum = powerSpectrum(s, kSpacing, Boundary::Windowed);
      INFO("offset " << offset << " light " << l.x << "," << l.y << "," << l.z << ": bound " << bound
                     << " cycles/voxel, turn " << rates.turn << ", gradient rate " << rates.gradient);
      const double measured = spectrumBandwidth(spectrum, 0.99);
      INFO("measured 99% bandwidth " << measured << " cycles/voxel");
      CHECK(energyAbove(spectrum, bound) <= 0.01);
      // Conservative, as eq. 13 is (it takes the largest rate along the ray): measured 3.5-10.1x.
      CHECK(bound < 12.0 * measured);
      ++checked;
    }
  }
  CHECK(checked == 8);
}
