// The per-cell table cache of mapped volumes (cell_cache.h): keyed on a hash of the voxels' bytes
// taken in the load's scan (MappedVoxels::contentHash), so that a file edited in place with its
// size and modification time kept rebuilds the tables, and checked by its own checksum, so that a
// damaged file is rebuilt instead of rendering wrong cells.
#include "render/derived/cell_cache.h"
#include "core/hash64.h"

#include "support/files.h"
#include "support/images.h"

#include <nyqvol/core/fwd.h>
#include <nyqvol/data/vdb_grid.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/transfer_function.h>

#include <tbb/global_control.h>
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>

using namespace nyqvol;
using namespace nyqvol::test;

namespace {

LoadOptions mapMode(MapMode m) {
  LoadOptions o;
  o.map = m;
  return o;
}

std::uint64_t contentHashOf(const Volume& v) { return v.data().mapped->contentHash; }

template <class T>
void writeVoxels(const fs::path& path, const std::vector<T>& v) {
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(v.data()), std::streamsize(v.size() * sizeof(T)));
}

void writeBytes(const fs::path& path, const std::string& bytes) { std::ofstream(path, std::ios::binary) << bytes; }

/// Writes `value` into the box [lo, hi) of a uint8 raw file of `dims` in place (its other bytes,
/// and its size, kept).
void writeBox(const fs::path& path, glm::ivec3 dims, glm::ivec3 lo, glm::ivec3 hi, std::uint8_t value) {
  const int fd = ::open(path.c_str(), O_WRONLY);
  REQUIRE(fd >= 0);
  const std::vector<std::uint8_t> row(std::size_t(hi.x - lo.x), value);
  for (int k = lo.z; k < hi.z; ++k)
    for (int j = lo.y; j < hi.y; ++j) {
      const off_t at = off_t((std::uint64_t(k) * dims.y + std::uint64_t(j)) * dims.x + std::uint64_t(lo.x));
      REQUIRE(::pwrite(fd, row.data(), row.size(), at) == ssize_t(row.size()));
    }
  ::close(fd);
}

/// A sparse uint8 raw file past kMaxDenseBytes (holes read as zeros and take no disk), holding
/// one box of 200: mapped, it renders from slabs of the file with the per-cell tables that the
/// cache keeps.
struct LargeFile {
  static constexpr glm::ivec3 kDims{1040, 1040, 1000};
  fs::path dir, path;

  explicit LargeFile(const std::string& name) {
    dir = freshFolder("cell_cache", name);
    path = dir / "box_1040x1040x1000_uint8.raw";
    REQUIRE(std::uint64_t(kDims.x) * kDims.y * kDims.z > kMaxDenseBytes);
    const int fd = ::open(path.c_str(), O_CREAT | O_TRUNC | O_WRONLY, 0644);
    REQUIRE(fd >= 0);
    REQUIRE(::ftruncate(fd, off_t(std::uint64_t(kDims.x) * kDims.y * kDims.z)) == 0);
    ::close(fd);
    writeBox(path, kDims, {390, 490, 510}, {450, 550, 570}, 200);
  }
  ~LargeFile() {
    std::error_code ignored;
    fs::remove_all(dir, ignored);
  }

  static TransferFunction tf() {
    return TransferFunction(
        {{0.0, {0.0f, 0.0f, 0.0f}, 0.0}, {100.0, {0.9f, 0.6f, 0.4f}, 0.02}, {255.0, {1.0f, 1.0f, 0.9f}, 0.5}},
        {0.0, 255.0}, "box");
  }
  static Camera camera() { return Camera::perspective({520.0, 520.0, 200.0}, {520.0, 520.0, 540.0}, {0, 1, 0}, 40.0); }
};

struct Rendered {
  Image image;
  std::string cellCache;
};

