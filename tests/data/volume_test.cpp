#include <nyqvol/core/io.h>
#include <nyqvol/data/vdb_grid.h>
#include <nyqvol/data/volume.h>

#include <catch2/catch.hpp>

#include "support/files.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace nyqvol;
using Catch::Matchers::Contains;

namespace {

/// Values in [0, 1] stored as float32 round to within half an ulp (6e-8); leave headroom.
constexpr double kFloatStorage = 1e-6;
/// Spacing and origin pass through double arithmetic and shortest-round-trip text.
constexpr double kGeometryRelative = 1e-12;

/// An empty folder of its own for each test case (ctest runs cases in parallel processes).
fs::path freshFolder(const std::string& name) { return test::freshFolder("volume_test", name); }

std::vector<std::string> listFolder(const fs::path& dir) { return test::folderEntries(dir); }

void writeBytes(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), std::streamsize(bytes.size()));
}

template <typename T>
std::string bytesOf(const std::vector<T>& values) {
  std::string s(values.size() * sizeof(T), '\0');
  std::memcpy(s.data(), values.data(), s.size());
  return s;
}

float voxel(const Volume& volume, int i, int j, int k) {
  return volume.data().grid->getConstAccessor().getValue(openvdb::Coord(i, j, k));
}

/// Every voxel of the domain box, x fastest.
std::vector<float> domainValues(const Volume& volume) {
  std::vector<float> values;
  auto acc = volume.data().grid->getConstAccessor();
  const glm::ivec3 lo = volume.indexMin(), d = volume.dims();
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i) values.push_back(acc.getValue(openvdb::Coord(lo.x + i, lo.y + j, lo.z + k)));
  return values;
}

/// A small test volume with negative, zero and fractional values and a non-unit placement.
Volume sampleVolume() {
  const glm::ivec3 dims(5, 4, 3);
  std::vector<float> values(5 * 4 * 3);
  for (std::size_t n = 0; n < values.size(); ++n) values[n] = (n % 7 == 0) ? 0.0f : 0.25f * float(n) - 3.0f;
  return makeDenseVolume(dims, values, "sample", glm::dvec3(0.5, 1.25, 3.3333), glm::dvec3(-10.0, 2.5, 7.0));
}

void requireSameGeometry(const Volume& a, const Volume& b) {
  REQUIRE(a.dims() == b.dims());
  for (int c = 0; c < 3; ++c) {
    CHECK(a.spacing()[c] == Approx(b.spacing()[c]).epsilon(kGeometryRelative));
    CHECK(a.origin()[c] == Approx(b.origin()[c]).epsilon(kGeometryRelative));
  }
}

/// A file of the repository's data/ folder (NYQVOL_TEST_DATA_DIR), or an empty path when it is
/// absent: optional files (the cloud's dense float raw is not bundled, data/PROVENANCE.md) are
/// then skipped with a warning by the test that wants them.
fs::path dataFile(const std::string& name) {
  const fs::path file = fs::path(NYQVOL_TEST_DATA_DIR) / name;
  return fs::exists(file) ? file : fs::path();
}

}  // namespace

TEST_CASE("scalar type names round trip and report their sizes", "[volume]") {
  const std::pair<ScalarType, std::size_t> kTypes[] = {
      {ScalarType::UInt8, 1},  {ScalarType::Int8, 1},  {ScalarType::UInt16, 2},  {ScalarType::Int16, 2},
      {ScalarType::UInt32, 4}, {ScalarType::Int32, 4}, {ScalarType::Float32, 4}, {ScalarType::Float64, 8}};
  for (const auto& [type, size] : kTypes) {
    CHECK(scalarTypeFromString(toString(type)) == type);
    CHECK(scalarTypeSize(type) == size);
  }
  CHECK(toString(ScalarType::Float32) == "float32");
}

TEST_CASE("an unknown scalar type name is refused with the allowed names", "[volume]") {
  REQUIRE_THROWS_AS(scalarTypeFromString("float16"), std::invalid_argument);
  REQUIRE_THROWS_WITH(scalarTypeFromString("float16"), Contains("float16") && Contains("uint8, int8"));
}

