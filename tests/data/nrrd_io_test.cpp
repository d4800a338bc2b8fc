// NRRD through Teem: files written here with Teem's own nrrdSave in every encoding it has.
#include "support/files.h"

#include <nyqvol/data/volume.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/transfer_function.h>

#include <catch2/catch.hpp>

#include <teem/biff.h>
#include <teem/nrrd.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

#include <sys/stat.h>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using nyqvol::InputError;
using nyqvol::LoadOptions;
using nyqvol::Volume;
using namespace nyqvol::test;

namespace {

/// short values that differ under every mirror of the box, so a dropped flip shows.
std::vector<std::int16_t> asymmetricShorts(glm::ivec3 d) {
  std::vector<std::int16_t> v;
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i) v.push_back(std::int16_t(1 + i + 7 * j + 31 * k - 40 + (i * j * k) % 5));
  return v;
}

std::vector<float> asFloats(const std::vector<std::int16_t>& v) { return std::vector<float>(v.begin(), v.end()); }

/// Saves shorts as a NRRD with Teem: encoding by name, space directions (columns) and origin.
void saveWithTeem(const fs::path& path, std::vector<std::int16_t> values, glm::ivec3 d, const NrrdEncoding* encoding,
                  const glm::dmat3& directions = glm::dmat3(1.0), const glm::dvec3& origin = glm::dvec3(0.0)) {
  Nrrd* nrrd = nrrdNew();
  NrrdIoState* nio = nrrdIoStateNew();
  REQUIRE(nrrdWrap_va(nrrd, values.data(), nrrdTypeShort, 3, std::size_t(d.x), std::size_t(d.y), std::size_t(d.z)) ==
          0);
  REQUIRE(nrrdSpaceDimensionSet(nrrd, 3) == 0);
  const double o[3] = {origin.x, origin.y, origin.z};
  REQUIRE(nrrdSpaceOriginSet(nrrd, o) == 0);
  double dir[3][NRRD_SPACE_DIM_MAX] = {};
  for (int a = 0; a < 3; ++a)
    for (int c = 0; c < 3; ++c) dir[a][c] = directions[a][c];
  nrrdAxisInfoSet_va(nrrd, nrrdAxisInfoSpaceDirection, dir[0], dir[1], dir[2]);
  nrrdAxisInfoSet_va(nrrd, nrrdAxisInfoKind, nrrdKindSpace, nrrdKindSpace, nrrdKindSpace);
  REQUIRE(nrrdIoStateEncodingSet(nio, encoding) == 0);
  const int failed = nrrdSave(path.c_str(), nrrd, nio);
  if (failed) {
    char* e = biffGetDone(NRRD);
    INFO(e);
    std::free(e);
    REQUIRE(failed == 0);
  }
  nrrdIoStateNix(nio);
  nrrdNix(nrrd);  // the values belong to the vector
}

std::vector<float> domainValues(const Volume& v) {
  // One folder per process: ctest runs each test case as its own process, several at once.
  const fs::path tmp = freshFolder("nrrd_io", "values-" + std::to_string(::getpid())) / "copy_1x1x1_float32.raw";
  nyqvol::writeRaw(v, tmp, nyqvol::ScalarType::Float32);
  const std::string bytes = slurp(tmp);
  std::vector<float> out(bytes.size() / sizeof(float));
  std::memcpy(out.data(), bytes.data(), bytes.size());
  return out;
}

nyqvol::Image renderOf(const Volume& v, const nyqvol::Camera& camera) {
  const nyqvol::TransferFunction tf({{-40.0, {0.2f, 0.4f, 0.9f}, 0.0}, {110.0, {1.0f, 0.8f, 0.3f}, 0.6}},
                                    {-40.0, 110.0}, "ramp");
  nyqvol::RenderOptions options;
  options.step = nyqvol::UniformStep{0.25};
  options.execution.threads = 1;
  return nyqvol::RayCaster(v, tf).render(camera, 24, 20, options).image;
}

