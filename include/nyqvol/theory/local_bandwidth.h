/// @file local_bandwidth.h
/// The transfer function's bandwidth over a value interval, v_g(I), for the composite step bound
/// (docs/theory.md, "The composite bound"): zero where g is linear over I (a linear piece adds no
/// frequency beyond f's own), large where I holds a kink or a narrow peak; and whether g is
/// constant over I (an exact segment of any length).
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/theory/nyquist.h>
#include <nyqvol/theory/transfer_function.h>

#include <cstddef>
#include <vector>

namespace nyqvol {

/// Options for RangeBandwidth.
struct RangeBandwidthOptions {
  double energyFraction = kDefaultEnergyFraction;  ///< in (0, 1), as transferFunctionBandwidth()
  int bins = 256;                                  ///< value bins over the function's range; a power of two, 2 .. 4096
  int samplesPerBin = 32;                          ///< samples of g per bin in each window's spectrum, 4 .. 256
};

/// v_g(I) in O(1) per query, from a table built once per transfer function.
///
/// The function's range [lo, hi] (its domain widened to hold its points, as
/// transferFunctionBandwidth()) is cut into `bins` equal bins. For each dyadic width w = 2^s bins
/// (s = 0 .. log2 bins) the table holds windows of w bins every max(1, w/4) bins; for each window
/// and integrand channel (tau and k_c tau) the chord through the window's end values is taken
/// out, and the channel's bandwidth is the smallest frequency above which what is left carries at
/// most (1 - energyFraction) of the channel's whole non-DC energy over the window (mirrored
/// spectrum, as essentialBandwidth()). The chord is a linear piece of g: through it h = a + b f
/// carries f's own band only, which the composite bound counts as v_f, so its energy counts as
/// lying below any frequency. The window's value is the largest of the four channels.
///
/// A query [a, b] takes the narrowest window that contains every bin [a, b] touches: fewer than
/// 8/3 times the interval's width (rounded up to whole bins) plus a bin, so features of g that
/// close to I may raise the answer (never lower it below a window's own content).
/// @note Immutable; thread safe.
class NYQVOL_API RangeBandwidth {
 public:
  /// Builds the table: per width, 4 bins/w windows of 32 w samples per channel in FFTs.
  /// @throw std::invalid_argument for options out of range.
  explicit RangeBandwidth(const TransferFunction& tf, const RangeBandwidthOptions& options = {});

  /// v_g over the data values [a, b] (a <= b; swapped otherwise), cycles per data unit. 0 where
  /// [a, b] lies beyond the function's range (g is constant there) or g is linear over the window.
  double over(double a, double b) const;
  /// True when the integrand is the same at every value of [a, b]: colour and extinction both
  /// constant, or extinction 0 throughout (exact: the piecewise-linear function evaluated in
  /// double at a, b and every point between).
  bool constantOver(double a, double b) const;

  /// The integrand's variation over the data values [a, b] (swapped where b < a): the largest,
  /// over the four channels (tau and k_c tau), of max - min over [a, b]; exact for the
  /// piecewise-linear function (each channel's extremes lie at a, b, a point between, or the
  /// vertex of k_c tau's parabola between two points). 0 for a NaN end.
  double variationOver(double a, double b) const;
  /// variationOver() the whole range [lo(), hi()]: what the amplitude refinement measures a
  /// cell's variation against.
  double variation() const { return mVariation; }

  /// The function's value range the bins cover.
  double lo() const { return mLo; }
  double hi() const { return mHi; }
  int bins() const { return mBins; }
  /// Largest v_g over any window: the table's answer for the whole range.
  double maxBandwidth() const;
  /// Seconds the table took to build.
  double buildSeconds() const { return mBuildSeconds; }

 private:
  /// Index of the window of level `level` that starts at or before bin i0 (the last one if none
  /// starts later).
  std::size_t windowIndex(int level, int i0) const;

  TransferFunction mTf;
  double mLo = 0.0, mHi = 1.0, mBinWidth = 1.0;
  int mBins = 0, mLevels = 0;
  std::vector<std::size_t> mLevelStart;  // first window of each level in mBandwidth
  std::vector<double> mBandwidth;        // per window, cycles per data unit
  double mBuildSeconds = 0.0;
  double mVariation = 0.0;
};

}  // namespace nyqvol
