// NIfTI-1/2 through libnifti: files written here with libnifti's own nifti_image_write.
#include "support/cli_run.h"
#include "support/files.h"

#include <nyqvol/data/volume.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/transfer_function.h>

#include "support/sanitizers.h"

#include <catch2/catch.hpp>

#include <unistd.h>

extern "C" {
#include <nifti2_io.h>
}

#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using nyqvol::InputError;
using nyqvol::LoadOptions;
using nyqvol::Volume;
using namespace nyqvol::test;

namespace {

/// field(i,j,k) differs under every mirror of the box, so a dropped flip shows.
std::vector<float> asymmetricField(glm::ivec3 d, int frame = 0) {
  std::vector<float> v;
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i) v.push_back(float(1 + i + 7 * j + 31 * k + 100 * frame + (i * j * k) % 5));
  return v;
}

/// The field with its voxels reversed along axis.
std::vector<float> flippedAlong(const std::vector<float>& v, glm::ivec3 d, int axis) {
  std::vector<float> out(v.size());
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i) {
        glm::ivec3 m(i, j, k);
        m[axis] = d[axis] - 1 - m[axis];
        out[std::size_t((k * d.y + j) * d.x + i)] = v[std::size_t((m.z * d.y + m.y) * d.x + m.x)];
      }
  return out;
}

/// Writes a NIfTI file with libnifti: frames of dims voxels of datatype (bytes as stored in
/// memory), pixdim spacing; `setup` adjusts the header (qform, sform, scaling) before writing.
void writeNifti(const fs::path& path, glm::ivec3 d, int frames, int datatype, const std::string& bytes,
                glm::dvec3 spacing, const std::function<void(nifti_image&)>& setup = {}) {
  const int64_t dims[8] = {frames > 1 ? 4 : 3, d.x, d.y, d.z, frames, 1, 1, 1};
  nifti_image* nim = nifti_make_new_nim(dims, datatype, 1);
  REQUIRE(nim);
  REQUIRE(std::size_t(nim->nvox) * std::size_t(nim->nbyper) == bytes.size());
  std::memcpy(nim->data, bytes.data(), bytes.size());
  nim->dx = nim->pixdim[1] = spacing.x;
  nim->dy = nim->pixdim[2] = spacing.y;
  nim->dz = nim->pixdim[3] = spacing.z;
  if (setup) setup(*nim);
  REQUIRE(nifti_set_filenames(nim, path.c_str(), 0, 1) == 0);
  nifti_image_write(nim);
  nifti_image_free(nim);
  REQUIRE(fs::exists(path));
}

std::string floatBytes(const std::vector<float>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float));
}

/// The qform of an axis-aligned scan: no rotation, qfac +1 or -1 (-1 mirrors the slice axis).
std::function<void(nifti_image&)> qform(glm::dvec3 offset, double qfac, double quaternD = 0.0) {
  return [=](nifti_image& nim) {
    nim.qform_code = NIFTI_XFORM_SCANNER_ANAT;
    nim.quatern_b = 0.0;
    nim.quatern_c = 0.0;
    nim.quatern_d = quaternD;
    nim.qfac = qfac;
    nim.qoffset_x = offset.x;
    nim.qoffset_y = offset.y;
    nim.qoffset_z = offset.z;
  };
}

std::vector<float> domainValues(const Volume& v) {
  // Index space and the world map are checked by the callers; the values through a raw copy, in
  // a folder of this process's own (ctest runs the cases of this file in parallel).
  const fs::path tmp = freshFolder("nifti_io", "values-" + std::to_string(::getpid())) / "copy_1x1x1_float32.raw";
  nyqvol::writeRaw(v, tmp, nyqvol::ScalarType::Float32);
  const std::string bytes = slurp(tmp);
  std::vector<float> out(bytes.size() / sizeof(float));
  std::memcpy(out.data(), bytes.data(), bytes.size());
  return out;
}