constexpr double kExact = 1e-12;  // header numbers are small binary fractions, read back exactly

}  // namespace

TEST_CASE("NRRD files Teem writes in every encoding load with their values, attached and detached", "[nrrd]") {
  const fs::path dir = freshFolder("nrrd_io", "encodings");
  const glm::ivec3 d(5, 4, 3);
  const auto values = asymmetricShorts(d);
  const glm::dmat3 directions(glm::dvec3(0.5, 0, 0), glm::dvec3(0, 2, 0), glm::dvec3(0, 0, 1.5));
  for (const NrrdEncoding* e :
       {nrrdEncodingRaw, nrrdEncodingAscii, nrrdEncodingHex, nrrdEncodingGzip, nrrdEncodingBzip2}) {
    for (const char* ext : {".nrrd", ".nhdr"}) {
      const fs::path file = dir / (std::string(e->name) + ext);
      INFO(file.filename().string());
      saveWithTeem(file, values, d, e, directions, {1.0, -2.0, 3.0});
      const Volume v = nyqvol::loadVolume(file);
      CHECK(v.dims() == d);
      CHECK(domainValues(v) == asFloats(values));
      CHECK(v.spacing().x == Approx(0.5).margin(kExact));
      CHECK(v.spacing().y == Approx(2.0).margin(kExact));
      CHECK(v.origin().y == Approx(-2.0).margin(kExact));
      CHECK(v.dataFilePath().empty() == (std::string(ext) == ".nrrd"));
    }
  }
}

TEST_CASE("a mirrored NRRD (negative space direction) renders as the explicitly flipped raw does", "[nrrd]") {
  const fs::path dir = freshFolder("nrrd_io", "mirror");
  const glm::ivec3 d(5, 4, 3);
  const auto values = asymmetricShorts(d);
  // File voxel (i,j,k) sits at world (10 + i, -3 + j, 2 - 2k).
  const glm::dmat3 directions(glm::dvec3(1, 0, 0), glm::dvec3(0, 1, 0), glm::dvec3(0, 0, -2));
  saveWithTeem(dir / "mirrored.nrrd", values, d, nrrdEncodingGzip, directions, {10.0, -3.0, 2.0});
  const Volume mirrored = nyqvol::loadVolume(dir / "mirrored.nrrd");
  CHECK(mirrored.spacing().z == Approx(2.0).margin(kExact));

  // The same samples as a raw file, flipped along z and placed at the lowest corner.
  std::vector<std::int16_t> flipped(values.size());
  for (int k = 0; k < d.z; ++k)
    for (std::size_t n = 0; n < std::size_t(d.x * d.y); ++n)
      flipped[std::size_t(k * d.x * d.y) + n] = values[std::size_t((d.z - 1 - k) * d.x * d.y) + n];
  auto bytesOf = [](const std::vector<std::int16_t>& v) {
    return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(std::int16_t));
  };
  writeText(dir / "flipped_5x4x3_int16.raw", bytesOf(flipped));
  writeText(dir / "unflipped_5x4x3_int16.raw", bytesOf(values));
  LoadOptions placed;
  placed.spacing = glm::dvec3(1.0, 1.0, 2.0);
  placed.origin = glm::dvec3(10.0, -3.0, 2.0 - 2.0 * (d.z - 1));
  const Volume explicitFlip = nyqvol::loadVolume(dir / "flipped_5x4x3_int16.raw", placed);
  const Volume unflipped = nyqvol::loadVolume(dir / "unflipped_5x4x3_int16.raw", placed);

  CHECK(domainValues(mirrored) == domainValues(explicitFlip));
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      CHECK(mirrored.indexToWorld()[c][r] == Approx(explicitFlip.indexToWorld()[c][r]).margin(kExact));
  const nyqvol::Camera camera =
      nyqvol::Camera::orthographic({-4.0, 3.0, -9.0}, {12.0, -1.5, 0.0}, {0.0, 1.0, 0.0}, 9.0);
  const nyqvol::Image a = renderOf(mirrored, camera);
  CHECK(a == renderOf(explicitFlip, camera));
  CHECK_FALSE(a == renderOf(unflipped, camera));
}

