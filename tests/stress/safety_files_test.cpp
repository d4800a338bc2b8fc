// An input is all of its files: no output (--out, --stats, spectrum's pictures, a report folder)
// may replace any file a load read (both halves of a header/image pair, each slice of a TIFF
// stack or a DICOM series, a DICOMDIR's references), and the scene options the renderer cannot
// honour as given are refused rather than guessed at. Run against the nyqvol program.
#include "support/cli_run.h"

#include <catch2/catch.hpp>

#include <nifti1.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

using namespace nyqvol::test;
namespace fs = std::filesystem;

namespace {

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

fs::path scratch(const std::string& name) { return freshFolder("safety-files", name); }

/// A NIfTI-1 header/image pair x.hdr + x.img (int16, 8x8x8, a ramp), written byte by byte.
void writeNiftiPair(const fs::path& stem) {
  nifti_1_header h;
  std::memset(&h, 0, sizeof h);
  h.sizeof_hdr = 348;
  h.dim[0] = 3;
  h.dim[1] = h.dim[2] = h.dim[3] = 8;
  h.datatype = DT_INT16;
  h.bitpix = 16;
  h.pixdim[1] = h.pixdim[2] = h.pixdim[3] = 1.0f;
  h.vox_offset = 0.0f;
  std::memcpy(h.magic, "ni1", 4);
  std::ofstream(fs::path(stem.string() + ".hdr"), std::ios::binary).write(reinterpret_cast<const char*>(&h), sizeof h);
  std::vector<std::int16_t> voxels(8 * 8 * 8);
  for (std::size_t i = 0; i < voxels.size(); ++i) voxels[i] = std::int16_t(i % 200);
  std::ofstream(fs::path(stem.string() + ".img"), std::ios::binary)
      .write(reinterpret_cast<const char*>(voxels.data()), std::streamsize(voxels.size() * sizeof(std::int16_t)));
}

/// A folder of slice_<N>.tif files, 8x8 uint8 each.
void writeTiffStack(const fs::path& dir, int slices) {
  fs::create_directories(dir);
  for (int k = 0; k < slices; ++k) {
    const fs::path file = dir / ("slice_" + std::to_string(k) + ".tif");
    std::unique_ptr<OIIO::ImageOutput> out = OIIO::ImageOutput::create(file.string());
    REQUIRE(out);
    const OIIO::ImageSpec spec(8, 8, 1, OIIO::TypeDesc::UINT8);
    REQUIRE(out->open(file.string(), spec));
    std::vector<std::uint8_t> pixels(64);
    for (int i = 0; i < 64; ++i) pixels[std::size_t(i)] = std::uint8_t(i * 4 + k);
    REQUIRE(out->write_image(OIIO::TypeDesc::UINT8, pixels.data()));
    out->close();
  }
}

const fs::path kPydicom = "/usr/lib/python3/dist-packages/pydicom/data/test_files";

/// A copy of pydicom's DICOMDIR test tree (a DICOMDIR and the series it references), or empty
/// when python3-pydicom is absent (the caller skips, visibly).
fs::path copyOfDicomTree(const fs::path& dir) {
  if (!fs::is_directory(kPydicom / "dicomdirtests")) {
    WARN("skipped: " << kPydicom / "dicomdirtests"
                     << " is absent (install python3-pydicom)");
    return {};
  }
  fs::copy(kPydicom / "dicomdirtests", dir / "dicomdirtests", fs::copy_options::recursive);
  return dir / "dicomdirtests";
}

/// The first regular file under `dir` (sorted), for "a slice of the series".
fs::path firstFileIn(const fs::path& dir) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file()) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  REQUIRE(!files.empty());
  return files.front();
}

}  // namespace

TEST_CASE("no output replaces either half of a NIfTI header/image pair", "[stress][cli][files]") {
  const fs::path dir = scratch("pair");
  writeNiftiPair(dir / "x");
  const std::string hdr = slurp(dir / "x.hdr"), img = slurp(dir / "x.img");
  const std::string render = "render " + q(dir / "x.img") + " --tf hipip --size 8x8 --out " + q(dir / "x.png");
  requireRefused(runCli(render + " --stats " + q(dir / "x.hdr"), dir), "refusing to replace an input");
  const std::string fromHeader = "render " + q(dir / "x.hdr") + " --tf hipip --size 8x8 --out " + q(dir / "x.png");
  requireRefused(runCli(fromHeader + " --stats " + q(dir / "x.img"), dir), "refusing to replace an input");
  CHECK(slurp(dir / "x.hdr") == hdr);
  CHECK(slurp(dir / "x.img") == img);
  CHECK_FALSE(fs::exists(dir / "x.png"));
  // The pair still loads and renders where the outputs are elsewhere.
  const CliRun ok = runCli(render + " --stats " + q(dir / "x.json"), dir);
  INFO(ok.err);
  CHECK(ok.status == 0);
}

