// Out-of-core volumes (issue 19, part 1): raw and NRRD voxels read through a memory map, against
// the same files loaded into memory (the same volume, the same images bit for bit), the files
// that cannot be mapped, the memory budget, the chunked view of a mapped file past the dense limit
// (against the chunked copy of the same grid), and the per-cell table cache.
#include "render/derived/analysis_internals.h"
#include "render/derived/cell_cache.h"
#include "render/derived/chunked_grid.h"
#include "render/derived/fast_tables.h"

#include "support/files.h"
#include "support/images.h"
#include "support/sample_compare.h"
#include "support/synthetic_ct.h"

#include <nyqvol/core/fwd.h>
#include <nyqvol/data/sampler.h>
#include <nyqvol/data/vdb_grid.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/render/empty_space.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/presets.h>
#include <nyqvol/theory/transfer_function.h>

#include <catch2/catch.hpp>

#include <fcntl.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>
#include <thread>

using namespace nyqvol;
using namespace nyqvol::test;

namespace {

LoadOptions mapMode(MapMode m) {
  LoadOptions o;
  o.map = m;
  return o;
}

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

/// The derived data of `volume` with its per-cell tables kept in `folder`.
std::shared_ptr<const VolumeAnalysis> cachedAnalysis(Volume volume, const TransferFunction& tf,
                                                     const fs::path& folder) {
  auto analysis = std::make_shared<VolumeAnalysis>(std::move(volume), tf);
  analysis->setCacheFolder(folder);
  return analysis;
}

RenderOptions withStep(StepPolicy step) {
  RenderOptions o;
  o.step = step;
  return o;
}

/// The render options the comparisons run: every 1D policy on both integrators and samplers.
std::vector<std::pair<std::string, RenderOptions>> policies() {
  std::vector<std::pair<std::string, RenderOptions>> list;
  list.emplace_back("uniform 0.5", withStep(UniformStep{0.5}));
  RenderOptions scalar = withStep(UniformStep{0.7});
  scalar.engine.simd = "off";
  list.emplace_back("uniform 0.7, scalar loop", scalar);
  list.emplace_back("global", withStep(GlobalNyquistStep{}));
  list.emplace_back("kraus", withStep(KrausStep{}));
  list.emplace_back("adaptive, paper's bound", withStep(AdaptiveStep{kDefaultOversampling, kDefaultWindowVoxels,
                                                                     kDefaultMinStepVoxels, AdaptiveBound::Paper}));
  list.emplace_back("adaptive, composite bound", withStep(AdaptiveStep{}));
  RenderOptions precise = withStep(UniformStep{0.5});
  precise.engine.integrator = Integrator::Reference;
  list.emplace_back("reference integrator", precise);
  RenderOptions tree = withStep(UniformStep{1.0});
  tree.engine.sampler = SamplerKind::OpenVdb;
  list.emplace_back("openvdb sampler", tree);
  return list;
}

void requireSameRenders(const Volume& loaded, const Volume& mapped, const TransferFunction& tf) {
  const RayCaster a(loaded, tf), b(mapped, tf);
  const Camera camera = Camera::orbit(loaded, 60.0, 20.0, 1.0);
  for (const auto& [name, options] : policies()) {
    INFO(name);
    const auto ra = a.render(camera, 48, 48, options);
    const auto rb = b.render(camera, 48, 48, options);
    CHECK(sameImage(ra.image, rb.image));
    CHECK(ra.stats.samples == rb.stats.samples);
    CHECK_FALSE(ra.stats.mapped);
    CHECK(rb.stats.mapped);
  }
}

/// Writes `bytes` as a file.
void writeBytes(const fs::path& path, const std::string& bytes) { std::ofstream(path, std::ios::binary) << bytes; }

}  // namespace

