/// @file sampling_summary.h
/// What the Nyquist estimators predict for one volume and transfer function (`nyqvol info --tf`).
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/render/ray_caster.h>

#include <array>
#include <cstdint>
#include <optional>

namespace nyqvol {

/// What the Nyquist estimators predict for one volume and transfer function (`nyqvol info --tf`).
struct SamplingSummary {
  double tfBandwidth = 0.0;    ///< v_g, cycles per data unit
  double maxGradient = 0.0;    ///< max|f'| over the volume, data units per voxel
  double vh = 0.0;             ///< v_g max|f'|, cycles per voxel (eq. 13)
  double globalStep = 0.0;     ///< 1 / (2 q v_h), clamped as GlobalNyquistStep does
  double dataBandwidth = 0.0;  ///< v_f, cycles per voxel
  double krausStep = 0.0;      ///< 1 / (2 q pi v_f v_g), clamped
  /// Filtered-gradient percentiles over the domain's voxels: 0, 50, 90, 99, 100 %.
  std::array<double, 5> filteredPercentiles{};
  double adaptiveSamplesPerVoxel = 0.0;  ///< mean over voxels of 1 / adaptive step
  double rayLengthVoxels = 0.0;          ///< the longest axis of the domain, minus one
  double globalSamplesPerRay = 0.0, krausSamplesPerRay = 0.0, adaptiveSamplesPerRay = 0.0;
  /// The composite bound per macro-cell (AdaptiveBound::Composite): cells by class (empty: tau = 0
  /// over the value range; constant: g constant over it; stepped: the rest), the largest local
  /// v_g(I), the stepped cells' frequency max(v_f, v_g(I) m) at the median and the largest, and
  /// samples per voxel averaged over the non-empty cells (a constant cell as one sample per cell
  /// width); the paper's bound per cell over the same cells for comparison.
  std::uint64_t emptyCells = 0, constantCells = 0, steppedCells = 0;
  double maxLocalTfBandwidth = 0.0;
  double compositeMedianFrequency = 0.0, compositeMaxFrequency = 0.0;
  double compositeSamplesPerVoxel = 0.0, paperCellSamplesPerVoxel = 0.0;
  double rangeTableSeconds = 0.0;  ///< building the v_g(I) table
};
/// Fills a SamplingSummary for oversampling q, window W and the minimum step.
NYQVOL_API SamplingSummary summarizeSampling(const RayCaster& caster, double oversampling, int windowVoxels,
                                             double minStepVoxels, std::optional<double> tfBandwidth = std::nullopt);

}  // namespace nyqvol