TEST_CASE("no output replaces a slice of a TIFF stack folder", "[stress][cli][files]") {
  const fs::path dir = scratch("tiff");
  writeTiffStack(dir / "stack", 4);
  const std::string slice1 = slurp(dir / "stack" / "slice_1.tif"), slice2 = slurp(dir / "stack" / "slice_2.tif");
  const std::string render = "render " + q(dir / "stack") + " --tf hipip --size 8x8";
  requireRefused(runCli(render + " --out " + q(dir / "stack" / "slice_2.tif"), dir), "refusing to replace an input");
  requireRefused(runCli(render + " --out " + q(dir / "x.png") + " --stats " + q(dir / "stack" / "slice_1.tif"), dir),
                 "refusing to replace an input");
  CHECK(slurp(dir / "stack" / "slice_1.tif") == slice1);
  CHECK(slurp(dir / "stack" / "slice_2.tif") == slice2);
  CHECK_FALSE(fs::exists(dir / "x.png"));
  // A report folder that holds the stack is refused too, even with --overwrite.
  requireRefused(runCli("compare " + q(dir / "stack") +
                            " --tf hipip --size 8x8 --steps 1 --quiet --overwrite --report " + q(dir / "stack"),
                        dir),
                 "stack");
  CHECK(slurp(dir / "stack" / "slice_2.tif") == slice2);
}

TEST_CASE("no output replaces a file of a DICOM series, named directly or through its DICOMDIR",
          "[stress][cli][files][dicom]") {
  const fs::path dir = scratch("dicom");
  const fs::path tree = copyOfDicomTree(dir);
  if (tree.empty()) return;
  const fs::path series = tree / "98892001" / "CT5N";
  const fs::path slice = firstFileIn(series);
  const std::string before = slurp(slice);
  requireRefused(runCli("render " + q(series) + " --size 8x8 --out " + q(dir / "x.png") + " --stats " + q(slice), dir),
                 "refusing to replace an input");
  CHECK(slurp(slice) == before);
  CHECK_FALSE(fs::exists(dir / "x.png"));
  // spectrum's SVG pictures likewise.
  requireRefused(
      runCli("spectrum --volume " + q(series) + " --ray 0,0,0,1,1,1 --tf ct_soft --spectra " + q(slice), dir),
      "refusing to replace an input");
  CHECK(slurp(slice) == before);

  // Through the DICOMDIR: the referenced slices and the DICOMDIR itself are inputs.
  const fs::path dicomdir = tree / "DICOMDIR";
  const std::string index = slurp(dicomdir);
  const std::string viaIndex = "render " + q(dicomdir) + " --size 8x8 --series " +
                               "1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.6 --out " + q(dir / "y.png");
  const CliRun listed = runCli("info --json " + q(dicomdir), dir);
  if (listed.status != 0 || listed.out.find("1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.6") == std::string::npos) {
    WARN("skipped the DICOMDIR half: its series list is not what this test expects: " << listed.out << listed.err);
    return;
  }
  requireRefused(runCli(viaIndex + " --stats " + q(slice), dir), "refusing to replace an input");
  requireRefused(runCli(viaIndex + " --stats " + q(dicomdir), dir), "refusing to replace an input");
  CHECK(slurp(slice) == before);
  CHECK(slurp(dicomdir) == index);
}

TEST_CASE("a volume one voxel thick is refused by render and compare, not rendered as an empty image",
          "[stress][cli]") {
  const fs::path dir = scratch("one-slice");
  std::string slice(64 * 64, '\0');
  for (std::size_t i = 0; i < slice.size(); ++i) slice[i] = char(i % 251);
  writeText(dir / "one_64x64x1_uint8.raw", slice);
  requireRefused(
      runCli("render " + q(dir / "one_64x64x1_uint8.raw") + " --tf hipip --size 8x8 --out " + q(dir / "one.png"), dir),
      "at least 2 voxels along each axis");
  CHECK_FALSE(fs::exists(dir / "one.png"));
  requireRefused(runCli("compare " + q(dir / "one_64x64x1_uint8.raw") + " --tf hipip --size 8x8 --quiet --report " +
                            q(dir / "report"),
                        dir),
                 "one along z");
  CHECK_FALSE(fs::exists(dir / "report"));
}