TEST_CASE("a raw file read through a memory map is the loaded volume, and renders the same images bit for bit",
          "[mapped]") {
  const fs::path path = dataFile("tooth_103x94x161_uint8.raw");
  const Volume loaded = loadVolume(path, mapMode(MapMode::Never));
  const Volume mapped = loadVolume(path, mapMode(MapMode::Always));
  REQUIRE_FALSE(loaded.mapped());
  REQUIRE(mapped.mapped());
  CHECK(mapped.mappedBytes() == 103u * 94u * 161u);
  CHECK(mapped.memoryBytes() == 0);  // no tree yet
  CHECK(mapped.dims() == loaded.dims());
  CHECK(mapped.indexMin() == loaded.indexMin());
  CHECK(mapped.minValue() == loaded.minValue());
  CHECK(mapped.maxValue() == loaded.maxValue());
  CHECK(mapped.background() == loaded.background());
  CHECK(mapped.activeVoxelCount() == loaded.activeVoxelCount());
  CHECK(mapped.name() == loaded.name());
  CHECK(mapped.sourcePath() == loaded.sourcePath());
  CHECK(mapped.indexToWorld() == loaded.indexToWorld());
  requireSameRenders(loaded, mapped, TransferFunction::load(resolveTransferFunction("tooth")));
  // The composite bound and the tree sampler asked for the tree: built from the mapped voxels.
  CHECK(mapped.memoryBytes() > 0);
  CHECK(mapped.data().tree().activeVoxelCount() == loaded.data().tree().activeVoxelCount());
}

TEST_CASE("NRRD voxels are mapped where they lie as they are, and loaded into memory otherwise", "[mapped]") {
  const fs::path dir = freshFolder("mapped", "nrrd");
  const fs::path rawPath = dataFile("tooth_103x94x161_uint8.raw");
  const std::string raw = slurp(rawPath);
  const TransferFunction tf = TransferFunction::load(resolveTransferFunction("tooth"));

  SECTION("attached float32, raw encoding: mapped where the header leaves the floats aligned") {
    const Volume src = loadVolume(rawPath);
    writeNrrd(src, dir / "tooth.nrrd", false);
    const std::string written = slurp(dir / "tooth.nrrd");
    const std::size_t header = written.size() - 4u * 103u * 94u * 161u;
    // The same file with its header padded by a comment line to a multiple of 4 bytes, and one
    // byte off it: aligned floats are mapped, misaligned ones loaded (reading them where they lie
    // would be a misaligned load).
    const std::size_t blank = written.find("\n\n");
    REQUIRE(blank != std::string::npos);
    const auto padded = [&](std::size_t extra) {
      return written.substr(0, blank + 1) + "#" + std::string(extra - 2, 'p') + "\n" + written.substr(blank + 1);
    };
    const std::size_t toAligned = 8 + (4 - (header + 8) % 4) % 4;  // a comment of >= 2 bytes
    writeBytes(dir / "aligned.nrrd", padded(toAligned));
    writeBytes(dir / "misaligned.nrrd", padded(toAligned + 1));
    const Volume loaded = loadVolume(dir / "aligned.nrrd", mapMode(MapMode::Never));
    const Volume mapped = loadVolume(dir / "aligned.nrrd", mapMode(MapMode::Always));
    REQUIRE(mapped.mapped());
    CHECK(mapped.mappedBytes() == 4u * 103u * 94u * 161u);
    requireSameRenders(loaded, mapped, tf);
    const Volume misaligned = loadVolume(dir / "misaligned.nrrd", mapMode(MapMode::Always));
    CHECK_FALSE(misaligned.mapped());
    CHECK(misaligned.maxValue() == loaded.maxValue());
    // gzip: nothing to map.
    writeNrrd(src, dir / "tooth_gz.nrrd", true);
    CHECK_FALSE(loadVolume(dir / "tooth_gz.nrrd", mapMode(MapMode::Always)).mapped());
  }
  SECTION("a detached header naming a raw data file, with a byte skip and spacings") {
    writeBytes(dir / "data.bin", std::string(37, 'x') + raw);
    writeText(dir / "tooth.nhdr",
              "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 103 94 161\nspacings: 0.5 0.5 1\n"
              "encoding: raw\nbyte skip: 37\ndata file: data.bin\n");
    const Volume loaded = loadVolume(dir / "tooth.nhdr", mapMode(MapMode::Never));
    const Volume mapped = loadVolume(dir / "tooth.nhdr", mapMode(MapMode::Always));
    REQUIRE(mapped.mapped());
    CHECK(mapped.dataFilePath() == loaded.dataFilePath());
    CHECK(mapped.spacing() == loaded.spacing());
    requireSameRenders(loaded, mapped, tf);
  }
  SECTION("what cannot be mapped as it is loads into memory, also with --map always") {
    // A mirrored axis (its voxels are reversed on loading).
    writeBytes(dir / "data.bin", raw);
    writeText(dir / "mirrored.nhdr",
              "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 103 94 161\nspace: RAS\n"
              "space directions: (-1,0,0) (0,1,0) (0,0,1)\nencoding: raw\ndata file: data.bin\n");
    CHECK_FALSE(loadVolume(dir / "mirrored.nhdr", mapMode(MapMode::Always)).mapped());
    // Big-endian 16-bit voxels.
    writeBytes(dir / "data16.bin", std::string(2 * 8 * 8 * 8, '\1'));
    writeText(dir / "big.nhdr",
              "NRRD0004\ntype: uint16\ndimension: 3\nsizes: 8 8 8\nendian: big\nencoding: raw\n"
              "data file: data16.bin\n");
    const Volume big = loadVolume(dir / "big.nhdr", mapMode(MapMode::Always));
    CHECK_FALSE(big.mapped());
    CHECK(big.maxValue() == 257.0f);
    // Types the fast path does not hold as they are: 32-bit integers, doubles.
    writeBytes(dir / "v_8x8x8_int32.raw", std::string(4 * 512, '\0'));
    writeBytes(dir / "v_8x8x8_float64.raw", std::string(8 * 512, '\0'));
    CHECK_FALSE(loadVolume(dir / "v_8x8x8_int32.raw", mapMode(MapMode::Always)).mapped());
    CHECK_FALSE(loadVolume(dir / "v_8x8x8_float64.raw", mapMode(MapMode::Always)).mapped());
  }
}

