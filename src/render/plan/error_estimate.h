/// @file error_estimate.h
/// A render's estimate of its own error (RenderOptions::estimateError, RenderStats::estimatedSnrDb):
/// one pilot render of the same camera and pixels at twice the step, its difference from the image
/// read as the sum of two uncorrelated errors of the midpoint rule's order 2; internal to the
/// render part.
#pragma once

#include <nyqvol/core/image.h>
#include <nyqvol/render/ray_caster.h>

namespace nyqvol {

/// The midpoint rule's order p: the error at step 2s is taken as 2^p times the one at s.
inline constexpr double kEstimateOrder = 2.0;

/// The policy with every step scaled by `factor` (uniform and pre-integrated: the step; global,
/// kraus and adaptive: the oversampling q divided by it; clamps and windows kept).
StepPolicy coarsenedPolicy(const StepPolicy& policy, double factor);

/// The error of an image at step s from its difference D1 = I(2s) - I(s) to the image at 2s:
/// with e(2s) = 2^p e(s) in norm and uncorrelated with it (measured: the correlation of
/// successive errors on the bundled data is -0.4 to 0.1), ||D1||^2 = (1 + 4^p) ||e(s)||^2, so
/// ||e(s)|| = ||D1|| / sqrt(1 + 4^p), p = kEstimateOrder. Returns the paper's SNR it implies,
/// 10 log10(||I(s)|| / ||e(s)||) over R, G, B, A: +infinity where D1 = 0 (an empty image
/// included), as paperSnr() gives for equal images. Summed in pixel order in double, so it does not
/// depend on the threads that rendered.
/// @throw std::invalid_argument when the sizes differ.
double estimatedSnrDb(const Image& atStep, const Image& atTwiceStep);

/// Fills stats.estimatedSnrDb and stats.estimateSeconds for the render of `image` by `caster`
/// with `options` when options.estimateError is on and the render is not one part of a sort-last
/// render (whose image is not the picture); else leaves them. The pilot renders without the
/// progress callback and, as render() does, the same image at any thread count.
void addErrorEstimate(const RayCaster& caster, const Camera& camera, const Image& image, const RenderOptions& options,
                      RenderStats& stats);

}  // namespace nyqvol
