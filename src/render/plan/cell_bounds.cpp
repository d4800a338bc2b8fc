// The per-cell adaptive bounds (cell_bounds.h).
#include "render/plan/cell_bounds.h"

#include <nyqvol/theory/nyquist.h>

#include <limits>

namespace nyqvol {

CellBoundRule cellBoundRule(const AdaptiveStep& p) {
  CellBoundRule rule;
  rule.bound = p.bound;
  rule.oversampling = p.oversampling;
  rule.minStepVoxels = p.minStepVoxels;
  rule.windowVoxels = double(p.windowVoxels);
  return rule;
}

CellBound cellBound(const CellBoundRule& rule, glm::vec2 values, double maxGradient, double shading) {
  CellBound b;
  if (rule.bound == AdaptiveBound::Paper) {
    // adaptiveStep(v_g, m) is stepForFrequency(v_g m), bit for bit; the shading term adds to
    // v_g m.
    b.frequency = rule.tfBandwidth * maxGradient;
    b.step = stepForFrequency(b.frequency + shading, rule.oversampling, rule.minStepVoxels, rule.windowVoxels);
    return b;
  }
  const double lo = values.x, hi = values.y;
  b.constant = rule.rangeBandwidth->constantOver(lo, hi);
  b.localTfBandwidth = b.constant ? 0.0 : rule.rangeBandwidth->over(lo, hi);
  // compositeStep() is this with shading 0: +infinity for a constant cell, else the step for
  // compositeFrequency(). A shaded constant cell is stepped by its shading term alone.
  b.frequency = compositeFrequency(rule.dataBandwidth, b.localTfBandwidth, maxGradient, b.constant);
  b.step = b.constant && shading == 0.0
               ? std::numeric_limits<double>::infinity()
               : stepForFrequency(b.frequency + shading, rule.oversampling, rule.minStepVoxels, rule.windowVoxels);
  return b;
}

}  // namespace nyqvol