TEST_CASE("auto maps exactly when the in-memory load would exceed the memory budget", "[mapped]") {
  const fs::path path = dataFile("tooth_103x94x161_uint8.raw");
  const double voxels = 103.0 * 94.0 * 161.0;
  LoadOptions o;                              // MapMode::Auto
  o.memoryBudgetBytes = voxels * 9.0 * 1.01;  // the file's byte, 4 decoded, ~4 of tree per voxel
  CHECK_FALSE(loadVolume(path, o).mapped());
  o.memoryBudgetBytes = voxels * 9.0 * 0.99;
  CHECK(loadVolume(path, o).mapped());
  CHECK(defaultMemoryBudgetBytes() > 0.0);
  CHECK_FALSE(loadVolume(path).mapped());  // 1.5 MB: well inside the default
}

TEST_CASE("a mapped file's bad voxels and sizes are refused as the loaded file's are", "[mapped]") {
  const fs::path dir = freshFolder("mapped", "bad");
  std::vector<float> v(6 * 5 * 4, 1.0f);
  v[3 + 6 * (2 + 5 * 1)] = std::numeric_limits<float>::quiet_NaN();
  const fs::path nanPath = dir / "bad_6x5x4_float32.raw";
  writeBytes(nanPath, std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float)));
  const std::string mappedError = errorOf([&] { loadVolume(nanPath, mapMode(MapMode::Always)); });
  CHECK(mappedError == errorOf([&] { loadVolume(nanPath, mapMode(MapMode::Never)); }));
  CHECK_THAT(mappedError, Catch::Contains("voxel (3,2,1) is nan") && Catch::Contains(nanPath.string()));
  v[3 + 6 * (2 + 5 * 1)] = 1.0f;
  v[5 + 6 * (4 + 5 * 3)] = -std::numeric_limits<float>::infinity();
  writeBytes(nanPath, std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float)));
  CHECK_THAT(errorOf([&] { loadVolume(nanPath, mapMode(MapMode::Always)); }), Catch::Contains("voxel (5,4,3) is -inf"));

  const fs::path shortPath = dir / "short_6x5x4_uint8.raw";
  writeBytes(shortPath, std::string(119, '\1'));
  const std::string shortError = errorOf([&] { loadVolume(shortPath, mapMode(MapMode::Always)); });
  CHECK_THAT(shortError, Catch::Contains("truncated"));
  CHECK(shortError == errorOf([&] { loadVolume(shortPath, mapMode(MapMode::Never)); }));
}

TEST_CASE("a mapped volume's tree past the memory budget is refused naming the file and the budget", "[mapped]") {
  const fs::path path = dataFile("tooth_103x94x161_uint8.raw");
  LoadOptions o = mapMode(MapMode::Always);
  o.memoryBudgetBytes = 1e6;
  const Volume v = loadVolume(path, o);
  const TransferFunction tf = TransferFunction::load(resolveTransferFunction("tooth"));
  const RayCaster caster(v, tf);
  const Camera camera = Camera::orbit(v, 60.0, 20.0, 1.0);
  // The fast path reads the mapped voxels: no tree.
  CHECK(caster.render(camera, 16, 16, withStep(UniformStep{0.5})).stats.mapped);
  RenderOptions tree = withStep(UniformStep{1.0});
  tree.engine.sampler = SamplerKind::OpenVdb;
  const std::string e = errorOf([&] { caster.render(camera, 16, 16, tree); });
  CHECK_THAT(e, Catch::Contains(path.string()) && Catch::Contains("memory budget of 0.00 GiB") &&
                    Catch::Contains("OpenVDB tree"));
  CHECK(v.memoryBytes() == 0);
}

