/// @file cell_steps.h
/// Adaptive sampling with one step per macro-cell over the interval iterator: the segment walk
/// both integrators share, and the reference integrator's march over it; internal to the render
/// part.
#pragma once

#include "render/cell_walk.h"
#include "render/march.h"

#include <algorithm>
#include <cmath>

namespace nyqvol {

/// The per-cell steps of an adaptive render and the segments they give a ray. A cell's step
/// bounds the segments that overlap it: a segment that reaches into later cells takes the
/// smallest step of every cell it overlaps (a look-ahead along the walk); it ends where an empty
/// cell begins, and empty cells are jumped whole. A cell whose step is +infinity (the composite
/// bound's constant cells, where g(f) is the same everywhere) is one segment to its exit.
struct CellSteps {
  const double* cellStep = nullptr;  ///< per macro-cell
  EmptySpaceSkipper cells;           ///< the walk's cells; empty flags all 0 without skipping
  /// Sort-last (RenderOptions::sampleCells): where its flags are set, a segment whose midpoint
  /// lies in a flagged cell is another renderer's: walked (so the segments stay the whole
  /// render's), not handed on. Null flags: every segment is handed on.
  EmptySpaceSkipper foreign;

  /// Calls segment(a, e, s) for the ray's segments [a, e] in order (s: the step chosen, before
  /// clipping at an empty cell or t1) until it returns false; counts skipped length and the
  /// smallest step into r. Both integrators call it, so they walk the same segments.
  template <class Segment>
  void segments(const IndexRay& ray, RayResult& r, Segment&& segment) const {
    r.smallestStep = kInf;
    if (!(ray.t0 < ray.t1)) return;
    CellWalk walk(cells, ray.origin, ray.direction, ray.t0, ray.t1);
    double a = ray.t0;
    double fraction = ray.jitter;
    for (;;) {
      while (!walk.last() && !(a < walk.exit())) walk.next();
      if (!(a < ray.t1)) return;
      if (walk.empty()) {
        r.skippedLength += walk.exit() - a;
        a = walk.exit();
        if (walk.last()) return;
        walk.next();
        continue;
      }
      double s = cellStep[walk.index()];
      double e;
      if (std::isinf(s)) {
        e = walk.exit();  // constant cell: exact to its exit, whatever the jitter
      } else {
        e = a + fraction * s;
        r.smallestStep = std::min(r.smallestStep, s);
        if (e > walk.exit() && !walk.last()) {
          CellWalk ahead = walk;
          do {
            ahead.next();
            if (ahead.empty()) {
              e = std::min(e, ahead.enter());
              break;
            }
            s = std::min(s, cellStep[ahead.index()]);
            e = std::min(e, a + fraction * s);
          } while (e > ahead.exit() && !ahead.last());
          r.smallestStep = std::min(r.smallestStep, s);
        }
      }
      fraction = 1.0;
      e = std::min(e, ray.t1);
      if (!(e > a)) return;
      glm::ivec3 cell;
      const bool theirs = foreign.empty && foreign.emptyAt(ray.origin + (0.5 * (a + e)) * ray.direction, cell);
      if (!theirs && !segment(a, e, s)) return;
      a = e;
    }
  }
};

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
