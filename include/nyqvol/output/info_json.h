/// @file info_json.h
/// The JSON documents of `nyqvol info --json`: a volume's metadata and the Nyquist estimates for a
/// transfer function (docs/conventions.md, "Statistics"). The Python module's info() returns them too.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/core/fwd.h>

#include <string>

namespace nyqvol {

struct SamplingSummary;

/// {"name", "file", "grid", "grids_in_file", "load_note", "dims", "index_min", "spacing", "origin",
/// "value_range", "background", "active_voxels", "memory_bytes"} as compact JSON text.
NYQVOL_API std::string volumeInfoJson(const Volume& volume);

/// The parameters a SamplingSummary was made with.
struct SamplingParameters {
  std::string transferFunction;  ///< its name
  double oversampling = 0.0;
  int windowVoxels = 0;
  double minStepVoxels = 0.0;
};

/// {"transfer_function", "oversampling", "window_voxels", "min_step_voxels", "tf_bandwidth",
/// "max_gradient", "v_h", "global_step_voxels", "data_bandwidth", "kraus_step_voxels",
/// "filtered_gradient_percentiles", "adaptive_samples_per_voxel", "ray_length_voxels",
/// "predicted_samples_per_ray", "composite"} as compact JSON text.
NYQVOL_API std::string samplingSummaryJson(const SamplingParameters& parameters, const SamplingSummary& summary);

}  // namespace nyqvol