TEST_CASE("the chunked view of dense voxels gives the dense copy's cells and samples, bit for bit", "[mapped]") {
  const glm::ivec3 dims(70, 45, 93), lo(3, -5, 8);
  DenseGrid dense;
  dense.storage = VoxelStorage::UInt8;
  dense.lo = lo;
  dense.dims = dims;
  dense.u8.resize(std::size_t(dims.x) * dims.y * dims.z);
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i) dense.u8[dense.index(i, j, k)] = syntheticCtValue(i, j, k, dims);
  const std::size_t plane = std::size_t(dims.x) * dims.y;
  // Slabs of one, two and all core cells along z.
  for (const std::uint64_t limit : {std::uint64_t(plane * 24), std::uint64_t(plane * 32), std::uint64_t(1) << 30}) {
    INFO("slab limit " << limit);
    const ChunkedGrid view = chunkedView(dense.u8.data(), VoxelStorage::UInt8, lo, dims, limit);
    const int perSlab = int(std::max<std::uint64_t>(limit / (plane * 8), 3) - 2);
    CHECK(view.chunks.size() == std::size_t((MacroCells::cellsFor(dims).z + perSlab - 1) / perSlab));
    CHECK(view.memoryBytes() == view.owner.size() * sizeof(std::uint32_t));  // no voxel copied
    for (std::uint32_t o : view.owner) CHECK(o != 0);
    const MacroCells want(dense);
    const MacroCells got = chunkedMacroCells(view);
    const std::vector<glm::vec2> wantGradient = gradientCellRanges(dense);
    const std::vector<glm::vec2> gotGradient = chunkedGradientRanges(view);
    REQUIRE(got.ranges().size() == want.ranges().size());
    std::size_t mismatches = 0;
    for (std::size_t i = 0; i < want.ranges().size(); ++i)
      mismatches += !sameBits(got.ranges()[i].x, want.ranges()[i].x) ||
                    !sameBits(got.ranges()[i].y, want.ranges()[i].y) ||
                    !sameBits(gotGradient[i].x, wantGradient[i].x) || !sameBits(gotGradient[i].y, wantGradient[i].y);
    CHECK(mismatches == 0);
    withFastVolume(dense, [&](const auto& fast) {
      CHECK(differingSamples(ChunkedVolume<std::uint8_t>(view), fast, lo, dims, 100000, 5) == 0);
    });
  }
}

namespace {

/// A smooth integer-valued ball (values 1..255) of radius r around c: what the sparse file holds.
float ballValue(glm::ivec3 p, glm::ivec3 c, int r) {
  const double d = glm::length(glm::dvec3(p - c));
  if (d > r) return 0.0f;
  return float(std::round(128.0 + 120.0 * std::cos(d / 5.0) * std::cos(double(p.x - c.x) / 7.0)));
}

}  // namespace