nyqvol::Image renderOf(const Volume& v, const nyqvol::Camera& camera) {
  const nyqvol::TransferFunction tf({{0.0, {0.2f, 0.4f, 0.9f}, 0.0}, {150.0, {1.0f, 0.8f, 0.3f}, 0.6}}, {0.0, 150.0},
                                    "ramp");
  nyqvol::RenderOptions options;
  options.step = nyqvol::UniformStep{0.25};
  options.execution.threads = 1;
  return nyqvol::RayCaster(v, tf).render(camera, 24, 20, options).image;
}

constexpr double kExact = 1e-12;  // header numbers are small binary fractions, read back exactly

}  // namespace

TEST_CASE("NIfTI files written by nifti_image_write load with their values, spacing and origin", "[nifti]") {
  const fs::path dir = freshFolder("nifti_io", "round-trip");
  const glm::ivec3 d(5, 4, 3);
  const std::vector<float> field = asymmetricField(d);
  for (const char* name : {"plain.nii", "packed.nii.gz"}) {
    INFO(name);
    writeNifti(dir / name, d, 1, DT_FLOAT32, floatBytes(field), {0.5, 1.0, 2.0}, qform({1.0, 2.0, 3.0}, 1.0));
    const Volume v = nyqvol::loadVolume(dir / name);
    CHECK(v.dims() == d);
    CHECK(v.spacing().x == Approx(0.5).margin(kExact));
    CHECK(v.spacing().z == Approx(2.0).margin(kExact));
    CHECK(v.origin().x == Approx(1.0).margin(kExact));
    CHECK(v.origin().y == Approx(2.0).margin(kExact));
    CHECK(v.origin().z == Approx(3.0).margin(kExact));
    CHECK(domainValues(v) == field);
    CHECK(v.loadNote().empty());
  }
  // A .nii.gz really is compressed (libnifti chose by the name), and loads the same.
  CHECK(slurp(dir / "packed.nii.gz").substr(0, 2) == "\x1f\x8b");
}

TEST_CASE("a NIfTI with a negative qform axis renders as the explicitly flipped raw does", "[nifti]") {
  const fs::path dir = freshFolder("nifti_io", "mirror");
  const glm::ivec3 d(5, 4, 3);
  const std::vector<float> field = asymmetricField(d);
  // qfac -1: file voxel (i,j,k) sits at world (10 + i, -3 + j, 2 - 2k).
  writeNifti(dir / "mirrored.nii", d, 1, DT_FLOAT32, floatBytes(field), {1.0, 1.0, 2.0}, qform({10, -3, 2}, -1.0));
  const Volume mirrored = nyqvol::loadVolume(dir / "mirrored.nii");
  CHECK(mirrored.spacing().z == Approx(2.0).margin(kExact));

  // The same samples written as a raw file, flipped along z and placed at the lowest corner.
  const fs::path raw = dir / "flipped_5x4x3_float32.raw";
  writeText(raw, floatBytes(flippedAlong(field, d, 2)));
  LoadOptions placed;
  placed.spacing = glm::dvec3(1.0, 1.0, 2.0);
  placed.origin = glm::dvec3(10.0, -3.0, 2.0 - 2.0 * (d.z - 1));
  const Volume explicitFlip = nyqvol::loadVolume(raw, placed);
  const LoadOptions unflippedPlacement = placed;
  writeText(dir / "unflipped_5x4x3_float32.raw", floatBytes(field));
  const Volume unflipped = nyqvol::loadVolume(dir / "unflipped_5x4x3_float32.raw", unflippedPlacement);

  CHECK(domainValues(mirrored) == domainValues(explicitFlip));
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      CHECK(mirrored.indexToWorld()[c][r] == Approx(explicitFlip.indexToWorld()[c][r]).margin(kExact));
  // Every file voxel is where the header puts it: world (10 + i, -3 + j, 2 - 2k) holds field(i,j,k).
  for (int k = 0; k < d.z; ++k) {
    const glm::dvec3 index = glm::dvec3(mirrored.worldToIndex() * glm::dvec4(11.0, -1.0, 2.0 - 2.0 * k, 1.0));
    CHECK(index.z == Approx(double(d.z - 1 - k)).margin(kExact));
  }

  const nyqvol::Camera camera =
      nyqvol::Camera::orthographic({-4.0, 3.0, -9.0}, {12.0, -1.5, 0.0}, {0.0, 1.0, 0.0}, 9.0);
  const nyqvol::Image a = renderOf(mirrored, camera);
  CHECK(a == renderOf(explicitFlip, camera));
  CHECK_FALSE(a == renderOf(unflipped, camera));
}

