// The heavy libraries (OpenImageIO and its codecs, GDCM, Teem, libnifti2) are loaded only when a
// file needs them, through libnyqvol's plugins (src/plugins/plugin_api.h). This program links
// the shared libnyqvol and none of those libraries, so whatever of them it maps, libnyqvol opened.
#include "support/cli_run.h"
#include "support/files.h"

#include <nyqvol/core/image.h>
#include <nyqvol/core/io.h>
#include <nyqvol/data/dicom.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/output/image_io.h>

#include <catch2/catch.hpp>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

using namespace nyqvol;
using namespace nyqvol::test;
namespace fs = std::filesystem;

namespace {

/// The libraries only plugins may bring in, as their file names start.
const std::vector<std::string> kHeavy = {"libOpenImageIO", "libgdcm", "libteem", "libnifti", "libnyqvol_"};

/// The file names of every shared object this process has mapped.
std::vector<std::string> mappedLibraries() {
  std::ifstream maps("/proc/self/maps");
  std::vector<std::string> names;
  std::string line;
  while (std::getline(maps, line)) {
    const auto slash = line.rfind('/');
    if (slash != std::string::npos && line.find(".so", slash) != std::string::npos)
      names.push_back(line.substr(slash + 1));
  }
  return names;
}

/// The mapped libraries whose names start with prefix.
std::vector<std::string> mappedStartingWith(const std::string& prefix) {
  std::vector<std::string> found;
  for (const std::string& name : mappedLibraries())
    if (name.rfind(prefix, 0) == 0) found.push_back(name);
  return found;
}

/// What the dynamic loader loads for a program before it runs (LD_TRACE_LOADED_OBJECTS: ldd's
/// list, dependencies of dependencies included).
std::string loadedAtStart(const std::string& program) {
  const std::string cmd = "LD_TRACE_LOADED_OBJECTS=1 '" + program + "' 2>&1";
  std::string text;
  if (FILE* p = popen(cmd.c_str(), "r")) {
    char buffer[4096];
    for (std::size_t n; (n = std::fread(buffer, 1, sizeof buffer, p)) > 0;) text.append(buffer, n);
    pclose(p);
  }
  return text;
}

/// A 4x4x4 uint8 raw volume with a bright centre (named for the hipip preset).
fs::path writeRawVolume(const fs::path& dir) {
  const fs::path path = dir / "hipip_4x4x4_uint8.raw";
  std::string bytes(64, '\0');
  bytes[21] = bytes[22] = bytes[25] = bytes[26] = char(200);
  writeText(path, bytes);
  return path;
}

/// Points the plugin search at folder for the lifetime of the object.
struct PluginFolder {
  explicit PluginFolder(const fs::path& folder) { setenv("NYQVOL_PLUGIN_DIR", folder.c_str(), 1); }
  ~PluginFolder() { unsetenv("NYQVOL_PLUGIN_DIR"); }
  PluginFolder(const PluginFolder&) = delete;
  PluginFolder& operator=(const PluginFolder&) = delete;
};

}  // namespace

TEST_CASE("the nyqvol program and libnyqvol start without OpenImageIO GDCM Teem or libnifti", "[plugins]") {
  const std::string loaded = loadedAtStart(NYQVOL_CLI_PATH);
  INFO(loaded);
  REQUIRE(loaded.find("libnyqvol.so") != std::string::npos);  // the list is the program's
  REQUIRE(loaded.find("libopenvdb") != std::string::npos);
  for (const std::string& heavy : kHeavy) CHECK(loaded.find(heavy) == std::string::npos);
  // And this test program, which links libnyqvol alone, has none of them mapped.
  for (const std::string& heavy : kHeavy) CHECK(mappedStartingWith(heavy).empty());
}

TEST_CASE("a raw volume read and a png and an exr written load no plugin until a tiff is read", "[plugins]") {
  const fs::path dir = freshFolder("plugin_test", "lazy");
  const Volume volume = loadVolume(writeRawVolume(dir));
  CHECK(volume.dims() == glm::ivec3(4));
  Image image(3, 2);
  image.at(1, 0) = glm::vec4(0.25f, 0.5f, 0.75f, 1.0f);
  writeImage(image, dir / "a.png");
  writeImage(image, dir / "a.exr");
  CHECK(fs::file_size(dir / "a.png") > 0);
  CHECK(fs::file_size(dir / "a.exr") > 0);
  for (const std::string& heavy : kHeavy) CHECK(mappedStartingWith(heavy).empty());

  // Reading an image opens libnyqvol_oiio.so, which brings OpenImageIO with it.
  CHECK(readImage(dir / "a.exr") == image);
  CHECK(mappedStartingWith("libnyqvol_oiio.so").size() >= 1);
  CHECK(!mappedStartingWith("libOpenImageIO").empty());
  CHECK(mappedStartingWith("libnyqvol_dicom.so").empty());  // (Debian's OpenImageIO links GDCM itself)
}

