/// @file shading_gradient.h
/// The precomputed shading gradient (EngineOptions::normals "precomputed"): the differences of
/// neighbouring voxels of the dense copy along each axis, one int16 grid per axis (6 bytes per
/// voxel), scaled by a power of two; internal to the render part. VolumeAnalysis::
/// shadingGradient() builds it on first use and keeps it.
///
/// Why staggered differences: ShadeSetup::gradientAt takes f(p + e_a / 2) - f(p - e_a / 2) of the
/// trilinear field f. Trilinear interpolation is separable and the two points differ along a
/// only, so that difference is the trilinear interpolation, at p - e_a / 2, of the forward
/// differences D_a(i) = v(i + e_a) - v(i) placed at the half-voxel points i + e_a / 2; clamping
/// that position to D_a's own box reproduces gradientAt's one-sided differences within half a
/// voxel of the domain's faces. So the normals are the reference's (to float rounding and the
/// int16 scaling) from three trilinear lookups instead of six. Interpolating central differences
/// stored at the voxels instead is a smoother, different filter (measured: 6.6 degrees mean error
/// on the tooth, tests/bench/speed_bench.cpp).
#pragma once

#include <nyqvol/data/sampler.h>

#include <glm/glm.hpp>

#include <cstdint>
#include <vector>

namespace nyqvol {

/// Bytes the precomputed gradient takes per voxel (three int16 grids).
inline constexpr int kShadingGradientBytes = 3 * int(sizeof(std::int16_t));
/// The most voxels it covers: the packet kernels address element 3 n + 1 of the buffer with
/// 32-bit signed indices. Beyond, the fast path shades with central differences.
inline constexpr std::uint64_t kMaxShadingGradientVoxels = (std::uint64_t(1) << 31) / 3 - 1;

/// Grid a (0: x, 1: y, 2: z) at values[a n + index(i, j, k)], n the voxel count, in the dense
/// copy's order and strides: round(scale (v(i + e_a) - v(i))) for i_a <= dims_a - 2 (the rest 0,
/// unread). scale is the largest power of two with scale max|D| <= 32767: exact for 8-bit voxels
/// and for any differences within 16383. A normal's direction does not depend on it; the fade
/// compares |scale g| with scale t. Two elements of slack follow the grids (the kernels read a
/// 4-byte word at the last element).
struct ShadingGradient {
  std::vector<std::int16_t> values;
  glm::ivec3 dims{1};
  float scale = 1.0f;
  std::size_t voxels() const { return std::size_t(dims.x) * std::size_t(dims.y) * std::size_t(dims.z); }
  std::size_t memoryBytes() const { return values.size() * sizeof(std::int16_t); }
};

/// The differences of the dense copy `grid` (TBB-parallel over slices; two passes: the largest
/// difference, then the rounded values).
ShadingGradient buildShadingGradient(const DenseGrid& grid);

}  // namespace nyqvol
