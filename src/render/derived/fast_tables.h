/// @file fast_tables.h
/// What the float integrator (Integrator::Fast) reads per render: the transfer function tabulated
/// over its value range, once as (colour, tau) and once as (premultiplied colour, alpha) for the
/// policy's fixed step, and the float view of the dense volume; internal to the render part.
#pragma once

#include <nyqvol/data/sampler.h>
#include <nyqvol/theory/transfer_function.h>

#include <glm/glm.hpp>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <vector>

/// The per-sample functions of the float integrator, inlined into the marches: GCC's heuristics
/// kept colourTau, stepEntry and segmentEntry out of line (each call returning its vec4 through
/// the stack; docs/performance.md).
#if defined(__GNUC__)
#define NYQVOL_HOT __attribute__((always_inline)) inline
#else
#define NYQVOL_HOT inline
#endif

namespace nyqvol {

/// Entries of the fast path's transfer-function tables (over the points' value range; the
/// function is constant beyond). Measured on the bundled data (tests/render/fast_march_test.cpp):
/// 4096 entries left the uniform policies 51-53 dB from the reference at step 2 (alpha = 1 -
/// exp(-tau d) bends more between entries at long steps), 16384 leave >= 58.5 dB at every step
/// from 1/8 to 2 for 256 KB per table and a few percent of speed.
inline constexpr int kFastTableEntries = 16384;

/// A transfer function sampled at kFastTableEntries evenly spaced values (evaluateDouble),
/// read back by linear interpolation between the two nearest entries; exact where the function
/// is linear over an entry's interval, a smeared kink or step within one interval elsewhere.
class FastTables {
 public:
  /// `stepVoxels` > 0: also tabulate (c alpha, alpha) with alpha = 1 - exp(-tau d) for segments
  /// of that length (the uniform policies); 0: only (c, tau).
  FastTables(const TransferFunction& tf, double stepVoxels);

  /// Fractional entry of value v, clamped to [0, entries - 1] (NaN reads as entry 0).
  NYQVOL_HOT float position(float v) const {
    const float u = std::max(0.0f, (v - mLo) * mScale);
    return std::min(u, mLast);
  }
  /// (r, g, b, tau) at v.
  NYQVOL_HOT glm::vec4 colourTau(float v) const { return lerp(mColourTau, position(v)); }
  /// (r alpha, g alpha, b alpha, alpha) at v for a segment of the table's step.
  NYQVOL_HOT glm::vec4 stepEntry(float v) const { return lerp(mStep, position(v)); }
  bool hasStep() const { return !mStep.empty(); }
  /// The step table as 4 floats per entry, and the constants of position() and lerp() (packets).
  const float* stepData() const { return &mStep.front().x; }
  /// The (colour, tau) table as 4 floats per entry (the adaptive packets).
  const float* colourTauData() const { return &mColourTau.front().x; }
  float lo() const { return mLo; }
  float scale() const { return mScale; }
  float last() const { return mLast; }
  int entries() const { return int(mColourTau.size()); }

  /// True when the interpolated tau is exactly 0 for every value in [lo, hi]: every entry the
  /// two interpolate between, over the range, holds tau = 0 (so alpha and colour are 0 too).
  bool zeroOver(float lo, float hi) const;

 private:
  NYQVOL_HOT static glm::vec4 lerp(const std::vector<glm::vec4>& t, float u) {
    const int i = std::min(int(u), int(t.size()) - 2);
    const float f = u - float(i);
    const glm::vec4& a = t[std::size_t(i)];
    const glm::vec4& b = t[std::size_t(i) + 1];
    return a + f * (b - a);
  }

  float mLo = 0.0f, mScale = 0.0f, mLast = 0.0f;
  std::vector<glm::vec4> mColourTau, mStep;
  std::vector<std::uint32_t> mNonzeroBefore;  ///< entries with tau > 0 before entry i
};

/// Float trilinear reconstruction from a DenseGrid of voxel type T (its storage: DenseGrid::
/// visit) at an index-space point (clamped to the box): the reconstruction DenseSampler
/// computes, with precomputed strides.
template <class T>
class FastVolume {
 public:
  FastVolume(const DenseGrid& grid, const T* values) : mValues(values), mLo(grid.lo) {
    const std::size_t stride[3] = {1, std::size_t(grid.dims.x), std::size_t(grid.dims.x) * std::size_t(grid.dims.y)};
    for (int a = 0; a < 3; ++a) {
      mHi[a] = double(grid.dims[a] - 1);
      mMaxBase[a] = std::max(grid.dims[a] - 2, 0);
      mStride[a] = stride[a];
      mNext[a] = grid.dims[a] > 1 ? stride[a] : 0;
      mHiF[a] = float(grid.dims[a] - 1);
      mMaxBaseF[a] = float(mMaxBase[a]);
    }
  }

  NYQVOL_HOT float value(const glm::dvec3& p) const {
    std::size_t base = 0;
    float w[3];
    for (int a = 0; a < 3; ++a) {
      const double x = std::clamp(p[a] - mLo[a], 0.0, mHi[a]);
      const int i = std::min(int(x), mMaxBase[a]);
      w[a] = float(x - double(i));
      base += std::size_t(i) * mStride[a];
    }
    return trilinear(mValues + base, mNext[0], mNext[1], mNext[2], w);
  }

  /// The same reconstruction at a box-relative position held in float (the uniform march's
  /// interior samples and the packet kernels, packet_kernel_impl.h, which mirror it lane by lane).
  NYQVOL_HOT float valueAt(const glm::vec3& q) const {
    std::size_t base = 0;
    float w[3];
    for (int a = 0; a < 3; ++a) {
      const float x = std::clamp(q[a], 0.0f, mHiF[a]);
      const float i = std::min(float(int(x)), mMaxBaseF[a]);
      w[a] = x - i;
      base += std::size_t(i) * mStride[a];
    }
    return trilinear(mValues + base, mNext[0], mNext[1], mNext[2], w);
  }

  glm::ivec3 lo() const { return glm::ivec3(mLo); }
  const T* values() const { return mValues; }
  const std::size_t* strides() const { return mStride; }
  const std::size_t* next() const { return mNext; }
  float hiF(int a) const { return mHiF[a]; }
  float maxBaseF(int a) const { return mMaxBaseF[a]; }

 private:
  const T* mValues;
  glm::dvec3 mLo, mHi;
  int mMaxBase[3];
  float mHiF[3], mMaxBaseF[3];
  std::size_t mStride[3], mNext[3];
};

/// Calls f with the FastVolume of the grid's storage type.
template <class F>
decltype(auto) withFastVolume(const DenseGrid& grid, F&& f) {
  return grid.visit([&](const auto* values) {
    using T = std::remove_const_t<std::remove_pointer_t<decltype(values)>>;
    return f(FastVolume<T>(grid, values));
  });
}

}  // namespace nyqvol
