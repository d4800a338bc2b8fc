/// @file metrics.h
/// Image comparison (docs/conventions.md, "Image comparison"): the paper's SNR, PSNR, RMSE, the
/// largest absolute error, and an error image for people to look at.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/core/image.h>

namespace nyqvol {

/// Errors of `test` against the ground truth `truth`, over all pixels and the R, G, B, A
/// channels of the linear float images.
struct ImageErrors {
  /// Paper §4.1: 10 log10(||x|| / ||x - y||), x the truth (note: a norm ratio, not a power
  /// ratio). +infinity when the images are equal; -infinity when the truth is all zero and the
  /// test is not.
  double snr = 0.0;
  /// 10 log10(peak^2 / MSE) with peak = the truth's largest channel value (1 if it is 0);
  /// +infinity when equal.
  double psnr = 0.0;
  double rmse = 0.0;         ///< sqrt(mean of squared channel differences)
  double maxAbsError = 0.0;  ///< largest |x - y| over all channels
};

/// Compares two images. @throw std::invalid_argument when their sizes differ.
NYQVOL_API ImageErrors compareImages(const Image& truth, const Image& test);

/// The paper's SNR alone (see ImageErrors::snr).
NYQVOL_API double paperSnr(const Image& truth, const Image& test);

/// An opaque false-colour picture of the per-pixel error: e = max over channels |x - y|, scaled
/// by `scale` (e.g. 1 / the largest error of a set of images, so several share one scale; 0 =
/// this image's own largest error) and mapped through a perceptual colour ramp (black = 0,
/// through purple and orange, to light yellow = the scale or more).
/// @throw std::invalid_argument when the sizes differ or scale < 0.
NYQVOL_API Image errorImage(const Image& truth, const Image& test, double scale = 0.0);

}  // namespace nyqvol
