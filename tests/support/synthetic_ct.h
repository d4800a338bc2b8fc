/// @file synthetic_ct.h
/// A CT-like 8-bit field for large-volume tests: a smooth ellipsoidal body (about 90) with hashed
/// noise (+-6 inside it) and two thin high-contrast shells (about 240 at radii 0.5 and 0.3 of the
/// box), integers in [0, 255]; written straight to a raw file slab by slab, so a volume larger
/// than memory can be made.
#pragma once

#include <tbb/parallel_for.h>
#include <glm/glm.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace nyqvol::test {

/// The field at voxel (i, j, k) of a dims box (each axis mapped onto [-1, 1]).
inline std::uint8_t syntheticCtValue(int i, int j, int k, glm::ivec3 dims) {
  glm::dvec3 p;
  for (int a = 0; a < 3; ++a) {
    const int v = a == 0 ? i : a == 1 ? j : k;
    p[a] = dims[a] > 1 ? -1.0 + 2.0 * double(v) / double(dims[a] - 1) : 0.0;
  }
  const double h = 2.0 / double(std::max(std::max(dims.x, dims.y), dims.z) - 1);
  const double shellWidth = 0.75 * h;  // shells about 1.5 voxels thick
  const double e = glm::length(p / glm::dvec3(0.8, 0.7, 0.9));
  const double r = glm::length(p);
  const double inside = 1.0 - glm::smoothstep(0.9, 1.0, e);
  std::uint32_t x = std::uint32_t(i) * 73856093u ^ std::uint32_t(j) * 19349663u ^ std::uint32_t(k) * 83492791u;
  x ^= x >> 13;
  x *= 0x5bd1e995u;
  x ^= x >> 15;
  const double noise = (double(x & 0xffffu) / 65535.0 - 0.5) * 12.0;
  double v = inside * (90.0 + noise);
  for (const double r0 : {0.5, 0.3}) {
    const double d = (r - r0) / shellWidth;
    v += 150.0 * std::exp(-(d * d));
  }
  return std::uint8_t(std::clamp(std::round(v), 0.0, 255.0));
}

/// Writes the field as raw uint8 (x fastest), 16 z slices at a time (rows in parallel).
inline void writeSyntheticCtRaw(const std::filesystem::path& path, glm::ivec3 dims) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  constexpr int kSlices = 16;
  const std::size_t plane = std::size_t(dims.x) * std::size_t(dims.y);
  std::vector<std::uint8_t> block(plane * kSlices);
  for (int k0 = 0; k0 < dims.z; k0 += kSlices) {
    const int k1 = std::min(k0 + kSlices, dims.z);
    tbb::parallel_for(0, (k1 - k0) * dims.y, [&](int row) {
      const int k = k0 + row / dims.y, j = row % dims.y;
      std::uint8_t* at = block.data() + std::size_t(row) * std::size_t(dims.x);
      for (int i = 0; i < dims.x; ++i) at[i] = syntheticCtValue(i, j, k, dims);
    });
    out.write(reinterpret_cast<const char*>(block.data()), std::streamsize(plane * std::size_t(k1 - k0)));
  }
  if (!out) throw std::runtime_error("cannot write " + path.string());
}

}  // namespace nyqvol::test
