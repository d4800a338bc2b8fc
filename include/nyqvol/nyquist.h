/// @file nyquist.h
/// Essential bandwidths and the Nyquist step estimators (paper §3.2 eq. 13, §3.6, §4.1).
///
/// Units (docs/conventions.md): data values f in file units; v_g in cycles per data unit; f' in
/// data units per voxel; v_h = v_g * max|f'| in cycles per voxel; the step at oversampling q is
/// 1 / (2 q v_h) voxels.
#pragma once

#include <nyqvol/transfer_function.h>
#include <nyqvol/volume.h>

#include <vector>

namespace nyqvol {

/// Default fraction of the non-DC spectral energy below the essential bandwidth. Why 0.99: see
/// bandwidth_test.cpp and the README (piecewise-linear functions' spectra decay like 1/l^2).
inline constexpr double kDefaultEnergyFraction = 0.99;

/// Options for transferFunctionBandwidth().
struct BandwidthOptions {
  double energyFraction = kDefaultEnergyFraction;  ///< in (0, 1)
  int samples = 8192;  ///< samples of the function over its value range (before mirroring)
};

/// Essential bandwidth of a sampled real signal: the smallest frequency (cycles per unit of
/// sampleSpacing) below which energyFraction of the signal's non-DC spectral energy lies. The
/// signal is mirrored (even extension) before the FFT so that its ends do not make a jump.
/// Returns 0 for a constant signal.
/// @throw std::invalid_argument for fewer than 2 samples, spacing <= 0, fraction outside (0,1).
double essentialBandwidth(const std::vector<double>& signal, double sampleSpacing, double energyFraction);

/// v_g: the essential bandwidth, in cycles per data unit, of what the integrand sees — the
/// extinction tau(v) and the emission k(v) tau(v) per colour channel — the largest of the four,
/// over the value range [lo, hi] = the transfer function's domain widened to hold all its points.
/// 0 for a constant function.
double transferFunctionBandwidth(const TransferFunction& tf, const BandwidthOptions& options = {});

/// v_f: the data's essential bandwidth along the ray axes, in cycles per voxel: the power
/// spectra of all lines of the domain box along x, along y and along z (mean removed per line,
/// mirrored), summed per axis; the essential bandwidth at energyFraction of each axis; the
/// largest of the three.
double dataBandwidth(const Volume& volume, double energyFraction = kDefaultEnergyFraction);

}  // namespace nyqvol