TEST_CASE("a NIfTI sform takes precedence over its qform, and a negative sform axis mirrors", "[nifti]") {
  const fs::path dir = freshFolder("nifti_io", "sform");
  const glm::ivec3 d(5, 4, 3);
  const std::vector<float> field = asymmetricField(d);
  writeNifti(dir / "s.nii", d, 1, DT_FLOAT32, floatBytes(field), {1.0, 1.0, 1.0}, [](nifti_image& nim) {
    qform({0, 0, 0}, 1.0)(nim);
    nim.sform_code = NIFTI_XFORM_MNI_152;
    nifti_dmat44 m{};
    m.m[0][0] = -2.0;  // x mirrored, 2 units per voxel
    m.m[1][1] = 1.5;
    m.m[2][2] = 1.0;
    m.m[0][3] = 20.0;
    m.m[1][3] = 0.5;
    m.m[2][3] = -1.0;
    m.m[3][3] = 1.0;
    nim.sto_xyz = m;
  });
  const Volume v = nyqvol::loadVolume(dir / "s.nii");
  CHECK(v.spacing().x == Approx(2.0).margin(kExact));
  CHECK(v.spacing().y == Approx(1.5).margin(kExact));
  CHECK(v.origin().x == Approx(20.0 - 2.0 * (d.x - 1)).margin(kExact));
  CHECK(domainValues(v) == flippedAlong(field, d, 0));
}

TEST_CASE("NIfTI scl_slope and scl_inter are applied and reported", "[nifti]") {
  const fs::path dir = freshFolder("nifti_io", "scaling");
  const glm::ivec3 d(3, 2, 2);
  std::vector<std::int16_t> stored;
  for (int n = 0; n < 12; ++n) stored.push_back(std::int16_t(n * 100 - 300));
  const std::string bytes(reinterpret_cast<const char*>(stored.data()), stored.size() * sizeof(std::int16_t));
  writeNifti(dir / "scaled.nii", d, 1, DT_INT16, bytes, {1, 1, 1}, [](nifti_image& nim) {
    nim.scl_slope = 0.5;
    nim.scl_inter = 10.0;
  });
  const Volume v = nyqvol::loadVolume(dir / "scaled.nii");
  const std::vector<float> values = domainValues(v);
  REQUIRE(values.size() == stored.size());
  for (std::size_t n = 0; n < stored.size(); ++n) CHECK(values[n] == Approx(0.5 * stored[n] + 10.0).margin(kExact));
  CHECK_THAT(v.loadNote(), Contains("scl_slope 0.5"));

  // Slope 0 means "not scaled".
  writeNifti(dir / "unscaled.nii", d, 1, DT_INT16, bytes, {1, 1, 1}, [](nifti_image& nim) {
    nim.scl_slope = 0.0;
    nim.scl_inter = 10.0;
  });
  CHECK(domainValues(nyqvol::loadVolume(dir / "unscaled.nii"))[0] == Approx(-300.0).margin(kExact));
}

TEST_CASE("a frame of a 4D NIfTI is chosen explicitly and checked", "[nifti]") {
  const fs::path dir = freshFolder("nifti_io", "frames");
  const glm::ivec3 d(4, 3, 2);
  std::vector<float> all;
  for (int t = 0; t < 3; ++t) {
    const auto f = asymmetricField(d, t);
    all.insert(all.end(), f.begin(), f.end());
  }
  writeNifti(dir / "series.nii.gz", d, 3, DT_FLOAT32, floatBytes(all), {1, 1, 1});
  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / "series.nii.gz"), InputError);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "series.nii.gz"), Contains("series.nii.gz") && Contains("--frame"));
  LoadOptions second;
  second.frame = 1;
  const Volume v = nyqvol::loadVolume(dir / "series.nii.gz", second);
  CHECK(domainValues(v) == asymmetricField(d, 1));
  CHECK_THAT(v.loadNote(), Contains("frame 1 of 3"));
  LoadOptions beyond;
  beyond.frame = 3;
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "series.nii.gz", beyond), Contains("frame 3") && Contains("0 to 2"));
  beyond.frame = -1;
  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / "series.nii.gz", beyond), InputError);
  // A frame for a file that has none is a contradiction in the options.
  writeText(dir / "v_2x2x2_uint8.raw", std::string(8, '\1'));
  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / "v_2x2x2_uint8.raw", second), std::invalid_argument);
}

