// MetaImage (.mhd + data file, .mha with the data after the header): fixtures written here as the
// header text and the voxels' bytes (zlib's compress2 for CompressedData).
#include "support/files.h"

#include <nyqvol/data/volume.h>

#include <catch2/catch.hpp>

#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using nyqvol::InputError;
using nyqvol::LoadOptions;
using nyqvol::Volume;
using namespace nyqvol::test;

namespace {

const glm::ivec3 kDims(5, 4, 3);

/// Values that differ under every mirror and axis swap of the box, so a dropped flip shows.
std::vector<float> asymmetricField(glm::ivec3 d) {
  std::vector<float> v;
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i) v.push_back(float(1 + i + 7 * j + 31 * k + (i * j * k) % 5));
  return v;
}

template <typename T>
std::string bytesOf(const std::vector<float>& v, bool bigEndian = false) {
  std::string out;
  for (float f : v) {
    const T t = T(f);
    char raw[sizeof(T)];
    std::memcpy(raw, &t, sizeof(T));
    if (bigEndian) std::reverse(raw, raw + sizeof(T));
    out.append(raw, sizeof(T));
  }
  return out;
}

std::string zlibCompressed(const std::string& in) {
  uLongf size = compressBound(uLong(in.size()));
  std::string out(size, '\0');
  REQUIRE(compress2(reinterpret_cast<Bytef*>(out.data()), &size, reinterpret_cast<const Bytef*>(in.data()),
                    uLong(in.size()), 6) == Z_OK);
  out.resize(size);
  return out;
}

/// A header of the usual keys for kDims voxels; `extra` lines go before ElementDataFile.
std::string header(const std::string& type, const std::string& dataFile, const std::string& extra = "",
                   const std::string& dims = "5 4 3") {
  return "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\nDimSize = " + dims +
         "\nElementType = " + type + "\n" + extra + "ElementDataFile = " + dataFile + "\n";
}

std::vector<float> domainValues(const Volume& v) {
  const fs::path tmp = freshFolder("metaimage_io", "values-" + std::to_string(::getpid())) / "copy_1x1x1_float32.raw";
  nyqvol::writeRaw(v, tmp, nyqvol::ScalarType::Float32);
  const std::string bytes = slurp(tmp);
  std::vector<float> out(bytes.size() / sizeof(float));
  std::memcpy(out.data(), bytes.data(), bytes.size());
  return out;
}

/// Every file voxel (i,j,k) lies where m puts it and holds field(i,j,k).
void requireVoxelsWhereTheMapPutsThem(const Volume& v, const glm::dmat4& m, const std::vector<float>& field,
                                      glm::ivec3 d) {
  const std::vector<float> values = domainValues(v);
  const glm::ivec3 vd = v.dims();
  REQUIRE(values.size() == field.size());
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i) {
        const glm::dvec3 index =
            glm::dvec3(v.worldToIndex() * (m * glm::dvec4(i, j, k, 1.0))) - glm::dvec3(v.indexMin());
        const glm::ivec3 at(glm::round(index));
        INFO("file voxel (" << i << "," << j << "," << k << ")");
        REQUIRE(glm::length(index - glm::dvec3(at)) < 1e-9);
        REQUIRE((at.x >= 0 && at.y >= 0 && at.z >= 0 && at.x < vd.x && at.y < vd.y && at.z < vd.z));
        CHECK(values[std::size_t((at.z * vd.y + at.y) * vd.x + at.x)] == field[std::size_t((k * d.y + j) * d.x + i)]);
      }
}

bool names(const std::vector<fs::path>& files, const fs::path& file) {
  return std::any_of(files.begin(), files.end(), [&](const fs::path& f) { return fs::equivalent(f, file); });
}

}  // namespace

