// The shading term of the step bound (docs/theory.md, "The shading term").
#include <nyqvol/theory/shading_bandwidth.h>

#include <nyqvol/theory/spectrum.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace nyqvol {

namespace {

// Samples of Phi around the circle: 16384 resolve a specular lobe of shininess up to ~10^5
// (its width 1/sqrt(shininess) radians spans over 5 samples).
constexpr int kAngleSamples = 16384;
// theta0 over [0, pi/2] in this many steps.
constexpr int kLightAngles = 16;
// The fade over |grad f| in [0, kWeightWindow t]: the fade [t, 2t] and the margin the per-cell
// rates take (up to 3t), mirrored.
constexpr int kWeightSamples = 4096;
constexpr double kWeightWindow = 4.0;

void requireFraction(double f) {
  if (!(f > 0.0 && f < 1.0))
    throw std::invalid_argument("shading bandwidth: energy fraction " + std::to_string(f) + " must be in (0, 1)");
}

}  // namespace

double shadingAngularBandwidth(const Material& m, double energyFraction) {
  checkMaterial(m);
  requireFraction(energyFraction);
  if (m.diffuse == 0.0 && m.specular == 0.0) return 0.0;
  const double pi = std::acos(-1.0);
  const double spacing = 2.0 * pi / kAngleSamples;
  std::vector<double> phi(kAngleSamples);
  double widest = 0.0;
  for (int a = 0; a <= kLightAngles; ++a) {
    const double theta0 = 0.5 * pi * a / kLightAngles;
    for (int j = 0; j < kAngleSamples; ++j) {
      const double theta = j * spacing;
      phi[std::size_t(j)] = m.ambient + m.diffuse * std::abs(std::cos(theta)) +
                            m.specular * std::pow(std::abs(std::cos(theta - theta0)), m.shininess);
    }
    widest = std::max(widest, signalBandwidth(phi, spacing, Boundary::Periodic, energyFraction));
    if (m.specular == 0.0) break;  // diffuse alone does not depend on theta0
  }
  return widest;
}

double normalWeightBandwidth(double threshold, double energyFraction) {
  if (!(threshold > 0.0) || !std::isfinite(threshold))
    throw std::invalid_argument("shading bandwidth: gradient threshold " + std::to_string(threshold) +
                                " must be a finite number > 0");
  requireFraction(energyFraction);
  // In units of the threshold: the smoothstep w over |grad f| in [0, kWeightWindow], mirrored at
  // its ends as v_g's function is over its domain.
  const double spacing = kWeightWindow / kWeightSamples;
  std::vector<double> w(kWeightSamples + 1);
  for (int j = 0; j <= kWeightSamples; ++j) {
    // render/shading.h's normalWeight(g, 1) (theory does not reach into render; a test checks they agree)
    const double x = std::clamp(j * spacing - 1.0, 0.0, 1.0);
    w[std::size_t(j)] = x * x * (3.0 - 2.0 * x);
  }
  return signalBandwidth(w, spacing, Boundary::Windowed, energyFraction) / threshold;
}

double shadingFrequency(double angularBandwidth, double weightBandwidth, const ShadingRates& rates) {
  for (double x : {angularBandwidth, weightBandwidth, rates.turn, rates.gradient})
    if (!(x >= 0.0)) throw std::invalid_argument("shading frequency: inputs must be >= 0, got " + std::to_string(x));
  return angularBandwidth * rates.turn + weightBandwidth * rates.gradient;
}

}  // namespace nyqvol