TEST_CASE(
    "a mapped file past the dense limit renders from slabs of the file, as the chunked copy of its grid does, "
    "and keeps its per-cell tables in a cache file",
    "[mapped]") {
  // A sparse file (holes read as zeros and take no disk): 1040 x 1040 x 1000 bytes, past
  // kMaxDenseBytes, holding one ball.
  const fs::path dir = freshFolder("mapped", "large");
  const glm::ivec3 dims(1040, 1040, 1000), c(300, 620, 540);
  const int r = 40;
  REQUIRE(std::uint64_t(dims.x) * dims.y * dims.z > kMaxDenseBytes);
  const fs::path path = dir / "ball_1040x1040x1000_uint8.raw";
  openvdb::initialize();
  auto grid = openvdb::FloatGrid::create(0.0f);
  {
    const int fd = ::open(path.c_str(), O_CREAT | O_TRUNC | O_WRONLY, 0644);
    REQUIRE(fd >= 0);
    REQUIRE(::ftruncate(fd, off_t(std::uint64_t(dims.x) * dims.y * dims.z)) == 0);
    auto acc = grid->getAccessor();
    std::vector<std::uint8_t> row(std::size_t(2 * r + 1));
    for (int k = c.z - r; k <= c.z + r; ++k)
      for (int j = c.y - r; j <= c.y + r; ++j) {
        for (int i = c.x - r; i <= c.x + r; ++i) {
          const float v = ballValue({i, j, k}, c, r);
          row[std::size_t(i - c.x + r)] = std::uint8_t(v);
          if (v != 0.0f) acc.setValue(openvdb::Coord(i, j, k), v);
        }
        const off_t at = off_t((std::uint64_t(k) * dims.y + std::uint64_t(j)) * dims.x + std::uint64_t(c.x - r));
        REQUIRE(::pwrite(fd, row.data(), row.size(), at) == ssize_t(row.size()));
      }
    ::close(fd);
  }
  const Volume inMemory = volumeFromGrid(
      grid, "ball", openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(dims.x - 1, dims.y - 1, dims.z - 1)));
  const Volume mapped = loadVolume(path, mapMode(MapMode::Always));
  REQUIRE(mapped.mapped());
  CHECK(mapped.activeVoxelCount() == inMemory.activeVoxelCount());
  CHECK(mapped.maxValue() == inMemory.maxValue());

  const TransferFunction tf(
      {{0.0, {0.0f, 0.0f, 0.0f}, 0.0}, {100.0, {0.9f, 0.6f, 0.4f}, 0.02}, {255.0, {1.0f, 1.0f, 0.9f}, 0.5}},
      {0.0, 255.0}, "ball");
  const Camera camera = Camera::perspective({300.0, 620.0, 300.0}, glm::dvec3(c), {0, 1, 0}, 25.0);
  const auto mappedAnalysis = std::make_shared<VolumeAnalysis>(mapped, tf);
  mappedAnalysis->setCacheFolder(dir);
  const RayCaster a(inMemory, tf), b(mappedAnalysis);
  const RenderOptions uniform = withStep(UniformStep{0.5});
  const RenderOptions paper =
      withStep(AdaptiveStep{kDefaultOversampling, kDefaultWindowVoxels, kDefaultMinStepVoxels, AdaptiveBound::Paper});
  for (const RenderOptions& o : {uniform, paper}) {
    const auto ra = a.render(camera, 40, 40, o);
    const auto rb = b.render(camera, 40, 40, o);
    CHECK(ra.stats.sampler == "chunked");
    CHECK(rb.stats.sampler == "chunked");
    CHECK(rb.stats.mapped);
    CHECK(rb.stats.cellCache == "written");
    CHECK(ra.stats.samplesNonzero > 0);
    CHECK(sameImage(ra.image, rb.image));
  }
  CHECK(chunkedVolume(b.analysis())->view);
  CHECK(chunkedVolume(b.analysis())->memoryBytes() < 64u << 20);  // the owner table only
  const Image want = b.render(camera, 40, 40, uniform).image;

  // A second run reads the tables back; a file changed since rebuilds them.
  const fs::path cacheFile = cellCachePath(dir, cellCacheKey(mapped));
  REQUIRE(fs::exists(cacheFile));
  {
    const RayCaster again(cachedAnalysis(loadVolume(path, mapMode(MapMode::Always)), tf, dir));
    const auto r2 = again.render(camera, 40, 40, uniform);
    CHECK(r2.stats.cellCache == "read");
    CHECK(sameImage(r2.image, want));
  }
  {
    // Same size, a new modification time (1 s on, whatever the file system's resolution).
    const auto t = fs::last_write_time(path);
    fs::last_write_time(path, t + std::chrono::seconds(1));
    const RayCaster changed(cachedAnalysis(loadVolume(path, mapMode(MapMode::Always)), tf, dir));
    CHECK(changed.render(camera, 40, 40, uniform).stats.cellCache == "written");
  }
  {
    // A damaged cache file is rebuilt, not trusted.
    const std::string bytes = slurp(cacheFile);
    writeBytes(cacheFile, bytes.substr(0, bytes.size() / 2));
    const RayCaster damaged(cachedAnalysis(loadVolume(path, mapMode(MapMode::Always)), tf, dir));
    const auto r3 = damaged.render(camera, 40, 40, uniform);
    CHECK(r3.stats.cellCache == "written");
    CHECK(sameImage(r3.image, want));
  }
  std::error_code ignored;
  fs::remove(path, ignored);
}
