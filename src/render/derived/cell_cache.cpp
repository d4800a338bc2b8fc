#include "render/derived/cell_cache.h"

#include "core/hash64.h"

#include <nyqvol/core/fwd.h>
#include <nyqvol/core/io.h>
#include <nyqvol/core/mapped_file.h>
#include <nyqvol/data/vdb_grid.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <stdexcept>

namespace nyqvol {

namespace {

namespace fs = std::filesystem;

/// The format: version 2 adds the content hash and the checksum (a version 1 file is stale).
constexpr char kMagic[8] = {'N', 'Y', 'Q', 'C', 'E', 'L', 'L', '2'};

/// The header: magic, then the key's numbers, the path's length, the cell count; the path's
/// bytes follow, then both tables, then the checksum (checksumOf()).
struct Header {
  char magic[8];
  std::uint64_t fileSize;
  std::int64_t modifiedNs;
  std::uint64_t contentHash;
  std::int32_t dims[3];
  std::uint32_t type;
  std::uint64_t pathBytes;
  std::uint64_t cells;
};

static_assert(sizeof(Header) == 64, "no padding: headers are compared byte for byte");

Header headerOf(const CellCacheKey& key, std::uint64_t cells) {
  Header h{};
  std::memcpy(h.magic, kMagic, sizeof kMagic);
  h.fileSize = key.fileSize;
  h.modifiedNs = key.modifiedNs;
  h.contentHash = key.contentHash;
  for (int a = 0; a < 3; ++a) h.dims[a] = key.dims[a];
  h.type = key.type;
  h.pathBytes = key.file.size();
  h.cells = cells;
  return h;
}

/// XXH64 over the header, the path and both tables, chained (each part's hash seeds the next).
std::uint64_t checksumOf(const Header& h, const std::string& file, const CellTables& t) {
  std::uint64_t sum = hash64(&h, sizeof h);
  sum = hash64(file.data(), file.size(), sum);
  sum = hash64(t.values.data(), t.values.size() * sizeof(glm::vec2), sum);
  return hash64(t.gradients.data(), t.gradients.size() * sizeof(glm::vec2), sum);
}

/// Every range finite with lo <= hi (what the builder writes; a damaged file need not be).
bool rangesValid(const std::vector<glm::vec2>& ranges) {
  return std::all_of(ranges.begin(), ranges.end(),
                     [](glm::vec2 r) { return std::isfinite(r.x) && std::isfinite(r.y) && r.x <= r.y; });
}

/// FNV-1a, 64 bits: a stable name for a path (std::hash may differ between builds).
std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

}  // namespace

CellCacheKey cellCacheKey(const Volume& volume) {
  const MappedVoxels& m = *volume.data().mapped;
  CellCacheKey key;
  std::error_code ec;
  const fs::path absolute = fs::absolute(m.file->path(), ec);
  key.file = (ec ? m.file->path() : absolute).lexically_normal().string();
  key.fileSize = m.file->fileSize();
  key.modifiedNs = m.file->modifiedNs();
  key.contentHash = m.contentHash;
  key.wholeFile = m.hashedSlices == glm::ivec2(0, volume.dims().z);
  key.dims = volume.dims();
  key.type = std::uint32_t(m.type);
  return key;
}

fs::path cellCachePath(const fs::path& folder, const CellCacheKey& key) {
  if (!key.wholeFile) return {};  // the hash could not vouch for the tables
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(fnv1a(key.file)));
  return folder / (fs::path(key.file).stem().string() + "-" + hex + ".nyqcells");
}

std::optional<CellTables> readCellCache(const fs::path& path, const CellCacheKey& key, std::uint64_t cells) {
  std::error_code ec;
  if (!key.wholeFile || !fs::is_regular_file(path, ec)) return std::nullopt;
  const Header want = headerOf(key, cells);
  const std::uint64_t tableBytes = cells * sizeof(glm::vec2);
  const std::uint64_t total = sizeof(Header) + key.file.size() + 2 * tableBytes + sizeof(std::uint64_t);
  const std::uint64_t size = fs::file_size(path, ec);
  if (ec || size != total) return std::nullopt;
  std::ifstream in(path, std::ios::binary);
  Header have{};
  if (!in.read(reinterpret_cast<char*>(&have), sizeof have) || std::memcmp(&have, &want, sizeof have) != 0)
    return std::nullopt;
  std::string file(key.file.size(), '\0');
  if (!in.read(file.data(), std::streamsize(file.size())) || file != key.file) return std::nullopt;
  CellTables t;
  t.values.resize(cells);
  t.gradients.resize(cells);
  std::uint64_t checksum = 0;
  if (!in.read(reinterpret_cast<char*>(t.values.data()), std::streamsize(tableBytes)) ||
      !in.read(reinterpret_cast<char*>(t.gradients.data()), std::streamsize(tableBytes)) ||
      !in.read(reinterpret_cast<char*>(&checksum), sizeof checksum))
    return std::nullopt;
  if (checksum != checksumOf(have, file, t) || !rangesValid(t.values) || !rangesValid(t.gradients)) return std::nullopt;
  return t;
}

void writeCellCache(const fs::path& path, const CellCacheKey& key, const CellTables& tables) {
  if (!key.wholeFile) throw std::invalid_argument("writeCellCache: the key's hash covers part of the file only");
  const Header h = headerOf(key, tables.values.size());
  writeAtomically(path, [&](const fs::path& temporary) {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(&h), sizeof h);
    out.write(key.file.data(), std::streamsize(key.file.size()));
    out.write(reinterpret_cast<const char*>(tables.values.data()),
              std::streamsize(tables.values.size() * sizeof(glm::vec2)));
    out.write(reinterpret_cast<const char*>(tables.gradients.data()),
              std::streamsize(tables.gradients.size() * sizeof(glm::vec2)));
    const std::uint64_t checksum = checksumOf(h, key.file, tables);
    out.write(reinterpret_cast<const char*>(&checksum), sizeof checksum);
    out.close();
    if (!out) throw InputError("'" + path.string() + "': cannot write the cell cache");
  });
}

}  // namespace nyqvol