TEST_CASE("parseRawName reads dims and type from NAME_XxYxZ_TYPE.raw", "[volume]") {
  const auto tooth = parseRawName("/some/dir/tooth_103x94x161_uint8.raw");
  REQUIRE(tooth);
  CHECK(tooth->dims == glm::ivec3(103, 94, 161));
  CHECK(tooth->type == ScalarType::UInt8);

  const auto underscores = parseRawName("wdas_cloud_sixteenth_126x86x154_float32.raw");
  REQUIRE(underscores);
  CHECK(underscores->dims == glm::ivec3(126, 86, 154));
  CHECK(underscores->type == ScalarType::Float32);

  CHECK_FALSE(parseRawName("tooth.raw"));
  CHECK_FALSE(parseRawName("tooth_103x94_uint8.raw"));
  CHECK_FALSE(parseRawName("tooth_103x94x161_uint8.dat"));
  CHECK_FALSE(parseRawName("_103x94x161_uint8.raw"));
  CHECK_FALSE(parseRawName("tooth_103xAx161_uint8.raw"));
}

TEST_CASE("parseRawName refuses an unknown type in a name that follows the pattern", "[volume]") {
  REQUIRE_THROWS_AS(parseRawName("tooth_103x94x161_uint12.raw"), std::invalid_argument);
  REQUIRE_THROWS_WITH(parseRawName("tooth_103x94x161_uint12.raw"), Contains("uint12") && Contains("float64"));
  REQUIRE_THROWS_AS(parseRawName("tooth_0x94x161_uint8.raw"), std::invalid_argument);
}

TEST_CASE("Marschner-Lobb samples equal the analytic function at voxel centres", "[volume]") {
  constexpr int kN = 41;
  const Volume ml = makeMarschnerLobb(kN);
  CHECK(ml.name() == "marschner_lobb_41");
  CHECK(ml.dims() == glm::ivec3(kN));
  CHECK(ml.indexMin() == glm::ivec3(0));
  CHECK(ml.spacing() == glm::dvec3(1.0));
  auto acc = ml.data().grid->getConstAccessor();
  double maxError = 0.0;
  for (int k = 0; k < kN; ++k)
    for (int j = 0; j < kN; ++j)
      for (int i = 0; i < kN; ++i) {
        const glm::dvec3 p(-1.0 + 2.0 * i / (kN - 1), -1.0 + 2.0 * j / (kN - 1), -1.0 + 2.0 * k / (kN - 1));
        maxError = std::max(maxError, std::abs(double(acc.getValue(openvdb::Coord(i, j, k))) - marschnerLobb(p)));
      }
  CHECK(maxError == Approx(0.0).margin(kFloatStorage));
  CHECK(ml.minValue() >= 0.0f);
  CHECK(ml.maxValue() <= 1.0f);
}

TEST_CASE("the Marschner-Lobb function has its closed-form values on the z axis", "[volume]") {
  // r = 0: rho = (1 - sin(pi z / 2) + alpha (1 + cos(2 pi fM))) / (2 (1 + alpha)), cos(2 pi 6) = 1.
  CHECK(marschnerLobb({0.0, 0.0, -1.0}) == Approx(1.0).epsilon(1e-12));
  CHECK(marschnerLobb({0.0, 0.0, 1.0}) == Approx(0.2).epsilon(1e-12));
  CHECK(marschnerLobb({0.0, 0.0, 0.0}) == Approx(0.6).epsilon(1e-12));
  // r = 1: cos(pi / 2) = 0, so the radial term is alpha (1 + cos 0) = 2 alpha whatever fM is.
  CHECK(marschnerLobb({1.0, 0.0, 0.0}, 3.0, 0.5) == Approx((1.0 + 1.0) / 3.0).epsilon(1e-12));
}

TEST_CASE("makeMarschnerLobb refuses fewer than two voxels", "[volume]") {
  REQUIRE_THROWS_AS(makeMarschnerLobb(1), std::invalid_argument);
}

TEST_CASE("makeDenseVolume keeps values, spacing and origin and makes zero voxels inactive", "[volume]") {
  const glm::ivec3 dims(6, 5, 4);
  std::vector<float> values(6 * 5 * 4, 0.0f);
  // Only interior voxels are non-zero: the domain must still be the full array, not the active box.
  values[(2 * 5 + 2) * 6 + 3] = 4.5f;
  values[(1 * 5 + 3) * 6 + 1] = -2.0f;
  const Volume v = makeDenseVolume(dims, values, "dense", glm::dvec3(2.0, 3.0, 0.5), glm::dvec3(1.0, -1.0, 8.0));
  CHECK(v.name() == "dense");
  CHECK(v.gridName() == "density");
  CHECK(v.sourcePath().empty());
  CHECK(v.indexMin() == glm::ivec3(0));
  CHECK(v.dims() == dims);
  CHECK(v.activeVoxelCount() == 2);
  CHECK(v.background() == 0.0f);
  CHECK(v.minValue() == -2.0f);
  CHECK(v.maxValue() == 4.5f);
  CHECK(voxel(v, 3, 2, 2) == 4.5f);
  CHECK(voxel(v, 1, 3, 1) == -2.0f);
  CHECK(domainValues(v) == values);
  CHECK(v.spacing() == glm::dvec3(2.0, 3.0, 0.5));
  CHECK(v.origin() == glm::dvec3(1.0, -1.0, 8.0));
  // world = origin + spacing * index
  const glm::dvec4 w = v.indexToWorld() * glm::dvec4(1.0, 2.0, 3.0, 1.0);
  CHECK(glm::dvec3(w) == glm::dvec3(3.0, 5.0, 9.5));
  const glm::dvec4 back = v.worldToIndex() * w;
  for (int c = 0; c < 3; ++c) CHECK(back[c] == Approx(double(c + 1)).epsilon(kGeometryRelative));
  CHECK(v.memoryBytes() > 0);
}