/// A render of `volume` at 40 x 40 (uniform steps), with the cache in `folder` (empty: none, as
/// `nyqvol render --no-cache` does).
Rendered render(const Volume& volume, const fs::path& folder) {
  const auto analysis = std::make_shared<VolumeAnalysis>(volume, LargeFile::tf());
  if (!folder.empty()) analysis->setCacheFolder(folder);
  const RayCaster caster(analysis);
  RenderOptions o;
  o.step = UniformStep{0.5};
  const auto r = caster.render(LargeFile::camera(), 40, 40, o);
  REQUIRE(r.stats.sampler == "chunked");
  return {r.image, r.stats.cellCache};
}

/// The cell count of a mapped volume's tables, from a valid cache file's size.
std::uint64_t cellsOf(const fs::path& cacheFile, const CellCacheKey& key) {
  return (fs::file_size(cacheFile) - 64 - key.file.size() - 8) / (2 * sizeof(glm::vec2));
}

bool sameTables(const CellTables& a, const CellTables& b) { return a.values == b.values && a.gradients == b.gradients; }

/// A key and small tables for the file-level tests.
CellCacheKey smallKey() {
  CellCacheKey key;
  key.file = "/volumes/head_64x64x64_uint8.raw";
  key.fileSize = 64 * 64 * 64;
  key.modifiedNs = 1700000000123456789;
  key.contentHash = 0x0123456789abcdefull;
  key.wholeFile = true;
  key.dims = glm::ivec3(64);
  key.type = std::uint32_t(ScalarType::UInt8);
  return key;
}

CellTables smallTables() {
  CellTables t;
  for (int i = 0; i < 512; ++i) {
    t.values.emplace_back(float(i % 7), float(i % 7 + i % 3));
    t.gradients.emplace_back(0.0f, float(i % 5) * 0.25f);
  }
  return t;
}

}  // namespace

TEST_CASE("the 64-bit hash is XXH64", "[cell_cache]") {
  CHECK(hash64("", 0) == 0xEF46DB3751D8E999ull);
  CHECK(hash64("abc", 3) == 0x44BC2CF5AD770999ull);
  CHECK(hash64("abc", 3, 1) != hash64("abc", 3));
}

TEST_CASE("the content hash is the same for one and two threads and changes when one voxel changes", "[cell_cache]") {
  const fs::path dir = freshFolder("cell_cache", "hash");
  // Slices of 1.1 MiB: two blocks a slice.
  const glm::ivec3 dims(800, 700, 6);
  std::vector<std::uint16_t> voxels(std::size_t(dims.x) * dims.y * dims.z);
  std::mt19937 rng(11);
  for (auto& v : voxels) v = std::uint16_t(rng() & 0x0fff);
  const fs::path path = dir / "noise_800x700x6_uint16.raw";
  writeVoxels(path, voxels);

  std::uint64_t one = 0, two = 0;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = contentHashOf(loadVolume(path, mapMode(MapMode::Always)));
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    two = contentHashOf(loadVolume(path, mapMode(MapMode::Always)));
  }
  CHECK(one == two);
  // What the header says it is: the blocks' XXH64, seeded with their index, summed.
  const std::size_t slice = std::size_t(dims.x) * dims.y, chunk = kContentHashBlockBytes / 2;
  std::uint64_t want = 0, block = 0;
  for (int z = 0; z < dims.z; ++z)
    for (std::size_t c = 0; c < slice; c += chunk, ++block)
      want += hash64(voxels.data() + z * slice + c, std::min(chunk, slice - c) * 2, block);
  CHECK(block == 2u * dims.z);
  CHECK(one == want);

  // One voxel one step up, then the same bytes again.
  voxels[voxels.size() / 2 + 17] += 1;
  writeVoxels(path, voxels);
  const std::uint64_t changed = contentHashOf(loadVolume(path, mapMode(MapMode::Always)));
  CHECK(changed != one);
  voxels[voxels.size() / 2 + 17] -= 1;
  writeVoxels(path, voxels);
  CHECK(contentHashOf(loadVolume(path, mapMode(MapMode::Always))) == one);

  // Two voxels swapped: the same values at other places.
  std::swap(voxels[3], voxels[voxels.size() - 3]);
  REQUIRE(voxels[3] != voxels[voxels.size() - 3]);
  writeVoxels(path, voxels);
  CHECK(contentHashOf(loadVolume(path, mapMode(MapMode::Always))) != one);
}

