/// @file empty_space.h
/// Transfer-function-aware empty-space skipping: macro-cells holding the value range of their
/// trilinear footprint, classified per transfer function, and the per-ray query the march uses.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/theory/transfer_function.h>

#include <glm/glm.hpp>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <vector>

namespace nyqvol {

struct DenseGrid;           // data/sampler.h
class PreintegrationTable;  // theory/preintegration.h

/// Macro-cells of kCellVoxels^3 voxels over a DenseGrid. Cell c covers the index box
/// lo + [c, c + 1] * kCellVoxels (the last cell per axis is clamped to the domain). Its range is
/// the min and max voxel value over every voxel a trilinear sample inside the box can read,
/// dilated by one voxel for rounding: lo + [c kCellVoxels - 1, (c + 1) kCellVoxels + 1],
/// clamped to the domain. Inactive voxels take part with the background value they hold.
/// Independent of the transfer function: built once per volume.
class NYQVOL_API MacroCells {
 public:
  static constexpr int kCellVoxels = 8;

  /// TBB-parallel over cells; deterministic.
  explicit MacroCells(const DenseGrid& grid);
  /// Cells over the box lo + [0, dims - 1] with ranges computed elsewhere (x fastest, one per
  /// cell of cellsFor(dims)). @throw std::invalid_argument when the count does not match.
  MacroCells(glm::ivec3 lo, glm::ivec3 dims, std::vector<glm::vec2> ranges);
  /// Cells per axis over a box of `dims` voxels: ceil((dims - 1) / kCellVoxels), at least 1.
  static glm::ivec3 cellsFor(glm::ivec3 dims);

  /// Per cell, 1 where tau = 0 over the whole range (TransferFunction::zeroExtinctionOver, with
  /// the range widened by a few float ulps for trilinear rounding), else 0. The only part that
  /// depends on the transfer function: rebuild this when it changes.
  std::vector<std::uint8_t> classify(const TransferFunction& tf) const;
  /// The same for pre-integrated segments: 1 where every segment with both ends in the cell reads
  /// opacity 0 from `table` (PreintegrationTable::zeroOver).
  std::vector<std::uint8_t> classify(const PreintegrationTable& table) const;

  glm::ivec3 cells() const { return mCells; }
  glm::ivec3 lo() const { return mLo; }
  const std::vector<glm::vec2>& ranges() const { return mRanges; }
  std::size_t memoryBytes() const { return mRanges.size() * sizeof(glm::vec2); }

 private:
  glm::ivec3 mLo, mDims, mCells;
  std::vector<glm::vec2> mRanges;  // (min, max) per cell, x fastest
};

/// Per macro-cell of MacroCells(grid), (0, m) with m the largest |grad f| over the voxels of the
/// cell's footprint: central differences of the voxel values (f(i+1) - f(i-1)) / 2 per axis,
/// one-sided at the box's border, zero along an axis of one voxel, in double, the magnitude
/// rounded to float: gradientMagnitudeGrid()'s rule, so each m is the largest value of that grid
/// over the footprint, bit for bit, without building it (nor its 4 bytes per voxel). The largest
/// m of all cells is max|f'|. TBB-parallel over slabs of cells; deterministic.
NYQVOL_API std::vector<glm::vec2> gradientCellRanges(const DenseGrid& grid);

/// The per-render view the march queries: which cell a point is in, whether it is empty, and
/// where a ray leaves it.
struct EmptySpaceSkipper {
  const std::uint8_t* empty = nullptr;
  glm::ivec3 cells{0};
  glm::dvec3 lo{0.0};

  /// The cell holding index-space point p (clamped), and whether it is empty.
  bool emptyAt(const glm::dvec3& p, glm::ivec3& cell) const {
    for (int a = 0; a < 3; ++a) {
      const double x = (p[a] - lo[a]) * (1.0 / MacroCells::kCellVoxels);
      int c = x <= 0.0 ? 0 : int(x);
      cell[a] = c >= cells[a] ? cells[a] - 1 : c;
    }
    return empty[(std::size_t(cell.z) * std::size_t(cells.y) + std::size_t(cell.y)) * std::size_t(cells.x) +
                 std::size_t(cell.x)] != 0;
  }

  /// The ray parameter where origin + t dir leaves the box of `cell`.
  double exitT(const glm::dvec3& origin, const glm::dvec3& dir, const glm::ivec3& cell) const {
    double t = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) {
      if (dir[a] == 0.0) continue;
      const double face = lo[a] + double(dir[a] > 0.0 ? cell[a] + 1 : cell[a]) * MacroCells::kCellVoxels;
      t = std::min(t, (face - origin[a]) / dir[a]);
    }
    return t;
  }
};

}  // namespace nyqvol
