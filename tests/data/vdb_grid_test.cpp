#include <nyqvol/core/io.h>
#include <nyqvol/data/vdb_grid.h>

#include "support/files.h"

#include <catch2/catch.hpp>

#include <openvdb/io/Compression.h>
#include <openvdb/io/File.h>
#include <openvdb/tools/ChangeBackground.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace nyqvol;
using Catch::Matchers::Contains;

namespace {

/// Index-to-world products of a few doubles; both sides compute them in double precision.
constexpr double kTransformRelative = 1e-12;
constexpr double kTransformMargin = 1e-9;  // components that should be 0 (e.g. rotated axes)

fs::path freshFolder(const std::string& name) {
  const fs::path dir = fs::path(NYQVOL_TEST_TMP_DIR) / ("vdb_grid_test_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

void requireSameWorld(const glm::dvec3& ours, const openvdb::Vec3d& theirs) {
  for (int c = 0; c < 3; ++c) {
    if (std::abs(theirs[c]) < 1e-6)
      CHECK(ours[c] == Approx(theirs[c]).margin(kTransformMargin));
    else
      CHECK(ours[c] == Approx(theirs[c]).epsilon(kTransformRelative));
  }
}

/// Compares our matrices with OpenVDB's own index-to-world mapping at several points.
void requireTransformMatches(const Volume& volume, const openvdb::math::Transform& xform) {
  const openvdb::Vec3d points[] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {3, -7, 11}, {-66.5, 64, 0.25}};
  for (const auto& p : points) {
    INFO("index " << p);
    const openvdb::Vec3d world = xform.indexToWorld(p);
    const glm::dvec4 ours = volume.indexToWorld() * glm::dvec4(p.x(), p.y(), p.z(), 1.0);
    requireSameWorld(glm::dvec3(ours), world);
    const glm::dvec4 back = volume.worldToIndex() * ours;
    requireSameWorld(glm::dvec3(back), p);
  }
}

openvdb::FloatGrid::Ptr boxGrid(const openvdb::CoordBBox& box, float value) {
  initializeOpenVdb();
  auto grid = openvdb::FloatGrid::create(0.0f);
  grid->setName("density");
  auto acc = grid->getAccessor();
  for (auto it = box.begin(); it; ++it) acc.setValue(*it, value);
  return grid;
}

/// A file of the repository's data/ folder (NYQVOL_TEST_DATA_DIR), or an empty path when it is
/// absent: optional files (the cloud's dense float raw is not bundled, data/PROVENANCE.md) are
/// then skipped with a warning by the test that wants them.
fs::path dataFile(const std::string& name) {
  const fs::path file = fs::path(NYQVOL_TEST_DATA_DIR) / name;
  return fs::exists(file) ? file : fs::path();
}

}  // namespace

TEST_CASE("volumeFromGrid maps index to world with a scale and translation", "[vdb_grid]") {
  auto grid = boxGrid({{-2, -3, -4}, {5, 6, 7}}, 1.0f);
  auto xform = openvdb::math::Transform::createLinearTransform(3.3333);
  xform->postTranslate(openvdb::Vec3d(10.0, -20.0, 30.5));
  grid->setTransform(xform);
  const Volume v = volumeFromGrid(grid, "scaled");
  CHECK(v.spacing().x == Approx(3.3333).epsilon(kTransformRelative));
  CHECK(v.spacing().y == Approx(3.3333).epsilon(kTransformRelative));
  CHECK(v.spacing().z == Approx(3.3333).epsilon(kTransformRelative));
  CHECK(v.origin() == glm::dvec3(10.0, -20.0, 30.5));
  // index (1,2,3) -> 3.3333 * (1,2,3) + translation
  const glm::dvec4 w = v.indexToWorld() * glm::dvec4(1.0, 2.0, 3.0, 1.0);
  CHECK(w.x == Approx(13.3333).epsilon(kTransformRelative));
  CHECK(w.y == Approx(-13.3334).epsilon(kTransformRelative));
  CHECK(w.z == Approx(40.4999).epsilon(kTransformRelative));
  CHECK(w.w == 1.0);
  requireTransformMatches(v, *xform);
}

TEST_CASE("volumeFromGrid transposes a rotated, sheared affine map correctly", "[vdb_grid]") {
  auto grid = boxGrid({{0, 0, 0}, {3, 3, 3}}, 1.0f);
  auto xform = openvdb::math::Transform::createLinearTransform(1.0);
  xform->postScale(openvdb::Vec3d(2.0, 0.5, 1.5));
  xform->postRotate(0.3, openvdb::math::Z_AXIS);
  xform->postRotate(-1.1, openvdb::math::X_AXIS);
  xform->postShear(0.25, openvdb::math::X_AXIS, openvdb::math::Y_AXIS);
  xform->postTranslate(openvdb::Vec3d(-4.0, 5.0, 6.0));
  grid->setTransform(xform);
  const Volume v = volumeFromGrid(grid, "affine");
  requireTransformMatches(v, *xform);
  CHECK(v.origin() == glm::dvec3(-4.0, 5.0, 6.0));
}

TEST_CASE("volumeFromGrid refuses a frustum transform", "[vdb_grid]") {
  auto grid = boxGrid({{0, 0, 0}, {3, 3, 3}}, 1.0f);
  grid->setTransform(openvdb::math::Transform::createFrustumTransform(
      openvdb::BBoxd(openvdb::Vec3d(0.0), openvdb::Vec3d(3.0)), 0.5, 2.0, 1.0));
  REQUIRE_THROWS_AS(volumeFromGrid(grid, "frustum"), InputError);
  REQUIRE_THROWS_WITH(volumeFromGrid(grid, "frustum"), Contains("not affine"));
}

TEST_CASE("volumeFromGrid takes the active bounding box as the default domain", "[vdb_grid]") {
  auto grid = boxGrid({{-3, 2, 10}, {4, 9, 12}}, 2.0f);
  const Volume v = volumeFromGrid(grid, "box");
  CHECK(v.indexMin() == glm::ivec3(-3, 2, 10));
  CHECK(v.dims() == glm::ivec3(8, 8, 3));
  CHECK(v.gridName() == "density");
  CHECK(v.activeVoxelCount() == 8u * 8u * 3u);
  // Every voxel of the domain is active, so the background does not enter the range.
  CHECK(v.minValue() == 2.0f);
  CHECK(v.maxValue() == 2.0f);

  const Volume wide = volumeFromGrid(grid, "wide", openvdb::CoordBBox({-4, 2, 10}, {4, 9, 12}));
  CHECK(wide.indexMin() == glm::ivec3(-4, 2, 10));
  CHECK(wide.dims() == glm::ivec3(9, 8, 3));
  CHECK(wide.minValue() == 0.0f);
  CHECK(wide.maxValue() == 2.0f);
}

TEST_CASE("an inactive voxel inside the domain counts as the background", "[vdb_grid]") {
  auto grid = boxGrid({{0, 0, 0}, {4, 4, 4}}, 3.0f);
  grid->tree().setValueOff(openvdb::Coord(2, 2, 2), grid->background());
  const Volume v = volumeFromGrid(grid, "hole");
  CHECK(v.dims() == glm::ivec3(5));
  CHECK(v.minValue() == 0.0f);
  CHECK(v.maxValue() == 3.0f);

  auto negative = boxGrid({{0, 0, 0}, {2, 2, 2}}, 1.0f);
  negative->tree().setValueOff(openvdb::Coord(0, 0, 0), 0.0f);
  openvdb::tools::changeBackground(negative->tree(),
                                   -0.5f);  // also rewrites inactive values equal to the old background
  const Volume n = volumeFromGrid(negative, "negative background", openvdb::CoordBBox({0, 0, 0}, {2, 2, 2}));
  CHECK(n.background() == -0.5f);
  CHECK(n.minValue() == -0.5f);
}

TEST_CASE("active tiles count once per voxel they cover in the domain", "[vdb_grid]") {
  initializeOpenVdb();
  auto grid = openvdb::FloatGrid::create(0.0f);
  grid->fill(openvdb::CoordBBox({0, 0, 0}, {127, 127, 127}), 5.0f, true);  // 128^3 tile
  grid->tree().setValue(openvdb::Coord(130, 1, 1), 9.0f);
  const Volume v = volumeFromGrid(grid, "tiles");
  CHECK(v.indexMin() == glm::ivec3(0));
  CHECK(v.dims() == glm::ivec3(131, 128, 128));
  CHECK(v.activeVoxelCount() == 128u * 128u * 128u + 1u);
  CHECK(v.minValue() == 0.0f);  // the gap x = 128..129 and most of x = 130 are background
  CHECK(v.maxValue() == 9.0f);

  const Volume inside = volumeFromGrid(grid, "inside", openvdb::CoordBBox({8, 8, 8}, {100, 100, 100}));
  CHECK(inside.minValue() == 5.0f);
  CHECK(inside.maxValue() == 5.0f);
}

TEST_CASE("volumeFromGrid refuses an empty domain", "[vdb_grid]") {
  initializeOpenVdb();
  auto empty = openvdb::FloatGrid::create(0.0f);
  REQUIRE_THROWS_AS(volumeFromGrid(empty, "empty"), InputError);
  REQUIRE_THROWS_WITH(volumeFromGrid(empty, "empty"), Contains("no active voxels"));
  REQUIRE_THROWS_AS(
      volumeFromGrid(boxGrid({{0, 0, 0}, {1, 1, 1}}, 1.0f), "inverted", openvdb::CoordBBox({3, 0, 0}, {1, 1, 1})),
      InputError);
}

TEST_CASE("volumeFromGrid refuses a non-finite voxel or tile and names it", "[vdb_grid]") {
  auto grid = boxGrid({{-5, -5, -5}, {5, 5, 5}}, 1.0f);
  grid->tree().setValue(openvdb::Coord(3, -4, 5), std::numeric_limits<float>::quiet_NaN());
  grid->tree().setValue(openvdb::Coord(4, 4, 4), std::numeric_limits<float>::infinity());
  REQUIRE_THROWS_AS(volumeFromGrid(grid, "nan", std::nullopt, "bad.vdb"), InputError);
  // The first in (x, y, z) order is named, whichever thread finds it.
  REQUIRE_THROWS_WITH(volumeFromGrid(grid, "nan", std::nullopt, "bad.vdb"),
                      Contains("'bad.vdb'") && Contains("'density'") && Contains("(3,-4,5)") && Contains("nan"));

  initializeOpenVdb();
  auto tile = openvdb::FloatGrid::create(0.0f);
  tile->fill(openvdb::CoordBBox({8, 0, 0}, {15, 7, 7}), std::numeric_limits<float>::infinity(), true);
  REQUIRE_THROWS_AS(volumeFromGrid(tile, "tile"), InputError);
  REQUIRE_THROWS_WITH(volumeFromGrid(tile, "tile"), Contains("(8,0,0)") && Contains("inf"));
}

TEST_CASE("vdb files round trip with values, activity and transform", "[vdb_grid]") {
  const fs::path dir = freshFolder("round_trip");
  auto grid = boxGrid({{-2, 0, 1}, {6, 3, 9}}, 0.5f);
  grid->tree().setValue(openvdb::Coord(0, 1, 2), -1.25f);
  grid->setName("smoke");
  auto xform = openvdb::math::Transform::createLinearTransform(0.75);
  xform->postTranslate(openvdb::Vec3d(1.0, 2.0, -3.0));
  grid->setTransform(xform);
  const Volume v = volumeFromGrid(grid, "smoke_volume");
  writeVdb(v, dir / "smoke.vdb");

  const Volume back = loadVolume(dir / "smoke.vdb");
  CHECK(back.name() == "smoke");
  CHECK(back.gridName() == "smoke");
  CHECK(back.sourcePath() == dir / "smoke.vdb");
  REQUIRE(back.gridsInFile().size() == 1);
  CHECK(back.gridsInFile()[0].name == "smoke");
  CHECK(back.gridsInFile()[0].valueType == "float");
  CHECK(back.indexMin() == v.indexMin());
  CHECK(back.dims() == v.dims());
  CHECK(back.activeVoxelCount() == v.activeVoxelCount());
  CHECK(back.minValue() == -1.25f);
  CHECK(back.maxValue() == 0.5f);
  requireTransformMatches(back, *xform);
  auto a = v.data().grid->getConstAccessor();
  auto b = back.data().grid->getConstAccessor();
  for (auto it = openvdb::CoordBBox({-3, -1, 0}, {7, 4, 10}).begin(); it; ++it) {
    REQUIRE(a.getValue(*it) == b.getValue(*it));
    REQUIRE(a.isValueOn(*it) == b.isValueOn(*it));
  }
  // The grid written is renamed on a copy; the volume's own grid keeps its name.
  CHECK(v.data().grid->getName() == "smoke");
}

TEST_CASE("a dense volume written as .vdb keeps its spacing and origin", "[vdb_grid]") {
  const fs::path dir = freshFolder("dense_vdb");
  const Volume ml = makeMarschnerLobb(17);
  const Volume placed = makeDenseVolume(ml.dims(), std::vector<float>(17 * 17 * 17, 0.25f), "placed",
                                        glm::dvec3(0.5, 2.0, 1.5), glm::dvec3(-1.0, 3.0, 4.0));
  writeVdb(placed, dir / "placed.vdb");
  const Volume back = loadVolume(dir / "placed.vdb");
  CHECK(back.dims() == placed.dims());
  CHECK(back.spacing() == placed.spacing());
  CHECK(back.origin() == placed.origin());
  CHECK(back.gridName() == "density");
}

TEST_CASE("a .vdb without a scalar grid is refused, naming its grids", "[vdb_grid]") {
  const fs::path dir = freshFolder("vec3");
  initializeOpenVdb();
  auto vel = openvdb::Vec3SGrid::create();
  vel->setName("velocity");
  vel->tree().setValue(openvdb::Coord(1, 2, 3), openvdb::Vec3s(1, 0, 0));
  openvdb::io::File((dir / "vel.vdb").string()).write({vel});
  REQUIRE_THROWS_AS(loadVolume(dir / "vel.vdb"), InputError);
  REQUIRE_THROWS_WITH(loadVolume(dir / "vel.vdb"), Contains("'velocity' (vec3s)") && Contains("no scalar grid"));
  LoadOptions named;
  named.gridName = "velocity";
  REQUIRE_THROWS_AS(loadVolume(dir / "vel.vdb", named), InputError);
  REQUIRE_THROWS_WITH(loadVolume(dir / "vel.vdb", named), Contains("vec3s") && Contains("not scalars"));
}

TEST_CASE("a grid name chooses among several grids and a missing one lists them", "[vdb_grid]") {
  const fs::path dir = freshFolder("several");
  auto vel = openvdb::Vec3SGrid::create();
  vel->setName("velocity");
  auto a = boxGrid({{0, 0, 0}, {1, 1, 1}}, 1.0f);
  a->setName("density");
  auto b = boxGrid({{0, 0, 0}, {3, 3, 3}}, 7.0f);
  b->setName("temperature");
  openvdb::io::File((dir / "multi.vdb").string()).write({vel, a, b});

  const Volume first = loadVolume(dir / "multi.vdb");
  CHECK(first.gridName() == "density");
  CHECK(first.gridsInFile().size() == 3);
  LoadOptions named;
  named.gridName = "temperature";
  const Volume t = loadVolume(dir / "multi.vdb", named);
  CHECK(t.gridName() == "temperature");
  CHECK(t.dims() == glm::ivec3(4));
  CHECK(t.maxValue() == 7.0f);

  named.gridName = "pressure";
  REQUIRE_THROWS_AS(loadVolume(dir / "multi.vdb", named), InputError);
  REQUIRE_THROWS_WITH(loadVolume(dir / "multi.vdb", named),
                      Contains("'pressure'") && Contains("'density' (float)") && Contains("'temperature' (float)"));
}

TEST_CASE("double, int and bool grids load as float with their activity and background", "[vdb_grid]") {
  const fs::path dir = freshFolder("convert");
  initializeOpenVdb();
  auto d = openvdb::DoubleGrid::create(0.5);
  d->setName("d");
  d->tree().setValue(openvdb::Coord(1, 2, 3), 2.25);
  d->tree().setValue(openvdb::Coord(9, 2, 3), -4.0);
  d->tree().setValueOff(openvdb::Coord(5, 2, 3), 8.0);
  d->fill(openvdb::CoordBBox({16, 0, 0}, {23, 7, 7}), 1.5, true);  // a leaf-sized active tile
  auto i = openvdb::Int32Grid::create(0);
  i->setName("i");
  i->tree().setValue(openvdb::Coord(0, 0, 0), 42);
  i->tree().setValue(openvdb::Coord(2, 0, 0), -7);
  auto bools = openvdb::BoolGrid::create(false);
  bools->setName("b");
  bools->tree().setValue(openvdb::Coord(0, 0, 0), true);
  bools->tree().setValue(openvdb::Coord(1, 0, 0), true);
  openvdb::io::File((dir / "scalars.vdb").string()).write({d, i, bools});

  LoadOptions options;
  options.gridName = "d";
  const Volume dv = loadVolume(dir / "scalars.vdb", options);
  auto acc = dv.data().grid->getConstAccessor();
  CHECK(dv.background() == 0.5f);
  CHECK(acc.getValue({1, 2, 3}) == 2.25f);
  CHECK(acc.getValue({9, 2, 3}) == -4.0f);
  CHECK(acc.getValue({5, 2, 3}) == 8.0f);
  CHECK_FALSE(acc.isValueOn({5, 2, 3}));
  CHECK(acc.getValue({20, 4, 4}) == 1.5f);
  CHECK(acc.isValueOn({20, 4, 4}));
  CHECK(acc.getValue({100, 100, 100}) == 0.5f);
  CHECK(dv.activeVoxelCount() == d->activeVoxelCount());
  CHECK(dv.indexMin() == glm::ivec3(1, 0, 0));
  CHECK(dv.dims() == glm::ivec3(23, 8, 8));

  options.gridName = "i";
  const Volume iv = loadVolume(dir / "scalars.vdb", options);
  CHECK(iv.minValue() == -7.0f);
  CHECK(iv.maxValue() == 42.0f);
  CHECK(iv.dims() == glm::ivec3(3, 1, 1));

  options.gridName = "b";
  const Volume bv = loadVolume(dir / "scalars.vdb", options);
  CHECK(bv.minValue() == 1.0f);
  CHECK(bv.maxValue() == 1.0f);
  CHECK(bv.dims() == glm::ivec3(2, 1, 1));
}

TEST_CASE("an unreadable or empty .vdb file is refused", "[vdb_grid]") {
  const fs::path dir = freshFolder("unreadable");
  {
    std::ofstream out(dir / "junk.vdb", std::ios::binary);
    out << "this is not an OpenVDB file at all";
  }
  REQUIRE_THROWS_AS(loadVolume(dir / "junk.vdb"), InputError);
  REQUIRE_THROWS_WITH(loadVolume(dir / "junk.vdb"), Contains((dir / "junk.vdb").string()));

  initializeOpenVdb();
  openvdb::io::File((dir / "none.vdb").string()).write(openvdb::GridCPtrVec{});
  REQUIRE_THROWS_AS(loadVolume(dir / "none.vdb"), InputError);
  REQUIRE_THROWS_WITH(loadVolume(dir / "none.vdb"), Contains("no grids"));

  auto empty = openvdb::FloatGrid::create(0.0f);
  empty->setName("density");
  openvdb::io::File((dir / "empty.vdb").string()).write({empty});
  REQUIRE_THROWS_AS(loadVolume(dir / "empty.vdb"), InputError);
  REQUIRE_THROWS_WITH(loadVolume(dir / "empty.vdb"), Contains("no active voxels"));
}

TEST_CASE("the Disney cloud .vdb loads its density grid over the active box", "[vdb_grid]") {
  const fs::path file = dataFile("wdas_cloud_sixteenth.vdb");
  if (file.empty()) {
    WARN("wdas_cloud_sixteenth.vdb not found; skipped");
    return;
  }
  const Volume cloud = loadVolume(file);
  CHECK(cloud.name() == "wdas_cloud_sixteenth");
  CHECK(cloud.gridName() == "density");
  CHECK(cloud.dims() == glm::ivec3(126, 86, 154));
  CHECK(cloud.indexMin() == glm::ivec3(-66, -21, -90));
  CHECK(cloud.activeVoxelCount() == 415642u);
  CHECK(cloud.background() == 0.0f);
  CHECK(cloud.minValue() == 0.0f);
  CHECK(cloud.maxValue() <= 1.0f);
  constexpr double kVoxelSizeRelative = 1e-4;  // the manifest prints the voxel size to 5 digits
  CHECK(cloud.spacing().x == Approx(3.3333).epsilon(kVoxelSizeRelative));

  // The dense float raw of the same grid holds exactly the same values (index offset by indexMin).
  const fs::path raw = dataFile("wdas_cloud_sixteenth_126x86x154_float32.raw");
  if (raw.empty()) {
    WARN(
        "the comparison with the dense float raw skipped: wdas_cloud_sixteenth_126x86x154_float32.raw is "
        "absent (not bundled, data/PROVENANCE.md)");
    return;
  }
  const Volume dense = loadVolume(raw);
  auto a = cloud.data().grid->getConstAccessor();
  auto b = dense.data().grid->getConstAccessor();
  std::size_t mismatches = 0;
  for (int k = 0; k < 154; ++k)
    for (int j = 0; j < 86; ++j)
      for (int i = 0; i < 126; ++i) mismatches += a.getValue({i - 66, j - 21, k - 90}) != b.getValue({i, j, k});
  CHECK(mismatches == 0);
  CHECK(dense.minValue() == cloud.minValue());
  CHECK(dense.maxValue() == cloud.maxValue());
}

namespace {

/// The offset of the one chunk size `size` in `bytes` (a chunk's 8-byte little-endian signed
/// size), or npos.
std::size_t findChunkSize(const std::string& bytes, std::int64_t size) {
  const std::string pattern(reinterpret_cast<const char*>(&size), sizeof(size));
  const std::size_t at = bytes.find(pattern);
  if (at == std::string::npos || bytes.find(pattern, at + 1) != std::string::npos) return std::string::npos;
  return at;
}

void putChunkSize(std::string& bytes, std::size_t at, std::int64_t size) {
  bytes.replace(at, sizeof(size), std::string(reinterpret_cast<const char*>(&size), sizeof(size)));
}

std::string chunkOf(std::uint32_t codec, const std::vector<float>& values) {
  std::ostringstream out;
  if (codec == openvdb::io::COMPRESS_ZIP)
    openvdb::io::zipToStream(out, reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float));
  else
    openvdb::io::bloscToStream(out, reinterpret_cast<const char*>(values.data()), sizeof(float), values.size());
  return out.str();
}

void readChunk(std::uint32_t codec, const std::string& chunk, std::vector<float>& into) {
  std::istringstream in(chunk);
  char* data = into.empty() ? nullptr : reinterpret_cast<char*>(into.data());
  const std::size_t n = (into.empty() ? 512 : into.size()) * sizeof(float);
  if (codec == openvdb::io::COMPRESS_ZIP)
    openvdb::io::unzipFromStream(in, data, n);
  else
    openvdb::io::bloscFromStream(in, data, n);
}

}  // namespace