TEST_CASE("NIfTI-1 and Analyze 7.5 header/image pairs load from the .hdr or the .img, and name their data file",
          "[nifti]") {
  const fs::path dir = freshFolder("nifti_io", "pairs");
  const glm::ivec3 d(5, 4, 3);
  const std::vector<float> field = asymmetricField(d);
  writeNifti(dir / "single.nii", d, 1, DT_FLOAT32, floatBytes(field), {0.5, 1.0, 2.0}, qform({1.0, 2.0, 3.0}, -1.0));
  const Volume single = nyqvol::loadVolume(dir / "single.nii");
  for (const char* name : {"pair.hdr", "packed.hdr.gz"}) {
    INFO(name);
    writeNifti(dir / name, d, 1, DT_FLOAT32, floatBytes(field), {0.5, 1.0, 2.0}, qform({1.0, 2.0, 3.0}, -1.0));
    const std::string stem = std::string(name).substr(0, std::string(name).find('.'));
    const fs::path image = dir / (stem + (std::string(name).size() > 9 ? ".img.gz" : ".img"));
    REQUIRE(fs::exists(image));  // libnifti wrote the voxels beside the header
    for (const fs::path& input : {dir / name, image}) {
      INFO("loaded from " << input.filename());
      const Volume v = nyqvol::loadVolume(input);
      CHECK(domainValues(v) == domainValues(single));  // the same voxels, placed (and mirrored) alike
      CHECK(v.origin() == single.origin());
      CHECK(v.spacing() == single.spacing());
      CHECK(fs::equivalent(v.dataFilePath(), image));
    }
  }
  // A pair's image cut short, or missing, is refused naming the file.
  fs::resize_file(dir / "pair.img", fs::file_size(dir / "pair.img") - 5);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "pair.hdr"), Contains("pair.img") && Contains("truncated"));
  fs::remove(dir / "pair.img");
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "pair.hdr"), Contains("pair.img") && Contains("no such file"));
  // An Analyze 7.5 header (no NIfTI magic) loads, placed by pixdim, and says so.
  writeNifti(dir / "old.hdr", d, 1, DT_INT16, std::string(d.x * d.y * d.z * 2, '\x01'), {2.0, 2.0, 3.0},
             [](nifti_image& nim) { nim.nifti_type = NIFTI_FTYPE_ANALYZE; });
  const Volume old = nyqvol::loadVolume(dir / "old.hdr");
  CHECK(old.spacing() == glm::dvec3(2.0, 2.0, 3.0));
  CHECK(old.maxValue() == 257.0f);
  CHECK_THAT(old.loadNote(), Contains("Analyze 7.5"));
  // An .img without a header beside it is not taken for NIfTI: it is a raw file like any other.
  writeText(dir / "lone_2x2x2_uint8.img", std::string(8, '\x05'));
  CHECK(nyqvol::loadVolume(dir / "lone_2x2x2_uint8.img",
                           [] {
                             LoadOptions o;
                             o.rawDims = glm::ivec3(2, 2, 2);
                             o.rawType = nyqvol::ScalarType::UInt8;
                             return o;
                           }())
            .maxValue() == 5.0f);
}

