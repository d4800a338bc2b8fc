/// @file target_snr.h
/// Rendering to a target quality (`nyqvol render --target-snr DB`, Python's target_snr=): the plan
/// predicted to reach the paper's SNR `targetDb` against the converged image in the least work,
/// chosen from pilot renders at a reduced resolution, and rendered (docs/quality.md).
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/render/ray_caster.h>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace nyqvol {

/// The targets renderToTarget() takes, in dB: above 0 and at most this (the fast integrator is
/// measured 58 dB or more from the reference; the estimate's own accuracy is about 1 dB).
inline constexpr double kMaxTargetSnrDb = 80.0;

/// Fixed relative costs of a sample and of a ray that meets the volume, per policy, in units of a
/// uniform sample: the planner's time model, cost = samples x sample cost + rays hit x ray cost
/// with the counts of its pilots. Wall time never enters a choice, so the same inputs give the same
/// plan. Measured once (docs/quality.md): the bundled tooth at 256x256 on one thread, unshaded,
/// skipping on, best of 5, t = rays hit x c_r + samples x c_s fitted between uniform steps 4 and
/// 0.1 (c_s 6.4 ns, c_r 270 ns) and between adaptive q 1 and 8 (c_s 5.2 to 6.6 ns, c_r 1.0 to
/// 1.2 us: the macro-cell walk and the step of each cell); shaded, every sample costs about 2.3
/// times more and the ratios of the rays fall (19 and 120). A global plan is a uniform step.
inline constexpr double kUniformSampleCost = 1.0;
inline constexpr double kUniformRayCost = 40.0;
inline constexpr double kAdaptiveSampleCost = 1.0;
inline constexpr double kAdaptiveRayCost = 180.0;

/// One policy family the planner considered: its prediction at the step it settled on.
struct TargetCandidate {
  StepPolicy step;                ///< the plan (uniform step, or global / adaptive q)
  double predictedSnrDb = 0.0;    ///< the pilots' estimate at that plan
  double order = 0.0;             ///< measured order p (error ratio 2^p per halving of the step)
  double predictedSamples = 0.0;  ///< at the full resolution, from the pilots' counts
  double predictedCost = 0.0;     ///< samples x the policy's sample cost + rays hit x its ray cost
  int pilotRounds = 0;            ///< pilot ladders it took (0: global, costed from uniform's)
};

struct NYQVOL_API TargetResult {
  RayCaster::Result result;  ///< the image and its statistics (stats.estimatedSnrDb: the estimate below)
  double targetDb = 0.0;
  StepPolicy plan;                      ///< the plan rendered
  double estimatedSnrDb = 0.0;          ///< the pilots' estimate for it
  double order = 0.0;                   ///< the order measured for it
  int passes = 1;                       ///< ladders on the chosen policy after its first (1: the first prediction held)
  int pilotRenders = 0;                 ///< reduced-resolution pilot renders in all
  int pilotWidth = 0, pilotHeight = 0;  ///< their size
  std::uint64_t pilotSamples = 0;       ///< samples they took in all
  double pilotSeconds = 0.0;            ///< their time (reported only)
  double seconds = 0.0;                 ///< pilots and render together (reported only)
  std::vector<TargetCandidate> candidates;  ///< uniform, global and adaptive, in that order
};

/// @throw std::invalid_argument "target SNR X dB: must be a number above 0 and at most 80" for
///        NaN, infinite or out-of-range targets.
NYQVOL_API void checkTargetSnr(double targetDb);

/// Renders the plan predicted to reach `targetDb` in the least cost. `base` supplies everything
/// but the step (shading, clipping, engine, threads, the work limit); its adaptive window, minimum
/// step and bound are kept when its policy is adaptive. The candidates: uniform steps, global q
/// (one uniform step each, so costed from the uniform exploration) and adaptive q; x is the step or
/// 1/q. A pilot ladder at x = 2^k renders x/2, x and 2x at a reduced resolution (pilotSize()) and
/// measures the SNR at x and the order p (error_estimate.h); SNR(x') = SNR(x) - 10 p log10(x'/x)
/// gives the x' of the aim (targetDb + kTargetMarginDb), and the sample counts at x/2, x and 2x
/// (a local power law) its samples. Each family's first ladder sits at k = 0; families whose first
/// prediction costs at most twice the cheapest take ladders at the lattice point nearest their
/// prediction (at most two points finer at once) until it stays there (at most 4 ladders, which
/// share renders); the cheapest is
/// rendered, its estimate read from its last ladder (within a factor sqrt 2 of the plan). Pass 1
/// is that ladder when the first prediction held; each move to another lattice point adds a pass.
/// Deterministic: the choice reads sample counts and fixed costs, never wall time, so the same
/// inputs give the same plan and, as render() does, the same image at any thread count. The final
/// render takes base.estimateError off: its estimate is the pilots'.
/// @throw std::invalid_argument for a bad target (checkTargetSnr) or options render() refuses.
NYQVOL_API TargetResult renderToTarget(const RayCaster& caster, const Camera& camera, int width, int height,
                                       const RenderOptions& base, double targetDb);

/// The aim above the target the planner plans for, dB: covers the pilots' estimate error.
inline constexpr double kTargetMarginDb = 0.5;

/// The pilots' image size for a width x height render: an eighth of each side, at least 32 pixels
/// (never more than the image).
NYQVOL_API std::pair<int, int> pilotSize(int width, int height);

/// "uniform step 0.25", "adaptive q 3.2" and the like.
NYQVOL_API std::string targetPlanName(const StepPolicy& plan);

/// The result for the statistics document ("target" object): target_db, plan, mode, step_voxels or
/// oversampling, estimated_snr_db, order, passes, pilot_renders, pilot_size, pilot_samples,
/// pilot_seconds, seconds and the candidates.
NYQVOL_API nlohmann::ordered_json targetJson(const TargetResult& result);

}  // namespace nyqvol
