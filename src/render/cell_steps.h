/// @file cell_steps.h
/// Adaptive sampling with one step per macro-cell over the interval iterator: the segment walk
/// both integrators share, and the reference integrator's march over it; internal to the render
/// part.
#pragma once

#include "render/cell_walk.h"
#include "render/march.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>

namespace nyqvol {

/// A run of equal adaptive segments inside one macro-cell: segment j (0 <= j < n) is
/// [a + j s, a + (j + 1) s], every one of them within the cell (`cell`, the walk's flat index).
struct AdaptiveRun {
  double a = 0.0, s = 0.0;
  std::uint64_t n = 0;
  std::size_t cell = 0;
  double start(std::uint64_t j) const { return a + double(j) * s; }
};

struct CellSteps;

/// One ray's adaptive segments as a resumable sequence (CellSteps' rule, below): runs of equal
/// segments inside a cell are handed out whole (AdaptiveRun), the others (the jittered first
/// segment, those that reach into later cells, a constant cell's, the ray's shortened last one)
/// one at a time through a callback. The scalar marches and the packet march (fast_packets.cpp)
/// all consume it, so they walk the same segments.
class AdaptiveCursor {
 public:
  inline AdaptiveCursor(const CellSteps& steps, const IndexRay& ray, RayResult& r);
  /// The next run, after the single segments before it (single(a, e, s) samples one and returns
  /// false once the ray is opaque; s: the step chosen, before clipping at an empty cell or t1).
  /// False when the ray is done or a single segment ended it. Segments and runs whose midpoint
  /// lies in a foreign cell (CellSteps::foreign) are walked and not handed on.
  template <class Single>
  bool next(Single&& single, RayResult& r, AdaptiveRun& run);

 private:
  /// Full segments of step s from a that end by `end`: the largest n with a + n s <= end.
  static std::uint64_t fullSegments(double a, double s, double end) {
    const double estimate = std::floor((end - a) / s);
    std::uint64_t n = estimate > 0.0 ? std::uint64_t(estimate) : 0;
    while (n > 0 && a + double(n) * s > end) --n;
    while (a + double(n + 1) * s <= end) ++n;
    return n;
  }
  inline bool foreignAt(double t) const;

  const CellSteps* mSteps;
  const IndexRay* mRay;
  std::optional<CellWalk> mWalk;
  double mA, mFraction;
};

/// The per-cell steps of an adaptive render and the segments they give a ray. A cell's step
/// bounds the segments that overlap it: inside a cell the segments are equal, a + j s from
/// where the ray's segments reached it (exact multiples, no running sum); a segment that reaches
/// into later cells takes the smallest step of every cell it overlaps (a look-ahead along the
/// walk); it ends where an empty cell begins, and empty cells are jumped whole. A cell whose step
/// is +infinity (the composite bound's constant cells, where g(f) is the same everywhere) is one
/// segment to its exit.
struct CellSteps {
  const double* cellStep = nullptr;  ///< per macro-cell
  EmptySpaceSkipper cells;           ///< the walk's cells; empty flags all 0 without skipping
  /// Sort-last (RenderOptions::sampleCells): where its flags are set, a segment (or a run, by
  /// its middle) whose midpoint lies in a flagged cell is another renderer's: walked (so the
  /// segments stay the whole render's), not handed on. Null flags: every segment is handed on.
  EmptySpaceSkipper foreign;

  /// Calls segment(a, e, s) for the ray's segments [a, e] in order (s: the step chosen, before
  /// clipping at an empty cell or t1) until it returns false; counts skipped length and the
  /// smallest step into r. The reference integrator walks the segments this way; the float
  /// integrator walks the same ones through AdaptiveCursor.
  template <class Segment>
  void segments(const IndexRay& ray, RayResult& r, Segment&& segment) const {
    AdaptiveCursor cursor(*this, ray, r);
    AdaptiveRun run;
    while (cursor.next(segment, r, run))
      for (std::uint64_t j = 0; j < run.n; ++j)
        if (!segment(run.start(j), run.start(j + 1), run.s)) return;
  }
};

AdaptiveCursor::AdaptiveCursor(const CellSteps& steps, const IndexRay& ray, RayResult& r)
    : mSteps(&steps), mRay(&ray), mA(ray.t0), mFraction(ray.jitter) {
  r.smallestStep = kInf;
  if (ray.t0 < ray.t1) mWalk.emplace(steps.cells, ray.origin, ray.direction, ray.t0, ray.t1);
}

bool AdaptiveCursor::foreignAt(double t) const {
  glm::ivec3 cell;
  return mSteps->foreign.empty && mSteps->foreign.emptyAt(mRay->origin + t * mRay->direction, cell);
}

template <class Single>
bool AdaptiveCursor::next(Single&& single, RayResult& r, AdaptiveRun& run) {
  if (!mWalk) return false;
  const IndexRay& ray = *mRay;
  CellWalk& walk = *mWalk;
  for (;;) {
    while (!walk.last() && !(mA < walk.exit())) walk.next();
    if (!(mA < ray.t1)) break;
    if (walk.empty()) {
      r.skippedLength += walk.exit() - mA;
      mA = walk.exit();
      if (walk.last()) break;
      walk.next();
      continue;
    }
    double s = mSteps->cellStep[walk.index()];
    double e;
    if (std::isinf(s)) {
      e = walk.exit();  // constant cell: exact to its exit, whatever the jitter
    } else {
      r.smallestStep = std::min(r.smallestStep, s);
      if (mFraction == 1.0) {
        const std::uint64_t n = fullSegments(mA, s, walk.last() ? ray.t1 : walk.exit());
        if (n > 0) {
          run.a = mA;
          run.s = s;
          run.n = n;
          run.cell = walk.index();
          mA = run.start(n);
          if (foreignAt(0.5 * (run.a + mA))) continue;
          return true;
        }
      }
      e = mA + mFraction * s;
      if (e > walk.exit() && !walk.last()) {
        CellWalk ahead = walk;
        do {
          ahead.next();
          if (ahead.empty()) {
            e = std::min(e, ahead.enter());
            break;
          }
          s = std::min(s, mSteps->cellStep[ahead.index()]);
          e = std::min(e, mA + mFraction * s);
        } while (e > ahead.exit() && !ahead.last());
        r.smallestStep = std::min(r.smallestStep, s);
      }
    }
    mFraction = 1.0;
    e = std::min(e, ray.t1);
    if (!(e > mA)) break;
    if (!foreignAt(0.5 * (mA + e)) && !single(mA, e, s)) break;
    mA = e;
  }
  mWalk.reset();
  return false;
}

/// The per-cell adaptive march on the reference integrator: CellSteps' segments, each sampled at
/// its midpoint from the reference sampler and transfer function, composited in double.
struct CellAdaptiveMarch {
  CellSteps steps;
  template <class Sampler, class TF>
  void operator()(const Sampler& sampler, const TF& tf, const IndexRay& ray, double earlyExit,
                  const EmptySpaceSkipper*, Compositor& comp, RayResult& r) const {
    steps.segments(ray, r, [&](double a, double e, double) {
      return nyqvol::segment(sampler, tf, ray, a, e, earlyExit, comp, r);
    });
  }
};

}  // namespace nyqvol