TEST_CASE("bad NIfTI files are refused naming the file and the problem", "[nifti]") {
  const fs::path dir = freshFolder("nifti_io", "bad");
  const glm::ivec3 d(5, 4, 3);
  const std::vector<float> field = asymmetricField(d);

  writeText(dir / "garbage.nii", std::string(400, 'x'));
  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / "garbage.nii"), InputError);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "garbage.nii"), Contains("garbage.nii") && Contains("NIfTI"));

  // A degenerate sform (an axis of length 0) cannot place the voxels.
  writeNifti(dir / "flat.nii", d, 1, DT_FLOAT32, floatBytes(field), {1, 1, 1}, [](nifti_image& nim) {
    nim.sform_code = NIFTI_XFORM_SCANNER_ANAT;
    nifti_dmat44 m{};
    m.m[0][0] = 1.0;
    m.m[1][1] = 1.0;
    m.m[3][3] = 1.0;
    nim.sto_xyz = m;
  });
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "flat.nii"),
                      Contains("flat.nii") && Contains("zero or non-finite direction"));

  writeNifti(dir / "cut.nii", d, 1, DT_FLOAT32, floatBytes(field), {1, 1, 1});
  fs::resize_file(dir / "cut.nii", fs::file_size(dir / "cut.nii") - 7);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "cut.nii"), Contains("cut.nii") && Contains("truncated"));

  std::vector<float> withNan = field;
  withNan[7] = std::numeric_limits<float>::quiet_NaN();
  writeNifti(dir / "nan.nii.gz", d, 1, DT_FLOAT32, floatBytes(withNan), {1, 1, 1});
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "nan.nii.gz"), Contains("nan.nii.gz") && Contains("nan"));

  writeNifti(dir / "complex.nii", d, 1, DT_COMPLEX64, floatBytes(field) + floatBytes(field), {1, 1, 1});
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "complex.nii"), Contains("complex.nii") && Contains("datatype"));

  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / "missing.nii"), InputError);
}

TEST_CASE("nyqvol info takes --frame for a 4D NIfTI and says which frame it loaded", "[nifti][cli]") {
  const fs::path dir = freshFolder("nifti_io", "cli");
  const glm::ivec3 d(4, 3, 2);
  std::vector<float> all;
  for (int t = 0; t < 2; ++t) {
    const auto f = asymmetricField(d, t);
    all.insert(all.end(), f.begin(), f.end());
  }
  writeNifti(dir / "series.nii", d, 2, DT_FLOAT32, floatBytes(all), {1, 1, 1});
  const std::string file = "'" + (dir / "series.nii").string() + "'";
  requireRefused(runCli("info " + file, dir), "--frame");
  const CliRun second = runCli("info " + file + " --frame 1", dir);
  INFO(second.err);
  CHECK(second.status == 0);
  CHECK_THAT(second.out, Contains("loaded as") && Contains("NIfTI frame 1 of 2"));
  // The value range is frame 1's (frame 0 starts at 1, frame 1 at 101).
  CHECK_THAT(second.out, Contains("value range    101 .."));
  const CliRun json = runCli("info " + file + " --frame 1 --json", dir);
  CHECK_THAT(json.out, Contains("\"load_note\": \"NIfTI frame 1 of 2"));
  requireRefused(runCli("info " + file + " --frame 2", dir), "frame 2");
}

namespace {

/// Checks that every file voxel (i,j,k) lies where the affine m puts it and holds field(i,j,k):
/// the volume's worldToIndex() of m * (i,j,k) is a voxel of its domain whose value is the file's.
void requireVoxelsWhereTheAffinePutsThem(const Volume& v, const glm::dmat4& m, const std::vector<float>& field,
                                         glm::ivec3 d) {
  const std::vector<float> values = domainValues(v);
  const glm::ivec3 vd = v.dims();
  REQUIRE(values.size() == field.size());
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i) {
        const glm::dvec4 world = m * glm::dvec4(i, j, k, 1.0);
        const glm::dvec3 index = glm::dvec3(v.worldToIndex() * world) - glm::dvec3(v.indexMin());
        const glm::ivec3 at(glm::round(index));
        INFO("file voxel (" << i << "," << j << "," << k << ") at index " << index.x << "," << index.y << ","
                            << index.z);
        REQUIRE(glm::length(index - glm::dvec3(at)) < 1e-9);
        REQUIRE((at.x >= 0 && at.y >= 0 && at.z >= 0 && at.x < vd.x && at.y < vd.y && at.z < vd.z));
        CHECK(values[std::size_t((at.z * vd.y + at.y) * vd.x + at.x)] == field[std::size_t((k * d.y + j) * d.x + i)]);
      }
}

