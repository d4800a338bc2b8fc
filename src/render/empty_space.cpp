#include <nyqvol/render/empty_space.h>
#include <nyqvol/data/sampler.h>
#include <nyqvol/theory/preintegration.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include <limits>

namespace nyqvol {

glm::ivec3 MacroCells::cellsFor(glm::ivec3 dims) {
  glm::ivec3 cells;
  for (int a = 0; a < 3; ++a) cells[a] = std::max(1, (dims[a] - 1 + kCellVoxels - 1) / kCellVoxels);
  return cells;
}

MacroCells::MacroCells(glm::ivec3 lo, glm::ivec3 dims, std::vector<glm::vec2> ranges)
    : mLo(lo), mDims(dims), mCells(cellsFor(dims)), mRanges(std::move(ranges)) {
  if (mRanges.size() != std::size_t(mCells.x) * std::size_t(mCells.y) * std::size_t(mCells.z))
    throw std::invalid_argument("MacroCells: " + std::to_string(mRanges.size()) + " ranges for " +
                                std::to_string(mCells.x) + "x" + std::to_string(mCells.y) + "x" +
                                std::to_string(mCells.z) + " cells");
}

MacroCells::MacroCells(const DenseGrid& grid) : mLo(grid.lo), mDims(grid.dims) {
  constexpr int kB = kCellVoxels;
  // Cells cover [0, dims - 1] in local coordinates; a point at dims - 1 belongs to the last cell.
  mCells = cellsFor(mDims);
  mRanges.resize(std::size_t(mCells.x) * std::size_t(mCells.y) * std::size_t(mCells.z));
  tbb::parallel_for(tbb::blocked_range<int>(0, mCells.z), [&](const tbb::blocked_range<int>& r) {
    for (int cz = r.begin(); cz != r.end(); ++cz)
      for (int cy = 0; cy < mCells.y; ++cy)
        for (int cx = 0; cx < mCells.x; ++cx) {
          const glm::ivec3 c(cx, cy, cz);
          glm::ivec3 v0, v1;
          for (int a = 0; a < 3; ++a) {
            v0[a] = std::max(0, c[a] * kB - 1);
            v1[a] = std::min(mDims[a] - 1, (c[a] + 1) * kB + 1);
          }
          // The last cell per axis also holds the points up to dims - 1.
          for (int a = 0; a < 3; ++a)
            if (c[a] == mCells[a] - 1) v1[a] = mDims[a] - 1;
          float lo = std::numeric_limits<float>::infinity(), hi = -lo;
          for (int k = v0.z; k <= v1.z; ++k)
            for (int j = v0.y; j <= v1.y; ++j)
              for (int i = v0.x; i <= v1.x; ++i) {
                const float v = grid.at(i, j, k);
                lo = std::min(lo, v);
                hi = std::max(hi, v);
              }
          mRanges[(std::size_t(cz) * std::size_t(mCells.y) + std::size_t(cy)) * std::size_t(mCells.x) +
                  std::size_t(cx)] = glm::vec2(lo, hi);
        }
  });
}

namespace {

/// Per cell, whether `zeroOver(lo, hi)` holds over its range widened by a few float ulps
/// (trilinear interpolation of values in [lo, hi] stays within that), plus the smallest float
/// when `denormPad` (without it a cell of zeros is [0, 0]: trilinear weights of zeros give 0).
template <class ZeroOver>
std::vector<std::uint8_t> classifyRanges(const std::vector<glm::vec2>& ranges, const ZeroOver& zeroOver,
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

}  // namespace

std::vector<std::uint8_t> MacroCells::classify(const TransferFunction& tf) const {
  return classifyRanges(mRanges, [&](float lo, float hi) { return tf.zeroExtinctionOver(lo, hi); }, true);
}

std::vector<std::uint8_t> MacroCells::classify(const PreintegrationTable& table) const {
  // The table reads a value exactly on a node from that node alone: a cell of zeros, [0, 0],
  // must not reach the next node (the cloud's tau rises right above 0).
  return classifyRanges(mRanges, [&](float lo, float hi) { return table.zeroOver(lo, hi); }, false);
}

}  // namespace nyqvol