TEST_CASE(
    "a slab load's hash covers its slab only, the slabs' hashes add up to the file's, and no cache file is named for "
    "it",
    "[cell_cache]") {
  const fs::path dir = freshFolder("cell_cache", "slab");
  const glm::ivec3 dims(64, 48, 40);
  std::vector<std::uint8_t> voxels(std::size_t(dims.x) * dims.y * dims.z);
  std::mt19937 rng(5);
  for (auto& v : voxels) v = std::uint8_t(rng());
  const fs::path path = dir / "noise_64x48x40_uint8.raw";
  writeVoxels(path, voxels);
  const auto slab = [&](int z0, int z1) {
    LoadOptions o = mapMode(MapMode::Always);
    o.scanSlices = [z0, z1](glm::ivec3) { return std::pair(z0, z1); };
    return loadVolume(path, o);
  };
  const Volume whole = loadVolume(path, mapMode(MapMode::Always));
  const Volume lower = slab(0, 16), upper = slab(16, 40);
  CHECK(whole.data().mapped->hashedSlices == glm::ivec2(0, 40));
  CHECK(lower.data().mapped->hashedSlices == glm::ivec2(0, 16));
  CHECK(upper.data().mapped->hashedSlices == glm::ivec2(16, 40));
  CHECK(contentHashOf(lower) != contentHashOf(whole));
  CHECK(contentHashOf(lower) + contentHashOf(upper) == contentHashOf(whole));
  // The tables cover the whole file, the hash only the slab: the cache is not used.
  CHECK(cellCacheKey(whole).wholeFile);
  CHECK_FALSE(cellCachePath(dir, cellCacheKey(whole)).empty());
  const CellCacheKey key = cellCacheKey(upper);
  CHECK_FALSE(key.wholeFile);
  CHECK(cellCachePath(dir, key).empty());
  CHECK_FALSE(readCellCache(cellCachePath(dir, cellCacheKey(whole)), key, 10));
  REQUIRE_THROWS_WITH(writeCellCache(dir / "slab.nyqcells", key, smallTables()), Catch::Contains("part of the file"));
  CHECK_FALSE(fs::exists(dir / "slab.nyqcells"));
}

TEST_CASE("a cache file reads back only with its key, its size, its format version and its checksum", "[cell_cache]") {
  const fs::path dir = freshFolder("cell_cache", "file");
  const fs::path file = dir / "head.nyqcells";
  const CellCacheKey key = smallKey();
  const CellTables tables = smallTables();
  writeCellCache(file, key, tables);
  const std::string bytes = slurp(file);
  CHECK(bytes.size() == 64 + key.file.size() + 2 * 512 * sizeof(glm::vec2) + 8);
  const auto read = readCellCache(file, key, 512);
  REQUIRE(read);
  CHECK(sameTables(*read, tables));
  CHECK_FALSE(readCellCache(file, key, 511));

  SECTION("another content hash (the voxels changed, the size and time did not)") {
    CellCacheKey other = key;
    other.contentHash ^= 1;
    CHECK_FALSE(readCellCache(file, other, 512));
  }
  SECTION("the cells of a table cleared to valid looking empty ranges") {
    std::string damaged = bytes;
    const std::size_t at = 64 + key.file.size() + 100 * sizeof(glm::vec2);
    std::memset(damaged.data() + at, 0, 40 * sizeof(glm::vec2));
    REQUIRE(damaged != bytes);
    writeBytes(file, damaged);
    CHECK_FALSE(readCellCache(file, key, 512));
  }
  SECTION("one bit of the checksum") {
    std::string damaged = bytes;
    damaged.back() = char(damaged.back() ^ 1);
    writeBytes(file, damaged);
    CHECK_FALSE(readCellCache(file, key, 512));
  }
  SECTION("the format of version 1") {
    std::string old = bytes;
    REQUIRE(old.compare(0, 8, "NYQCELL2") == 0);
    old[7] = '1';
    writeBytes(file, old);
    CHECK_FALSE(readCellCache(file, key, 512));
  }
  SECTION("a short file and a long one") {
    writeBytes(file, bytes.substr(0, bytes.size() - 1));
    CHECK_FALSE(readCellCache(file, key, 512));
    writeBytes(file, bytes + '\0');
    CHECK_FALSE(readCellCache(file, key, 512));
  }
}

