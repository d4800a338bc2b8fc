/// @file sample_compare.h
/// Two reconstructions of one domain compared sample by sample, bit for bit (the chunked copy
/// and the chunked view against the dense copy's FastVolume).
#pragma once

#include <glm/glm.hpp>

#include <cmath>
#include <cstddef>
#include <cstring>
#include <random>

namespace nyqvol::test {

inline bool sameBits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }

/// Samples at which a and b (both with value(dvec3) in the domain's index frame and valueAt(vec3)
/// relative to lo) differ in any bit: `count` random positions in and just around the box
/// [lo, lo + dims - 1], every 7th floored onto voxel centres and cell faces, each in double and
/// in float.
template <class A, class B>
std::size_t differingSamples(const A& a, const B& b, glm::ivec3 lo, glm::ivec3 dims, int count, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-0.05, 1.05);
  std::size_t differ = 0;
  for (int n = 0; n < count; ++n) {
    glm::dvec3 p;
    for (int k = 0; k < 3; ++k) p[k] = double(lo[k]) + unit(rng) * double(dims[k] - 1);
    if (n % 7 == 0) p = glm::floor(p);
    differ += !sameBits(a.value(p), b.value(p));
    const glm::vec3 q(p - glm::dvec3(lo));
    differ += !sameBits(a.valueAt(q), b.valueAt(q));
  }
  return differ;
}

}  // namespace nyqvol::test