TEST_CASE("MetaImage .mhd and .mha files load with their values, spacing, origin and data file", "[metaimage]") {
  const fs::path dir = freshFolder("metaimage_io", "load");
  const std::vector<float> field = asymmetricField(kDims);
  const std::string placement = "ElementSpacing = 0.5 2 1.5\nOffset = 1 -2 3\n";

  // A .mhd and its raw data file.
  writeText(dir / "short.mhd", header("MET_SHORT", "short.raw", placement));
  writeText(dir / "short.raw", bytesOf<std::int16_t>(field));
  const Volume a = nyqvol::loadVolume(dir / "short.mhd");
  CHECK(a.dims() == kDims);
  CHECK(domainValues(a) == field);
  CHECK(a.spacing() == glm::dvec3(0.5, 2.0, 1.5));
  CHECK(a.origin() == glm::dvec3(1.0, -2.0, 3.0));
  CHECK(fs::equivalent(a.dataFilePath(), dir / "short.raw"));
  CHECK(names(a.inputFiles(), dir / "short.raw"));
  CHECK(names(a.inputFiles(), dir / "short.mhd"));
  CHECK(a.loadNote().empty());

  // A .mha with its data after the header, in every element type, either byte order.
  for (bool msb : {false, true}) {
    const std::string order = msb ? "True" : "False";
    const std::pair<const char*, std::string> types[] = {
        {"MET_UCHAR", bytesOf<std::uint8_t>(field, msb)},   {"MET_CHAR", bytesOf<std::int8_t>(field, msb)},
        {"MET_USHORT", bytesOf<std::uint16_t>(field, msb)}, {"MET_SHORT", bytesOf<std::int16_t>(field, msb)},
        {"MET_UINT", bytesOf<std::uint32_t>(field, msb)},   {"MET_INT", bytesOf<std::int32_t>(field, msb)},
        {"MET_FLOAT", bytesOf<float>(field, msb)},          {"MET_DOUBLE", bytesOf<double>(field, msb)}};
    for (const auto& [type, bytes] : types) {
      INFO(type << " MSB " << order);
      std::string text = header(type, "LOCAL", placement);
      text.replace(text.find("MSB = False"), 11, "MSB = " + order);
      writeText(dir / "attached.mha", text + bytes);
      const Volume v = nyqvol::loadVolume(dir / "attached.mha");
      CHECK(domainValues(v) == field);
      CHECK(v.origin() == glm::dvec3(1.0, -2.0, 3.0));
      CHECK(v.dataFilePath().empty());
    }
  }

  // ElementByteOrderMSB is BinaryDataByteOrderMSB's synonym, Position and Origin Offset's, and
  // ElementSize stands in for a missing ElementSpacing; unknown keys are named in the load note.
  writeText(dir / "synonyms.mha",
            "NDims = 3\nDimSize = 5 4 3\nElementType = MET_USHORT\nElementByteOrderMSB = True\n"
            "ElementSize = 2 2 4\nPosition = 7 8 9\nFancyKey = 12\nComment = kept quiet\n"
            "ElementDataFile = LOCAL\n" +
                bytesOf<std::uint16_t>(field, true));
  const Volume s = nyqvol::loadVolume(dir / "synonyms.mha");
  CHECK(domainValues(s) == field);
  CHECK(s.spacing() == glm::dvec3(2.0, 2.0, 4.0));
  CHECK(s.origin() == glm::dvec3(7.0, 8.0, 9.0));
  CHECK_THAT(s.loadNote(), Contains("FancyKey") && !Contains("Comment"));

  // HeaderSize skips bytes of the data file; -1 takes its last bytes.
  writeText(dir / "skip.mhd", header("MET_SHORT", "skip.raw", "HeaderSize = 7\n"));
  writeText(dir / "skip.raw", "1234567" + bytesOf<std::int16_t>(field));
  CHECK(domainValues(nyqvol::loadVolume(dir / "skip.mhd")) == field);
  writeText(dir / "tail.mhd", header("MET_SHORT", "tail.raw", "HeaderSize = -1\n"));
  writeText(dir / "tail.raw", "a preamble of any length" + bytesOf<std::int16_t>(field));
  CHECK(domainValues(nyqvol::loadVolume(dir / "tail.mhd")) == field);

  // Uncompressed host-order data may be mapped; a mirrored axis needs the voxels reordered.
  LoadOptions map;
  map.map = nyqvol::MapMode::Always;
  const Volume mapped = nyqvol::loadVolume(dir / "short.mhd", map);
  CHECK(mapped.mapped());
  CHECK(mapped.origin() == a.origin());
  CHECK(fs::equivalent(mapped.dataFilePath(), dir / "short.raw"));
  writeText(dir / "flipped.mhd", header("MET_SHORT", "short.raw", "TransformMatrix = -1 0 0 0 1 0 0 0 1\n"));
  CHECK_FALSE(nyqvol::loadVolume(dir / "flipped.mhd", map).mapped());
}