TEST_CASE("makeDenseVolume refuses a non-finite voxel and names it", "[volume]") {
  std::vector<float> values(4 * 3 * 2, 1.0f);
  values[(1 * 3 + 2) * 4 + 1] = std::numeric_limits<float>::quiet_NaN();
  REQUIRE_THROWS_AS(makeDenseVolume({4, 3, 2}, values, "bad"), std::invalid_argument);
  REQUIRE_THROWS_WITH(makeDenseVolume({4, 3, 2}, values, "bad"), Contains("(1,2,1)") && Contains("nan"));
  values[(1 * 3 + 2) * 4 + 1] = std::numeric_limits<float>::infinity();
  REQUIRE_THROWS_WITH(makeDenseVolume({4, 3, 2}, values, "bad"), Contains("(1,2,1)") && Contains("inf"));
}

TEST_CASE("makeDenseVolume refuses bad dims, value counts and spacing", "[volume]") {
  REQUIRE_THROWS_AS(makeDenseVolume({2, 2, 2}, std::vector<float>(7), "short"), std::invalid_argument);
  REQUIRE_THROWS_AS(makeDenseVolume({0, 2, 2}, std::vector<float>(), "empty"), std::invalid_argument);
  REQUIRE_THROWS_AS(makeDenseVolume({1, 1, 1}, {1.0f}, "flat", glm::dvec3(1.0, 0.0, 1.0)), std::invalid_argument);
  REQUIRE_THROWS_AS(makeDenseVolume({1, 1, 1}, {1.0f}, "far", glm::dvec3(1.0), glm::dvec3(INFINITY, 0, 0)),
                    std::invalid_argument);
}

TEST_CASE("makeConstant fills the whole domain with its value", "[volume]") {
  const Volume c = makeConstant({40, 30, 20}, 0.75f);
  CHECK(c.dims() == glm::ivec3(40, 30, 20));
  CHECK(c.minValue() == 0.75f);
  CHECK(c.maxValue() == 0.75f);
  CHECK(c.activeVoxelCount() == 40u * 30u * 20u);
  CHECK(voxel(c, 0, 0, 0) == 0.75f);
  CHECK(voxel(c, 39, 29, 19) == 0.75f);
  CHECK(voxel(c, 40, 29, 19) == 0.0f);

  const Volume zero = makeConstant({3, 3, 3}, 0.0f);
  CHECK(zero.dims() == glm::ivec3(3));
  CHECK(zero.minValue() == 0.0f);
  CHECK(zero.maxValue() == 0.0f);
  REQUIRE_THROWS_AS(makeConstant({3, 3, 3}, NAN), std::invalid_argument);
}

TEST_CASE("makeRamp is offset plus the gradient dotted with the index", "[volume]") {
  const Volume r = makeRamp({8, 6, 4}, {0.5f, -1.0f, 2.0f}, 10.0f);
  CHECK(voxel(r, 0, 0, 0) == 10.0f);
  CHECK(voxel(r, 7, 5, 3) == Approx(10.0 + 3.5 - 5.0 + 6.0).epsilon(1e-7));
  CHECK(voxel(r, 2, 1, 3) == Approx(10.0 + 1.0 - 1.0 + 6.0).epsilon(1e-7));
  CHECK(r.minValue() == Approx(5.0).epsilon(1e-7));   // (0, 5, 0)
  CHECK(r.maxValue() == Approx(19.5).epsilon(1e-7));  // (7, 0, 3)
}

