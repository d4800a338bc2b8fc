// Writes the seed corpus (fuzz/corpus/<target>/) from small crops of the bundled data sets, so
// every seed is a valid input a few hundred bytes long. Run: make_seeds DATA_DIR CORPUS_DIR.
#include <nyqvol/core/io.h>
#include <nyqvol/data/vdb_grid.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/theory/transfer_function.h>

#include "support/tiff_bytes.h"

#include <openvdb/openvdb.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

using namespace nyqvol;
namespace fs = std::filesystem;

namespace {

/// The dims-sized box of `volume` starting at `start` (index space), as a dense volume.
Volume crop(const Volume& volume, glm::ivec3 start, glm::ivec3 dims) {
  const openvdb::FloatGrid& grid = volume.data().tree();
  auto acc = grid.getConstAccessor();
  std::vector<float> values;
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i) {
        const glm::ivec3 c = volume.indexMin() + start + glm::ivec3(i, j, k);
        values.push_back(acc.getValue(openvdb::Coord(c.x, c.y, c.z)));
      }
  return makeDenseVolume(dims, values, volume.name(), volume.spacing());
}

void writeBytes(const fs::path& path, const std::string& bytes) { std::ofstream(path, std::ios::binary) << bytes; }

using test::tiffBytes;
using test::TiffPage;

