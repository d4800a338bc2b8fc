// Issue 12, the input side: hostile-user cases run against the nyqvol program.
#include "support/cli_run.h"

#include <catch2/catch.hpp>

using namespace nyqvol::test;

#include <nyqvol/core/io.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/transfer_function.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <sys/stat.h>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using nyqvol::InputError;

namespace {

const std::string kCloud = dataFile("wdas_cloud_sixteenth.vdb");
const std::string kCloudTf = dataFile("tf/wdas_cloud.json");

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

/// A render of `volume` into dir/out.png that is quick on any of the bundled volumes.
std::string quickRender(const fs::path& volume, const fs::path& dir, const std::string& extra = "") {
  return "render " + q(volume) + " --tf " + q(kCloudTf) + " --size 8x8 --quiet --out " + q(dir / "out.png") + " " +
         extra;
}

/// A bad input: exit 2 naming `mention`, and no output file next to the inputs.
void requireRefusedRender(const fs::path& volume, const fs::path& dir, const std::string& mention,
                          const std::string& extra = "") {
  const CliRun r = runCli(quickRender(volume, dir, extra), dir, "timeout 60");
  requireRefused(r, mention);
  CHECK(!fs::exists(dir / "out.png"));
}

std::string bytesOf(const std::vector<double>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(double));
}

const std::string kNrrdHead = "NRRD0004\ntype: uchar\ndimension: 3\nencoding: raw\n";

/// A uchar NRRD with attached data: `fields` are extra header lines.
std::string ucharNrrd(const std::string& sizes, const std::string& fields, const std::string& data) {
  return kNrrdHead + "sizes: " + sizes + "\n" + fields + "\n" + data;
}

/// An asymmetric 5x4x3 field: every voxel holds a different value, so a mirrored axis shows.
std::vector<float> asymmetricField(glm::ivec3 d) {
  std::vector<float> v;
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i) v.push_back(float(1 + i + 7 * j + 31 * k));
  return v;
}

std::string asBytes(const std::vector<float>& v) {
  std::string s;
  for (float f : v) s += char(static_cast<unsigned char>(f));
  return s;
}

nyqvol::Image renderOf(const nyqvol::Volume& v, const nyqvol::Camera& camera) {
  const nyqvol::TransferFunction tf({{0.0, {0.2f, 0.4f, 0.9f}, 0.0}, {150.0, {1.0f, 0.8f, 0.3f}, 0.6}}, {0.0, 150.0},
                                    "ramp");
  nyqvol::RenderOptions options;
  options.step = nyqvol::UniformStep{0.25};
  options.execution.threads = 1;
  return nyqvol::RayCaster(v, tf).render(camera, 24, 20, options).image;
}

}  // namespace

