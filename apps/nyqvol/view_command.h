// `nyqvol view`: an interactive viewer in the browser. A local HTTP server (cpp-httplib) serves
// the page embedded in the program (apps/nyqvol/view/) and renders the frames it asks for; every
// address carries a random token, and requests without it are refused (403).
#pragma once

#include "scene_args.h"

#include <nyqvol/render/ray_caster.h>

#include <CLI/CLI.hpp>

#include <optional>
#include <string>

namespace nyqvol::app {

/// The viewer's work limit per frame (ExecutionOptions::maxSamples): about three minutes on two
/// cores, so that no slider position starts a render of hours.
inline constexpr double kDefaultViewMaxSamples = 2e9;

struct ViewArgs {
  SceneArgs scene;
  StepPolicyRequest policy;  ///< the quality refined to: --sampling uniform|global|adaptive, --step, --oversample
  std::optional<double> targetSnr;  ///< or --target-snr DB: the plan renderToTarget() picks
  int threads = 0;
  double maxSamples = kDefaultViewMaxSamples;
  bool noEstimate = false;
  std::string host = "127.0.0.1";
  int port = 0;  ///< 0: any free port
  bool noOpen = false;
};

/// Registers the `view` subcommand and its options on app, parsed into `view`.
void addViewCommand(CLI::App& app, ViewArgs& view);

/// Serves until SIGINT, SIGTERM or SIGHUP, then returns 0. The page's address is the first line
/// of stdout. @throw UsageError for bad options, InputError for unreadable inputs or a port that
/// cannot be bound.
int runView(const ViewArgs& a);

}  // namespace nyqvol::app
