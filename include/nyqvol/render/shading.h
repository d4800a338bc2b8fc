/// @file shading.h
/// Gradient (Blinn–Phong) shading of the emitted colour (docs/conventions.md, "Shading"): the
/// light, the shading factor of a normal and the rule that fades shading out where the gradient
/// is too small to give a normal.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/theory/transfer_function.h>

#include <glm/glm.hpp>

#include <algorithm>
#include <cmath>
#include <optional>

namespace nyqvol {

class Camera;

/// A directional light: the direction towards the light, in camera space (x right, y up, z
/// towards the viewer; the headlight is (0, 0, 1)) or in world space.
struct Light {
  enum class Space { Camera, World };
  Space space = Space::Camera;
  glm::dvec3 direction{0.0, 0.0, 1.0};
};

/// How the shading term enters the global and adaptive step bounds, per macro-cell.
enum class ShadingStepTerm {
  Off,     ///< left out: the unshaded bound's steps
  Median,  ///< the cell's median turn rate, each voxel weighted by tau(f) w(|grad f|): what it can show
  Max,     ///< the cell's largest turn rate (the worst case, set by the noisiest voxel)
};
/// The cell percentile of each ShadingStepTerm (1 for Max; unused for Off).
inline double shadingStepFraction(ShadingStepTerm t) { return t == ShadingStepTerm::Median ? 0.5 : 1.0; }

/// Shading options of a render.
struct ShadingOptions {
  /// On, off, or (none) as the transfer function says: on when it has a material.
  std::optional<bool> enabled;
  /// Overrides the transfer function's material (else its own, else Material's defaults).
  std::optional<Material> material;
  Light light;
  /// Below the threshold t the normal is undefined: the sample is unshaded; shading fades in up
  /// to 2t (normalWeight()). Set: t is this fraction of the data range per voxel (finite, >= 0;
  /// 0: no fade). Unset: the transfer function's "gradient_threshold" (same meaning), else t comes
  /// from the volume's noise, noiseGradientThreshold(VolumeAnalysis::noiseSigma()).
  std::optional<double> gradientThreshold;
  /// How the shading term (theory/shading_bandwidth.h) enters the global and adaptive step
  /// bounds, where the steps shrink as normals turn fast (docs/theory.md, "The shading term").
  /// Off by default: on the bundled volumes the term cost more samples than it saved at equal
  /// SNR on all but the one it was built on (docs/shading.md, "The shading step").
  ShadingStepTerm stepTerm = ShadingStepTerm::Off;
};

/// The default fade threshold t in multiples of the spread sigma_g = sigma / sqrt(2) that white
/// noise of sigma per voxel gives each component of the central-difference gradient: |grad f| of
/// noise alone is then chi-distributed with 3 degrees of freedom and scale sigma_g, and reaches
/// 2t = 5 sigma_g with probability 1.5e-5 (erfc(5 / sqrt 2) + sqrt(2 / pi) 5 e^-12.5), t itself
/// with 0.10: noise alone is all but never fully shaded, while any surface whose gradient stands
/// out of the noise by 5 sigma_g is lit fully.
inline constexpr double kNoiseFadeMultiple = 2.5;

/// The fade threshold for noise of sigma per voxel (data units): kNoiseFadeMultiple sigma / sqrt(2),
/// in data units per voxel.
inline double noiseGradientThreshold(double noiseSigma) { return kNoiseFadeMultiple * noiseSigma / std::sqrt(2.0); }

/// Blinn–Phong for one unit normal n, unit light direction l and unit halfway vector h (all
/// world space), two-sided: ambient + diffuse |n.l| + specular |n.h|^shininess.
inline double shadingFactor(const Material& m, const glm::dvec3& n, const glm::dvec3& l, const glm::dvec3& h) {
  return m.ambient + m.diffuse * std::abs(glm::dot(n, l)) +
         m.specular * std::pow(std::abs(glm::dot(n, h)), m.shininess);
}

/// How much of the shading a sample gets from its gradient magnitude g: 0 for g <= t, 1 for
/// g >= 2t, a smoothstep between (so normals that noise could flip fade out instead of flickering).
inline double normalWeight(double g, double t) {
  if (!(t > 0.0)) return g > 0.0 ? 1.0 : 0.0;
  const double x = std::clamp(g / t - 1.0, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

/// The colour scale for a sample whose index-space gradient is gIndex: 1 - w + w
/// shadingFactor(n), w = normalWeight(|gIndex|, threshold), n the unit world-space normal
/// normalMatrix gIndex / |normalMatrix gIndex| (normalMatrix: the inverse transpose of
/// index-to-world's linear part).
inline double shadingScale(const Material& m, const glm::dvec3& gIndex, const glm::dmat3& normalMatrix,
                           double threshold, const glm::dvec3& l, const glm::dvec3& h) {
  const double w = normalWeight(glm::length(gIndex), threshold);
  if (w == 0.0) return 1.0;
  const glm::dvec3 n = normalMatrix * gIndex;
  const double len = glm::length(n);
  if (!(len > 0.0)) return 1.0;
  return 1.0 - w + w * shadingFactor(m, n / len, l, h);
}

/// A light in world space: unit direction towards it, and the halfway vector for a viewer at
/// infinity along `toViewer` (Blinn's h = normalize(l + v); l itself where l = -v).
struct WorldLight {
  glm::dvec3 l{0.0, 0.0, 1.0}, h{0.0, 0.0, 1.0};
};
/// The light for a camera: camera space maps x to right(), y to trueUp(), z to -forward(); the
/// viewer is at infinity along -forward(). @throw std::invalid_argument for a zero or non-finite
/// light direction.
NYQVOL_API WorldLight worldLight(const Light& light, const Camera& camera);
/// The same for one ray of direction dir (RayCaster::traceRay, no camera): camera space is the
/// frame looking along dir with world +y up (+z when dir is along y).
NYQVOL_API WorldLight worldLight(const Light& light, const glm::dvec3& dir);

}  // namespace nyqvol
