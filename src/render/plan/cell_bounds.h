/// @file cell_bounds.h
/// The adaptive step rule per macro-cell: the paper's bound (eq. 13 over the cell's largest
/// |grad f|) and the composite bound (v_f, and v_g over the cell's value range times its largest
/// |grad f|; docs/theory.md), with the refinements of AdaptiveStep (AdaptiveRefinement). The one
/// computation the plan steps each cell by and `info` (summarizeSampling) predicts from; internal
/// to the render part.
#pragma once

#include <nyqvol/data/sampler.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/local_bandwidth.h>

#include <glm/glm.hpp>

#include <vector>

namespace nyqvol {

/// The refinements an adaptive policy takes, Auto resolved (cellBoundRule()).
struct CellRefinements {
  bool cellBand = false;       ///< composite: v_f per macro-cell
  bool powerOfTwo = false;     ///< steps rounded down to W / 2^k; equal steps continue across cells
  bool amplitude = false;      ///< steps widened by sqrt(A / A_c), A_c the cell's integrand variation
  bool balance = false;        ///< steps for balancedFrequency(v) instead of v
  bool transmittance = false;  ///< steps widened where the ray's transmittance is low (the cursor)
};

/// What Auto resolves to for a bound: what measured best (docs/theory.md); none for the paper's.
CellRefinements defaultRefinements(AdaptiveBound bound);
/// The refinements of a policy, Auto resolved.
CellRefinements resolveRefinements(const AdaptiveStep& p);
/// The refinements as a name ("none" or e.g. "pow2,amplitude"), for statistics.
std::string refinementsName(const CellRefinements& r);

/// What one render's (or one summary's) per-cell bounds read besides the cell itself.
struct CellBoundRule {
  AdaptiveBound bound = AdaptiveBound::Composite;
  double oversampling = kDefaultOversampling;
  double minStepVoxels = kDefaultMinStepVoxels;
  double windowVoxels = kDefaultWindowVoxels;      ///< also the largest step
  double tfBandwidth = 0.0;                        ///< v_g of the whole transfer function (paper)
  double dataBandwidth = 0.0;                      ///< v_f (composite)
  const RangeBandwidth* rangeBandwidth = nullptr;  ///< v_g over value ranges (composite; amplitude)
  CellRefinements refine;                          ///< resolved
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
  /// shading term. The refinements then widen it (amplitude) and round it down (powerOfTwo).
  double step = 0.0;
};

/// The bound of a cell with value range `values` (composite; also the paper's with amplitude),
/// largest |grad f| `maxGradient` and shading term `shading` (cycles per voxel; 0 without
/// shading). cellDataBandwidth: the cell's own v_f where refine.cellBand (negative: the rule's).
CellBound cellBound(const CellBoundRule& rule, glm::vec2 values, double maxGradient, double shading = 0.0,
                    double cellDataBandwidth = -1.0);

/// The power-of-two rounding of a step s in [minStep, W]: the largest W / 2^k <= s, k >= 0, where
/// that is at least minStep; s itself below the smallest such step (so no step falls below
/// minStep, which the work bound counts on). +infinity stays.
double powerOfTwoStep(double s, double minStepVoxels, double windowVoxels);

/// The balance refinement's reference frequency v_r, cycles per voxel: a cell of this frequency
/// keeps its step.
inline constexpr double kBalanceFrequency = 0.25;

/// The frequency the balance refinement steps a cell of frequency v by: v^(2/3) v_r^(1/3)
/// (docs/theory.md, "Balancing the error across cells"); 0 and +infinity stay. Increasing in v,
/// so the step of the largest frequency is still the smallest.
double balancedFrequency(double frequency);

/// The widening of a step for the amplitude refinement: sqrt(reference / variation), at least 1
/// (and +infinity for no variation).
double amplitudeFactor(double variation, double reference);

/// The cell-band refinement's v_f per macro-cell (cells of kCellVoxels^3 voxels over `grid`,
/// `cells` per axis, cell 0 at the grid's first voxel): the box's v_f scaled by the ratio of the
/// cell's RMS frequency to the box's, each from the data's first and second differences along the
/// three axes, sin^2(pi v_rms) = sum (D2 f)^2 / (4 sum (D1 f)^2) (exact for a sinusoid; the
/// largest axis), over the cell's footprint (one voxel wider each side); at most 1/2. 0 where the
/// data is constant over the footprint. Deterministic whatever the threads.
std::vector<double> cellDataBandwidths(const DenseGrid& grid, glm::ivec3 cells, double boxBandwidth);

}  // namespace nyqvol
