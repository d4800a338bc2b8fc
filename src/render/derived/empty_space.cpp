#include <nyqvol/data/sampler.h>
#include <nyqvol/render/empty_space.h>
#include <nyqvol/theory/preintegration.h>

#include "render/derived/empty_cells.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>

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

/// lo[i] = min(lo[i], row[i]) and hi[i] = max(hi[i], row[i]) for i < n. The arrays do not
/// overlap (restrict): without that promise GCC keeps 8-bit voxels scalar, one byte per cmov.
template <class T>
void foldRow(const T* __restrict row, T* __restrict lo, T* __restrict hi, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    lo[i] = std::min(lo[i], row[i]);
    hi[i] = std::max(hi[i], row[i]);
  }
}

}  // namespace

MacroCells::MacroCells(const DenseGrid& grid) : mLo(grid.lo), mDims(grid.dims) {
  // Separable, in the voxels' own type (float(T) is exact and monotone, so min and max commute
  // with it): per slab of cells along z, each voxel row is folded by elementwise min and max into
  // one accumulator row per cell row (y) whose footprint holds it, a loop the compiler vectorises;
  // then each cell reduces its x footprint of its accumulator row. One task per slab owns its
  // cells (rows in two slabs' footprints are read by both). Min and max are exact: this is the
  // brute-force pass's result.
  mCells = cellsFor(mDims);
  const Footprints f(mDims, mCells);
  const std::size_t nx = std::size_t(mDims.x), cx = std::size_t(mCells.x), cy = std::size_t(mCells.y);
  mRanges.resize(cx * cy * std::size_t(mCells.z));
  grid.visit([&](const auto* values) {
    using T = std::remove_const_t<std::remove_pointer_t<decltype(values)>>;
    tbb::parallel_for(tbb::blocked_range<int>(0, mCells.z), [&](const tbb::blocked_range<int>& r) {
      std::vector<T> lows(cy * nx), highs(cy * nx);
      for (int cz = r.begin(); cz != r.end(); ++cz) {
        std::fill(lows.begin(), lows.end(), std::numeric_limits<T>::max());
        std::fill(highs.begin(), highs.end(), std::numeric_limits<T>::lowest());
        for (int k = f.v0[2][std::size_t(cz)]; k <= f.v1[2][std::size_t(cz)]; ++k)
          for (int j = 0; j < mDims.y; ++j) {
            const T* row = values + grid.index(0, j, k);
            for (int y = f.first[1][std::size_t(j)]; y <= f.last[1][std::size_t(j)]; ++y)
              foldRow(row, lows.data() + std::size_t(y) * nx, highs.data() + std::size_t(y) * nx, nx);
          }
        glm::vec2* out = mRanges.data() + std::size_t(cz) * cx * cy;
        for (std::size_t y = 0; y < cy; ++y) {
          const T* lo = lows.data() + y * nx;
          const T* hi = highs.data() + y * nx;
          for (std::size_t c = 0; c < cx; ++c) {
            T a = lo[f.v0[0][c]], b = hi[f.v0[0][c]];
            for (int i = f.v0[0][c] + 1; i <= f.v1[0][c]; ++i) {
              a = std::min(a, lo[i]);
              b = std::max(b, hi[i]);
            }
            out[y * cx + c] = glm::vec2(float(a), float(b));
          }
        }
      }
    });
  });
}

namespace {

/// Squared gradient magnitudes of one voxel row, x from 0 to n.x - 1, given the rows above and
/// below it in y and z (the row itself where the box ends: one-sided differences).
///
/// Integer voxels: 4 |grad f|^2 as an integer, central differences weighted 1, one-sided ones 4
/// (their span is 1, not 2), none 0. Every term of the double rule below is an exact multiple of
/// 1/4 far below 2^53, so this is that rule's value times 4 exactly, in integer arithmetic that
/// vectorises (Acc: int32 for 8-bit voxels, int64 for 16-bit; `out` restrict, since 8-bit
/// voxels are a character type that may alias anything).
template <class Acc, class T>
void squaredRow(const T* row, const T* yUp, const T* yDown, const T* zUp, const T* zDown, int spanY, int spanZ, int nx,
                Acc* __restrict out) {
  const auto weight = [](int span) { return span == 2 ? Acc(1) : span == 1 ? Acc(4) : Acc(0); };
  const Acc wy = weight(spanY), wz = weight(spanZ);
  const auto yz = [&](int i) {
    const Acc dy = Acc(yUp[i]) - Acc(yDown[i]), dz = Acc(zUp[i]) - Acc(zDown[i]);
    return wy * dy * dy + wz * dz * dz;
  };
  if (nx == 1) {
    out[0] = yz(0);
    return;
  }
  const Acc first = Acc(row[1]) - Acc(row[0]), last = Acc(row[nx - 1]) - Acc(row[nx - 2]);
  out[0] = Acc(4) * first * first + yz(0);
  for (int i = 1; i < nx - 1; ++i) {
    const Acc d = Acc(row[i + 1]) - Acc(row[i - 1]);
    out[i] = d * d + yz(i);
  }
  out[nx - 1] = Acc(4) * last * last + yz(nx - 1);
}

/// Float voxels: |grad f|^2 in double, gradientMagnitudeGrid()'s rule (1 / span per axis: 1/2
/// central, 1 one-sided, 0 along an axis of one voxel; multiplying by these is exact, as
/// dividing by the span is).
template <>
void squaredRow<double, float>(const float* row, const float* yUp, const float* yDown, const float* zUp,
                               const float* zDown, int spanY, int spanZ, int nx, double* __restrict out) {
  const auto inverse = [](int span) { return span == 2 ? 0.5 : span == 1 ? 1.0 : 0.0; };
  const double iy = inverse(spanY), iz = inverse(spanZ);
  const auto yz = [&](int i, double gx) {
    const double gy = (double(yUp[i]) - double(yDown[i])) * iy;
    const double gz = (double(zUp[i]) - double(zDown[i])) * iz;
    return gx * gx + gy * gy + gz * gz;
  };
  if (nx == 1) {
    out[0] = yz(0, 0.0);
    return;
  }
  out[0] = yz(0, double(row[1]) - double(row[0]));
  for (int i = 1; i < nx - 1; ++i) out[i] = yz(i, (double(row[i + 1]) - double(row[i - 1])) * 0.5);
  out[nx - 1] = yz(nx - 1, double(row[nx - 1]) - double(row[nx - 2]));
}

/// The accumulator of squaredRow for voxels of type T, and |grad f| from it.
template <class T>
using SquaredOf = std::conditional_t<std::is_same_v<T, float>, double,
                                     std::conditional_t<(sizeof(T) == 1), std::int32_t, std::int64_t>>;
template <class T>
double squaredMagnitude(SquaredOf<T> s) {
  if constexpr (std::is_same_v<T, float>)
    return s;
  else
    return double(s) * 0.25;
}

}  // namespace

