/// @file empty_cells.h
/// The one classifier of macro-cells for a transfer function (the empty-space skip's tables):
/// a cell is empty where the integrand a march reads is exactly zero over the cell's value range;
/// internal to the render part. MacroCells::classify (the transfer function itself, a
/// pre-integration table) and the plan (the float integrator's tables) all classify through it.
#pragma once

#include <glm/glm.hpp>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace nyqvol {

/// Per cell of `ranges` (value [lo, hi] per macro-cell), 1 where `zeroOver(lo, hi)` holds over
/// the range widened by a few float ulps (trilinear interpolation of values in [lo, hi] stays
/// within that), plus the smallest float when `denormPad` (without it a cell of zeros is [0, 0]:
/// trilinear weights of zeros give exactly 0, which reads table entry 0 alone).
template <class ZeroOver>
std::vector<std::uint8_t> classifyEmptyCells(const std::vector<glm::vec2>& ranges, const ZeroOver& zeroOver,
                                             bool denormPad) {
  std::vector<std::uint8_t> empty(ranges.size());
  tbb::parallel_for(std::size_t(0), ranges.size(), [&](std::size_t i) {
    const float lo = ranges[i].x, hi = ranges[i].y;
    const float pad = 4.0f * std::numeric_limits<float>::epsilon() * std::max(std::abs(lo), std::abs(hi)) +
                      (denormPad ? std::numeric_limits<float>::denorm_min() : 0.0f);
    empty[i] = zeroOver(lo - pad, hi + pad) ? 1 : 0;
  });
  return empty;
}

}  // namespace nyqvol
