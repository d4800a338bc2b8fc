/// @file fast_shade.h
/// Gradient shading on the float integrator (Integrator::Fast): ShadeSetup's rule (shade.h,
/// render/shading.h) in float, one evaluation that the scalar fast loops call and the packet
/// kernels (packet_kernel_impl.h) repeat lane by lane with the same float operations in the same
/// order, so shaded packets are the scalar loop bit for bit; internal to the render part.
///
/// The gradient is ShadeSetup::gradientAt's central differences of the trilinear field, half a
/// voxel either side and clamped to the domain box, read in float from the fast path's copy; the
/// specular power |n.h|^shininess is read from a per-render table over [0, 1], linearly
/// interpolated (kSpecularIntervals), instead of std::pow per sample. Measured on the bundled tooth
/// (tests/render/shading_test.cpp): the fast shaded image stays far (> 10 dB) above the step's
/// own error against the reference integrator's double central differences and std::pow.
#pragma once

#include "render/derived/fast_tables.h"
#include "render/derived/shading_gradient.h"
#include "render/integrate/packets/packet_kernel.h"
#include "render/shading/shade.h"

#include <glm/glm.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace nyqvol {

/// Intervals of the specular table over |n.h| in [0, 1] (32 KB): linear interpolation errs by at
/// most shininess (shininess - 1) / (8 intervals^2), 2e-5 at shininess 100, 2e-6 at 32.
inline constexpr int kSpecularIntervals = 8192;

/// A render's shading in float: ShadeSetup's material, normal matrix, light and threshold, the
/// specular table and the cut planes' face factors.
class FastShade {
 public:
  /// For the fast path's copy whose box starts at boxLo (index space): positions are relative to
  /// it, and so is the domain box in params().
  /// With `gradient` (the dense copy's ShadingGradient, or null: central differences), normals
  /// come from its staggered differences (storedGradient).
  FastShade(const ShadeSetup& setup, const glm::ivec3& boxLo, const ShadingGradient* gradient = nullptr);
  FastShade(const FastShade&) = delete;  // params() points into the table
  FastShade& operator=(const FastShade&) = delete;

  /// The constants of the float evaluation (and of the packet kernels).
  const packet::Shading& params() const { return mParams; }
  /// The depth below which a sample of a ray cut by plane `cutPlane` (-1: none) takes the cut
  /// face's shading (kCutDepthF, or -infinity without a cut), and that face's shading factor.
  float cutDepth(int cutPlane) const {
    return cutPlane < 0 ? -std::numeric_limits<float>::infinity() : packet::kCutDepthF;
  }
  float cutFace(int cutPlane) const { return cutPlane < 0 ? 0.0f : mCutFaces[std::size_t(cutPlane)]; }

 private:
  std::vector<float> mSpecular;  ///< kSpecularIntervals + 1 entries
  std::vector<float> mCutFaces;  ///< shadingFactor of each cut plane's normal
  packet::Shading mParams;
};

/// The precomputed gradient's grids in s (Shading::gradient): grid c spans dims - e_c, in the
/// strides of the dense copy it was built from.
inline void setGradient(packet::Shading& s, const ShadingGradient& gradient) {
  const glm::ivec3 d = gradient.dims;
  const std::int32_t stride[3] = {1, d.x, d.x * d.y};  // below kMaxShadingGradientVoxels
  s.gradient = gradient.values.data();
  for (int c = 0; c < 3; ++c) {
    s.gOffset[c] = std::int32_t(std::size_t(c) * gradient.voxels());
    s.gStride[c] = stride[c];
    s.gFlat[c] = d[c] < 2;
    for (int a = 0; a < 3; ++a) {
      const int n = std::max(a == c ? d[a] - 1 : d[a], 1);  // grid c's points along a
      s.gHi[3 * c + a] = float(n - 1);
      s.gMaxBase[3 * c + a] = float(std::max(n - 2, 0));
      s.gNext[3 * c + a] = n > 1 ? stride[a] : 0;
    }
  }
  s.threshold *= gradient.scale;  // a power of two: exact
}

inline FastShade::FastShade(const ShadeSetup& setup, const glm::ivec3& boxLo, const ShadingGradient* gradient)
    : mSpecular(kSpecularIntervals + 1) {
  for (int i = 0; i <= kSpecularIntervals; ++i)
    mSpecular[std::size_t(i)] = float(std::pow(double(i) / kSpecularIntervals, setup.material.shininess));
  for (const glm::dvec3& n : setup.cutNormals)
    mCutFaces.push_back(float(shadingFactor(setup.material, n, setup.l, setup.h)));
  packet::Shading& s = mParams;
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) s.m[3 * c + r] = float(setup.normalMatrix[c][r]);
  for (int a = 0; a < 3; ++a) {
    s.l[a] = float(setup.l[a]);
    s.h[a] = float(setup.h[a]);
    s.lo[a] = float(std::max(setup.domainLo[a] - double(boxLo[a]), -1e30));
    s.hi[a] = float(std::min(setup.domainHi[a] - double(boxLo[a]), 1e30));
  }
  s.ambient = float(setup.material.ambient);
  s.diffuse = float(setup.material.diffuse);
  s.specular = float(setup.material.specular);
  s.threshold = float(setup.threshold);
  s.specularTable = mSpecular.data();
  s.specularIntervals = float(kSpecularIntervals);
  if (gradient) setGradient(s, *gradient);
}