glm::dmat4 qformOf(const fs::path& path) {
  nifti_image* nim = nifti_image_read(path.c_str(), 0);
  REQUIRE(nim);
  const glm::dmat4 m = [&] {
    glm::dmat4 g(1.0);
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) g[c][r] = (nim->sform_code > 0 ? nim->sto_xyz : nim->qto_xyz).m[r][c];
    return g;
  }();
  nifti_image_free(nim);
  return m;
}

}  // namespace

TEST_CASE(
    "slightly oblique, rotated and sagittal (axes swapped) NIfTI files load with each voxel where the affine puts it",
    "[nifti]") {
  const fs::path dir = freshFolder("nifti_io", "oblique");
  const glm::ivec3 d(5, 4, 3);
  const std::vector<float> field = asymmetricField(d);

  // 0.01 degrees about z (quatern_d = sin(angle / 2)): kept as the volume's affine map.
  const double tilt = std::sin(0.01 * M_PI / 180.0 / 2.0);
  writeNifti(dir / "tilted.nii", d, 1, DT_FLOAT32, floatBytes(field), {0.5, 1.0, 2.0},
             qform({3.0, -2.0, 1.0}, 1.0, tilt));
  const Volume tilted = nyqvol::loadVolume(dir / "tilted.nii");
  const glm::dmat4 tiltedMap = qformOf(dir / "tilted.nii");
  CHECK(tiltedMap[0][1] != 0.0);  // really oblique
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) CHECK(tilted.indexToWorld()[c][r] == Approx(tiltedMap[c][r]).margin(1e-12));
  requireVoxelsWhereTheAffinePutsThem(tilted, tiltedMap, field, d);

  // 45 degrees about z, with the slice axis mirrored (qfac -1).
  writeNifti(dir / "rotated.nii.gz", d, 1, DT_FLOAT32, floatBytes(field), {1, 1, 1},
             qform({0, 0, 0}, -1.0, 0.38268343));
  requireVoxelsWhereTheAffinePutsThem(nyqvol::loadVolume(dir / "rotated.nii.gz"), qformOf(dir / "rotated.nii.gz"),
                                      field, d);

  // Sagittal: file axis 0 runs along world y, axis 1 along -z, axis 2 along x (an sform).
  writeNifti(dir / "sagittal.nii", d, 1, DT_FLOAT32, floatBytes(field), {1, 1, 1}, [](nifti_image& nim) {
    nim.sform_code = NIFTI_XFORM_SCANNER_ANAT;
    nifti_dmat44 m{};
    m.m[1][0] = 0.5;
    m.m[2][1] = -2.0;
    m.m[0][2] = 1.5;
    m.m[0][3] = 10.0;
    m.m[1][3] = -4.0;
    m.m[2][3] = 7.0;
    m.m[3][3] = 1.0;
    nim.sto_xyz = m;
  });
  const Volume sagittal = nyqvol::loadVolume(dir / "sagittal.nii");
  // Reordered onto the world axes: a diagonal transform with positive spacing.
  CHECK(sagittal.dims() == glm::ivec3(d.z, d.x, d.y));
  CHECK(sagittal.spacing() == glm::dvec3(1.5, 0.5, 2.0));
  CHECK(sagittal.indexToWorld()[0][1] == 0.0);
  requireVoxelsWhereTheAffinePutsThem(sagittal, qformOf(dir / "sagittal.nii"), field, d);
}