// OpenVDB 10 reads a chunk stored uncompressed into its buffer before it compares the sizes: a
// damaged file wrote past a 512-value leaf buffer (fuzz_vdb, under AddressSanitizer).
// src/data/openvdb_chunks.cpp replaces its two chunk readers; their messages say "damaged".
TEST_CASE("a .vdb leaf chunk claiming more bytes than its buffer is refused before it is read", "[vdb_grid]") {
  const fs::path dir = freshFolder("damaged_chunk");
  initializeOpenVdb();
  for (const std::uint32_t codec : {openvdb::io::COMPRESS_ZIP, openvdb::io::COMPRESS_BLOSC}) {
    const std::string name = codec == openvdb::io::COMPRESS_ZIP ? "zip" : "blosc";
    INFO(name);
    // One leaf of 512 active values that neither codec can shrink, so they are stored as they are.
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setName("density");
    auto acc = grid->getAccessor();
    std::uint32_t state = 12345u;
    for (auto it = openvdb::CoordBBox({0, 0, 0}, {7, 7, 7}).begin(); it; ++it) {
      // Random bits, the exponent's lowest cleared so that every value is finite.
      state = state * 1664525u + 1013904223u;
      const std::uint32_t bits = (state ^ (state >> 13) * 2654435761u) & 0xff7fffffu;
      float value;
      std::memcpy(&value, &bits, sizeof(value));
      acc.setValue(*it, value);
    }
    const fs::path whole = dir / (name + ".vdb");
    {
      openvdb::io::File file(whole.string());
      file.setCompression(codec | openvdb::io::COMPRESS_ACTIVE_MASK);
      file.write({grid});
    }
    const Volume loaded = loadVolume(whole);
    CHECK(loaded.activeVoxelCount() == 512);

    const std::string bytes = test::slurp(whole);
    // zip stores the leaf's 2048 bytes uncompressed (size -2048); blosc keeps them behind its
    // 16-byte header (size 2064). Either size is then damaged into an uncompressed one.
    const std::size_t at = findChunkSize(bytes, codec == openvdb::io::COMPRESS_ZIP ? -2048 : 2048 + 16);
    REQUIRE(at != std::string::npos);
    for (const std::int64_t claimed :
         {std::int64_t(-2048 - 4096), std::int64_t(-2047), std::numeric_limits<std::int64_t>::min()}) {
      INFO("claimed " << claimed);
      std::string damaged = bytes;
      putChunkSize(damaged, at, claimed);
      const fs::path path = dir / (name + "_damaged.vdb");
      std::ofstream(path, std::ios::binary) << damaged;
      REQUIRE_THROWS_AS(loadVolume(path), InputError);
      REQUIRE_THROWS_WITH(loadVolume(path), Contains(path.string()) && Contains("damaged " + name + " chunk") &&
                                                Contains("stored uncompressed with") &&
                                                Contains("where 2048 bytes were expected"));
    }
  }
}

