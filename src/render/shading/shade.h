/// @file shade.h
/// Gradient shading inside the marches (render/shading.h has the public rule): the per-render
/// setup, the gradient of the trilinear field by central differences, and the classifier that
/// shades the reference integrator's samples; internal to the render part.
#pragma once

#include <nyqvol/render/shading.h>

#include <glm/glm.hpp>

#include <algorithm>
#include <vector>

namespace nyqvol {

/// What a shaded render fixes once: the material, the map from index-space gradients to world
/// normals (the inverse transpose of index-to-world's linear part), the light and halfway vectors
/// (world, unit) and the gradient threshold in data units per voxel.
struct ShadeSetup {
  Material material;
  glm::dmat3 normalMatrix{1.0};
  glm::dvec3 l{0.0, 0.0, 1.0}, h{0.0, 0.0, 1.0};
  double threshold = 0.0;
  /// The domain box in index space (what the samplers clamp to).
  glm::dvec3 domainLo{-1e300}, domainHi{1e300};
  /// World unit normals of the clip planes (IndexClip's order): a cut face is shaded by its
  /// plane's normal over the first kCutDepth voxels behind it, fading to the gradient's.
  std::vector<glm::dvec3> cutNormals;
  static constexpr double kCutDepth = 1.0;

  /// The colour scale at index-space point p of a field sampled by `sampler` (value(p) -> float).
  template <class Sampler>
  double scaleAt(const Sampler& sampler, const glm::dvec3& p) const {
    return shadingScale(material, gradientAt(sampler, p), normalMatrix, threshold, l, h);
  }
  /// The same for a sample `depth` voxels behind the ray's entry, which clip plane `cutPlane` cut
  /// (-1: none): within kCutDepth of a cut the plane's normal shades it, blended linearly into the
  /// gradient's (docs/conventions.md, "Clipping").
  template <class Sampler>
  double scaleAt(const Sampler& sampler, const glm::dvec3& p, double depth, int cutPlane) const {
    if (cutPlane < 0 || !(depth < kCutDepth)) return scaleAt(sampler, p);
    const double u = std::max(depth, 0.0) / kCutDepth;
    const glm::dvec3& n = cutNormals[std::size_t(cutPlane)];
    const double face = shadingFactor(material, n, l, h);
    return u == 0.0 ? face : (1.0 - u) * face + u * scaleAt(sampler, p);
  }

  /// Central differences of the trilinear field at p, half a voxel either side; within half a
  /// voxel of the domain's border [domainLo, domainHi] (index space) the far point is moved onto
  /// the border and the difference divided by the distance left, so a linear field's gradient is
  /// exact up to the border (a fixed divisor would shrink the normal's component across it).
  template <class Sampler>
  glm::dvec3 gradientAt(const Sampler& sampler, const glm::dvec3& p) const {
    constexpr double kHalf = 0.5;
    glm::dvec3 g;
    for (int a = 0; a < 3; ++a) {
      glm::dvec3 lo = p, hi = p;
      lo[a] = std::max(p[a] - kHalf, domainLo[a]);
      hi[a] = std::min(p[a] + kHalf, domainHi[a]);
      const double d = hi[a] - lo[a];
      g[a] = d > 0.0 ? (double(sampler.value(hi)) - double(sampler.value(lo))) / d : 0.0;
    }
    return g;
  }
};

/// A classifier (reference_march.h's classifyAt) that shades what `inner` classifies.
template <class Inner>
struct Shaded {
  Inner inner;
  const ShadeSetup* setup;
};

}  // namespace nyqvol
