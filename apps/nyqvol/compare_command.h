// `nyqvol compare`: a fine-step ground truth and a sweep of step policies, reported as SNR against
// samples in a report folder.
#pragma once

#include "scene_args.h"

#include <nyqvol/render/ray_caster.h>

#include <CLI/CLI.hpp>

#include <optional>
#include <string>
#include <vector>

namespace nyqvol::app {

struct CompareArgs {
  SceneArgs scene;
  std::string report;
  std::vector<std::string> steps = {"4", "2", "1", "0.5", "0.25", "0.125"};
  std::vector<std::string> oversample = {"0.5", "1", "2", "4"};
  std::vector<std::string> windows = {"2", "4", "8"};
  std::vector<std::string> preSteps = {"4", "2", "1", "0.5"};
  double truthStep = 1.0 / 16.0;
  int refinements = 4;
  bool noGlobal = false, noKraus = false, noPaper = false, jitter = false, quiet = false, overwrite = false,
       precise = false;
  double minStep = kDefaultMinStepVoxels;
  std::optional<double> tfBandwidth;
  int threads = 0;
  double maxSamples = kDefaultMaxSamples;
};

/// Registers the `compare` subcommand and its options on app, parsed into `compare`.
void addCompareCommand(CLI::App& app, CompareArgs& compare);

/// Runs the parsed subcommand; `commandLine` is recorded in the report. Returns the exit status (0).
/// @throw UsageError for bad options, InputError for unreadable inputs or an unusable report folder.
int runCompare(const CompareArgs& a, const std::string& commandLine);

}  // namespace nyqvol::app