TEST_CASE("zlib-compressed MetaImage data are inflated to exactly the voxels' bytes, their stream checked",
          "[metaimage]") {
  const fs::path dir = freshFolder("metaimage_io", "zlib");
  const std::vector<float> field = asymmetricField(kDims);
  const std::string raw = bytesOf<float>(field);
  const std::string packed = zlibCompressed(raw);
  const std::string sized = "CompressedData = True\nCompressedDataSize = " + std::to_string(packed.size()) + "\n";

  writeText(dir / "packed.mha", header("MET_FLOAT", "LOCAL", sized) + packed);
  CHECK(domainValues(nyqvol::loadVolume(dir / "packed.mha")) == field);
  writeText(dir / "unsized.mhd", header("MET_FLOAT", "unsized.zraw", "CompressedData = True\n"));
  writeText(dir / "unsized.zraw", packed);
  CHECK(domainValues(nyqvol::loadVolume(dir / "unsized.mhd")) == field);

  // Cut short (its Adler-32 trailer gone), or a corrupt checksum.
  writeText(dir / "cut.mha",
            header("MET_FLOAT", "LOCAL", "CompressedData = True\n") + packed.substr(0, packed.size() - 4));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "cut.mha"),
                      Contains("cut.mha") && Contains("truncated zlib stream (no trailer)"));
  std::string corrupt = packed;
  corrupt.back() = char(corrupt.back() ^ 0x21);
  writeText(dir / "corrupt.mha", header("MET_FLOAT", "LOCAL", "CompressedData = True\n") + corrupt);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "corrupt.mha"),
                      Contains("corrupt.mha") && Contains("corrupt zlib stream"));
  // A stream of fewer or more bytes than DimSize and ElementType need.
  writeText(dir / "short.mha", header("MET_FLOAT", "LOCAL", "CompressedData = True\n") + zlibCompressed(raw.substr(4)));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "short.mha"), Contains("short.mha") && Contains("truncated"));
  writeText(dir / "long.mha", header("MET_FLOAT", "LOCAL", "CompressedData = True\n") + zlibCompressed(raw + "more"));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "long.mha"), Contains("long.mha") && Contains("size does not match"));
  // CompressedDataSize beyond the file, or short of it; junk after an unsized stream.
  writeText(dir / "beyond.mha", header("MET_FLOAT", "LOCAL", sized) + packed.substr(0, packed.size() - 1));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "beyond.mha"), Contains("beyond.mha") && Contains("CompressedDataSize"));
  writeText(dir / "junk.mha", header("MET_FLOAT", "LOCAL", sized) + packed + "junk");
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "junk.mha"), Contains("junk.mha") && Contains("trailing junk"));
  writeText(dir / "junk2.mha", header("MET_FLOAT", "LOCAL", "CompressedData = True\n") + packed + "junk");
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "junk2.mha"), Contains("junk2.mha") && Contains("trailing junk"));
  // A claim no deflate stream of this size can hold is refused before anything is allocated.
  writeText(dir / "bomb.mha", header("MET_FLOAT", "LOCAL", "CompressedData = True\n", "2000 2000 2000") + packed);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "bomb.mha"), Contains("bomb.mha") && Contains("cannot hold"));
}

