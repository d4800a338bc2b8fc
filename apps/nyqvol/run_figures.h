// What `nyqvol render` measures itself, besides the render's RenderStats: the mapped file's
// resident bytes (read from /proc, which the library's render() leaves alone) and, under mpirun,
// the sort-last exchange. The statistics document's "stats" object holds them beside RenderStats'.
#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>

namespace nyqvol::app {

struct RunFigures {
  /// Mapped: the bytes of the file this process had read by the render's end
  /// (Volume::mappedResidentBytes(); under mpirun the most any rank read); 0 otherwise.
  std::uint64_t mappedResidentBytes = 0;
  /// Sort-last under mpirun: the ranks, the exchange ("swap" or "direct"), its time on the slowest
  /// rank and the most bytes one rank sent; 1, "", 0, 0 for a render in one process.
  int ranks = 1;
  std::string composite;
  double compositeSeconds = 0.0;
  std::uint64_t compositeBytesPerRank = 0;
};

/// `stats` (a statsJson() object) with the figures added after "cell_cache", where RenderStats'
/// text once held them: "mapped_resident_bytes", "ranks", "composite", "composite_seconds",
/// "composite_bytes_per_rank". (The document writes its keys in name order in any case.)
inline nlohmann::ordered_json withRunFigures(const nlohmann::ordered_json& stats, const RunFigures& f) {
  nlohmann::ordered_json out = nlohmann::ordered_json::object();
  const auto addFigures = [&] {
    out["mapped_resident_bytes"] = f.mappedResidentBytes;
    out["ranks"] = f.ranks;
    out["composite"] = f.composite;
    out["composite_seconds"] = f.compositeSeconds;
    out["composite_bytes_per_rank"] = f.compositeBytesPerRank;
  };
  for (const auto& [key, value] : stats.items()) {
    out[key] = value;
    if (key == "cell_cache") addFigures();
  }
  if (!stats.contains("cell_cache")) addFigures();
  return out;
}

}  // namespace nyqvol::app