TEST_CASE("makeGaussianBlobs sums blobs that peak at their centres", "[volume]") {
  constexpr double kFloatRelative = 1e-6;  // float storage of values near 1
  const Volume g = makeGaussianBlobs({32, 32, 32}, {{{8.0, 8.0, 8.0}, 2.0, 1.0}, {{24.0, 20.0, 16.0}, 3.0, 0.5}});
  CHECK(voxel(g, 8, 8, 8) == Approx(1.0 + 0.5 * std::exp(-(256.0 + 144.0 + 64.0) / 18.0)).epsilon(kFloatRelative));
  CHECK(voxel(g, 10, 8, 8) ==
        Approx(std::exp(-4.0 / 8.0) + 0.5 * std::exp(-(196.0 + 144.0 + 64.0) / 18.0)).epsilon(kFloatRelative));
  CHECK(g.maxValue() == Approx(voxel(g, 8, 8, 8)).epsilon(kFloatRelative));
  REQUIRE_THROWS_AS(makeGaussianBlobs({4, 4, 4}, {{{1.0, 1.0, 1.0}, 0.0, 1.0}}), std::invalid_argument);
}

TEST_CASE("raw files round trip through writeRaw and loadVolume", "[volume]") {
  const fs::path dir = freshFolder("raw_round_trip");
  const Volume v = sampleVolume();
  for (ScalarType type : {ScalarType::Float32, ScalarType::Float64}) {
    const fs::path file = dir / ("sample_5x4x3_" + std::string(toString(type)) + ".raw");
    writeRaw(v, file, type);
    CHECK(fs::file_size(file) == 60 * scalarTypeSize(type));
    LoadOptions options;
    options.spacing = v.spacing();
    options.origin = v.origin();
    const Volume back = loadVolume(file, options);
    CHECK(back.name() == file.stem().string());
    CHECK(back.sourcePath() == file);
    requireSameGeometry(back, v);
    CHECK(domainValues(back) == domainValues(v));
    CHECK(back.minValue() == v.minValue());
    CHECK(back.maxValue() == v.maxValue());
  }
  const Volume defaults = loadVolume(dir / "sample_5x4x3_float32.raw");
  CHECK(defaults.spacing() == glm::dvec3(1.0));
  CHECK(defaults.origin() == glm::dvec3(0.0));
}

TEST_CASE("writeRaw rounds and clamps to integer types", "[volume]") {
  const fs::path dir = freshFolder("raw_clamp");
  const Volume v = makeDenseVolume({4, 1, 1}, {-5.0f, 3.6f, 300.0f, 70000.0f}, "clamp");
  writeRaw(v, dir / "c_4x1x1_uint8.raw", ScalarType::UInt8);
  CHECK(readFile(dir / "c_4x1x1_uint8.raw") == std::string("\x00\x04\xff\xff", 4));
  writeRaw(v, dir / "c_4x1x1_int16.raw", ScalarType::Int16);
  const Volume back = loadVolume(dir / "c_4x1x1_int16.raw");
  CHECK(domainValues(back) == std::vector<float>{-5.0f, 4.0f, 300.0f, 32767.0f});
}

TEST_CASE("every raw voxel type decodes little endian with x fastest", "[volume]") {
  const fs::path dir = freshFolder("raw_types");
  writeBytes(dir / "u8_2x1x1_uint8.raw", std::string("\x01\xfe", 2));
  writeBytes(dir / "i8_2x1x1_int8.raw", std::string("\x01\xfe", 2));
  writeBytes(dir / "u16_2x1x1_uint16.raw", bytesOf(std::vector<std::uint16_t>{1, 65535}));
  writeBytes(dir / "i16_2x1x1_int16.raw", bytesOf(std::vector<std::int16_t>{-300, 3926}));
  writeBytes(dir / "u32_2x1x1_uint32.raw", bytesOf(std::vector<std::uint32_t>{7, 100000}));
  writeBytes(dir / "i32_2x1x1_int32.raw", bytesOf(std::vector<std::int32_t>{-7, 100000}));
  writeBytes(dir / "f64_2x1x1_float64.raw", bytesOf(std::vector<double>{-0.5, 1e10}));
  writeBytes(dir / "xyz_2x2x2_uint8.raw", std::string("\x01\x02\x03\x04\x05\x06\x07\x08", 8));
  CHECK(domainValues(loadVolume(dir / "u8_2x1x1_uint8.raw")) == std::vector<float>{1, 254});
  CHECK(domainValues(loadVolume(dir / "i8_2x1x1_int8.raw")) == std::vector<float>{1, -2});
  CHECK(domainValues(loadVolume(dir / "u16_2x1x1_uint16.raw")) == std::vector<float>{1, 65535});
  CHECK(domainValues(loadVolume(dir / "i16_2x1x1_int16.raw")) == std::vector<float>{-300, 3926});
  CHECK(domainValues(loadVolume(dir / "u32_2x1x1_uint32.raw")) == std::vector<float>{7, 100000});
  CHECK(domainValues(loadVolume(dir / "i32_2x1x1_int32.raw")) == std::vector<float>{-7, 100000});
  CHECK(domainValues(loadVolume(dir / "f64_2x1x1_float64.raw")) == std::vector<float>{-0.5f, 1e10f});
  const Volume xyz = loadVolume(dir / "xyz_2x2x2_uint8.raw");
  CHECK(voxel(xyz, 1, 0, 0) == 2.0f);
  CHECK(voxel(xyz, 0, 1, 0) == 3.0f);
  CHECK(voxel(xyz, 0, 0, 1) == 5.0f);
}

