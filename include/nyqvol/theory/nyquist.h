/// @file nyquist.h
/// Essential bandwidths and the Nyquist step estimators (paper §3.2 eq. 13, §3.6, §4.1).
///
/// Units (docs/conventions.md): data values f in file units; v_g in cycles per data unit; f' in
/// data units per voxel; v_h = v_g * max|f'| in cycles per voxel; the step at oversampling q is
/// 1 / (2 q v_h) voxels.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/data/volume.h>
#include <nyqvol/theory/transfer_function.h>

#include <cstddef>
#include <cstdint>
#include <vector>

namespace nyqvol {

/// Default fraction of the non-DC spectral energy below the essential bandwidth. Why 0.99: see
/// bandwidth_test.cpp and docs/theory.md (piecewise-linear functions' spectra decay like 1/l^2).
inline constexpr double kDefaultEnergyFraction = 0.99;

/// Options for transferFunctionBandwidth().
struct BandwidthOptions {
  double energyFraction = kDefaultEnergyFraction;  ///< in (0, 1)
  int samples = 8192;                              ///< samples of the function over its value range (before mirroring)
};

/// Essential bandwidth of a sampled real signal: the smallest frequency (cycles per unit of
/// sampleSpacing) below which energyFraction of the signal's non-DC spectral energy lies. The
/// signal is mirrored (even extension) before the FFT so that its ends do not make a jump.
/// The N samples are point values with both ends on the interval: the mirror reflects about the
/// end samples (period 2(N-1) samples, bins k / (2(N-1) sampleSpacing)), and within the bin that
/// crosses the fraction the result is interpolated linearly (bin k spread over (k-1, k]).
/// Returns 0 for a constant signal (non-DC energy <= 1e-24 of the mean square).
/// @throw std::invalid_argument for fewer than 2 samples, spacing <= 0 or not finite, fraction
///        outside (0,1), or a sample that is not finite.
NYQVOL_API double essentialBandwidth(const std::vector<double>& signal, double sampleSpacing, double energyFraction);

/// v_g: the essential bandwidth, in cycles per data unit, of what the integrand sees — the
/// extinction tau(v) and the emission k(v) tau(v) per colour channel — the largest of the four,
/// over the value range [lo, hi] = the transfer function's domain widened to hold all its points.
/// 0 for a constant function. Evaluated in double from the points.
/// @throw std::invalid_argument for options.samples < 2 or energyFraction outside (0,1).
NYQVOL_API double transferFunctionBandwidth(const TransferFunction& tf, const BandwidthOptions& options = {});

/// Most lines per axis dataBandwidth() transforms: beyond it (a cross-section above 181^2 voxels)
/// it takes the lines on a regular sub-lattice of the other two axes, every s-th in each, s the
/// smallest stride that fits. Every bundled volume stays below it; 256^3 takes every second line
/// in each direction (a quarter of them: 0.30 s instead of 1.39 s on 2 cores, `speed_bench "setup*"`).
inline constexpr std::size_t kDataBandwidthMaxLines = std::size_t(1) << 15;
/// Most values per axis dataBandwidth() transforms (lines times their length): 2^23, what 2^15
/// lines of 256 hold, so longer lines take proportionally fewer of them (1024^3: 8192 lines of
/// 1024, every 12th in each direction: 1.3 s instead of 3.9 s on 2 cores, `speed_bench "a 1024 cubed*"`). Every bundled
/// volume and 256^3 stay at or below it.
inline constexpr std::size_t kDataBandwidthMaxSamples = std::size_t(1) << 23;

/// v_f: the data's essential bandwidth along the ray axes, in cycles per voxel: the power
/// spectra of the lines of the domain box along x, along y and along z (mean removed per line,
/// mirrored), summed per axis; the essential bandwidth at energyFraction of each axis; the
/// largest of the three. An axis of one voxel contributes 0. All lines up to maxLinesPerAxis
/// lines per axis (kDataBandwidthMaxLines) and kDataBandwidthMaxSamples values per axis, a
/// regular sub-lattice of them beyond.
/// @param values the domain box, x fastest (dims.x * dims.y * dims.z floats).
/// @note Threaded with TBB; the result does not depend on the thread count.
/// @throw std::invalid_argument for energyFraction outside (0,1), dims < 1 or maxLinesPerAxis 0.
NYQVOL_API double dataBandwidth(const float* values, glm::ivec3 dims, double energyFraction = kDefaultEnergyFraction,
                                std::size_t maxLinesPerAxis = kDataBandwidthMaxLines);
/// The same over integer voxels (a native-precision dense copy): each value as its float.
NYQVOL_API double dataBandwidth(const std::uint8_t* values, glm::ivec3 dims,
                                double energyFraction = kDefaultEnergyFraction,
                                std::size_t maxLinesPerAxis = kDataBandwidthMaxLines);
NYQVOL_API double dataBandwidth(const std::int8_t* values, glm::ivec3 dims,
                                double energyFraction = kDefaultEnergyFraction,
                                std::size_t maxLinesPerAxis = kDataBandwidthMaxLines);
NYQVOL_API double dataBandwidth(const std::uint16_t* values, glm::ivec3 dims,
                                double energyFraction = kDefaultEnergyFraction,
                                std::size_t maxLinesPerAxis = kDataBandwidthMaxLines);
NYQVOL_API double dataBandwidth(const std::int16_t* values, glm::ivec3 dims,
                                double energyFraction = kDefaultEnergyFraction,
                                std::size_t maxLinesPerAxis = kDataBandwidthMaxLines);
/// The same over a volume's domain box (a dense copy of it first, in its native storage).
NYQVOL_API double dataBandwidth(const Volume& volume, double energyFraction = kDefaultEnergyFraction,
                                std::size_t maxLinesPerAxis = kDataBandwidthMaxLines);

}  // namespace nyqvol