TEST_CASE("a mirrored, axis-swapped or oblique MetaImage places each voxel where its TransformMatrix puts it",
          "[metaimage]") {
  const fs::path dir = freshFolder("metaimage_io", "placement");
  const std::vector<float> field = asymmetricField(kDims);
  writeText(dir / "v.raw", bytesOf<float>(field));
  struct Case {
    const char* name;
    const char* matrix;  // columns: the directions of the file's axes
  } cases[] = {
      {"mirrored", "1 0 0 0 -1 0 0 0 1"},
      {"swapped", "0 1 0 0 0 -1 1 0 0"},
      {"oblique", "0.99999998476912904 0.00017453292431333681 0 -0.00017453292431333681 0.99999998476912904 0 0 0 1"}};
  for (const Case& c : cases) {
    INFO(c.name);
    const fs::path file = dir / (std::string(c.name) + ".mhd");
    writeText(file,
              header("MET_FLOAT", "v.raw",
                     "ElementSpacing = 0.5 2 1.5\nOffset = 10 -4 7\nAnatomicalOrientation = RAI\nTransformMatrix = " +
                         std::string(c.matrix) + "\n"));
    std::vector<double> t;
    std::istringstream in(c.matrix);
    for (double x; in >> x;) t.push_back(x);
    glm::dmat4 m(1.0);
    const glm::dvec3 spacing(0.5, 2.0, 1.5);
    for (int a = 0; a < 3; ++a) m[a] = glm::dvec4(glm::dvec3(t[3 * a], t[3 * a + 1], t[3 * a + 2]) * spacing[a], 0.0);
    m[3] = glm::dvec4(10.0, -4.0, 7.0, 1.0);
    const Volume v = nyqvol::loadVolume(file);
    requireVoxelsWhereTheMapPutsThem(v, m, field, kDims);
    if (std::string(c.name) == "oblique") {
      for (int col = 0; col < 4; ++col)
        for (int r = 0; r < 4; ++r) CHECK(v.indexToWorld()[col][r] == Approx(m[col][r]).margin(1e-12));
    } else {
      CHECK(v.indexToWorld()[0][1] == 0.0);  // reordered onto the world axes
    }
  }
  // The mirrored file is the explicitly flipped raw, placed at its lowest corner.
  std::vector<float> flipped(field.size());
  for (int k = 0; k < kDims.z; ++k)
    for (int j = 0; j < kDims.y; ++j)
      for (int i = 0; i < kDims.x; ++i)
        flipped[std::size_t((k * kDims.y + j) * kDims.x + i)] =
            field[std::size_t((k * kDims.y + (kDims.y - 1 - j)) * kDims.x + i)];
  const Volume mirrored = nyqvol::loadVolume(dir / "mirrored.mhd");
  CHECK(domainValues(mirrored) == flipped);
  CHECK(mirrored.origin() == glm::dvec3(10.0, -4.0 - 2.0 * (kDims.y - 1), 7.0));
}

