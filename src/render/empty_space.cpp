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

namespace {

/// Per axis, the voxel footprint of each cell, [c kB - 1, (c + 1) kB + 1] clamped to the box (the
/// last cell to its end), and for each voxel the cells whose footprint holds it (at most two).
struct Footprints {
  std::vector<int> v0[3], v1[3], first[3], last[3];
  Footprints(glm::ivec3 n, glm::ivec3 cells) {
    constexpr int kB = MacroCells::kCellVoxels;
    for (int a = 0; a < 3; ++a) {
      v0[a].resize(std::size_t(cells[a]));
      v1[a].resize(std::size_t(cells[a]));
      for (int c = 0; c < cells[a]; ++c) {
        v0[a][std::size_t(c)] = std::max(0, c * kB - 1);
        v1[a][std::size_t(c)] = c == cells[a] - 1 ? n[a] - 1 : std::min(n[a] - 1, (c + 1) * kB + 1);
      }
      first[a].assign(std::size_t(n[a]), cells[a]);
      last[a].assign(std::size_t(n[a]), -1);
      for (int c = 0; c < cells[a]; ++c)
        for (int x = v0[a][std::size_t(c)]; x <= v1[a][std::size_t(c)]; ++x) {
          first[a][std::size_t(x)] = std::min(first[a][std::size_t(x)], c);
          last[a][std::size_t(x)] = std::max(last[a][std::size_t(x)], c);
        }
    }
  }
};

}  // namespace

MacroCells::MacroCells(const DenseGrid& grid) : mLo(grid.lo), mDims(grid.dims) {
  // Separable: per voxel row, the min and max over each cell's x footprint; folded into the cells
  // whose y footprint holds the row; one task per slab of cells along z (rows shared by two slabs
  // are read by both). Min and max are exact, so this is the brute-force pass's result.
  mCells = cellsFor(mDims);
  const Footprints f(mDims, mCells);
  const std::size_t cx = std::size_t(mCells.x), cy = std::size_t(mCells.y);
  mRanges.resize(cx * cy * std::size_t(mCells.z));
  grid.visit([&](const auto* values) {
    tbb::parallel_for(tbb::blocked_range<int>(0, mCells.z), [&](const tbb::blocked_range<int>& r) {
      std::vector<float> rowLo(cx), rowHi(cx);
      for (int cz = r.begin(); cz != r.end(); ++cz) {
        glm::vec2* out = mRanges.data() + std::size_t(cz) * cx * cy;
        std::fill(out, out + cx * cy,
                  glm::vec2(std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity()));
        for (int k = f.v0[2][std::size_t(cz)]; k <= f.v1[2][std::size_t(cz)]; ++k)
          for (int j = 0; j < mDims.y; ++j) {
            const auto* row = values + grid.index(0, j, k);
            for (std::size_t c = 0; c < cx; ++c) {
              float lo = float(row[f.v0[0][c]]), hi = lo;
              for (int i = f.v0[0][c] + 1; i <= f.v1[0][c]; ++i) {
                const float v = float(row[i]);
                lo = std::min(lo, v);
                hi = std::max(hi, v);
              }
              rowLo[c] = lo;
              rowHi[c] = hi;
            }
            for (int y = f.first[1][std::size_t(j)]; y <= f.last[1][std::size_t(j)]; ++y) {
              glm::vec2* cell = out + std::size_t(y) * cx;
              for (std::size_t c = 0; c < cx; ++c) {
                cell[c].x = std::min(cell[c].x, rowLo[c]);
                cell[c].y = std::max(cell[c].y, rowHi[c]);
              }
            }
          }
      }
    });
  });
}

std::vector<glm::vec2> gradientCellRanges(const DenseGrid& grid) {
  const glm::ivec3 n = grid.dims, cells = MacroCells::cellsFor(n);
  const Footprints f(n, cells);
  const std::size_t cx = std::size_t(cells.x), cy = std::size_t(cells.y);
  const std::size_t sy = std::size_t(n.x), sz = std::size_t(n.x) * std::size_t(n.y);
  std::vector<glm::vec2> ranges(cx * cy * std::size_t(cells.z));
  // 1 / span of a difference: 0 along an axis of one voxel (the two ends coincide: a difference
  // of 0), 1 one-sided, 1/2 central; multiplying by these is exact, as dividing by the span is.
  const auto inverseSpan = [](int span) { return span == 2 ? 0.5 : span == 1 ? 1.0 : 0.0; };
  grid.visit([&](const auto* v) {
    // One task per slab of cells along z owns those cells: no atomics, the same result whatever
    // the schedule. Per voxel row, the squared magnitudes first (the x loop has no branches
    // inside the border), then their maxima per cell footprint, folded into the row's cells.
    tbb::parallel_for(tbb::blocked_range<int>(0, cells.z), [&](const tbb::blocked_range<int>& r) {
      std::vector<double> best(cx * cy), squared(std::size_t(n.x)), rowBest(cx);
      for (int cz = r.begin(); cz != r.end(); ++cz) {
        std::fill(best.begin(), best.end(), 0.0);
        for (int k = f.v0[2][std::size_t(cz)]; k <= f.v1[2][std::size_t(cz)]; ++k) {
          const int kd = k > 0 ? 1 : 0, ku = k < n.z - 1 ? 1 : 0;
          for (int j = 0; j < n.y; ++j) {
            const int jd = j > 0 ? 1 : 0, ju = j < n.y - 1 ? 1 : 0;
            const auto* row = v + std::size_t(k) * sz + std::size_t(j) * sy;
            const auto* yUp = row + std::size_t(ju) * sy;
            const auto* yDown = row - std::size_t(jd) * sy;
            const auto* zUp = row + std::size_t(ku) * sz;
            const auto* zDown = row - std::size_t(kd) * sz;
            const double iy = inverseSpan(jd + ju), iz = inverseSpan(kd + ku);
            const auto yz = [&](int i, double gx) {
              const double gy = (double(float(yUp[i])) - double(float(yDown[i]))) * iy;
              const double gz = (double(float(zUp[i])) - double(float(zDown[i]))) * iz;
              return gx * gx + gy * gy + gz * gz;
            };
            if (n.x == 1) {
              squared[0] = yz(0, 0.0);
            } else {
              squared[0] = yz(0, double(float(row[1])) - double(float(row[0])));
              for (int i = 1; i < n.x - 1; ++i) squared[std::size_t(i)] = yz(i, (double(float(row[i + 1])) - double(float(row[i - 1]))) * 0.5);
              squared[std::size_t(n.x - 1)] = yz(n.x - 1, double(float(row[n.x - 1])) - double(float(row[n.x - 2])));
            }
            for (std::size_t c = 0; c < cx; ++c) {
              double m = 0.0;
              for (int i = f.v0[0][c]; i <= f.v1[0][c]; ++i) m = std::max(m, squared[std::size_t(i)]);
              rowBest[c] = m;
            }
            for (int y = f.first[1][std::size_t(j)]; y <= f.last[1][std::size_t(j)]; ++y) {
              double* cell = best.data() + std::size_t(y) * cx;
              for (std::size_t c = 0; c < cx; ++c) cell[c] = std::max(cell[c], rowBest[c]);
            }
          }
        }
        // float(sqrt(.)) is monotone: the largest rounded magnitude is the rounded largest.
        glm::vec2* out = ranges.data() + std::size_t(cz) * best.size();
        for (std::size_t c = 0; c < best.size(); ++c) out[c] = glm::vec2(0.0f, float(std::sqrt(best[c])));
      }
    });
  });
  return ranges;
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