TEST_CASE("explicit raw dims and type supply what the name lacks", "[volume]") {
  const fs::path dir = freshFolder("raw_options");
  writeBytes(dir / "blob.bin", bytesOf(std::vector<std::int16_t>{1, 2, 3, 4, 5, 6}));
  LoadOptions options;
  options.rawDims = glm::ivec3(3, 2, 1);
  options.rawType = ScalarType::Int16;
  const Volume v = loadVolume(dir / "blob.bin", options);
  CHECK(v.name() == "blob");
  CHECK(v.dims() == glm::ivec3(3, 2, 1));
  CHECK(voxel(v, 2, 1, 0) == 6.0f);

  // An explicit type overrides (or replaces) the one in the name.
  writeBytes(dir / "named_3x2x1_uint12.raw", bytesOf(std::vector<std::int16_t>{1, 2, 3, 4, 5, 6}));
  LoadOptions typeOnly;
  typeOnly.rawType = ScalarType::Int16;
  CHECK(loadVolume(dir / "named_3x2x1_uint12.raw", typeOnly).dims() == glm::ivec3(3, 2, 1));
}

TEST_CASE("a raw file whose name carries no dims is refused with advice", "[volume]") {
  const fs::path dir = freshFolder("raw_no_dims");
  writeBytes(dir / "mystery.raw", std::string(8, '\0'));
  REQUIRE_THROWS_AS(loadVolume(dir / "mystery.raw"), InputError);
  REQUIRE_THROWS_WITH(loadVolume(dir / "mystery.raw"), Contains("NAME_XxYxZ_TYPE.raw") && Contains("mystery.raw"));
}

TEST_CASE("a truncated raw file is refused with both sizes", "[volume]") {
  const fs::path dir = freshFolder("raw_truncated");
  const fs::path file = dir / "tooth_103x94x161_uint8.raw";
  writeBytes(file, std::string(1558801, '\0'));
  REQUIRE_THROWS_AS(loadVolume(file), InputError);
  REQUIRE_THROWS_WITH(loadVolume(file), Contains("'" + file.string() +
                                                 "': truncated: 1558801 bytes, expected "
                                                 "1558802 for 103x94x161 uint8"));
}

TEST_CASE("a raw file larger than its name says is refused as a mismatch", "[volume]") {
  const fs::path dir = freshFolder("raw_too_large");
  const fs::path file = dir / "vol_4x4x4_uint16.raw";
  writeBytes(file, std::string(4 * 4 * 4 * 2 + 10, '\0'));
  REQUIRE_THROWS_AS(loadVolume(file), InputError);
  REQUIRE_THROWS_WITH(loadVolume(file),
                      Contains("does not match") && Contains("138 bytes, expected 128") && !Contains("truncated"));
}

TEST_CASE("an unknown type in a raw name is refused with the allowed types", "[volume]") {
  const fs::path dir = freshFolder("raw_bad_type");
  const fs::path file = dir / "vol_2x2x2_half.raw";
  writeBytes(file, std::string(16, '\0'));
  REQUIRE_THROWS_AS(loadVolume(file), InputError);
  REQUIRE_THROWS_WITH(loadVolume(file),
                      Contains("'half'") && Contains("uint8") && Contains("float64") && Contains(file.string()));
}

TEST_CASE("a missing volume file is refused as no such file", "[volume]") {
  const fs::path dir = freshFolder("missing");
  for (const char* name : {"nothing_2x2x2_uint8.raw", "nothing.nrrd", "nothing.vdb"}) {
    REQUIRE_THROWS_AS(loadVolume(dir / name), InputError);
    REQUIRE_THROWS_WITH(loadVolume(dir / name), Contains("'" + (dir / name).string() + "': no such file"));
  }
}