TEST_CASE("special files are refused by name, also behind symlinks, and a FIFO never blocks", "[stress][cli]") {
  const fs::path dir = freshFolder("safety-input", "special-files");
  const fs::path fifo = dir / "pipe_4x4x4_uint8.raw";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  fs::create_symlink(fifo, dir / "pipe.nrrd");
  fs::create_symlink(fifo, dir / "pipe.json");
  fs::create_symlink("/dev/zero", dir / "zero.nrrd");
  fs::create_symlink("/dev/zero", dir / "zero_4x4x4_uint8.raw");
  fs::create_symlink("/dev/zero", dir / "zero.vdb");
  fs::create_symlink("/dev/zero", dir / "zero.json");

  // The library: by name, before reading, with the kind of file.
  REQUIRE_THROWS_AS(nyqvol::readFile(fifo), InputError);
  REQUIRE_THROWS_WITH(nyqvol::readFile(fifo), Contains(fifo.string()) && Contains("FIFO"));
  REQUIRE_THROWS_WITH(nyqvol::readFile(dir / "zero.json"), Contains("character device") && Contains("/dev/zero"));
  REQUIRE_THROWS_AS(nyqvol::InputFile("/dev/null"), InputError);
  for (const char* name : {"pipe.nrrd", "zero.nrrd", "zero_4x4x4_uint8.raw", "zero.vdb"}) {
    INFO(name);
    REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / name), InputError);
  }

  // The program: one line naming the file, exit 2, within the timeout (a blocked open would hang).
  requireRefusedRender(fifo, dir, "FIFO");
  requireRefusedRender(dir / "pipe.nrrd", dir, "pipe.nrrd");
  requireRefusedRender(dir / "zero.nrrd", dir, "character device");
  requireRefusedRender(dir / "zero_4x4x4_uint8.raw", dir, "character device");
  requireRefusedRender(dir / "zero.vdb", dir, "zero.vdb");
  // JSON inputs: the transfer function's resolver looks for a regular file (else a preset), the
  // camera is read by readFile.
  for (const char* json : {"pipe.json", "zero.json"}) {
    INFO(json);
    requireRefused(
        runCli("render " + q(kCloud) + " --tf " + q(dir / json) + " --size 8x8 --quiet --out " + q(dir / "out.png"),
               dir, "timeout 60"),
        json);
    requireRefused(runCli("render " + q(kCloud) + " --tf " + q(kCloudTf) + " --camera " + q(dir / json) +
                              " --size 8x8 --quiet --out " + q(dir / "out.png"),
                          dir, "timeout 60"),
                   json[0] == 'p' ? "FIFO" : "character device");
  }
  CHECK(!fs::exists(dir / "out.png"));

  // A detached header whose data file is a device: refused by the folder policy, and when data
  // outside the folder is allowed, as a device.
  writeText(dir / "dev.nhdr", kNrrdHead + "sizes: 4 4 4\ndata file: /dev/zero\n");
  requireRefusedRender(dir / "dev.nhdr", dir, "data file");
  requireRefusedRender(dir / "dev.nhdr", dir, "character device", "--allow-outside-data");
  nyqvol::LoadOptions outside;
  outside.allowDataOutsideHeaderFolder = true;
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "dev.nhdr", outside),
                      Contains("dev.nhdr") && Contains("data file") && Contains("character device"));
}

TEST_CASE("readFile refuses a file over its byte cap by its size, and text inputs are capped at 64 MiB",
          "[stress][cli]") {
  const fs::path dir = freshFolder("safety-input", "byte-cap");
  writeText(dir / "ten.txt", "0123456789");
  CHECK(nyqvol::readFile(dir / "ten.txt", 10) == "0123456789");
  REQUIRE_THROWS_AS(nyqvol::readFile(dir / "ten.txt", 9), InputError);
  REQUIRE_THROWS_WITH(nyqvol::readFile(dir / "ten.txt", 9), Contains("ten.txt") && Contains("too large"));

  // A sparse file one byte over the cap: refused by size, without reading 64 MiB.
  const fs::path big = dir / "big.json";
  writeText(big, "{");
  fs::resize_file(big, nyqvol::kMaxTextFileBytes + 1);
  REQUIRE_THROWS_WITH(nyqvol::readFile(big), Contains("big.json") && Contains("too large"));
  requireRefused(
      runCli("render " + q(kCloud) + " --tf " + q(big) + " --size 8x8 --quiet --out " + q(dir / "out.png"), dir),
      "too large");
  CHECK(!fs::exists(dir / "out.png"));

  // A NRRD is checked by its magic before anything more is read: a large file without it is
  // "not a NRRD file", not read whole.
  const fs::path notNrrd = dir / "huge.nrrd";
  writeText(notNrrd, "PK\x03\x04 not a header");
  fs::resize_file(notNrrd, std::uintmax_t(2) << 30);
  requireRefusedRender(notNrrd, dir, "not a NRRD file");
  fs::remove(notNrrd);
}

TEST_CASE("raw files are checked by size before reading", "[stress][cli]") {
  const fs::path dir = freshFolder("safety-input", "raw-size");
  writeText(dir / "short_4x4x4_uint8.raw", std::string(63, '\1'));
  writeText(dir / "long_4x4x4_uint8.raw", std::string(65, '\1'));
  requireRefusedRender(dir / "short_4x4x4_uint8.raw", dir, "truncated");
  requireRefusedRender(dir / "long_4x4x4_uint8.raw", dir, "too large");
}

