/// @file cell_cache.h
/// The per-cell tables of a mapped volume (value ranges and gradient maxima per macro-cell) kept
/// in a file between runs (RayCaster::setCacheFolder()); internal to the render part.
#pragma once

#include <nyqvol/data/volume.h>

#include <glm/glm.hpp>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace nyqvol {

/// MacroCells' ranges and gradientCellRanges() of one domain, cell by cell (x fastest).
struct CellTables {
  std::vector<glm::vec2> values, gradients;
};

/// What a cache file must match to be reused: the volume file (its absolute path, size and
/// modification time) and the domain (dims and voxel type).
struct CellCacheKey {
  std::string file;
  std::uint64_t fileSize = 0;
  std::int64_t modifiedNs = 0;
  glm::ivec3 dims{0};
  std::uint32_t type = 0;
};

/// The key of a mapped volume (Volume::mapped()).
CellCacheKey cellCacheKey(const Volume& volume);

/// folder / "<stem>-<16 hex digits of the key's file path hash>.nyqcells".
std::filesystem::path cellCachePath(const std::filesystem::path& folder, const CellCacheKey& key);

/// The tables in `path` when it exists and holds this key with `cells` cells each; std::nullopt
/// when it does not exist, holds another key, or is damaged (short, wrong magic): the caller
/// rebuilds and rewrites it.
std::optional<CellTables> readCellCache(const std::filesystem::path& path, const CellCacheKey& key, std::uint64_t cells);

/// Writes the tables atomically (a temporary beside it, renamed).
/// @throw InputError naming the file when it cannot be written.
void writeCellCache(const std::filesystem::path& path, const CellCacheKey& key, const CellTables& tables);

}  // namespace nyqvol
