/// @file evaluation.h
/// Error against time: a fine-step ground truth, a sweep of step policies measured by the paper's
/// SNR (§4.1, Figs. 5–7), Pareto fronts, and the report `nyqvol compare` writes.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/evaluation/metrics.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>

#include <filesystem>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace nyqvol {

/// What to render and compare.
struct SweepConfig {
  std::vector<double> uniformSteps{4.0, 2.0, 1.0, 0.5, 0.25, 0.125};  ///< voxels
  std::vector<double> oversampling{0.5, 1.0, 2.0, 4.0};               ///< q for global, kraus and adaptive
  std::vector<int> windows{2, 4, 8};                                  ///< W for adaptive
  /// Besides the adaptive runs (the composite bound, mode "adaptive"; docs/theory.md), the same q
  /// and W with the paper's bound (mode "paper", labels "paper-q2-W4").
  bool paperAdaptive = true;
  std::vector<double> preintegratedSteps{4.0, 2.0, 1.0, 0.5};  ///< pre-integrated (§4.2) steps
  bool global = true;                                          ///< eq. 13 over the volume, at each q
  bool kraus = true;                                           ///< pi v_f v_g, at each q
  double minStepVoxels = kDefaultMinStepVoxels;
  std::optional<double> tfBandwidth;  ///< v_g override
  bool jitter = false;
  /// Gradient shading of every render, truths included (by default as the transfer function
  /// says); a shaded sweep leaves pre-integration out (its table holds unshaded colour).
  ShadingOptions shading;
  ClipOptions clip;  ///< of every render, truths included
  /// Ground truth: uniform at this step; its convergence is measured against half of it.
  double truthStepVoxels = 1.0 / 16.0;
  /// When the truth's convergence SNR is not at least kTruthMarginDb above every sweep result,
  /// halve the truth step (at most this many times, 0 .. kMaxTruthRefinements) and say so.
  int maxTruthRefinements = 4;
  int threads = 0;
  /// Integrator of the sweep renders; the truth chain always uses Integrator::Reference.
  Integrator integrator = Integrator::Fast;
  /// For each uniform, global and kraus sweep run the fast integrator rendered, render it again
  /// with the reference and record the fast path's own error (SweepRun::integratorSnr) beside
  /// the step's error. (Adaptive's reference is another discretisation, the paper's per-segment
  /// rule, so the difference would not be the float error.)
  bool measureIntegrator = true;
  /// Each sweep run estimates its own error (RenderOptions::estimateError; the report's
  /// estimated_snr_db beside snr_db); the truth chain never does.
  bool estimateError = true;
  /// Work limit of the whole comparison: runComparison() refuses, before rendering anything, a
  /// sweep whose renders may take more samples in all than this — the truth, its convergence
  /// render and every refinement's (each halving doubles the truth's work), and each sweep run,
  /// each by RayCaster::sampleBound(). 0 = no limit.
  double maxSamples = kDefaultMaxSamples;
};

/// Most truth refinements: each doubles the truth's work, so 10 already asks 2^12 - 1 times the
/// work of the first truth render.
inline constexpr int kMaxTruthRefinements = 10;

/// CONVENTIONS: the truth must be at least 10 dB better than anything it ranks.
inline constexpr double kTruthMarginDb = 10.0;

/// One rendered sweep point.
struct SweepRun {
  std::string
      mode;  ///< uniform, global, kraus, adaptive (composite bound), paper (adaptive, the paper's bound), preintegrated
  std::string label;      ///< e.g. "uniform-0.5", "adaptive-q2-W4" (file names in the report)
  double stepVoxels = 0;  ///< uniform step (resolved for global and kraus; mean for adaptive)
  double oversampling = 0;
  int windowVoxels = 0;
  RenderStats stats;
  ImageErrors errors;
  /// Paper SNR of this image against the reference integrator's render of the same policy: the
  /// fast path's own error (NaN when the reference rendered it, or it was not measured; adaptive
  /// with the paper's bound is not, its reference being another discretisation).
  double integratorSnr = std::numeric_limits<double>::quiet_NaN();
  Image image;
};

/// A ground truth and the sweep measured against it.
struct Comparison {
  Image truth;
  RenderStats truthStats;
  double truthStepVoxels = 0.0;
  double truthConvergenceSnr = 0.0;  ///< paper SNR of the truth against the render at half its step
  int truthRefinements = 0;          ///< how often the truth step was halved automatically
  bool truthGoodEnough = false;      ///< convergence >= best sweep SNR + kTruthMarginDb
  double bestSweepSnr = 0.0;
  std::vector<SweepRun> runs;
};