TEST_CASE("OpenVDB chunk readers check every size a chunk claims", "[vdb_grid]") {
  std::vector<float> values(512);
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = float(i % 7);  // compressible
  for (const std::uint32_t codec : {openvdb::io::COMPRESS_ZIP, openvdb::io::COMPRESS_BLOSC}) {
    const std::string name = codec == openvdb::io::COMPRESS_ZIP ? "zip" : "blosc";
    INFO(name);
    const std::string chunk = chunkOf(codec, values);
    std::int64_t packed = 0;
    std::memcpy(&packed, chunk.data(), sizeof(packed));
    REQUIRE(packed > 0);
    REQUIRE(chunk.size() == sizeof(packed) + std::size_t(packed));

    // A whole chunk decodes to its values; skipping it (no buffer) reads nothing.
    std::vector<float> back(values.size(), -1.0f);
    readChunk(codec, chunk, back);
    CHECK(back == values);
    std::vector<float> none;
    CHECK_NOTHROW(readChunk(codec, chunk, none));

    // A compressed size no codec could need for 2048 bytes: refused, not allocated.
    std::string huge = chunk;
    putChunkSize(huge, 0, std::int64_t(1) << 40);
    CHECK_THROWS_WITH(readChunk(codec, huge, back), Contains("damaged " + name + " chunk") && Contains("at most"));
    // Cut short: the stream ends inside the compressed data, or inside the size.
    CHECK_THROWS_WITH(readChunk(codec, chunk.substr(0, chunk.size() - 3), back),
                      Contains("damaged " + name + " chunk") && Contains("short of"));
    CHECK_THROWS_WITH(readChunk(codec, chunk.substr(0, 5), back), Contains("damaged " + name + " chunk"));
    // Corrupt compressed bytes: an error, whatever the codec makes of them.
    std::string corrupt = chunk;
    for (std::size_t i = 8; i < corrupt.size(); i += 3) corrupt[i] = char(corrupt[i] ^ 0x5a);
    CHECK_THROWS_WITH(readChunk(codec, corrupt, back), Contains("damaged " + name + " chunk"));
  }
  // blosc's own header must agree with the chunk's size and the buffer's.
  const std::string chunk = chunkOf(openvdb::io::COMPRESS_BLOSC, values);
  std::vector<float> shorter(256);
  CHECK_THROWS_WITH(readChunk(openvdb::io::COMPRESS_BLOSC, chunk, shorter), Contains("header promises"));
}