/// The z-th slice of a small volume as a TIFF page of `bits` (values clamped to the depth).
TiffPage tiffSlice(const Volume& volume, int z, int bits) {
  const glm::ivec3 d = volume.dims();
  const openvdb::FloatGrid& grid = volume.data().tree();
  auto acc = grid.getConstAccessor();
  TiffPage p;
  p.w = d.x;
  p.h = d.y;
  p.bits = bits;
  p.orientation = 1;  // the tag written, top-left
  const double max = double((std::uint64_t(1) << bits) - 1);
  for (int j = 0; j < d.y; ++j)
    for (int i = 0; i < d.x; ++i) {
      const glm::ivec3 c = volume.indexMin() + glm::ivec3(i, j, z);
      const double v = std::clamp(double(acc.getValue(openvdb::Coord(c.x, c.y, c.z))), 0.0, max);
      p.samples.push_back(std::uint32_t(v));
    }
  return p;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: make_seeds DATA_DIR CORPUS_DIR\n");
    return 2;
  }
  const fs::path data = argv[1], corpus = argv[2];
  for (const char* t :
       {"fuzz_raw", "fuzz_nrrd", "fuzz_vdb", "fuzz_tf_json", "fuzz_tf2d_json", "fuzz_camera_json", "fuzz_tiff"})
    fs::create_directories(corpus / t);

  // raw: a 4-byte prefix (type, dims - 1 mod 16) then the voxels.
  const Volume nucleon = loadVolume(data / "nucleon_41x41x41_uint8.raw");
  const fs::path tmp = corpus / "tmp.raw";
  writeRaw(crop(nucleon, {18, 18, 18}, {4, 4, 4}), tmp, ScalarType::UInt8);
  writeBytes(corpus / "fuzz_raw" / "nucleon_4x4x4_uint8", std::string("\x00\x03\x03\x03", 4) + readFile(tmp));
  const Volume headsq = loadVolume(data / "headsq.nhdr");
  writeRaw(crop(headsq, {30, 30, 40}, {3, 3, 2}), tmp, ScalarType::Int16);
  writeBytes(corpus / "fuzz_raw" / "headsq_3x3x2_int16", std::string("\x03\x02\x02\x01", 4) + readFile(tmp));
  writeRaw(crop(headsq, {30, 30, 40}, {2, 2, 2}), tmp, ScalarType::Float32);
  writeBytes(corpus / "fuzz_raw" / "headsq_2x2x2_float32", std::string("\x06\x01\x01\x01", 4) + readFile(tmp));
  fs::remove(tmp);

  // NRRD: attached headers, raw and gzip; a detached header with its data file after 0xFF 0xFE.
  writeNrrd(crop(headsq, {30, 30, 40}, {4, 4, 3}), corpus / "fuzz_nrrd" / "headsq_raw.nrrd", false);
  writeNrrd(crop(headsq, {30, 30, 40}, {4, 4, 3}), corpus / "fuzz_nrrd" / "headsq_gzip.nrrd", true);
  std::string detached =
      "NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nendian: big\nencoding: raw\n"
      "spacings: 3.2 3.2 1.5\ndata file: data.raw\n";
  detached += std::string("\xFF\xFE", 2);
  detached += std::string(16, '\x01');
  writeBytes(corpus / "fuzz_nrrd" / "detached", detached);

  // TIFF: 8-bit pages; a 1-bit min-is-white mask turned by its Orientation; a 12-bit ImageJ
  // hyperstack of 2 channels x 2 slices, with a trailing odd byte (the fuzzer then asks for
  // channel 1; the other seeds end in their last IFD's zero link and load without a channel).
  const Volume nucleonCrop = crop(nucleon, {18, 18, 18}, {4, 4, 3});
  std::vector<TiffPage> pages;
  for (int z = 0; z < 3; ++z) pages.push_back(tiffSlice(nucleonCrop, z, 8));
  writeBytes(corpus / "fuzz_tiff" / "nucleon_4x4x3_uint8.tif", tiffBytes(pages));
  TiffPage mask;
  mask.w = 9;
  mask.h = 3;
  mask.bits = 1;
  mask.photometric = 0;
  mask.orientation = 6;
  for (int n = 0; n < mask.w * mask.h; ++n) mask.samples.push_back(std::uint32_t(n % 3 == 0));
  writeBytes(corpus / "fuzz_tiff" / "mask_1bit_miniswhite.tif", tiffBytes({mask, mask}));
  const Volume headsqCrop = crop(headsq, {30, 30, 40}, {3, 3, 4});
  pages.clear();
  for (int z = 0; z < 4; ++z) pages.push_back(tiffSlice(headsqCrop, z, 12));
  pages[0].description = "ImageJ=1.54f\nimages=4\nchannels=2\nslices=2\nhyperstack=true\nmode=grayscale\n";
  writeBytes(corpus / "fuzz_tiff" / "hyperstack_12bit.tif", tiffBytes(pages) + "\x01");

  // .vdb: a small crop of the cloud, sparse (zeros inactive).
  const Volume cloud = loadVolume(data / "wdas_cloud_sixteenth.vdb");
  writeVdb(crop(cloud, {60, 40, 70}, {6, 6, 6}), corpus / "fuzz_vdb" / "cloud_6x6x6.vdb");

  // JSON: the presets as they are, and cameras in both projections.
  for (const auto& e : fs::directory_iterator(data / "tf"))
    if (e.path().extension() == ".json")
      fs::copy_file(
          e.path(),
          corpus / (e.path().stem().string().find("_2d") == std::string::npos ? "fuzz_tf_json" : "fuzz_tf2d_json") /
              e.path().filename(),
          fs::copy_options::overwrite_existing);
  writeBytes(corpus / "fuzz_camera_json" / "orbit_perspective.json",
             Camera::orbit({0, 0, 0}, {102, 93, 160}, 90, 10, 1.0, Projection::Perspective, 30, {0, 0, 1}).toJson());
  writeBytes(corpus / "fuzz_camera_json" / "orbit_orthographic.json",
             Camera::orbit({0, 0, 0}, {63, 63, 63}, 30, 20, 1.5, Projection::Orthographic).toJson());
  writeBytes(corpus / "fuzz_camera_json" / "conventions.json",
             R"({ "projection": "orthographic", "eye": [1,2,3], "target": [1,2,10], "up": [0,1,0], "height": 200 })");
  return 0;
}
