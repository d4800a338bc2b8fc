/// @file cell_bounds.h
/// The adaptive step rule per macro-cell: the paper's bound (eq. 13 over the cell's largest
/// |grad f|) and the composite bound (v_f, and v_g over the cell's value range times its largest
/// |grad f|; docs/theory.md). The one computation the plan steps each cell by and `info`
/// (summarizeSampling) predicts from; internal to the render part.
#pragma once

#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/local_bandwidth.h>

#include <glm/glm.hpp>

namespace nyqvol {

/// What one render's (or one summary's) per-cell bounds read besides the cell itself.
struct CellBoundRule {
  AdaptiveBound bound = AdaptiveBound::Composite;
  double oversampling = kDefaultOversampling;
  double minStepVoxels = kDefaultMinStepVoxels;
  double windowVoxels = kDefaultWindowVoxels;      ///< also the largest step
  double tfBandwidth = 0.0;                        ///< v_g of the whole transfer function (paper)
  double dataBandwidth = 0.0;                      ///< v_f (composite)
  const RangeBandwidth* rangeBandwidth = nullptr;  ///< v_g over value ranges (composite)
};

/// The rule of an adaptive policy; the bandwidths and the range table are the caller's to set.
CellBoundRule cellBoundRule(const AdaptiveStep& p);

/// One macro-cell's bound.
struct CellBound {
  bool constant = false;          ///< composite: g constant over the cell's value range
  double localTfBandwidth = 0.0;  ///< composite: v_g over the cell's value range (0 where constant)
  double frequency = 0.0;         ///< the essential frequency, cycles per voxel, shading term left out
  /// The step, voxels: for the frequency plus the shading term, clamped to [minStepVoxels,
  /// windowVoxels]; +infinity (one exact segment) for a composite constant cell without a
  /// shading term.
  double step = 0.0;
};

/// The bound of a cell with value range `values` (composite), largest |grad f| `maxGradient` and
/// shading term `shading` (cycles per voxel; 0 without shading).
CellBound cellBound(const CellBoundRule& rule, glm::vec2 values, double maxGradient, double shading = 0.0);

}  // namespace nyqvol