TEST_CASE("a missing plugin is one input error naming the format and the plugin file", "[plugins]") {
  // NIfTI, DICOM and NRRD only: no other case of this program opens their plugins, and an opened
  // plugin stays open (the missing image plugin is the program's case below).
  const fs::path dir = freshFolder("plugin_test", "missing");
  const fs::path empty = dir / "no-plugins";
  fs::create_directories(empty);
  const fs::path nifti = dir / "brain.nii";
  writeText(nifti, std::string(400, '\0'));
  writeText(dir / "scan.dcm", std::string(132, '\0'));
  // Every NRRD is read by Teem's reader, a plain raw one as an ascii-encoded one.
  const fs::path plain = dir / "plain.nrrd";
  writeText(plain, "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n\n\x07");
  const fs::path nrrd = dir / "ascii.nrrd";
  writeText(nrrd, "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 1 1 1\nencoding: ascii\n\n7\n");
  {
    const PluginFolder folder(empty);
    REQUIRE_THROWS_WITH(
        loadVolume(nifti),
        Catch::StartsWith("reading '" + nifti.string() + "': NIfTI support (libnyqvol_nifti.so) is not installed: " +
                          (empty / "libnyqvol_nifti.so").string() + ": cannot open shared object file"));
    REQUIRE_THROWS_WITH(loadVolume(dir / "scan.dcm"),
                        Catch::Contains("DICOM support (libnyqvol_dicom.so) is not installed"));
    REQUIRE_THROWS_WITH(listDicomSeries(dir), Catch::Contains("DICOM support (libnyqvol_dicom.so) is not installed"));
    REQUIRE_THROWS_WITH(loadVolume(plain), Catch::StartsWith("reading '" + plain.string() +
                                                             "': NRRD support (libnyqvol_nrrd.so) is not installed: " +
                                                             (empty / "libnyqvol_nrrd.so").string()));
    // A file that is no plugin is refused as well, with the loader's reason.
    writeText(empty / "libnyqvol_nrrd.so", "not a shared object");
    REQUIRE_THROWS_WITH(loadVolume(nrrd), Catch::StartsWith("reading '" + nrrd.string() +
                                                            "': NRRD support (libnyqvol_nrrd.so) is not installed: " +
                                                            (empty / "libnyqvol_nrrd.so").string()));
  }
  // A failed open is not remembered: with libnyqvol's own folder searched again, the file loads.
  CHECK(mappedStartingWith("libnyqvol_nrrd.so").empty());
  CHECK(loadVolume(nrrd).dims() == glm::ivec3(1, 1, 1));
  CHECK(mappedStartingWith("libnyqvol_nrrd.so").size() >= 1);
  CHECK(!mappedStartingWith("libteem").empty());
  const Volume plainVolume = loadVolume(plain);
  CHECK(plainVolume.dims() == glm::ivec3(1, 1, 1));
  CHECK(plainVolume.maxValue() == 7.0f);
}

TEST_CASE("the nyqvol program refuses a file whose plugin is missing with exit status 2 and one line", "[plugins]") {
  const fs::path dir = freshFolder("plugin_test", "cli");
  const fs::path empty = dir / "no-plugins";
  fs::create_directories(empty);
  const std::string prefix = "NYQVOL_PLUGIN_DIR='" + empty.string() + "'";
  writeText(dir / "brain.nii", std::string(400, '\0'));
  requireRefused(runCli("info '" + (dir / "brain.nii").string() + "'", dir, prefix),
                 "NIfTI support (libnyqvol_nifti.so) is not installed: " + (empty / "libnyqvol_nifti.so").string());
  // A .jpg needs OpenImageIO: the render is refused when it writes, and nothing is left behind.
  const fs::path jpg = dir / "out.jpg";
  requireRefused(runCli("render '" + writeRawVolume(dir).string() + "' --size 4x4 --quiet --out '" + jpg.string() + "'",
                        dir, prefix),
                 "writing '" + jpg.string() + "': JPEG image support (libnyqvol_oiio.so) is not installed");
  CHECK_FALSE(fs::exists(jpg));
}