namespace nyqvol {

/// The paper's advice (§5): sample at twice the critical rate, step = 1 / (4 v_h).
inline constexpr double kDefaultOversampling = 2.0;
/// The paper's clamp (§4.1): never sample more than a hundred times per voxel.
inline constexpr double kDefaultMinStepVoxels = 0.01;
/// Default rank-order filter window W (voxels), also the largest adaptive step.
inline constexpr int kDefaultWindowVoxels = 4;

/// Eq. 13: the step 1 / (2 q v_g m) in voxels for essential frequency v_h = v_g m, with v_g in
/// cycles per data unit and m = max|f'| in data units per voxel. +infinity when v_g m = 0 (the
/// integrand is constant: any step is exact). @throw std::invalid_argument for q <= 0, or a
/// negative or NaN v_g or m.
NYQVOL_API double nyquistStep(double tfBandwidth, double maxDerivative, double oversampling);

/// The earlier bound (Kraus; paper §2.1, §3.6): essential frequency pi v_f v_g, derived for data
/// scaled to [0, 1]; for data of range R (data units) g's frequency per unit of scaled data is
/// v_g R, so the step is 1 / (2 q pi v_f v_g R). v_f in cycles per voxel, v_g in cycles per data
/// unit. +infinity when the product is 0.
NYQVOL_API double krausStep(double tfBandwidth, double dataBandwidth, double dataRange, double oversampling);

/// The §4.1 local step: nyquistStep(v_g, m, q) clamped to [minStepVoxels, windowVoxels];
/// m = 0 gives windowVoxels. Never NaN: huge m gives minStepVoxels.
NYQVOL_API double adaptiveStep(double tfBandwidth, double maxDerivative, double oversampling, double minStepVoxels,
                               double windowVoxels);

/// The composite bound's essential frequency of h = g(f) over a region (docs/theory.md, "The
/// composite bound"): max(v_f, v_g(I) m) where g is not constant over the region's value range I,
/// 0 where it is. v_f is f's own band in cycles per voxel (what a linear piece of g passes on),
/// v_g(I) the transfer function's bandwidth over I (RangeBandwidth::over) in cycles per data
/// unit, m the region's largest |f'| in data units per voxel.
/// @throw std::invalid_argument for a negative or NaN input.
NYQVOL_API double compositeFrequency(double dataBandwidth, double localTfBandwidth, double maxDerivative,
                                     bool constant);

/// The composite bound's step over a region: +infinity where g is constant over it (one exact
/// segment of any length), else 1 / (2 q compositeFrequency()) clamped to [minStepVoxels,
/// windowVoxels] (windowVoxels where the frequency is 0).
NYQVOL_API double compositeStep(double dataBandwidth, double localTfBandwidth, double maxDerivative, bool constant,
                                double oversampling, double minStepVoxels, double windowVoxels);

/// The step for an essential frequency v (cycles per voxel) of a region's integrand: 1 / (2 q v)
/// clamped to [minStepVoxels, windowVoxels], windowVoxels where v = 0 (and minStepVoxels where v
/// is +infinity). @throw std::invalid_argument for q <= 0 or a negative or NaN v.
NYQVOL_API double stepForFrequency(double frequency, double oversampling, double minStepVoxels, double windowVoxels);

}  // namespace nyqvol