TEST_CASE("an inverted --clip-box, a 1e30 material and a key given twice are refused", "[stress][cli]") {
  const fs::path dir = scratch("scene");
  const std::string render =
      "render " + q(dataFile("hipip_64x64x64_uint8.raw")) + " --size 8x8 --out " + q(dir / "x.png") + " ";
  requireRefused(runCli(render + "--tf hipip --clip-box 40,0,0,10,64,64", dir), "low corner must not exceed");
  writeText(dir / "bright.json",
            R"({"points": [{"value": 0, "color": [1,1,1], "extinction": 0}, {"value": 255, "color": [1,1,1], )"
            R"("extinction": 1}], "shading": {"ambient": 1e30, "diffuse": 0.7, "specular": 0.2, "shininess": 24}})");
  requireRefused(runCli(render + "--tf " + q(dir / "bright.json"), dir), "ambient");
  writeText(dir / "twice.json", R"({"points": [{"value": 0, "color": [1,1,1], "extinction": 0, "extinction": 5}, )"
                                R"({"value": 255, "color": [1,1,1], "extinction": 1}]})");
  requireRefused(runCli(render + "--tf " + q(dir / "twice.json"), dir), "key 'extinction' appears twice");
  CHECK_FALSE(fs::exists(dir / "x.png"));
}

TEST_CASE("an output whose name is 249 bytes long is written, with its statistics", "[stress][cli]") {
  const fs::path dir = scratch("long-name");
  const std::string stem(245, 'n');
  const CliRun r = runCli("render " + q(dataFile("hipip_64x64x64_uint8.raw")) + " --tf hipip --size 8x8 --out " +
                              q(dir / (stem + ".png")) + " --stats " + q(dir / (stem + ".jsn")),
                          dir);
  INFO(r.err);
  CHECK(r.status == 0);
  CHECK(fs::exists(dir / (stem + ".png")));
  CHECK(fs::exists(dir / (stem + ".jsn")));
}

TEST_CASE("a folder of TIFF slices is a TIFF stack to info and to a render without --tf", "[stress][cli][files]") {
  const fs::path dir = scratch("tiff-folder");
  writeTiffStack(dir / "stack", 3);
  const CliRun info = runCli("info " + q(dir / "stack"), dir);
  INFO(info.err);
  CHECK(info.status == 0);
  CHECK(info.out.find("8 x 8 x 3") != std::string::npos);
  CHECK((info.out + info.err).find("DICOM") == std::string::npos);
  // Without --tf: the preset message, not a DICOM one.
  const CliRun r = runCli("render " + q(dir / "stack") + " --size 8x8 --out " + q(dir / "x.png"), dir);
  requireRefused(r, "no --tf given");
  CHECK(r.err.find("DICOM") == std::string::npos);
  // --channel is for ImageJ hyperstacks only.
  requireRefused(
      runCli("render " + q(dataFile("hipip_64x64x64_uint8.raw")) + " --channel 1 --size 8x8 --out " + q(dir / "x.png"),
             dir),
      "a channel applies to TIFF files");
  CHECK_FALSE(fs::exists(dir / "x.png"));
}

TEST_CASE("an empty file in a DICOM series folder is refused by name, and left out with --skip-bad-dicom",
          "[stress][cli][files][dicom]") {
  const fs::path dir = scratch("dicom-bad");
  const fs::path tree = copyOfDicomTree(dir);
  if (tree.empty()) return;
  const fs::path series = tree / "98892001" / "CT5N";
  writeText(series / "IM9999.dcm", "");
  const std::string render = "render " + q(series) + " --size 8x8 --out " + q(dir / "x.png");
  requireRefused(runCli(render, dir), "IM9999.dcm");
  CHECK_FALSE(fs::exists(dir / "x.png"));
  const CliRun skipped = runCli(render + " --skip-bad-dicom", dir);
  INFO(skipped.err);
  CHECK(skipped.status == 0);
  CHECK(fs::exists(dir / "x.png"));
  const CliRun info = runCli("info --skip-bad-dicom " + q(series), dir);
  CHECK(info.status == 0);
  CHECK(info.out.find("IM9999.dcm") != std::string::npos);
  requireRefused(runCli("info --skip-bad-dicom " + q(dataFile("hipip_64x64x64_uint8.raw")), dir),
                 "applies to DICOM inputs only");
}

TEST_CASE("a folder of neither DICOM nor TIFF files says what folders nyqvol reads", "[stress][cli][files]") {
  const fs::path dir = scratch("junk-folder");
  fs::create_directories(dir / "notes");
  writeText(dir / "notes" / "notes.txt", "not a volume");
  requireRefused(runCli("info " + q(dir / "notes"), dir), "a DICOM series or as a stack of numbered .tif files");
}