/// Called before each render with (index, count, what).
using SweepProgress = std::function<void(std::size_t, std::size_t, const std::string&)>;

/// Renders the truth, the sweep, and the truth's convergence; refines the truth if needed.
/// Before any render it checks the work (SweepConfig::maxSamples) and the memory: every image the
/// comparison keeps (the truth, its convergence render, one per run) and what writeReport() adds.
/// @throw std::invalid_argument for an empty sweep, bad steps, too many refinements, or work or
///        memory over the limits (naming the option).
NYQVOL_API Comparison runComparison(const RayCaster& caster, const Camera& camera, int width, int height,
                                    const SweepConfig& config, const SweepProgress& progress = {});

/// Points (samples, snr) with no other point having fewer-or-equal samples and higher-or-equal
/// SNR (one better): the Pareto front, sorted by samples.
NYQVOL_API std::vector<std::pair<double, double>> paretoFront(std::vector<std::pair<double, double>> points);

/// Does front `a` dominate front `b` over the samples range they share? For every point of b
/// whose samples lie within a's range, a's front (interpolated linearly in log samples) has at
/// least its SNR. Returns the number of b's points compared and how many of them a dominates.
struct Dominance {
  std::size_t compared = 0;
  std::size_t dominated = 0;
  bool holds() const { return compared > 0 && dominated == compared; }
};
NYQVOL_API Dominance frontDominates(const std::vector<std::pair<double, double>>& a,
                                    const std::vector<std::pair<double, double>>& b);

/// Samples the front needs to reach `snr` (interpolated in log samples between front points);
/// std::nullopt when the front never reaches it.
NYQVOL_API std::optional<double> samplesForSnr(const std::vector<std::pair<double, double>>& front, double snr);

/// How front `a` compares with front `b` where both are defined (the adaptive-versus-uniform
/// targets): the worst SNR gap a - b at b's points within a's samples range, and over the SNR
/// range both fronts cover (a grid of 0.25 dB, samples interpolated in log samples) the ratio
/// of a's samples to b's, as a geometric mean and at its largest.
struct FrontComparison {
  std::size_t pointsCompared = 0;
  double worstSnrGap = std::numeric_limits<double>::quiet_NaN();  ///< dB; NaN when nothing compared
  double overlapDb = 0.0;  ///< width of the shared SNR range (0 when they do not overlap)
  double samplesRatio = std::numeric_limits<double>::quiet_NaN();        ///< geometric mean a / b
  double worstSamplesRatio = std::numeric_limits<double>::quiet_NaN();   ///< largest a / b
  double medianSamplesRatio = std::numeric_limits<double>::quiet_NaN();  ///< median a / b
};
NYQVOL_API FrontComparison compareFronts(const std::vector<std::pair<double, double>>& a,
                                         const std::vector<std::pair<double, double>>& b);

/// The front of one mode's runs (x = samples_nonzero, y = SNR).
NYQVOL_API std::vector<std::pair<double, double>> modeFront(const Comparison& comparison, const std::string& mode);

/// Describes the scene for the report.
struct ReportInfo {
  std::string volume, transferFunction;
  std::optional<Camera> camera;  ///< none: results.json says null
  std::string commandLine;
  int width = 0, height = 0;
};

/// The text of the report's results.json: {"scene", "truth", "runs" (one object per sweep run:
/// mode, label, step, samples, SNR, ..., and its RenderStats as "stats"),
/// "adaptive_dominates_uniform"} (docs/conventions.md, "Statistics").
NYQVOL_API std::string resultsJson(const Comparison& comparison, const ReportInfo& info);

/// Writes the report folder: results.csv, results.json, snr_vs_samples.svg, snr_vs_seconds.svg,
/// images/*.png (truth and every run), errors/*.png (shared scale), index.html and the marker
/// .nyqvol-report. Written into a temporary folder beside `dir` and moved into place at the end, so
/// a failure leaves nothing; `dir` must be new or empty, or (overwrite) hold an earlier report and
/// nothing else (report_folder.h). @throw InputError naming the folder.
NYQVOL_API void writeReport(const Comparison& comparison, const ReportInfo& info, const std::filesystem::path& dir,
                            bool overwrite = false);

/// The CSV columns of results.csv, in order (documented in docs/command-line.md).
NYQVOL_API const std::vector<std::string>& resultColumns();

}  // namespace nyqvol
