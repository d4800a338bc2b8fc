// `nyqvol render`: one image (and its statistics) of a volume; under mpirun, sort-last over the
// ranks (sort_last_command.h).
#pragma once

#include "scene_args.h"

#include <nyqvol/render/ray_caster.h>

#include <CLI/CLI.hpp>

#include <optional>
#include <string>

namespace nyqvol::app {

struct RenderArgs {
  SceneArgs scene;
  StepPolicyRequest policy;  ///< --sampling and its parameters, the library's names and defaults
  std::optional<double> tfBandwidth;
  bool jitter = false;
  double earlyExit = kDefaultEarlyExit;
  bool noSkip = false;
  bool noEstimate = false;          ///< --no-estimate: no pilot render, no estimated_snr_db
  std::optional<double> targetSnr;  ///< --target-snr DB: the cheapest plan predicted to reach it (target_snr.h)
  bool precise = false;
  std::string simd = "auto";
  std::string normals = "auto";
  std::string sampler = "dense";
  int threads = 0;
  double maxSamples = kDefaultMaxSamples;
  std::string out;
  std::string stats;
  std::string cacheDir;
  bool noCache = false;
  std::string composite = "swap";
  std::string background;
  bool quiet = false;
};

/// Registers the `render` subcommand and its options on app, parsed into `render`.
void addRenderCommand(CLI::App& app, RenderArgs& render);

/// Runs the parsed subcommand. Returns the exit status (0).
/// @throw UsageError for bad options, InputError for unreadable inputs or unwritable outputs.
int runRender(const RenderArgs& a);

}  // namespace nyqvol::app
