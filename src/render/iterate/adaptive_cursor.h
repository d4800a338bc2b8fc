/// @file adaptive_cursor.h
/// Adaptive sampling with one step per macro-cell over the interval iterator: the segment walk
/// both integrators share, and the reference integrator's march over it; internal to the render
/// part.
#pragma once

#include "render/integrate/reference/reference_march.h"
#include "render/iterate/cell_walk.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>

namespace nyqvol {

/// A run of adaptive segments: either n >= 1 equal segments inside one macro-cell, segment j
/// being [a + j s, a + (j + 1) s] (`end` = a + n s), or one single segment [a, end] (n = 1,
/// s = end - a): the jittered first one, one that reaches into later cells, a constant cell's,
/// the ray's shortened last one. `chosen` is the step the rule chose (before clipping at an empty
/// cell or t1). Either way segment j's midpoint is a + (j + 1/2) s, which is how the float
/// integrator samples it (from the start, in float).
struct AdaptiveRun {
  double a = 0.0, s = 0.0, end = 0.0, chosen = 0.0;
  std::uint64_t n = 0;
  double start(std::uint64_t j) const { return j == n ? end : a + double(j) * s; }
};

/// The longest run handed out: a float segment index is exact to 2^24 (a longer run of equal
/// segments, from steps below 1e-5 voxel, continues as the next run).
inline constexpr std::uint64_t kMaxRunSegments = std::uint64_t(1) << 20;

struct CellSteps;

/// Runs a march hands the cursor between transmittance updates (AdaptiveCursor::setTransmittance):
/// the packet march's queue length, so the scalar and packet marches widen at the same runs.
inline constexpr int kTransmittanceRuns = 8;

/// The transmittance refinement's widening for a ray whose transmittance is T (docs/theory.md,
/// "Steps that grow behind what is already opaque"): the largest power of two 2^j <= T^(-1/3),
/// that is 8^j T <= 1 (1 for T > 1/8, 2 down to 1/64, 4 down to 1/512, ...), at most 2^20. A
/// segment's midpoint error grows as the cube of its length and reaches the pixel times T, so a
/// segment widened by 2^j errs in the pixel at most as much as the unwidened one at T = 1.
inline double transmittanceFactor(double transmittance) {
  double factor = 1.0;
  while (factor < double(1 << 20) && 8.0 * factor * factor * factor * transmittance <= 1.0) factor *= 2.0;
  return factor;
}

/// One ray's adaptive segments as a resumable sequence of runs (CellSteps' rule, below). Every
/// march consumes it, so the reference and float integrators, scalar and in packets, walk the same
/// segments.
class AdaptiveCursor {
 public:
  inline AdaptiveCursor(const CellSteps& steps, const IndexRay& ray, RayResult& r);
  /// The next run; false when the ray is done. Counts skipped length and the smallest step into
  /// r, and nothing else. Runs whose midpoint lies in a foreign cell (CellSteps::foreign) are
  /// walked and not handed on.
  inline bool next(RayResult& r, AdaptiveRun& run);
  /// The ray's transmittance so far, where CellSteps::transmittance: later runs' steps widen by
  /// transmittanceFactor(T), at most to CellSteps::maxStep. The marches call it every
  /// kTransmittanceRuns runs (before the first, after each kTransmittanceRuns-th), with the
  /// compositor's T then.
  inline void setTransmittance(double t);

 private:
  /// Full segments of step s from a that end by `end`: the largest n with a + n s <= end, at
  /// most kMaxRunSegments.
  static std::uint64_t fullSegments(double a, double s, double end) {
    const double estimate = std::floor((end - a) / s);
    std::uint64_t n = estimate > 0.0 ? std::uint64_t(std::min(estimate, double(kMaxRunSegments))) : 0;
    while (n > 0 && a + double(n) * s > end) --n;
    while (n < kMaxRunSegments && a + double(n + 1) * s <= end) ++n;
    return n;
  }
  inline bool foreignAt(double t) const;
  /// Cell i's step with the transmittance widening.
  inline double stepAt(std::size_t i) const;
  /// Where CellSteps::continueRuns: the end of the run of later non-empty cells with step s
  /// after the walk's cell (the walk's exit, or t1, without such cells).
  inline double equalStepsEnd(const CellWalk& walk, double s) const;
  /// Where full segments of the cell's step s fit from mA to `end` (no jitter left): run is
  /// the run of them (at most kMaxRunSegments) and mA moves to its end; false where none fits.
  inline bool fullRun(double s, double end, AdaptiveRun& run);
  /// A single segment from mA ending at e that reaches past the walk's cell: the look-ahead along
  /// the later cells, each lowering s to its step and e to mA + mFraction s, up to an empty
  /// cell's entry; returns e and counts the smallest s into r.
  inline double reachAhead(const CellWalk& walk, double e, double& s, RayResult& r) const;

