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
  grid.visit([&](const auto* values) {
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
                const float v = float(values[grid.index(i, j, k)]);
                lo = std::min(lo, v);
                hi = std::max(hi, v);
              }
          mRanges[(std::size_t(cz) * std::size_t(mCells.y) + std::size_t(cy)) * std::size_t(mCells.x) +
                  std::size_t(cx)] = glm::vec2(lo, hi);
        }
  });
  });
}

std::vector<glm::vec2> gradientCellRanges(const DenseGrid& grid) {
  constexpr int kB = MacroCells::kCellVoxels;
  const glm::ivec3 n = grid.dims, cells = MacroCells::cellsFor(n);
  // Per axis and voxel, the cells whose footprint [c kB - 1, (c + 1) kB + 1] (the last cell to
  // the border) holds it: at most two.
  std::vector<int> first[3], last[3];
  for (int a = 0; a < 3; ++a) {
    first[a].resize(std::size_t(n[a]));
    last[a].resize(std::size_t(n[a]));
    for (int x = 0; x < n[a]; ++x) {
      first[a][std::size_t(x)] = std::clamp((x - 9 + kB - 1 + kB) / kB - 1, 0, cells[a] - 1);  // ceil((x - 9) / kB)
      last[a][std::size_t(x)] = std::min((x + 1) / kB, cells[a] - 1);
    }
  }
  const std::size_t sy = std::size_t(n.x), sz = std::size_t(n.x) * std::size_t(n.y);
  std::vector<glm::vec2> ranges(std::size_t(cells.x) * std::size_t(cells.y) * std::size_t(cells.z));
  grid.visit([&](const auto* v) {
    // One task per slab of cells along z owns those cells: no atomics, the same result whatever
    // the schedule. A voxel row shared by two slabs is differenced by both.
    tbb::parallel_for(tbb::blocked_range<int>(0, cells.z), [&](const tbb::blocked_range<int>& r) {
      std::vector<double> best(std::size_t(cells.x) * std::size_t(cells.y));
      for (int cz = r.begin(); cz != r.end(); ++cz) {
        std::fill(best.begin(), best.end(), 0.0);
        const int z0 = std::max(0, cz * kB - 1), z1 = cz == cells.z - 1 ? n.z - 1 : std::min(n.z - 1, (cz + 1) * kB + 1);
        for (int k = z0; k <= z1; ++k) {
          const int kd = k > 0 ? 1 : 0, ku = k < n.z - 1 ? 1 : 0;
          for (int j = 0; j < n.y; ++j) {
            const int jd = j > 0 ? 1 : 0, ju = j < n.y - 1 ? 1 : 0;
            const std::size_t row = std::size_t(k) * sz + std::size_t(j) * sy;
            const int cy0 = first[1][std::size_t(j)], cy1 = last[1][std::size_t(j)];
            for (int i = 0; i < n.x; ++i) {
              const int id = i > 0 ? 1 : 0, iu = i < n.x - 1 ? 1 : 0;
              const std::size_t at = row + std::size_t(i);
              const auto diff = [&](std::size_t up, std::size_t down, int span) {
                return span == 0 ? 0.0 : (double(float(v[up])) - double(float(v[down]))) / double(span);
              };
              const double gx = diff(at + std::size_t(iu), at - std::size_t(id), id + iu);
              const double gy = diff(at + std::size_t(ju) * sy, at - std::size_t(jd) * sy, jd + ju);
              const double gz = diff(at + std::size_t(ku) * sz, at - std::size_t(kd) * sz, kd + ku);
              const double s = gx * gx + gy * gy + gz * gz;
              if (!(s > 0.0)) continue;
              const int cx0 = first[0][std::size_t(i)], cx1 = last[0][std::size_t(i)];
              for (int cy = cy0; cy <= cy1; ++cy)
                for (int cx = cx0; cx <= cx1; ++cx) {
                  double& b = best[std::size_t(cy) * std::size_t(cells.x) + std::size_t(cx)];
                  b = std::max(b, s);
                }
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
