/// @file stats_json.h
/// RenderStats as a JSON object (docs/conventions.md, "Statistics"), for the statistics document,
/// the evaluation's runs and the Python module's stats dict alike: no text round trip.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/core/fwd.h>

#include <nlohmann/json.hpp>

namespace nyqvol {

/// Every field of `stats` under its snake_case name (samples_per_second derived), in the order
/// "mode", "step_voxels", ..., "render_seconds", "samples_per_second". What the render measured
/// only: a caller's own figures (the CLI's ranks, composite, mapped_resident_bytes) are its to add.
/// @note Thread-safe.
NYQVOL_API nlohmann::ordered_json statsJson(const RenderStats& stats);

}  // namespace nyqvol
