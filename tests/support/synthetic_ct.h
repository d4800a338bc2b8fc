/// @file synthetic_ct.h
/// A CT-like 8-bit field for large-volume tests: a smooth ellipsoidal body (about 90) with hashed
/// noise (+-6 inside it) and two thin high-contrast shells (about 240 at radii 0.5 and 0.3 of the
/// box), integers in [0, 255]; written straight to a raw file slab by slab, so a volume larger
/// than memory can be made.
#pragma once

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
  for (const double r0 : {0.5, 0.3}) v += 150.0 * std::exp(-std::pow((r - r0) / shellWidth, 2.0));
  return std::uint8_t(std::clamp(std::round(v), 0.0, 255.0));
}

/// Writes the field as raw uint8 (x fastest), one z slice at a time.
inline void writeSyntheticCtRaw(const std::filesystem::path& path, glm::ivec3 dims) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  std::vector<std::uint8_t> slice(std::size_t(dims.x) * std::size_t(dims.y));
  for (int k = 0; k < dims.z; ++k) {
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i) slice[std::size_t(j) * std::size_t(dims.x) + std::size_t(i)] = syntheticCtValue(i, j, k, dims);
    out.write(reinterpret_cast<const char*>(slice.data()), std::streamsize(slice.size()));
  }
  if (!out) throw std::runtime_error("cannot write " + path.string());
}

}  // namespace nyqvol::test