TEST_CASE("tables with a not finite or inverted range are refused though their checksum matches", "[cell_cache]") {
  const fs::path dir = freshFolder("cell_cache", "ranges");
  const fs::path file = dir / "head.nyqcells";
  const CellCacheKey key = smallKey();
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  for (const glm::vec2 bad : {glm::vec2(nan, 1.0f), glm::vec2(0.0f, nan), glm::vec2(-inf, 2.0f), glm::vec2(3.0f, 2.0f)})
    for (const bool gradient : {false, true}) {
      CellTables tables = smallTables();
      (gradient ? tables.gradients : tables.values)[200] = bad;
      writeCellCache(file, key, tables);
      CHECK_FALSE(readCellCache(file, key, 512));
    }
  writeCellCache(file, key, smallTables());
  CHECK(readCellCache(file, key, 512));
}

TEST_CASE(
    "a volume edited in place with its size and modification time kept rebuilds its tables and renders as without a "
    "cache",
    "[cell_cache][mapped]") {
  const LargeFile large("edited");
  const Volume before = loadVolume(large.path, mapMode(MapMode::Always));
  REQUIRE(before.mapped());
  const Rendered first = render(before, large.dir);
  CHECK(first.cellCache == "written");
  const CellCacheKey oldKey = cellCacheKey(before);
  const fs::path cacheFile = cellCachePath(large.dir, oldKey);
  const std::uint64_t cells = cellsOf(cacheFile, oldKey);
  const auto oldTables = readCellCache(cacheFile, oldKey, cells);
  REQUIRE(oldTables);

  // A second box where the tables say the cells are empty; size and time set back as they were.
  const auto time = fs::last_write_time(large.path);
  writeBox(large.path, LargeFile::kDims, {570, 490, 510}, {630, 550, 570}, 200);
  fs::last_write_time(large.path, time);
  const Volume after = loadVolume(large.path, mapMode(MapMode::Always));
  const CellCacheKey newKey = cellCacheKey(after);
  REQUIRE(newKey.fileSize == oldKey.fileSize);
  REQUIRE(newKey.modifiedNs == oldKey.modifiedNs);
  CHECK(newKey.contentHash != oldKey.contentHash);
  CHECK(cellCachePath(large.dir, newKey) == cacheFile);

  const Rendered uncached = render(after, {});
  CHECK(uncached.cellCache.empty());
  const Rendered cached = render(after, large.dir);
  CHECK(cached.cellCache == "written");
  CHECK(sameImage(cached.image, uncached.image));
  CHECK_FALSE(sameImage(cached.image, first.image));  // the new box is in the picture
  // The file now holds the new tables; read back, they render the same again.
  const auto newTables = readCellCache(cacheFile, newKey, cells);
  REQUIRE(newTables);
  CHECK_FALSE(sameTables(*newTables, *oldTables));
  const Rendered again = render(after, large.dir);
  CHECK(again.cellCache == "read");
  CHECK(sameImage(again.image, uncached.image));

  // What a key without the hash let through: the old tables for the new voxels lose the box.
  writeCellCache(cacheFile, newKey, *oldTables);
  const Rendered stale = render(after, large.dir);
  CHECK(stale.cellCache == "read");
  CHECK_FALSE(sameImage(stale.image, uncached.image));
}

