/// @file stats_file.h
/// The statistics document of one render (`nyqvol render --stats`): the scene and RenderStats.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/core/fwd.h>

#include <nlohmann/json.hpp>

#include <string>

namespace nyqvol {

/// What a statistics document describes besides the statistics themselves.
struct RenderRecord {
  std::string volume;            ///< the volume's source path
  std::string transferFunction;  ///< its name
  std::string image;             ///< the image file written
};

/// The JSON text (2-space indented, ending in a newline) of {"volume", "transfer_function",
/// "camera", "image", "stats"} (docs/conventions.md, "Statistics"), "stats" being `stats` (a
/// statsJson() object, with whatever figures the caller added) with its keys in name order.
/// @note Thread-safe.
NYQVOL_API std::string renderStatsJson(const RenderRecord& record, const Camera& camera,
                                       const nlohmann::ordered_json& stats);

/// The same with "stats" statsJson(stats) (nyqvol/output/stats_json.h).
NYQVOL_API std::string renderStatsJson(const RenderRecord& record, const Camera& camera, const RenderStats& stats);

}  // namespace nyqvol
