// `nyqvol spectrum`: the spectral analysis of h = g(f) along one line (paper §3, Figs. 1–4).
#pragma once

#include <CLI/CLI.hpp>

namespace nyqvol::app {

/// Registers the `spectrum` subcommand and its options on app; returns it (check ->parsed()).
CLI::App* addSpectrumCommand(CLI::App& app);

/// Runs the subcommand with the options parsed into it. Returns the exit status (0).
/// @throw nyqvol::InputError for unreadable files; std::invalid_argument for bad options.
int runSpectrumCommand();

}  // namespace nyqvol::app
