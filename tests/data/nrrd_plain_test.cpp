// The plain NRRD reader (src/data/nrrd_map.cpp), which reads and maps the common NRRD without
// Teem, against Teem's reader (nrrd_io.cpp, the libnyqvol_nrrd.so plugin, built in here): the
// same volume for every plain header, mapped and in memory, and nothing for any other header.
#include "data/format_names.h"
#include "plugins/plugin_api.h"
#include "support/files.h"

#include <nyqvol/data/volume.h>

#include <catch2/catch.hpp>

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

using namespace nyqvol;
using namespace nyqvol::test;
namespace fs = std::filesystem;

namespace {

LoadOptions mapMode(MapMode mode) {
  LoadOptions o;
  o.map = mode;
  return o;
}

/// 4x3x2 voxels of type, little endian, value 10 * index + 1 (0 for the first).
std::string voxelBytes(int bytesPerVoxel, bool isFloat) {
  std::string bytes;
  for (int i = 0; i < 24; ++i) {
    const float f = i == 0 ? 0.0f : float(10 * i + 1);
    std::uint32_t bits = 0;
    if (isFloat)
      std::memcpy(&bits, &f, 4);
    else
      bits = std::uint32_t(i == 0 ? 0 : (10 * i + 1));
    for (int b = 0; b < bytesPerVoxel; ++b) bytes += char((bits >> (8 * b)) & 255);
  }
  return bytes;
}

/// The float voxels of a volume, through writeRaw.
std::string floatVoxels(const Volume& v, const fs::path& dir) {
  const fs::path raw = dir / "voxels.raw";
  writeRaw(v, raw, ScalarType::Float32);
  return slurp(raw);
}

/// Both readers agree on everything a volume says of its file.
void requireSameVolume(const fs::path& file, const LoadOptions& options, const fs::path& dir) {
  INFO(file.string() << ": " << slurp(file).substr(0, 400));
  const std::optional<Volume> plain = readers::loadPlainNrrd(file, options);
  REQUIRE(plain.has_value());
  const Volume teem = nyqvolNrrdPlugin()->load(file, options);
  CHECK(plain->dims() == teem.dims());
  CHECK(plain->indexToWorld() == teem.indexToWorld());
  CHECK(plain->mapped() == teem.mapped());
  CHECK(plain->sourcePath() == teem.sourcePath());
  CHECK(plain->dataFilePath() == teem.dataFilePath());
  CHECK(plain->inputFiles() == teem.inputFiles());
  CHECK(plain->loadNote() == teem.loadNote());
  CHECK(plain->minValue() == teem.minValue());
  CHECK(plain->maxValue() == teem.maxValue());
  CHECK(plain->activeVoxelCount() == teem.activeVoxelCount());
  CHECK(floatVoxels(*plain, dir) == floatVoxels(teem, dir));
}

const std::string kSizes = "dimension: 3\nsizes: 4 3 2\n";

}  // namespace