TEST_CASE("a truncated .vdb is refused as truncated, never rendered as a partial grid", "[stress][cli]") {
  const fs::path dir = freshFolder("safety-input", "vdb-truncated");
  const std::string whole = slurp(kCloud);
  REQUIRE(whole.size() > 1000000);
  CHECK_NOTHROW(nyqvol::loadVolume(kCloud));
  for (const std::size_t keep : {std::size_t(50000), std::size_t(500000), std::size_t(1000000), whole.size() - 1}) {
    INFO("kept " << keep << " of " << whole.size() << " bytes");
    const fs::path cut = dir / ("cut_" + std::to_string(keep) + ".vdb");
    writeText(cut, whole.substr(0, keep));
    REQUIRE_THROWS_AS(nyqvol::loadVolume(cut), InputError);
    REQUIRE_THROWS_WITH(nyqvol::loadVolume(cut), Contains("'" + cut.string() + "': truncated"));
    requireRefusedRender(cut, dir, "truncated");
    requireRefused(runCli("info " + q(cut), dir), "truncated");
  }
}

TEST_CASE("a negative NRRD space direction mirrors its axis and renders as the explicitly flipped data", "[stress]") {
  const fs::path dir = freshFolder("safety-input", "nrrd-mirror");
  const glm::ivec3 d(5, 4, 3);
  const std::vector<float> field = asymmetricField(d);
  const std::string origin = "space origin: (10,-3,2)\n";
  writeText(dir / "mirrored.nrrd",
            ucharNrrd("5 4 3", "space directions: (-1,0,0) (0,1,0) (0,0,2)\n" + origin, asBytes(field)));
  const nyqvol::Volume mirrored = nyqvol::loadVolume(dir / "mirrored.nrrd");
  CHECK(mirrored.spacing() == glm::dvec3(1.0, 1.0, 2.0));

  // The same samples explicitly flipped along x, placed so that the file's voxel i sits at
  // x = 10 - i, as the header says.
  std::vector<float> flipped(field.size());
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i)
        flipped[std::size_t((k * d.y + j) * d.x + i)] = field[std::size_t((k * d.y + j) * d.x + (d.x - 1 - i))];
  const glm::dvec3 firstCorner(10.0 - (d.x - 1), -3.0, 2.0);
  const nyqvol::Volume explicitFlip = nyqvol::makeDenseVolume(d, flipped, "flipped", {1.0, 1.0, 2.0}, firstCorner);
  // The same box holding the samples unflipped: what dropping the sign would give.
  const nyqvol::Volume unflipped = nyqvol::makeDenseVolume(d, field, "unflipped", {1.0, 1.0, 2.0}, firstCorner);

  // Every file voxel is where the header puts it: world (10 - i, -3 + j, 2 + 2k) holds field(i, j, k).
  for (int i = 0; i < d.x; ++i) {
    const glm::dvec3 world(10.0 - i, -3.0 + 1.0, 2.0 + 2.0 * 2.0);
    const glm::dvec3 index = glm::dvec3(mirrored.worldToIndex() * glm::dvec4(world, 1.0));
    INFO("file voxel " << i);
    CHECK(index.x == Approx(double(d.x - 1 - i)).margin(1e-12));
    CHECK(index.y == Approx(1.0).margin(1e-12));
    CHECK(index.z == Approx(2.0).margin(1e-12));
  }

  // Rendered from an oblique orthographic camera, the mirrored file and the flipped data agree
  // bit for bit; the unflipped samples differ (the field is asymmetric, so the test can tell).
  const nyqvol::Camera camera = nyqvol::Camera::orthographic({-4.0, 3.0, -9.0}, {8.0, -1.5, 4.0}, {0.0, 1.0, 0.0}, 9.0);
  const nyqvol::Image a = renderOf(mirrored, camera);
  CHECK(a == renderOf(explicitFlip, camera));
  CHECK_FALSE(a == renderOf(unflipped, camera));

  // The program takes it too.
  CHECK(runCli("info " + q(dir / "mirrored.nrrd"), dir).status == 0);
}