TEST_CASE("a NaN voxel in a float raw file is refused and named", "[volume]") {
  const fs::path dir = freshFolder("raw_nan");
  std::vector<float> values(3 * 2 * 2, 1.0f);
  values[(1 * 2 + 1) * 3 + 2] = std::numeric_limits<float>::quiet_NaN();
  const fs::path file = dir / "nan_3x2x2_float32.raw";
  writeBytes(file, bytesOf(values));
  REQUIRE_THROWS_AS(loadVolume(file), InputError);
  REQUIRE_THROWS_WITH(loadVolume(file), Contains(file.string()) && Contains("(2,1,1)") && Contains("nan"));
}

TEST_CASE("load options that contradict the file or each other are refused", "[volume]") {
  const fs::path dir = freshFolder("options");
  writeBytes(dir / "v_2x2x2_uint8.raw", std::string(8, '\1'));
  LoadOptions badDims;
  badDims.rawDims = glm::ivec3(2, 0, 2);
  REQUIRE_THROWS_AS(loadVolume(dir / "v_2x2x2_uint8.raw", badDims), std::invalid_argument);
  LoadOptions badSpacing;
  badSpacing.spacing = glm::dvec3(1.0, -1.0, 1.0);
  REQUIRE_THROWS_AS(loadVolume(dir / "v_2x2x2_uint8.raw", badSpacing), std::invalid_argument);
  LoadOptions gridForRaw;
  gridForRaw.gridName = "density";
  REQUIRE_THROWS_AS(loadVolume(dir / "v_2x2x2_uint8.raw", gridForRaw), std::invalid_argument);
  LoadOptions rawForNrrd;
  rawForNrrd.rawType = ScalarType::UInt8;
  REQUIRE_THROWS_AS(loadVolume(dir / "v.nrrd", rawForNrrd), std::invalid_argument);
}

TEST_CASE("NRRD files round trip raw and gzip encoded", "[volume]") {
  const fs::path dir = freshFolder("nrrd_round_trip");
  const Volume v = sampleVolume();
  for (bool gzip : {false, true}) {
    const fs::path file = dir / (gzip ? "sample_gz.nrrd" : "sample_raw.nrrd");
    writeNrrd(v, file, gzip);
    const std::string text = readFile(file);
    CHECK(text.rfind("NRRD0004\n", 0) == 0);
    CHECK_THAT(text, Contains(gzip ? "encoding: gzip" : "encoding: raw"));
    const Volume back = loadVolume(file);
    CHECK(back.name() == file.stem().string());
    requireSameGeometry(back, v);
    CHECK(domainValues(back) == domainValues(v));
  }
  // gzip actually compresses a smooth field.
  const Volume ml = makeMarschnerLobb(24);
  writeNrrd(ml, dir / "ml.nrrd", true);
  CHECK(fs::file_size(dir / "ml.nrrd") < 24u * 24u * 24u * 4u);
  CHECK(domainValues(loadVolume(dir / "ml.nrrd")) == domainValues(ml));
}

TEST_CASE("a detached NRRD header with big-endian shorts, comments and skips loads", "[volume]") {
  const fs::path dir = freshFolder("nrrd_detached");
  fs::create_directories(dir / "sub");
  // Big-endian int16 values 1, -2, 300, 4 after a text line and a 3-byte preamble.
  writeBytes(dir / "sub" / "data.bin", std::string("skip me\n\xAA\xBB\xCC\x00\x01\xff\xfe\x01\x2c\x00\x04", 19));
  writeBytes(dir / "head.nhdr",
             "NRRD0005\n"
             "# a comment\n"
             "content: test:=ignored\n"
             "type: signed short\n"
             "dimension: 3\n"
             "sizes: 2 2 1\n"
             "spacings: 0.5 2 4\n"
             "space origin: (1, 2, 3)\n"
             "endian: big\n"
             "encoding: raw\n"
             "line skip: 1\n"
             "byte skip: 3\n"
             "data file: sub/data.bin\n");
  const Volume v = loadVolume(dir / "head.nhdr");
  CHECK(v.name() == "head");
  CHECK(v.dims() == glm::ivec3(2, 2, 1));
  CHECK(domainValues(v) == std::vector<float>{1.0f, -2.0f, 300.0f, 4.0f});
  CHECK(v.spacing() == glm::dvec3(0.5, 2.0, 4.0));
  CHECK(v.origin() == glm::dvec3(1.0, 2.0, 3.0));

  LoadOptions override;
  override.spacing = glm::dvec3(3.0);
  override.origin = glm::dvec3(0.0);
  const Volume o = loadVolume(dir / "head.nhdr", override);
  CHECK(o.spacing() == glm::dvec3(3.0));
  CHECK(o.origin() == glm::dvec3(0.0));
}