TEST_CASE("plain nrrd files read without teem are the volumes teem reads", "[nrrd][plain]") {
  const fs::path dir = freshFolder("nrrd_plain", "same");
  struct Case {
    std::string name, header;
    int bytes;
    bool isFloat;
  };
  const std::vector<Case> cases = {
      {"spacings.nrrd", "type: uchar\n" + kSizes + "spacings: 3.2 3.2 1.5\nencoding: raw\n", 1, false},
      {"written.nrrd",
       "# a comment\ntype: float\n" + kSizes +
           "space dimension: 3\nspace directions: (2,0,0) (0,0.5,0) (0,0,1.25)\nspace origin: (-1,2.5,3)\n"
           "kinds: domain domain domain\nendian: little\nencoding: raw\n",
       4, false},
      {"las.nrrd",
       "type: int16\n" + kSizes +
           "space: left-anterior-superior\nspace directions: (-2, 0, 0) (0,1,0) (0,0,1)\nspace origin: "
           "(10,20,30)\nendian: little\nencoding: raw\nkey:=value\n",
       2, false},
      {"left.nrrd",
       "type: ushort\n" + kSizes +
           "space: 3D-left-handed\nspace directions: (1,0,0) (0,1,0) (0,0,-3)\nspace origin: (1,2,3)\nendian: "
           "little\nencoding: raw\n",
       2, false},
      {"origin-only.nrrd", "type: int8\n" + kSizes + "space origin: (4,5,6)\nencoding: raw\n", 1, false},
      {"skip.nrrd", "type: float\n" + kSizes + "endian: little\nbyte skip: 4\nencoding: raw\n", 4, true},
  };
  for (const Case& c : cases) {
    std::string payload = voxelBytes(c.bytes, c.isFloat);
    if (c.name == "skip.nrrd") payload = "junk" + payload;
    writeText(dir / c.name, "NRRD0004\n" + c.header + "\n" + payload);
    for (MapMode mode : {MapMode::Always, MapMode::Never}) requireSameVolume(dir / c.name, mapMode(mode), dir);
  }
  // A detached header, its data at the end of a file (byte skip -1), and the bundled one.
  writeText(dir / "data.bin", "header bytes" + voxelBytes(2, false));
  writeText(dir / "detached.nhdr",
            "NRRD0005\ntype: short\n" + kSizes + "endian: little\nbyte skip: -1\nencoding: raw\ndata file: data.bin\n");
  LoadOptions placed = mapMode(MapMode::Always);
  placed.spacing = glm::dvec3(0.5, 1.0, 2.0);
  placed.origin = glm::dvec3(7.0, 8.0, 9.0);
  for (const LoadOptions& o : {mapMode(MapMode::Always), mapMode(MapMode::Never), placed}) {
    requireSameVolume(dir / "detached.nhdr", o, dir);
    requireSameVolume(dataFile("headsq.nhdr"), o, dir);
  }
}

TEST_CASE("nrrd files that are not plain are left to teem", "[nrrd][plain]") {
  const fs::path dir = freshFolder("nrrd_plain", "other");
  const std::string bytes = voxelBytes(1, false);
  const std::vector<std::string> headers = {
      "type: uchar\n" + kSizes + "encoding: gzip\n",                                             // compressed
      "type: uchar\n" + kSizes + "encoding: raw\nline skip: 1\n",                                // line skip
      "type: uchar\n" + kSizes + "encoding: raw\nunits: mm mm mm\n",                             // another field
      "type: uchar\n" + kSizes + "encoding: raw\nencoding: raw\n",                               // a field twice
      "type: uchar\n" + kSizes + "space directions: (-1,0,0) (0,1,0) (0,0,1)\nencoding: raw\n",  // mirrored
      "type: uchar\n" + kSizes + "space: RAS\nspacings: 1 1 1\nencoding: raw\n",                 // spacings in a space
      "type: uchar\n" + kSizes + "kinds: domain domain RGB-color\nencoding: raw\n",
      "type: short\n" + kSizes + "encoding: raw\n",  // no endian
      "type: int\n" + kSizes + "endian: little\nencoding: raw\n",
      "type: uchar\ndimension: 3\nsizes: 4 3 3\nencoding: raw\n",  // too few bytes
  };
  for (std::size_t i = 0; i < headers.size(); ++i) {
    const fs::path file = dir / ("h" + std::to_string(i) + ".nrrd");
    writeText(file, "NRRD0004\n" + headers[i] + "\n" + bytes);
    INFO(headers[i]);
    CHECK_FALSE(readers::loadPlainNrrd(file, mapMode(MapMode::Always)).has_value());
  }
  writeText(dir / "crlf.nrrd", "NRRD0004\r\ntype: uchar\r\n" + kSizes + "encoding: raw\r\n\r\n" + bytes);
  CHECK_FALSE(readers::loadPlainNrrd(dir / "crlf.nrrd", {}).has_value());
  writeText(dir / "old.nrrd", "NRRD0001\ntype: uchar\n" + kSizes + "encoding: raw\n\n" + bytes);
  CHECK_FALSE(readers::loadPlainNrrd(dir / "old.nrrd", {}).has_value());
  CHECK_FALSE(readers::loadPlainNrrd(dir / "missing.nrrd", {}).has_value());
}