TEST_CASE("bad MetaImage headers and data are refused naming the file and the problem", "[metaimage]") {
  const fs::path dir = freshFolder("metaimage_io", "bad");
  const std::vector<float> field = asymmetricField(kDims);
  const std::string data = bytesOf<std::int16_t>(field);
  writeText(dir / "v.raw", data);
  auto refused = [&](const std::string& name, const std::string& text, const std::string& message,
                     const LoadOptions& options = {}) {
    INFO(name);
    writeText(dir / name, text);
    REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / name, options), InputError);
    REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / name, options), Contains(name) && Contains(message));
  };
  refused("binary.mhd", std::string("\x89PNG\r\n\x1a\n\0\0", 10), "not 'Key = Value'");
  refused("nul.mhd", std::string("NDims = 3\0\n", 11), "NUL byte");
  refused("empty.mhd", "\n\n", "not a MetaImage header");
  refused("prose.mhd", "NDims = 3\nthis is not a header line\n", "line 2 is not 'Key = Value'");
  refused("nodata.mhd", "NDims = 3\nDimSize = 5 4 3\nElementType = MET_SHORT\n", "no ElementDataFile");
  refused("long.mhd", "NDims = 3\n" + std::string(1100000, '\n'), "header longer than");
  refused("twice.mhd", header("MET_SHORT", "v.raw", "DimSize = 5 4 3\n"), "appears twice");
  refused("object.mhd", "ObjectType = Tube\n" + header("MET_SHORT", "v.raw").substr(19), "ObjectType Image");
  refused("nondims.mhd", "DimSize = 5 4 3\nElementType = MET_SHORT\nElementDataFile = v.raw\n", "no NDims");
  refused("ndims2.mhd", header("MET_SHORT", "v.raw", "", "5 4").replace(19, 9, "NDims = 2"), "3D volumes only");
  refused("dimcount.mhd", header("MET_SHORT", "v.raw", "", "5 4"), "expected 3 numbers");
  refused("dimzero.mhd", header("MET_SHORT", "v.raw", "", "5 0 3"), "sizes must be whole numbers");
  refused("dimfrac.mhd", header("MET_SHORT", "v.raw", "", "5 4.5 3"), "sizes must be whole numbers");
  refused("dimword.mhd", header("MET_SHORT", "v.raw", "", "5 four 3"), "expected numbers");
  refused("type.mhd", header("MET_LONG", "v.raw"), "unsupported element type");
  refused("notype.mhd", "NDims = 3\nDimSize = 5 4 3\nElementDataFile = v.raw\n", "no ElementType");
  refused("channels.mhd", header("MET_SHORT", "v.raw", "ElementNumberOfChannels = 3\n"), "1 channel");
  refused("ascii.mhd", header("MET_SHORT", "v.raw").replace(header("MET_SHORT", "v.raw").find("= True"), 6, "= False"),
          "BinaryData must be True");
  refused("msb.mhd",
          header("MET_SHORT", "v.raw").replace(header("MET_SHORT", "v.raw").find("MSB = False") + 6, 5, "Maybe"),
          "expected True or False");
  refused("spacing.mhd", header("MET_SHORT", "v.raw", "ElementSpacing = 1 0 1\n"), "spacings must be > 0");
  refused("spacingnan.mhd", header("MET_SHORT", "v.raw", "ElementSpacing = 1 nan 1\n"), "must be finite");
  refused("offset.mhd", header("MET_SHORT", "v.raw", "Offset = 1 2\n"), "expected 3 numbers");
  refused("matrix.mhd", header("MET_SHORT", "v.raw", "TransformMatrix = 1 0 0 0 0 0 0 0 1\n"), "zero direction");
  refused("orientation.mhd", header("MET_SHORT", "v.raw", "AnatomicalOrientation = RLI\n"), "one of each pair");
  refused("slope.mhd", header("MET_SHORT", "v.raw", "ElementToIntensityFunctionSlope = 2\n"), "intensity functions");
  refused("list.mhd", header("MET_SHORT", "LIST"), "not supported");
  refused("pattern.mhd", header("MET_SHORT", "slice_%03d.raw 1 3 1"), "not supported");
  refused("after.mhd", header("MET_SHORT", "v.raw") + "DimSize = 1 1 1\n", "text after the ElementDataFile line");
  refused("missing.mhd", header("MET_SHORT", "absent.raw"), "no such file");
  refused("nofile.mhd", header("MET_SHORT", ""), "expected LOCAL or a file name");
  refused("hs.mhd", header("MET_SHORT", "v.raw", "HeaderSize = -2\n"), "expected a byte count");
  refused("hslocal.mha", header("MET_SHORT", "LOCAL", "HeaderSize = 4\n") + data, "separate data file");
  refused("hspast.mhd", header("MET_SHORT", "v.raw", "HeaderSize = 100000\n"), "skips past the end");
  refused("hscompressed.mhd", header("MET_SHORT", "v.raw", "HeaderSize = -1\nCompressedData = True\n"),
          "uncompressed data only");
  refused("cds.mha", header("MET_SHORT", "LOCAL", "CompressedData = True\nCompressedDataSize = 0\n") + data,
          "at least 1");
  // Sizes: a data file or attached data cut short or too long; NaN voxels.
  refused("cut.mha", header("MET_SHORT", "LOCAL") + data.substr(1), "truncated");
  refused("longer.mha", header("MET_SHORT", "LOCAL") + data + "x", "size does not match");
  // A data file's own problems name it (as a NIfTI pair's .img).
  writeText(dir / "cut.raw", data.substr(2));
  writeText(dir / "cutfile.mhd", header("MET_SHORT", "cut.raw"));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "cutfile.mhd"), Contains("cut.raw") && Contains("truncated"));
  std::vector<float> withNan = field;
  withNan[6] = std::numeric_limits<float>::quiet_NaN();
  refused("nan.mha", header("MET_FLOAT", "LOCAL") + bytesOf<float>(withNan), "(1,1,0) is nan");

  // A data file outside the header's folder, by ../ or an absolute path, is refused unless allowed.
  fs::create_directories(dir / "sub");
  refused("sub/escape.mhd", header("MET_SHORT", "../v.raw"), "outside the header's folder");
  refused("absolute.mhd", header("MET_SHORT", (dir / "v.raw").string()), "absolute path");
  LoadOptions outside;
  outside.allowDataOutsideHeaderFolder = true;
  CHECK(domainValues(nyqvol::loadVolume(dir / "sub/escape.mhd", outside)) == field);
  CHECK(domainValues(nyqvol::loadVolume(dir / "absolute.mhd", outside)) == field);
  // Raw dims and type contradict a MetaImage's own.
  LoadOptions rawOptions;
  rawOptions.rawType = nyqvol::ScalarType::UInt8;
  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / "absolute.mhd", rawOptions), std::invalid_argument);
}