TEST_CASE("damaged or overclaiming NRRD payloads are refused before Teem reads or allocates", "[nrrd]") {
  const fs::path dir = freshFolder("nrrd_io", "payloads");
  const glm::ivec3 d(16, 16, 16);
  std::vector<std::int16_t> values(std::size_t(d.x * d.y * d.z));
  for (std::size_t n = 0; n < values.size(); ++n) values[n] = std::int16_t((n * n) % 977);

  // bzip2 cut short: an error naming the file, never a partial volume.
  saveWithTeem(dir / "whole.nrrd", values, d, nrrdEncodingBzip2);
  const std::string whole = slurp(dir / "whole.nrrd");
  const std::size_t dataStart = whole.find("\n\n") + 2;
  writeText(dir / "cut.nrrd", whole.substr(0, dataStart + (whole.size() - dataStart) / 2));
  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / "cut.nrrd"), InputError);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "cut.nrrd"), Contains("cut.nrrd") && Contains("bzip2"));

  // 1000^3 floats from 40 bytes of bzip2: refused by size before anything is allocated.
  writeText(dir / "claim.nrrd",
            "NRRD0004\ntype: float\ndimension: 3\nsizes: 1000 1000 1000\nendian: little\n"
            "encoding: bzip2\n\n" +
                whole.substr(dataStart, 40));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "claim.nrrd"), Contains("claim.nrrd") && Contains("cannot hold"));

  // Too few ascii values, and hex digits for half the bytes.
  writeText(dir / "few.nrrd", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: ascii\n\n1 2 3\n");
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "few.nrrd"), Contains("few.nrrd") && Contains("truncated"));
  writeText(dir / "hex.nrrd", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: hex\n\n01020304\n");
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "hex.nrrd"), Contains("hex.nrrd") && Contains("truncated"));
  writeText(dir / "words.nrrd",
            "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: ascii\n\n1 2 3 4 five 6 7 8\n");
  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / "words.nrrd"), InputError);

  // A detached header's data file that is a FIFO is refused by name, without blocking.
  const fs::path fifo = dir / "pipe.raw";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  writeText(dir / "pipe.nhdr",
            "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: pipe.raw\n");
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "pipe.nhdr"), Contains("pipe.nhdr") && Contains("FIFO"));

  // Teem's own header checks come back as one line naming the file and the field.
  writeText(dir / "dup.nrrd",
            "NRRD0004\ntype: uchar\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n" + std::string(8, '\1'));
  try {
    nyqvol::loadVolume(dir / "dup.nrrd");
    FAIL("a header with a repeated field loaded");
  } catch (const InputError& e) {
    const std::string m = e.what();
    CHECK_THAT(m, Contains("dup.nrrd") && Contains("'type'"));
    CHECK(m.find('\n') == std::string::npos);
  }
}

namespace {

std::string shortBytes(const std::vector<std::int16_t>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(std::int16_t));
}

/// v reversed along axis (x fastest).
std::vector<std::int16_t> flippedAlong(const std::vector<std::int16_t>& v, glm::ivec3 d, int axis) {
  std::vector<std::int16_t> out(v.size());
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i) {
        glm::ivec3 m(i, j, k);
        m[axis] = d[axis] - 1 - m[axis];
        out[std::size_t((k * d.y + j) * d.x + i)] = v[std::size_t((m.z * d.y + m.y) * d.x + m.x)];
      }
  return out;
}

