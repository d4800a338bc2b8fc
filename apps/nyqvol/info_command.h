// `nyqvol info`: a volume's dims, spacing, value range, grids and memory, a DICOM folder's series,
// and with --tf the Nyquist estimates.
#pragma once

#include "volume_args.h"

#include <nyqvol/render/ray_caster.h>

#include <CLI/CLI.hpp>

#include <optional>
#include <string>

namespace nyqvol::app {

struct InfoArgs {
  VolumeArgs volume;
  bool json = false;
  std::string tf;
  double oversample = kDefaultOversampling;
  int window = kDefaultWindowVoxels;
  double minStep = kDefaultMinStepVoxels;
  std::optional<double> tfBandwidth;
};

/// Registers the `info` subcommand and its options on app, parsed into `info`.
void addInfoCommand(CLI::App& app, InfoArgs& info);

/// Runs the parsed subcommand. Returns the exit status (0).
/// @throw UsageError for bad options, InputError for unreadable inputs.
int runInfo(const InfoArgs& a);

}  // namespace nyqvol::app
