// Writes the seed corpus (fuzz/corpus/<target>/) from small crops of the bundled data sets, so
// every seed is a valid input a few hundred bytes long. Run: make_seeds DATA_DIR CORPUS_DIR.
#include <nyqvol/render/camera.h>
#include <nyqvol/core/io.h>
#include <nyqvol/theory/transfer_function.h>
#include <nyqvol/data/vdb_grid.h>
#include <nyqvol/data/volume.h>

#include <openvdb/openvdb.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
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

void writeBytes(const fs::path& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: make_seeds DATA_DIR CORPUS_DIR\n");
    return 2;
  }
  const fs::path data = argv[1], corpus = argv[2];
  for (const char* t : {"fuzz_raw", "fuzz_nrrd", "fuzz_vdb", "fuzz_tf_json", "fuzz_tf2d_json", "fuzz_camera_json"})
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
  std::string detached = "NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nendian: big\nencoding: raw\n"
                         "spacings: 3.2 3.2 1.5\ndata file: data.raw\n";
  detached += std::string("\xFF\xFE", 2);
  detached += std::string(16, '\x01');
  writeBytes(corpus / "fuzz_nrrd" / "detached", detached);

  // .vdb: a small crop of the cloud, sparse (zeros inactive).
  const Volume cloud = loadVolume(data / "wdas_cloud_sixteenth.vdb");
  writeVdb(crop(cloud, {60, 40, 70}, {6, 6, 6}), corpus / "fuzz_vdb" / "cloud_6x6x6.vdb");

  // JSON: the presets as they are, and cameras in both projections.
  for (const auto& e : fs::directory_iterator(data / "tf"))
    if (e.path().extension() == ".json")
      fs::copy_file(e.path(),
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