std::string attachedHeader(const std::string& space, const std::string& origin, const std::string& encoding = "raw") {
  return "NRRD0004\ntype: short\ndimension: 3\nspace: " + space +
         "\nsizes: 5 4 3\nspace directions: (1,0,0) (0,1,0) (0,0,2)\nspace origin: " + origin +
         "\nkinds: domain domain domain\nendian: little\nencoding: " + encoding + "\n\n";
}

}  // namespace

TEST_CASE("a NRRD in a left-handed space is the mirror image of the same numbers in a right-handed one", "[nrrd]") {
  const fs::path dir = freshFolder("nrrd_io", "left-handed");
  const glm::ivec3 d(5, 4, 3);
  const auto values = asymmetricShorts(d);
  // 3D-left-handed: the third coordinate is negated, so file voxel (i,j,k) sits at (1 + i, 2 + j, -(3 + 2k)).
  writeText(dir / "left.nrrd", attachedHeader("3D-left-handed", "(1,2,3)") + shortBytes(values));
  // The right-handed file of the same picture: the voxels flipped along z, placed at the lowest corner.
  writeText(dir / "right.nrrd", attachedHeader("3D-right-handed", "(1,2," + std::to_string(-3 - 2 * (d.z - 1)) + ")") +
                                    shortBytes(flippedAlong(values, d, 2)));
  writeText(dir / "same.nrrd", attachedHeader("3D-right-handed", "(1,2,3)") + shortBytes(values));
  const Volume left = nyqvol::loadVolume(dir / "left.nrrd");
  const Volume right = nyqvol::loadVolume(dir / "right.nrrd");
  const Volume same = nyqvol::loadVolume(dir / "same.nrrd");
  CHECK(domainValues(left) == domainValues(right));
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) CHECK(left.indexToWorld()[c][r] == Approx(right.indexToWorld()[c][r]).margin(kExact));
  const nyqvol::Camera camera = nyqvol::Camera::orthographic({-6.0, 4.0, 9.0}, {3.0, 3.5, -5.0}, {0.0, 1.0, 0.0}, 9.0);
  const nyqvol::Image image = renderOf(left, camera);
  CHECK(image == renderOf(right, camera));
  // The same numbers read right-handed are another picture: the voxels in their file order.
  CHECK(domainValues(same) == asFloats(values));
  CHECK_FALSE(domainValues(left) == domainValues(same));

  // left-anterior-superior: the first coordinate is negated (L becomes R: the numbers are RAS).
  writeText(dir / "las.nrrd", attachedHeader("left-anterior-superior", "(1,2,3)") + shortBytes(values));
  writeText(dir / "ras.nrrd",
            attachedHeader("right-anterior-superior", "(" + std::to_string(-1 - (d.x - 1)) + ",2,3)") +
                shortBytes(flippedAlong(values, d, 0)));
  const Volume las = nyqvol::loadVolume(dir / "las.nrrd");
  const Volume ras = nyqvol::loadVolume(dir / "ras.nrrd");
  CHECK(domainValues(las) == domainValues(ras));
  CHECK(las.origin() == ras.origin());
  CHECK(las.spacing() == ras.spacing());
}

TEST_CASE("a gzip NRRD cut short, without its trailer or with a wrong checksum is refused", "[nrrd]") {
  const fs::path dir = freshFolder("nrrd_io", "gzip-trailer");
  const glm::ivec3 d(5, 4, 3);
  saveWithTeem(dir / "whole.nrrd", asymmetricShorts(d), d, nrrdEncodingGzip);
  const std::string whole = slurp(dir / "whole.nrrd");
  CHECK(domainValues(nyqvol::loadVolume(dir / "whole.nrrd")) == asFloats(asymmetricShorts(d)));
  // ISIZE gone (Teem's reader took that for a whole stream), the whole trailer gone.
  writeText(dir / "half.nrrd", whole.substr(0, whole.size() - 4));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "half.nrrd"),
                      Contains("half.nrrd") && Contains("truncated gzip stream (no trailer)"));
  writeText(dir / "untrailed.nrrd", whole.substr(0, whole.size() - 8));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "untrailed.nrrd"),
                      Contains("untrailed.nrrd") && Contains("truncated gzip stream (no trailer)"));
  std::string badCrc = whole;
  badCrc[badCrc.size() - 8] = char(badCrc[badCrc.size() - 8] ^ 0x55);
  writeText(dir / "crc.nrrd", badCrc);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "crc.nrrd"), Contains("crc.nrrd") && Contains("corrupt gzip stream"));
}