std::vector<glm::vec2> gradientCellRanges(const DenseGrid& grid) {
  const glm::ivec3 n = grid.dims, cells = MacroCells::cellsFor(n);
  const Footprints f(n, cells);
  const std::size_t cx = std::size_t(cells.x), cy = std::size_t(cells.y);
  const std::size_t sy = std::size_t(n.x), sz = std::size_t(n.x) * std::size_t(n.y);
  std::vector<glm::vec2> ranges(cx * cy * std::size_t(cells.z));
  grid.visit([&](const auto* v) {
    using T = std::remove_const_t<std::remove_pointer_t<decltype(v)>>;
    using Acc = SquaredOf<T>;
    // One task per slab of cells along z owns those cells: no atomics, the same result whatever
    // the schedule. Per voxel row, the squared magnitudes first (the x loop has no branches
    // inside the border), then their maxima per cell footprint, folded into the row's cells.
    tbb::parallel_for(tbb::blocked_range<int>(0, cells.z), [&](const tbb::blocked_range<int>& r) {
      std::vector<Acc> best(cx * cy), squared(std::size_t(n.x)), rowBest(cx);
      for (int cz = r.begin(); cz != r.end(); ++cz) {
        std::fill(best.begin(), best.end(), Acc(0));
        for (int k = f.v0[2][std::size_t(cz)]; k <= f.v1[2][std::size_t(cz)]; ++k) {
          const int kd = k > 0 ? 1 : 0, ku = k < n.z - 1 ? 1 : 0;
          for (int j = 0; j < n.y; ++j) {
            const int jd = j > 0 ? 1 : 0, ju = j < n.y - 1 ? 1 : 0;
            const T* row = v + std::size_t(k) * sz + std::size_t(j) * sy;
            squaredRow<Acc>(row, row + std::size_t(ju) * sy, row - std::size_t(jd) * sy, row + std::size_t(ku) * sz,
                            row - std::size_t(kd) * sz, jd + ju, kd + ku, n.x, squared.data());
            for (std::size_t c = 0; c < cx; ++c) {
              Acc m = 0;
              for (int i = f.v0[0][c]; i <= f.v1[0][c]; ++i) m = std::max(m, squared[std::size_t(i)]);
              rowBest[c] = m;
            }
            for (int y = f.first[1][std::size_t(j)]; y <= f.last[1][std::size_t(j)]; ++y) {
              Acc* cell = best.data() + std::size_t(y) * cx;
              for (std::size_t c = 0; c < cx; ++c) cell[c] = std::max(cell[c], rowBest[c]);
            }
          }
        }
        // float(sqrt(.)) is monotone: the largest rounded magnitude is the rounded largest.
        glm::vec2* out = ranges.data() + std::size_t(cz) * best.size();
        for (std::size_t c = 0; c < best.size(); ++c)
          out[c] = glm::vec2(0.0f, float(std::sqrt(squaredMagnitude<T>(best[c]))));
      }
    });
  });
  return ranges;
}

std::vector<std::uint8_t> MacroCells::classify(const TransferFunction& tf) const {
  return classifyEmptyCells(
      mRanges, [&](float lo, float hi) { return tf.zeroExtinctionOver(lo, hi); }, true);
}

std::vector<std::uint8_t> MacroCells::classify(const PreintegrationTable& table) const {
  // The table reads a value exactly on a node from that node alone: a cell of zeros, [0, 0],
  // must not reach the next node (the cloud's tau rises right above 0).
  return classifyEmptyCells(
      mRanges, [&](float lo, float hi) { return table.zeroOver(lo, hi); }, false);
}

}  // namespace nyqvol