TEST_CASE("NRRD space directions give the spacing", "[volume]") {
  const fs::path dir = freshFolder("nrrd_directions");
  writeBytes(dir / "d.nrrd",
             "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 1 1\nspace: right-anterior-superior\n"
             "space directions: (0.5,0,0) (0, -2, 0) (0,0,3)\nencoding: raw\n\n\x07\x09");
  const Volume v = loadVolume(dir / "d.nrrd");
  CHECK(v.spacing() == glm::dvec3(0.5, 2.0, 3.0));
  CHECK(domainValues(v) == std::vector<float>{7.0f, 9.0f});

  writeBytes(dir / "skew.nrrd",
             "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 1 1\n"
             "space directions: (1,1,0) (0,1,0) (0,0,1)\nencoding: raw\n\n\x07\x09");
  REQUIRE_THROWS_AS(loadVolume(dir / "skew.nrrd"), InputError);
  REQUIRE_THROWS_WITH(loadVolume(dir / "skew.nrrd"), Contains("axis aligned"));
}

TEST_CASE("bad NRRD headers are refused naming the file and the field", "[volume]") {
  const fs::path dir = freshFolder("nrrd_bad");
  const std::string body = "\n\n" + std::string(8, '\1');
  struct Case {
    const char* name;
    std::string header;
    const char* mentions;
  };
  const Case cases[] = {
      {"magic", "NRRX0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw", "NRRD000x"},
      {"no_sizes", "NRRD0004\ntype: uchar\ndimension: 3\nencoding: raw", "'sizes'"},
      {"no_type", "NRRD0004\ndimension: 3\nsizes: 2 2 2\nencoding: raw", "'type'"},
      {"no_encoding", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2", "'encoding'"},
      {"encoding", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: zip", "'encoding'"},
      {"bzip2", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: bzip2", "bzip2 data is corrupt"},
      {"ascii", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: ascii", "ascii"},
      {"sizes", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 two 2\nencoding: raw", "'sizes'"},
      {"dimension", "NRRD0004\ntype: uchar\ndimension: 2\nsizes: 2 4\nencoding: raw", "'dimension'"},
      {"type", "NRRD0004\ntype: int64\ndimension: 3\nsizes: 2 2 2\nencoding: raw", "'type'"},
      {"endian", "NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 1\nencoding: raw", "'endian'"},
      {"spacings", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nspacings: 1 nan 1\nencoding: raw", "'spacings'"},
      {"list", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: LIST", "LIST"},
      {"truncated", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 3\nencoding: raw", "truncated"},
  };
  for (const Case& c : cases) {
    INFO(c.name);
    const fs::path file = dir / (std::string(c.name) + ".nrrd");
    writeBytes(file, c.header + body);
    REQUIRE_THROWS_AS(loadVolume(file), InputError);
    REQUIRE_THROWS_WITH(loadVolume(file), Contains("'" + file.string() + "'") && Contains(c.mentions));
  }
  writeBytes(dir / "nodata.nhdr", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n");
  REQUIRE_THROWS_AS(loadVolume(dir / "nodata.nhdr"), InputError);
  writeBytes(dir / "lost.nhdr",
             "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n"
             "data file: lost.raw\n");
  REQUIRE_THROWS_WITH(loadVolume(dir / "lost.nhdr"), Contains("lost.raw") && Contains("no such file"));
}

TEST_CASE("a gzip NRRD stream cut short is refused", "[volume]") {
  const fs::path dir = freshFolder("nrrd_gzip_short");
  std::vector<float> values(16 * 16 * 16);
  for (std::size_t n = 0; n < values.size(); ++n) values[n] = float(std::sin(0.01 * double(n * n)));
  writeNrrd(makeDenseVolume({16, 16, 16}, values, "whole"), dir / "whole.nrrd", true);
  const std::string whole = readFile(dir / "whole.nrrd");
  const std::size_t dataStart = whole.find("\n\n") + 2;

  const fs::path cut = dir / "cut.nrrd";
  writeBytes(cut, whole.substr(0, dataStart + (whole.size() - dataStart) / 2));
  REQUIRE_THROWS_AS(loadVolume(cut), InputError);
  REQUIRE_THROWS_WITH(loadVolume(cut), Contains("'" + cut.string() + "': gzip stream cut short"));

  // A complete stream holding fewer bytes than the sizes ask for: 16x16x1 floats under a 16^3 header.
  writeNrrd(makeDenseVolume({16, 16, 1}, std::vector<float>(256, 1.0f), "slice"), dir / "slice.nrrd", true);
  std::string small = readFile(dir / "slice.nrrd");
  const auto sizes = small.find("sizes: 16 16 1\n");
  REQUIRE(sizes != std::string::npos);
  small.replace(sizes, 15, "sizes: 16 16 16\n");
  writeBytes(dir / "small.nrrd", small);
  REQUIRE_THROWS_AS(loadVolume(dir / "small.nrrd"), InputError);
  REQUIRE_THROWS_WITH(loadVolume(dir / "small.nrrd"), Contains("1024 bytes, expected 16384"));

  writeBytes(dir / "garbage.nrrd", whole.substr(0, dataStart) + std::string(64, 'x'));
  REQUIRE_THROWS_AS(loadVolume(dir / "garbage.nrrd"), InputError);
  REQUIRE_THROWS_WITH(loadVolume(dir / "garbage.nrrd"), Contains("corrupt"));
}

TEST_CASE("a failed volume write leaves no file behind", "[volume]") {
  const fs::path dir = freshFolder("failed_write");
  const Volume v = sampleVolume();
  REQUIRE_THROWS_AS(writeRaw(v, dir / "missing" / "v.raw", ScalarType::Float32), InputError);
  REQUIRE_THROWS_AS(writeNrrd(v, dir / "missing" / "v.nrrd", true), InputError);
  REQUIRE_THROWS_AS(writeVdb(v, dir / "missing" / "v.vdb"), InputError);
  fs::create_directories(dir / "taken.raw");
  REQUIRE_THROWS_AS(writeRaw(v, dir / "taken.raw", ScalarType::Float32), InputError);

  // Make the writer itself fail: occupy the temporary name it will use with a folder, so
  // opening it for writing fails half way through the write.
  for (const std::string name : {"busy.raw", "busy.nrrd", "busy.vdb"}) {
    INFO(name);
    const fs::path target = dir / name;
    const std::string probe = temporaryPathFor(target).filename().string();  // ".busy.tmp-PID-N.ext"
    const auto dash = probe.rfind('-');
    const auto dot = probe.find('.', dash);
    const unsigned next = unsigned(std::stoul(probe.substr(dash + 1, dot - dash - 1))) + 1;
    fs::create_directories(dir / (probe.substr(0, dash + 1) + std::to_string(next) + probe.substr(dot)));
    if (name == "busy.raw") REQUIRE_THROWS_AS(writeRaw(v, target, ScalarType::UInt8), InputError);
    if (name == "busy.nrrd") REQUIRE_THROWS_AS(writeNrrd(v, target, false), InputError);
    if (name == "busy.vdb") REQUIRE_THROWS_AS(writeVdb(v, target), InputError);
    CHECK_FALSE(fs::exists(target));
  }
  CHECK(listFolder(dir) == std::vector<std::string>{"taken.raw"});
}

TEST_CASE("the tooth CT loads with its dims and full 8-bit range", "[volume]") {
  const fs::path file = dataFile("tooth_103x94x161_uint8.raw");
  if (file.empty()) {
    WARN("tooth_103x94x161_uint8.raw not found; skipped");
    return;
  }
  const Volume tooth = loadVolume(file);
  CHECK(tooth.name() == "tooth_103x94x161_uint8");
  CHECK(tooth.dims() == glm::ivec3(103, 94, 161));
  CHECK(tooth.minValue() == 0.0f);
  CHECK(tooth.maxValue() == 255.0f);
  CHECK(tooth.spacing() == glm::dvec3(1.0));
}

TEST_CASE("the cloud's float raw loads with its shape and range", "[volume]") {
  const fs::path file = dataFile("wdas_cloud_sixteenth_126x86x154_float32.raw");
  if (file.empty()) {
    WARN("wdas_cloud_sixteenth_126x86x154_float32.raw not found; skipped");
    return;
  }
  // No wall-clock assertion on its load time: on a loaded 2-core CI machine it is noise.
  const Volume cloud = loadVolume(file);
  CHECK(cloud.dims() == glm::ivec3(126, 86, 154));
  CHECK(cloud.minValue() == 0.0f);
  CHECK(cloud.maxValue() <= 1.0f);
  CHECK(cloud.maxValue() > 0.5f);
}