TEST_CASE("a multi-file NRRD (a %d pattern or LIST) reads every data file, checked, and reports each as an input",
          "[nrrd]") {
  const fs::path dir = freshFolder("nrrd_io", "multi-file");
  const glm::ivec3 d(5, 4, 3);
  const auto values = asymmetricShorts(d);
  const std::string all = shortBytes(values);
  const std::size_t slice = all.size() / 3;
  fs::create_directories(dir / "parts");
  for (int k = 0; k < 3; ++k) writeText(dir / "parts" / ("q." + std::to_string(k + 1)), all.substr(k * slice, slice));
  const std::string head = "NRRD0004\ntype: short\ndimension: 3\nsizes: 5 4 3\nendian: little\nencoding: raw\n";
  writeText(dir / "pattern.nhdr", head + "data file: parts/q.%d 1 3 1\n");
  writeText(dir / "list.nhdr", head + "data file: LIST 2\nparts/q.1\nparts/q.2\nparts/q.3\n");
  for (const char* name : {"pattern.nhdr", "list.nhdr"}) {
    INFO(name);
    const Volume v = nyqvol::loadVolume(dir / name);
    CHECK(domainValues(v) == asFloats(values));
    const std::vector<fs::path> inputs = v.inputFiles();
    for (int k = 1; k <= 3; ++k)
      CHECK(std::any_of(inputs.begin(), inputs.end(), [&](const fs::path& f) {
        return fs::equivalent(f, dir / "parts" / ("q." + std::to_string(k)));
      }));
    // Never mapped: a mapped volume reads one file.
    LoadOptions map;
    map.map = nyqvol::MapMode::Always;
    CHECK_FALSE(nyqvol::loadVolume(dir / name, map).mapped());
  }
  // Each file is checked as a single data file is.
  writeText(dir / "missing.nhdr", head + "data file: parts/q.%d 1 4 1\n");
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "missing.nhdr"), Contains("missing.nhdr") && Contains("no such file"));
  writeText(dir / "parts" / "short.nhdr", head + "data file: LIST\nq.1\nq.2\n../outside.raw\n");
  writeText(dir / "outside.raw", all.substr(0, slice));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "parts" / "short.nhdr"), Contains("outside the header's folder"));
  writeText(dir / "parts" / "q.9", all.substr(0, slice - 2));
  writeText(dir / "cut.nhdr", head + "data file: LIST\nparts/q.1\nparts/q.2\nparts/q.9\n");
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "cut.nhdr"), Contains("q.9") && Contains("truncated"));
  writeText(
      dir / "uneven.nhdr", head + "data file: LIST\n" + [] {
        std::string seven;
        for (int n = 0; n < 7; ++n) seven += "parts/q.1\n";
        return seven;
      }());  // 120 bytes cannot be 7 equal shares
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "uneven.nhdr"), Contains("uneven.nhdr") && Contains("evenly"));
  // The format is expanded by nyqvol, never handed to printf.
  writeText(dir / "format.nhdr", head + "data file: parts/q.%s 1 3 1\n");
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "format.nhdr"), Contains("format.nhdr") && Contains("%d"));
  writeText(dir / "step.nhdr", head + "data file: parts/q.%d 1 3 -1\n");
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "step.nhdr"), Contains("step.nhdr") && Contains("step"));
  writeText(dir / "empty.nhdr", head + "data file: LIST\n");
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "empty.nhdr"), Contains("empty.nhdr") && Contains("names no files"));
}