TEST_CASE("unknown extensions and missing paths are named as such, raw-like names still load as raw", "[formats]") {
  const fs::path dir = freshFolder("metaimage_io", "formats");
  writeText(dir / "scan.xyz", std::string(8, '\1'));
  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / "scan.xyz"), InputError);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "scan.xyz"),
                      Contains("scan.xyz") && Contains("format not supported (.xyz)") && Contains(".mhd/.mha") &&
                          Contains(".nrrd/.nhdr") && Contains("DICOM"));
  writeText(dir / "image.vti", "<VTKFile type=\"ImageData\">");
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "image.vti"),
                      Contains("image.vti") && Contains("format not supported (.vti)"));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "nothing_here"),
                      Contains("nothing_here") && Contains("no such file or folder"));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "absent_2x2x2_uint8.raw"), Contains("no such file or folder"));

  // Raw-like names: NAME_XxYxZ_TYPE.raw; .bin, .dat and names without an extension with dims and
  // type given (also for any other extension).
  writeText(dir / "cube_2x2x2_uint8.raw", std::string(8, '\3'));
  CHECK(nyqvol::loadVolume(dir / "cube_2x2x2_uint8.raw").maxValue() == 3.0f);
  LoadOptions raw;
  raw.rawDims = glm::ivec3(2, 2, 2);
  raw.rawType = nyqvol::ScalarType::UInt8;
  for (const char* name : {"cube.bin", "cube.dat", "cube", "scan.xyz"}) {
    INFO(name);
    writeText(dir / name, std::string(8, '\1'));
    CHECK(nyqvol::loadVolume(dir / name, raw).maxValue() == 1.0f);
  }
  // A raw-like name without dims still gets the raw naming rules.
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "cube.bin"), Contains("NAME_XxYxZ_TYPE.raw"));
}