TEST_CASE("rotated NRRD space directions and non-spatial kinds are refused by field name", "[stress][cli]") {
  const fs::path dir = freshFolder("safety-input", "nrrd-fields");
  const std::string data(5 * 4 * 3, '\3');
  writeText(dir / "rotated.nrrd",
            ucharNrrd("5 4 3", "space directions: (0.7071,0.7071,0) (-0.7071,0.7071,0) (0,0,1)\n", data));
  writeText(dir / "swapped.nrrd", ucharNrrd("5 4 3", "space directions: (0,1,0) (1,0,0) (0,0,1)\n", data));
  requireRefusedRender(dir / "rotated.nrrd", dir, "'space directions'");
  requireRefusedRender(dir / "swapped.nrrd", dir, "'space directions'");
  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / "rotated.nrrd"), InputError);

  writeText(dir / "rgb.nrrd", ucharNrrd("3 32 32", "kinds: RGB-color domain domain\n", std::string(3 * 32 * 32, '\7')));
  requireRefusedRender(dir / "rgb.nrrd", dir, "'kinds'");
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "rgb.nrrd"), Contains("rgb.nrrd") && Contains("RGB-color"));
  for (const char* kind : {"vector", "3-color", "list", "time", "covariant-vector", "scalar"}) {
    INFO(kind);
    const fs::path file = dir / "kind.nrrd";
    writeText(file, ucharNrrd("5 4 3", std::string("kinds: domain domain ") + kind + "\n", data));
    REQUIRE_THROWS_AS(nyqvol::loadVolume(file), InputError);
    REQUIRE_THROWS_WITH(nyqvol::loadVolume(file), Contains("'kinds'") && Contains(kind));
  }
  for (const char* kinds : {"domain domain domain", "space space space", "none domain ???"}) {
    INFO(kinds);
    const fs::path file = dir / "spatial.nrrd";
    writeText(file, ucharNrrd("5 4 3", std::string("kinds: ") + kinds + "\n", data));
    CHECK(nyqvol::loadVolume(file).dims() == glm::ivec3(5, 4, 3));
  }
  writeText(dir / "two_kinds.nrrd", ucharNrrd("5 4 3", "kinds: domain domain\n", data));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "two_kinds.nrrd"), Contains("'kinds'"));
}

TEST_CASE("a NRRD origin or spacing OpenVDB cannot represent is an input error naming the file", "[stress][cli]") {
  const fs::path dir = freshFolder("safety-input", "nrrd-placement");
  const std::string data(8, '\5');
  writeText(dir / "far.nrrd", ucharNrrd("2 2 2", "space origin: (1e16,0,0)\n", data));
  writeText(dir / "huge.nrrd", ucharNrrd("2 2 2", "spacings: 1e200 1e200 1e200\n", data));
  for (const char* name : {"far.nrrd", "huge.nrrd"}) {
    INFO(name);
    REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / name), InputError);
    const CliRun r = runCli("info " + q(dir / name), dir);
    requireRefused(r, name);
    CHECK(r.err.find("internal error") == std::string::npos);
  }
}

TEST_CASE("a detached header's data file must lie inside the header's folder unless allowed", "[stress][cli]") {
  const fs::path root = freshFolder("safety-input", "data-file-policy");
  const fs::path dir = root / "headers";
  fs::create_directories(dir / "sub");
  const std::string data(8, '\4');
  writeText(dir / "sub" / "inside.raw", data);
  writeText(root / "outside.raw", data);
  fs::create_symlink(root / "outside.raw", dir / "link_out.raw");
  const std::string head = kNrrdHead + "sizes: 2 2 2\ndata file: ";
  writeText(dir / "inside.nhdr", head + "sub/inside.raw\n");
  writeText(dir / "dotted.nhdr", head + "sub/../sub/inside.raw\n");
  writeText(dir / "escape.nhdr", head + "../outside.raw\n");
  writeText(dir / "absolute.nhdr", head + (root / "outside.raw").string() + "\n");
  writeText(dir / "symlink.nhdr", head + "link_out.raw\n");

  CHECK(nyqvol::loadVolume(dir / "inside.nhdr").dims() == glm::ivec3(2));
  CHECK(nyqvol::loadVolume(dir / "dotted.nhdr").dims() == glm::ivec3(2));
  CHECK(runCli("info " + q(dataFile("headsq.nhdr")), root).status == 0);
  nyqvol::LoadOptions allow;
  allow.allowDataOutsideHeaderFolder = true;
  for (const char* name : {"escape.nhdr", "absolute.nhdr", "symlink.nhdr"}) {
    INFO(name);
    REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / name), InputError);
    REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / name), Contains(name) && Contains("'data file"));
    requireRefused(runCli("info " + q(dir / name), root), "data file");
    CHECK(nyqvol::loadVolume(dir / name, allow).dims() == glm::ivec3(2));
    CHECK(runCli("info --allow-outside-data " + q(dir / name), root).status == 0);
  }
}

