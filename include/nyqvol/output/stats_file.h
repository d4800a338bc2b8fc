/// @file stats_file.h
/// The statistics document of one render (`nyqvol render --stats`): the scene and RenderStats.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/core/fwd.h>

#include <string>

namespace nyqvol {

/// What a statistics document describes besides the statistics themselves.
struct RenderRecord {
  std::string volume;            ///< the volume's source path
  std::string transferFunction;  ///< its name
  std::string image;             ///< the image file written
};

/// The JSON text (2-space indented, ending in a newline) of {"volume", "transfer_function",
/// "camera", "image", "stats"} (docs/conventions.md, "Statistics"). @note Thread-safe.
NYQVOL_API std::string renderStatsJson(const RenderRecord& record, const Camera& camera,
                                       const RenderStats& stats);

}  // namespace nyqvol