  const CellSteps* mSteps;
  const IndexRay* mRay;
  std::optional<CellWalk> mWalk;
  double mA, mFraction, mFactor = 1.0;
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
  /// Sort-last (SortLastOptions::cells): where its flags are set, a segment (or a run, by
  /// its middle) whose midpoint lies in a flagged cell is another renderer's: walked (so the
  /// segments stay the whole render's), not handed on. Null flags: every segment is handed on.
  EmptySpaceSkipper foreign;
  /// The largest step (W), which the transmittance widening stops at.
  double maxStep = kInf;
  /// The power-of-two refinement: a run of full segments continues into later cells of the same
  /// step (no shortened segment at their faces), up to a cell of another step or an empty one.
  /// Not with foreign flags (a sort-last part's runs stay within cells).
  bool continueRuns = false;
  /// The transmittance refinement (AdaptiveCursor::setTransmittance); not with foreign flags.
  bool transmittance = false;

  /// Calls segment(a, e, s) for the ray's segments [a, e] in order (s: the step chosen, before
  /// clipping at an empty cell or t1) until it returns false; counts skipped length and the
  /// smallest step into r. The reference integrator walks the segments this way; the float
  /// integrator walks the same ones through AdaptiveCursor.
  /// transmittance() gives the ray's T for the transmittance refinement (every
  /// kTransmittanceRuns runs).
  template <class Segment, class Transmittance>
  void segments(const IndexRay& ray, RayResult& r, Segment&& segment, Transmittance&& transmittance) const {
    AdaptiveCursor cursor(*this, ray, r);
    AdaptiveRun run;
    for (std::uint64_t runs = 0;; ++runs) {
      if (runs % kTransmittanceRuns == 0) cursor.setTransmittance(transmittance());
      if (!cursor.next(r, run)) return;
      for (std::uint64_t j = 0; j < run.n; ++j)
        if (!segment(run.start(j), run.start(j + 1), run.chosen)) return;
    }
  }
  template <class Segment>
  void segments(const IndexRay& ray, RayResult& r, Segment&& segment) const {
    segments(ray, r, segment, [] { return 1.0; });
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

bool AdaptiveCursor::fullRun(double s, double end, AdaptiveRun& run) {
  const std::uint64_t n = fullSegments(mA, s, end);
  if (n == 0) return false;
  run.a = mA;
  run.s = s;
  run.n = n;
  run.end = mA + double(n) * s;
  run.chosen = s;
  mA = run.end;
  return true;
}

void AdaptiveCursor::setTransmittance(double t) {
  // Not in a sort-last part: its T is the part's, and its segments must stay the whole render's.
  if (mSteps->transmittance && !mSteps->foreign.empty) mFactor = transmittanceFactor(t);
}

double AdaptiveCursor::stepAt(std::size_t i) const {
  const double s = mSteps->cellStep[i];
  return mFactor == 1.0 || std::isinf(s) ? s : std::min(s * mFactor, std::max(s, mSteps->maxStep));
}

double AdaptiveCursor::equalStepsEnd(const CellWalk& walk, double s) const {
  if (walk.last()) return mRay->t1;
  CellWalk ahead = walk;
  double end = walk.exit();
  while (!ahead.last()) {
    ahead.next();
    if (ahead.empty() || stepAt(ahead.index()) != s) break;
    end = ahead.exit();
  }
  return end;
}

double AdaptiveCursor::reachAhead(const CellWalk& walk, double e, double& s, RayResult& r) const {
  CellWalk ahead = walk;
  do {
    ahead.next();
    if (ahead.empty()) {
      e = std::min(e, ahead.enter());
      break;
    }
    s = std::min(s, stepAt(ahead.index()));
    e = std::min(e, mA + mFraction * s);
  } while (e > ahead.exit() && !ahead.last());
  r.smallestStep = std::min(r.smallestStep, s);
  return e;
}

bool AdaptiveCursor::next(RayResult& r, AdaptiveRun& run) {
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
    double s = stepAt(walk.index());
    double e;
    if (std::isinf(s)) {
      e = walk.exit();  // constant cell: exact to its exit, whatever the jitter
    } else {
      r.smallestStep = std::min(r.smallestStep, s);
      const bool continued = mSteps->continueRuns && !mSteps->foreign.empty;
      const double runEnd = continued ? equalStepsEnd(walk, s) : walk.last() ? ray.t1 : walk.exit();
      if (mFraction == 1.0 && s > 0.0 && fullRun(s, runEnd, run)) {
        if (foreignAt(0.5 * (run.a + run.end))) continue;
        return true;
      }
      e = mA + mFraction * s;
      if (e > walk.exit() && !walk.last()) e = reachAhead(walk, e, s, r);
    }
    mFraction = 1.0;
    e = std::min(e, ray.t1);
    if (!(e > mA)) break;
    run.a = mA;
    run.s = e - mA;
    run.n = 1;
    run.end = e;
    run.chosen = s;
    mA = e;
    if (foreignAt(0.5 * (run.a + run.end))) continue;
    return true;
  }
  mWalk.reset();
  return false;
}

/// The per-cell adaptive march on the reference integrator: CellSteps' segments, each sampled at
/// its midpoint from the reference sampler and transfer function, composited in double.
struct CellAdaptiveMarch {
  CellSteps steps;
  template <class Sampler, class TF>
  void operator()(const Sampler& sampler, const TF& tf, const IndexRay& ray, double earlyExit, const EmptySpaceSkipper*,
                  Compositor& comp, RayResult& r) const {
    steps.segments(
        ray, r, [&](double a, double e, double) { return nyqvol::segment(sampler, tf, ray, a, e, earlyExit, comp, r); },
        [&] { return comp.transmittance; });
  }
};

}  // namespace nyqvol