TEST_CASE("raw dims and type that contradict the file's name are refused naming both", "[stress][cli]") {
  const fs::path dir = freshFolder("safety-input", "raw-name");
  const fs::path file = dir / "cube_64x64x64_uint8.raw";
  writeText(file, std::string(64 * 64 * 64, '\2'));

  const CliRun dims = runCli("info " + q(file) + " --dims 32x32x256", dir);
  requireRefused(dims, "32x32x256");
  CHECK(dims.err.find("64x64x64") != std::string::npos);
  const CliRun type = runCli("info " + q(file) + " --type int8", dir);
  requireRefused(type, "int8");
  CHECK(type.err.find("uint8") != std::string::npos);
  CHECK(runCli("info " + q(file) + " --dims 64x64x64 --type uint8", dir).status == 0);

  nyqvol::LoadOptions contradict;
  contradict.rawDims = glm::ivec3(32, 32, 256);
  REQUIRE_THROWS_AS(nyqvol::loadVolume(file, contradict), std::invalid_argument);

  // Dims are whole numbers in int range: no rounding, no wrap-around.
  const fs::path plain = dir / "blob.bin";
  writeText(plain, std::string(64, '\2'));
  requireRefused(runCli("info " + q(plain) + " --dims 64.9x64x64 --type uint8", dir), "whole numbers");
  const CliRun wide = runCli("info " + q(plain) + " --dims 4294967296x1x1 --type uint8", dir);
  requireRefused(wide, "4294967296");
  CHECK(wide.err.find("-2147483648") == std::string::npos);
  requireRefused(runCli("info " + q(plain) + " --dims 0x4x4 --type uint8", dir), "--dims");
  CHECK(runCli("info " + q(plain) + " --dims 4x4x4 --type uint8", dir).status == 0);
}

TEST_CASE("a float64 voxel beyond the float range is refused naming the file, voxel and value", "[stress][cli]") {
  const fs::path dir = freshFolder("safety-input", "float64-range");
  std::vector<double> values(12, 1.5);
  values[1 + 3 * 1 + 6 * 1] = 1e300;  // voxel (1,1,1) of 3x2x2
  const fs::path raw = dir / "big_3x2x2_float64.raw";
  writeText(raw, bytesOf(values));
  const fs::path nrrd = dir / "big.nrrd";
  writeText(nrrd,
            "NRRD0004\ntype: double\ndimension: 3\nsizes: 3 2 2\nendian: little\nencoding: raw\n\n" + bytesOf(values));
  for (const fs::path& p : {raw, nrrd}) {
    INFO(p);
    REQUIRE_THROWS_AS(nyqvol::loadVolume(p), InputError);
    REQUIRE_THROWS_WITH(nyqvol::loadVolume(p), Contains(p.filename().string()) && Contains("(1,1,1)") &&
                                                   Contains("1e+300") && Contains("float range"));
    const CliRun r = runCli("info " + q(p), dir);
    requireRefused(r, "1e+300");
    CHECK(r.err.find(" is inf") == std::string::npos);
  }
  values[1 + 3 * 1 + 6 * 1] = -3.0e38;  // still a float
  writeText(raw, bytesOf(values));
  CHECK(nyqvol::loadVolume(raw).minValue() == Approx(-3.0e38).epsilon(1e-6));
}
