/// @file error_estimate.h
/// A render's estimate of its own error (RenderOptions::estimateError, RenderStats::estimatedSnrDb):
/// two pilots of the same camera over a strided subset of the image's pixels, one at half the step
/// and one at twice it, and the error of the image read from the ladder of three over those pixels
/// (docs/quality.md); internal to the render
/// part. The ladder is also what rendering to a target SNR (nyqvol/render/target_snr.h) plans with.
#pragma once

#include <nyqvol/core/image.h>
#include <nyqvol/render/ray_caster.h>

namespace nyqvol {

/// The midpoint rule's order p, the error at step 2s taken as 2^p times the one at s, where the
/// order cannot be measured (the coarse-pair fallback of addErrorEstimate()).
inline constexpr double kEstimateOrder = 2.0;

/// The largest error ratio per halving of the step a ladder is read with (order 4); a larger
/// measured ratio is clamped to it, a smaller than 1 (no convergence seen) to 1.
inline constexpr double kMaxLadderRatio = 16.0;

/// The policy with every step scaled by `factor` (uniform and pre-integrated: the step; global,
/// kraus and adaptive: the oversampling q divided by it; clamps and windows kept).
StepPolicy coarsenedPolicy(const StepPolicy& policy, double factor);

/// The error of an image at step s from its difference D1 = I(2s) - I(s) to the image at 2s:
/// with e(2s) = 2^p e(s) in norm and uncorrelated with it, ||D1||^2 = (1 + 4^p) ||e(s)||^2, so
/// ||e(s)|| = ||D1|| / sqrt(1 + 4^p), p = kEstimateOrder. Returns the paper's SNR it implies,
/// 10 log10(||I(s)|| / ||e(s)||) over R, G, B, A: +infinity where D1 = 0 (an empty image
/// included), as paperSnr() gives for equal images. Summed in pixel order in double, so it does not
/// depend on the threads that rendered. The fallback where no finer pilot can be rendered.
/// @throw std::invalid_argument when the sizes differ.
double estimatedSnrDb(const Image& atStep, const Image& atTwiceStep);

/// Squared norms of a ladder of three images of the same pixels at steps s/2, s and 2s, summed
/// over R, G, B, A in pixel order in double.
struct LadderNorms {
  double image2 = 0.0;   ///< ||I(s)||^2
  double fine2 = 0.0;    ///< ||D0||^2, D0 = I(s) - I(s/2)
  double coarse2 = 0.0;  ///< ||D1||^2, D1 = I(2s) - I(s)
};
/// @throw std::invalid_argument when the sizes differ.
LadderNorms ladderNorms(const Image& atHalfStep, const Image& atStep, const Image& atTwiceStep);

/// The ladder's measured error ratio per halving of the step, k = ||D1|| / ||D0|| clamped to
/// [1, kMaxLadderRatio] (k = 2^p for an error of order p; 1 where D0 = 0).
double ladderRatio(const LadderNorms& norms);

/// The error of I(s) from its ladder: D0 = e(s/2) - e(s) with ||e(s/2)|| = ||e(s)|| / k and the
/// two errors uncorrelated (measured: -0.4 to +0.2 on the bundled data), so
/// ||e(s)|| = ||D0|| / sqrt(1 + 1/k^2). The finer pilot is what makes it accurate: the factor
/// moves by 1 dB over every k from 1 to 16, where the coarse pair's sqrt(1 + k^2) moves by 12.
double ladderErrorNorm(const LadderNorms& norms);

/// 10 log10(||I(s)|| / ladderErrorNorm()): +infinity where D0 = 0.
double ladderSnrDb(const LadderNorms& norms);

/// The fewest pixels the estimate's pilots trace: every m-th column and row of the image, m the
/// largest stride leaving at least this many (m = 1, every pixel, up to 64x64).
inline constexpr int kEstimatePixels = 4096;

/// The pixels the pilots trace: columns offset + c * stride (c < columns) and rows offset +
/// r * stride (r < rows) of a width x height image.
struct EstimateSubset {
  int stride = 1;
  int offset = 0;  ///< stride / 2 where the last column and row allow it, so each pixel is centred in its cell
  int columns = 0, rows = 0;
  int column(int c) const { return offset + c * stride; }
  int row(int r) const { return offset + r * stride; }
};
/// The largest stride m >= 1 whose subset of a width x height image has at least minPixels pixels
/// (every pixel where the image has fewer).
EstimateSubset estimateSubset(int width, int height, int minPixels = kEstimatePixels);

/// The subset's pixels of a width x height render through `camera` with `options`, as a
/// columns x rows image: render()'s plan, resolution and light (the camera's frame, which
/// RayCaster::traceRay() would replace by each ray's own), resolved once, and the scalar march of
/// each pixel's ray with its jitter seed, which is render()'s pixel bit for bit (tested, shaded
/// and clipped too). Rows in parallel on options.execution.threads; each pixel is written by one
/// ray, so the image does not depend on the threads. No work limit is checked here.
Image renderSubset(const RayCaster& caster, const Camera& camera, int width, int height, const RenderOptions& options,
                   const EstimateSubset& subset);

/// Fills stats.estimatedSnrDb and stats.estimateSeconds for the render of `image` by `caster`
/// with `options` when options.estimateError is on and the render is not one part of a sort-last
/// render (whose image is not the picture); else leaves them. The pilots (s/2 and 2s) trace only
/// estimateSubset(width, height, minPixels) of the image's pixels (renderSubset()), and the
/// ladder is read over those pixels of the three images, summed in pixel order: the same figure at
/// any thread count. Where the finer pilot cannot be rendered (a uniform step below
/// kFastMinStepVoxels on the fast integrator, which would take the reference; or render()'s work
/// bound at s/2, scaled to the subset, over options.execution.maxSamples) the coarse pair's
/// estimatedSnrDb() over the subset is used.
void addErrorEstimate(const RayCaster& caster, const Camera& camera, const Image& image, const RenderOptions& options,
                      RenderStats& stats, int minPixels = kEstimatePixels);

}  // namespace nyqvol
