/// @file cell_cache.h
/// The per-cell tables of a mapped volume (value ranges and gradient maxima per macro-cell) kept
/// in a file between runs (VolumeAnalysis::setCacheFolder()); internal to the render part.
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
/// modification time), its voxels' bytes (MappedVoxels::contentHash, taken in the load's scan)
/// and the domain (dims and voxel type). A file edited in place with its size and time kept (as
/// `cp -p`, `rsync -t` or an archive leave it) changes the hash, so the tables are rebuilt.
struct CellCacheKey {
  std::string file;
  std::uint64_t fileSize = 0;
  std::int64_t modifiedNs = 0;
  std::uint64_t contentHash = 0;
  /// The hash covers every voxel (false after a sort-last slab load, LoadOptions::scanSlices,
  /// whose scan saw the rank's slab only, while the tables cover the whole file): only then may
  /// the tables be cached.
  bool wholeFile = false;
  glm::ivec3 dims{0};
  std::uint32_t type = 0;
};

/// The key of a mapped volume (Volume::mapped()).
CellCacheKey cellCacheKey(const Volume& volume);

/// folder / "<stem>-<16 hex digits of the key's file path hash>.nyqcells"; empty (no cache file:
/// the tables are built in memory) when the key's hash does not cover the whole file.
std::filesystem::path cellCachePath(const std::filesystem::path& folder, const CellCacheKey& key);

/// The tables in `path` when it exists and holds this key with `cells` cells each; std::nullopt
/// when it does not exist, holds another key or another format version, or is damaged (a size
/// other than the key's, wrong magic, a checksum over header, path and tables that does not
/// match, a range that is not finite or lo > hi): the caller rebuilds and rewrites it.
std::optional<CellTables> readCellCache(const std::filesystem::path& path, const CellCacheKey& key,
                                        std::uint64_t cells);

/// Writes the tables atomically (a temporary beside it, renamed), with their checksum.
/// @throw InputError naming the file when it cannot be written; std::invalid_argument for a key
/// that is not wholeFile.
void writeCellCache(const std::filesystem::path& path, const CellCacheKey& key, const CellTables& tables);

}  // namespace nyqvol