TEST_CASE("a .nii.gz cut short, without its gzip trailer or with a wrong checksum is refused", "[nifti]") {
  const fs::path dir = freshFolder("nifti_io", "gzip");
  // Large enough that libnifti's header read stops long before the trailer.
  const glm::ivec3 d(40, 30, 20);
  const std::vector<float> field = asymmetricField(d);
  writeNifti(dir / "whole.nii.gz", d, 1, DT_FLOAT32, floatBytes(field), {1, 1, 1});
  const std::string whole = slurp(dir / "whole.nii.gz");
  CHECK(domainValues(nyqvol::loadVolume(dir / "whole.nii.gz")) == field);

  // The 8-byte trailer (CRC-32, ISIZE) gone: every voxel is still there, which gzread accepts.
  writeText(dir / "untrailed.nii.gz", whole.substr(0, whole.size() - 8));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "untrailed.nii.gz"),
                      Contains("untrailed.nii.gz") && Contains("truncated gzip stream (no trailer)"));
  // Half the trailer.
  writeText(dir / "half.nii.gz", whole.substr(0, whole.size() - 4));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "half.nii.gz"),
                      Contains("half.nii.gz") && Contains("truncated gzip stream"));
  // A CRC-32 that does not match the inflated bytes.
  std::string badCrc = whole;
  badCrc[badCrc.size() - 8] = char(badCrc[badCrc.size() - 8] ^ 0x55);
  writeText(dir / "crc.nii.gz", badCrc);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "crc.nii.gz"),
                      Contains("crc.nii.gz") && Contains("corrupt gzip stream"));
  // Junk after the stream.
  writeText(dir / "junk.nii.gz", whole + "junk");
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "junk.nii.gz"), Contains("junk.nii.gz") && Contains("trailing junk"));
  // Two gzip members (what gzip writes for concatenated files) are one stream, as gzread reads them.
  {
    const std::string plain = [&] {
      writeNifti(dir / "plain.nii", d, 1, DT_FLOAT32, floatBytes(field), {1, 1, 1});
      return slurp(dir / "plain.nii");
    }();
    for (int part = 0; part < 2; ++part) {
      const fs::path piece = dir / ("piece" + std::to_string(part) + ".gz");
      znzFile out = znzopen(piece.c_str(), "wb", 1);
      REQUIRE(!znz_isnull(out));
      const std::string bytes = part == 0 ? plain.substr(0, 400) : plain.substr(400);
      REQUIRE(znzwrite(bytes.data(), 1, bytes.size(), out) == bytes.size());
      znzclose(out);
    }
    writeText(dir / "members.nii.gz", slurp(dir / "piece0.gz") + slurp(dir / "piece1.gz"));
    CHECK(domainValues(nyqvol::loadVolume(dir / "members.nii.gz")) == field);
  }
}

TEST_CASE(
    "a gzip bomb .nii.gz whose header claims more memory than the process may have is refused before inflating, exit 2",
    "[nifti][cli]") {
#if defined(__SANITIZE_ADDRESS__) || NYQVOL_HAS_FEATURE(address_sanitizer)
  WARN("skipped under AddressSanitizer: no sanitized program starts under ulimit -v");
  return;
#endif
  const fs::path dir = freshFolder("nifti_io", "bomb");
  // A header of 2048x2048x1024 uint8 (4 GiB, more than the 2.9 GiB of address space the shell
  // allows), gzipped with 4.2 MB of incompressible bytes behind it so that the compression-ratio
  // check passes: it used to fail allocating with std::bad_alloc (internal error, exit 1).
  writeNifti(dir / "small.nii", {2, 2, 2}, 1, DT_UINT8, std::string(8, '\1'), {1, 1, 1});
  std::string header = slurp(dir / "small.nii").substr(0, 352);
  nifti_1_header h;
  std::memcpy(&h, header.data(), sizeof h);
  h.dim[1] = 2048;
  h.dim[2] = 2048;
  h.dim[3] = 1024;
  std::memcpy(header.data(), &h, sizeof h);
  std::string payload(4200000, '\0');
  std::uint32_t x = 12345;
  for (char& c : payload) c = char((x = x * 1664525u + 1013904223u) >> 24);
  const fs::path bomb = dir / "bomb.nii.gz";
  znzFile out = znzopen(bomb.c_str(), "wb", 1);
  REQUIRE(!znz_isnull(out));
  REQUIRE(znzwrite(header.data(), 1, header.size(), out) == header.size());
  REQUIRE(znzwrite(payload.data(), 1, payload.size(), out) == payload.size());
  znzclose(out);
  const CliRun r = runCli("info '" + bomb.string() + "'", dir, "ulimit -v 3000000; ");
  requireRefused(r, "bomb.nii.gz");
  CHECK_THAT(r.err, Contains("more than the") && Contains("of memory available"));
}
