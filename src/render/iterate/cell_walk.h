/// @file cell_walk.h
/// The interval iterator: a 3D DDA (Amanatides–Woo) over the macro-cells a ray crosses, handing
/// out each cell with its [enter, exit) interval of the ray parameter; internal to the render part.
#pragma once

#include <nyqvol/render/empty_space.h>

#include <glm/glm.hpp>

#include <cmath>
#include <cstddef>
#include <limits>

namespace nyqvol {

/// Walks the macro-cells of `cells` along origin + t dir for t in [t0, t1]. The intervals
/// partition [t0, t1] exactly: each cell's enter is the previous one's exit, the first enter is
/// t0 and the last exit is t1. Copyable: a copy advanced ahead is a look-ahead.
class CellWalk {
 public:
  CellWalk(const EmptySpaceSkipper& cells, const glm::dvec3& origin, const glm::dvec3& dir, double t0, double t1)
      : mCells(&cells), mOrigin(origin), mT1(t1), mEnter(t0) {
    const glm::dvec3 p = origin + dir * t0;
    for (int a = 0; a < 3; ++a) {
      const double x = (p[a] - cells.lo[a]) * (1.0 / MacroCells::kCellVoxels);
      int c = x <= 0.0 ? 0 : int(x);
      mCell[a] = c >= cells.cells[a] ? cells.cells[a] - 1 : c;
      mStep[a] = dir[a] > 0.0 ? 1 : (dir[a] < 0.0 ? -1 : 0);
      mInvDir[a] = mStep[a] != 0 ? 1.0 / dir[a] : 0.0;
    }
    settle();
  }

  /// Flat index of the current cell (x fastest), and whether the skipper marks it empty.
  std::size_t index() const {
    return (std::size_t(mCell.z) * std::size_t(mCells->cells.y) + std::size_t(mCell.y)) * std::size_t(mCells->cells.x) +
           std::size_t(mCell.x);
  }
  bool empty() const { return mCells->empty[index()] != 0; }
  double enter() const { return mEnter; }
  double exit() const { return mExit; }
  /// The current cell is the last one (its exit is t1).
  bool last() const { return mLast; }
  /// Moves to the next cell; only when !last().
  void next() {
    mCell[mAxis] += mStep[mAxis];
    mEnter = mExit;
    settle();
  }

 private:
  /// The current cell's exit: the nearest face ahead, or t1 when that is beyond t1 or leaves the grid.
  void settle() {
    double t = std::numeric_limits<double>::infinity();
    mAxis = 0;
    for (int a = 0; a < 3; ++a) {
      if (mStep[a] == 0) continue;
      const double face = mCells->lo[a] + double(mStep[a] > 0 ? mCell[a] + 1 : mCell[a]) * MacroCells::kCellVoxels;
      const double ta = (face - mOrigin[a]) * mInvDir[a];
      if (ta < t) {
        t = ta;
        mAxis = a;
      }
    }
    const int nextCell = mCell[mAxis] + mStep[mAxis];
    // max(t, enter) keeps the intervals ordered when rounding puts a face behind the entry.
    mLast = !(t < mT1) || mStep[mAxis] == 0 || nextCell < 0 || nextCell >= mCells->cells[mAxis];
    mExit = mLast ? mT1 : std::max(t, mEnter);
  }

  const EmptySpaceSkipper* mCells;
  glm::dvec3 mOrigin, mInvDir{0.0};
  double mT1, mEnter, mExit = 0.0;
  glm::ivec3 mCell{0}, mStep{0};
  int mAxis = 0;
  bool mLast = true;
};

}  // namespace nyqvol