TEST_CASE("a damaged cache file is rebuilt and rewritten valid, and the render is the uncached one",
          "[cell_cache][mapped]") {
  const LargeFile large("damaged");
  const Volume volume = loadVolume(large.path, mapMode(MapMode::Always));
  REQUIRE(volume.mapped());
  const Rendered uncached = render(volume, {});
  CHECK(render(volume, large.dir).cellCache == "written");
  const CellCacheKey key = cellCacheKey(volume);
  const fs::path cacheFile = cellCachePath(large.dir, key);
  const std::uint64_t cells = cellsOf(cacheFile, key);
  const auto good = readCellCache(cacheFile, key, cells);
  REQUIRE(good);
  const std::string bytes = slurp(cacheFile);
  const std::size_t tablesAt = 64 + key.file.size();

  std::vector<std::pair<std::string, std::string>> damages;
  {
    // Bytes flipped in the middle, the size kept.
    std::string flipped = bytes;
    for (std::size_t i = flipped.size() / 2; i < flipped.size() / 2 + 64; ++i) flipped[i] = char(flipped[i] ^ 0x5a);
    damages.emplace_back("flipped", flipped);
  }
  {
    // The box's cells cleared to (0, 0): valid looking ranges that would hide it.
    std::string cleared = bytes;
    std::size_t n = 0;
    for (std::size_t c = 0; c < cells; ++c)
      if (good->values[c].y > 0.0f) {
        std::memset(cleared.data() + tablesAt + c * sizeof(glm::vec2), 0, sizeof(glm::vec2));
        ++n;
      }
    REQUIRE(n > 0);
    damages.emplace_back("cleared", cleared);
  }
  damages.emplace_back("truncated", bytes.substr(0, bytes.size() / 2));
  {
    std::string random(bytes.size(), '\0');
    std::mt19937 rng(3);
    for (auto& c : random) c = char(rng());
    damages.emplace_back("random", random);
  }
  for (const auto& [what, damaged] : damages) {
    INFO(what);
    writeBytes(cacheFile, damaged);
    CHECK_FALSE(readCellCache(cacheFile, key, cells));
    const Rendered r = render(volume, large.dir);
    CHECK(r.cellCache == "written");
    CHECK(sameImage(r.image, uncached.image));
    const auto rewritten = readCellCache(cacheFile, key, cells);
    REQUIRE(rewritten);
    CHECK(sameTables(*rewritten, *good));
  }
}

TEST_CASE("a slab load renders without a cache file", "[cell_cache][mapped]") {
  const LargeFile large("slab");
  LoadOptions o = mapMode(MapMode::Always);
  o.scanSlices = [](glm::ivec3 dims) { return std::pair(0, dims.z / 2); };
  const Volume slab = loadVolume(large.path, o);
  const Volume whole = loadVolume(large.path, mapMode(MapMode::Always));
  const Rendered r = render(slab, large.dir);
  CHECK(r.cellCache.empty());
  CHECK(folderEntries(large.dir) == std::vector<std::string>{large.path.filename().string()});
  CHECK(sameImage(r.image, render(whole, {}).image));
}

TEST_CASE("the load scan of a 512 cubed 16-bit raw file takes this long", "[.][bench]") {
  const fs::path dir = freshFolder("cell_cache", "bench");
  const glm::ivec3 dims(512, 512, 512);
  const fs::path path = dir / "noise_512x512x512_uint16.raw";
  {
    std::vector<std::uint16_t> v(std::size_t(dims.x) * dims.y * dims.z);
    std::mt19937_64 rng(7);
    for (auto& x : v) x = std::uint16_t(rng() & 0x0fff);
    writeVoxels(path, v);
  }
  for (int threads : {1, 2}) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
    double best = 1e9;
    for (int run = 0; run < 7; ++run) {
      const auto t0 = std::chrono::steady_clock::now();
      const Volume v = loadVolume(path, mapMode(MapMode::Always));
      best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      REQUIRE(v.mapped());
    }
    WARN("threads " << threads << ": best load " << best * 1e3 << " ms");
  }
  fs::remove(path);
}