/// The precomputed gradient (Shading::gradient) at box-relative point p: per component c,
/// FastVolume::valueAt's cell and weights at p - e_c / 2 in grid c's box and trilinear();
/// packet_kernel_impl.h's storedGradientLanes repeats it operation for operation.
NYQVOL_HOT glm::vec3 storedGradient(const packet::Shading& s, const glm::vec3& p) {
  glm::vec3 g(0.0f);
  for (int c = 0; c < 3; ++c) {
    if (s.gFlat[c]) continue;
    std::size_t base = 0;
    float w[3];
    for (int a = 0; a < 3; ++a) {
      const int k = 3 * c + a;
      const float x = std::clamp(a == c ? p[a] - 0.5f : p[a], 0.0f, s.gHi[k]);
      const float i = std::min(float(int(x)), s.gMaxBase[k]);
      w[a] = x - i;
      base += std::size_t(i) * std::size_t(s.gStride[a]);
    }
    const std::int32_t* n = s.gNext + 3 * c;
    g[c] = trilinear(s.gradient + s.gOffset[c] + base, std::size_t(n[0]), std::size_t(n[1]), std::size_t(n[2]), w);
  }
  return g;
}

/// ShadeSetup::gradientAt in float at box-relative point p of `volume`; this and gradientScale
/// below are what packet_kernel_impl.h's gradientScaleLanes repeats, operation for operation.
template <class Volume>
NYQVOL_HOT glm::vec3 floatGradient(const packet::Shading& s, const Volume& volume, const glm::vec3& p) {
  glm::vec3 g;
  for (int a = 0; a < 3; ++a) {
    glm::vec3 lo = p, hi = p;
    lo[a] = std::max(p[a] - 0.5f, s.lo[a]);
    hi[a] = std::min(p[a] + 0.5f, s.hi[a]);
    const float d = hi[a] - lo[a];
    g[a] = d > 0.0f ? (volume.valueAt(hi) - volume.valueAt(lo)) / d : 0.0f;
  }
  return g;
}

/// The colour scale (shadingScale) of the gradient at box-relative point p in float.
template <class Volume>
NYQVOL_HOT float gradientScale(const packet::Shading& s, const Volume& volume, const glm::vec3& p) {
  const glm::vec3 g = s.gradient ? storedGradient(s, p) : floatGradient(s, volume, p);
  const float gl = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
  float w;
  if (s.threshold > 0.0f) {
    const float x = std::clamp(gl / s.threshold - 1.0f, 0.0f, 1.0f);
    w = x * x * (3.0f - 2.0f * x);
  } else {
    w = gl > 0.0f ? 1.0f : 0.0f;
  }
  if (w == 0.0f) return 1.0f;
  const float nx = s.m[0] * g[0] + s.m[3] * g[1] + s.m[6] * g[2];
  const float ny = s.m[1] * g[0] + s.m[4] * g[1] + s.m[7] * g[2];
  const float nz = s.m[2] * g[0] + s.m[5] * g[1] + s.m[8] * g[2];
  const float len = std::sqrt(nx * nx + ny * ny + nz * nz);
  if (!(len > 0.0f)) return 1.0f;
  const float nl = std::abs(nx * s.l[0] + ny * s.l[1] + nz * s.l[2]) / len;
  const float nh = std::abs(nx * s.h[0] + ny * s.h[1] + nz * s.h[2]) / len;
  const float u = std::min(nh, 1.0f) * s.specularIntervals;
  const float i = std::min(float(int(u)), s.specularIntervals - 1.0f);
  const float f = u - i;
  const float* e = s.specularTable + int(i);
  const float spec = e[0] + f * (e[1] - e[0]);
  const float factor = s.ambient + s.diffuse * nl + s.specular * spec;
  return 1.0f - w + w * factor;
}

/// The colour scale of a sample `depth` voxels behind its ray's entry (ShadeSetup::scaleAt's
/// second overload): below cutDepth (FastShade::cutDepth) the cut face's factor, blended linearly
/// into the gradient's.
template <class Volume>
NYQVOL_HOT float shadeScale(const packet::Shading& s, const Volume& volume, const glm::vec3& p, float depth,
                            float cutDepth, float cutFace) {
  if (!(depth < cutDepth)) return gradientScale(s, volume, p);
  const float u = std::max(depth, 0.0f) / packet::kCutDepthF;
  return u == 0.0f ? cutFace : (1.0f - u) * cutFace + u * gradientScale(s, volume, p);
}

/// Scales an entry's colour by the shading at p (where it has alpha).
template <class Volume>
NYQVOL_HOT void shadeEntry(const packet::Shading& s, const Volume& volume, const glm::vec3& p, float depth,
                           float cutDepth, float cutFace, glm::vec4& e) {
  if (!(e.w > 0.0f)) return;
  const float scale = shadeScale(s, volume, p, depth, cutDepth, cutFace);
  e.x *= scale;
  e.y *= scale;
  e.z *= scale;
}

}  // namespace nyqvol
