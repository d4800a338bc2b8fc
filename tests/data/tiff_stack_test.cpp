// TIFF stacks through OpenImageIO: multi-page files and folders of numbered slices.
#include "support/files.h"
#include "support/tiff_bytes.h"

#include <nyqvol/data/volume.h>

#include <catch2/catch.hpp>

#include <unistd.h>

#include <OpenImageIO/imageio.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using nyqvol::InputError;
using nyqvol::LoadOptions;
using nyqvol::Volume;
using namespace nyqvol::test;

namespace {

/// Pages of w x h pixels of one channel in `type`, written as one multi-page TIFF (several
/// pages) or one file per page.
template <typename T>
void writeTiff(const fs::path& path, int w, int h, const std::vector<std::vector<T>>& pages, OIIO::TypeDesc type,
               int channels = 1) {
  auto out = OIIO::ImageOutput::create("tiff");
  REQUIRE(out);
  std::vector<OIIO::ImageSpec> specs(pages.size(), OIIO::ImageSpec(w, h, channels, type));
  REQUIRE(out->open(path.string(), int(specs.size()), specs.data()));
  for (std::size_t p = 0; p < pages.size(); ++p) {
    if (p > 0) REQUIRE(out->open(path.string(), specs[p], OIIO::ImageOutput::AppendSubimage));
    REQUIRE(out->write_image(type, pages[p].data()));
  }
  REQUIRE(out->close());
}

/// A TIFF written byte by byte (support/tiff_bytes.h), so that the stored samples and tags are
/// exactly the test's: OpenImageIO's writer rescales samples of depths other than 8, 16 and 32 bits.
using Page = TiffPage;

void writeTiffBytes(const fs::path& path, const std::vector<Page>& pages) { writeText(path, tiffBytes(pages)); }

Page grey(int w, int h, int bits, std::vector<std::uint32_t> samples) {
  Page p;
  p.w = w;
  p.h = h;
  p.bits = bits;
  p.samples = std::move(samples);
  return p;
}

std::vector<float> asFloats(const std::vector<std::uint32_t>& v) { return std::vector<float>(v.begin(), v.end()); }

std::vector<float> domainValues(const Volume& v) {
  // One folder per process: ctest runs each test case as its own process, several at once.
  const fs::path tmp = freshFolder("tiff_stack", "values-" + std::to_string(::getpid())) / "copy_1x1x1_float32.raw";
  nyqvol::writeRaw(v, tmp, nyqvol::ScalarType::Float32);
  const std::string bytes = slurp(tmp);
  std::vector<float> out(bytes.size() / sizeof(float));
  std::memcpy(out.data(), bytes.data(), bytes.size());
  return out;
}

}  // namespace

TEST_CASE("a multi-page TIFF loads page by page as z slices with its stored values", "[tiff]") {
  const fs::path dir = freshFolder("tiff_stack", "pages");
  constexpr int kW = 5, kH = 4, kPages = 3;
  std::vector<std::vector<std::uint16_t>> pages(kPages);
  std::vector<float> expected;
  for (int k = 0; k < kPages; ++k)
    for (int j = 0; j < kH; ++j)
      for (int i = 0; i < kW; ++i) {
        pages[std::size_t(k)].push_back(std::uint16_t(1000 * k + 10 * j + i + 60000 * (i == 4 && j == 3)));
        expected.push_back(float(pages[std::size_t(k)].back()));
      }
  writeTiff(dir / "stack.tif", kW, kH, pages, OIIO::TypeDesc::UINT16);
  LoadOptions spaced;
  spaced.spacing = glm::dvec3(0.5, 0.5, 2.0);
  const Volume v = nyqvol::loadVolume(dir / "stack.tif", spaced);
  CHECK(v.dims() == glm::ivec3(kW, kH, kPages));
  CHECK(domainValues(v) == expected);  // not normalised to 0..1: 60002 stays 60002
  CHECK(v.spacing() == glm::dvec3(0.5, 0.5, 2.0));
  CHECK_THAT(v.loadNote(), Contains("3 slices"));
}

TEST_CASE("a folder of numbered slice_*.tif files loads in numeric order and gaps are refused", "[tiff]") {
  const fs::path dir = freshFolder("tiff_stack", "folder");
  constexpr int kW = 3, kH = 2;
  std::vector<float> expected;
  // Numbers out of lexical order: slice_9 comes before slice_10.
  for (int k : {8, 9, 10}) {
    std::vector<float> page;
    for (int n = 0; n < kW * kH; ++n) page.push_back(float(k * 100 + n) + 0.25f);
    expected.insert(expected.end(), page.begin(), page.end());
    writeTiff(dir / ("slice_" + std::to_string(k) + ".tif"), kW, kH, std::vector<std::vector<float>>{page},
              OIIO::TypeDesc::FLOAT);
  }
  writeText(dir / "notes.txt", "not a slice");
  const Volume v = nyqvol::loadVolume(dir);
  CHECK(v.dims() == glm::ivec3(kW, kH, 3));
  CHECK(domainValues(v) == expected);

  fs::remove(dir / "slice_9.tif");
  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir), InputError);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir), Contains("slice number 9 is missing"));
}

TEST_CASE("TIFF stacks with colour, mixed sizes or damage are refused naming the file", "[tiff]") {
  const fs::path dir = freshFolder("tiff_stack", "bad");
  writeTiff(dir / "rgb.tif", 2, 2, std::vector<std::vector<std::uint8_t>>{std::vector<std::uint8_t>(12, 7)},
            OIIO::TypeDesc::UINT8, 3);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "rgb.tif"), Contains("rgb.tif") && Contains("3 channels"));

  fs::create_directories(dir / "mixed");
  writeTiff(dir / "mixed" / "slice_0.tif", 2, 2,
            std::vector<std::vector<std::uint8_t>>{std::vector<std::uint8_t>(4, 1)}, OIIO::TypeDesc::UINT8);
  writeTiff(dir / "mixed" / "slice_1.tif", 3, 2,
            std::vector<std::vector<std::uint8_t>>{std::vector<std::uint8_t>(6, 1)}, OIIO::TypeDesc::UINT8);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "mixed"), Contains("slice_1.tif") && Contains("must agree"));

  writeText(dir / "junk.tif", std::string(100, 'j'));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "junk.tif"), Contains("junk.tif") && Contains("TIFF"));

  writeTiff(dir / "whole.tif", 64, 64, std::vector<std::vector<std::uint8_t>>{std::vector<std::uint8_t>(4096, 3)},
            OIIO::TypeDesc::UINT8);
  const std::string whole = slurp(dir / "whole.tif");
  writeText(dir / "cut.tif", whole.substr(0, whole.size() / 2));
  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / "cut.tif"), InputError);

  LoadOptions raw;
  raw.rawType = nyqvol::ScalarType::UInt8;
  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / "whole.tif", raw), std::invalid_argument);
}

TEST_CASE("samples of 1, 2, 4, 6, 10 and 12 bits load as the stored numbers, not widened", "[tiff]") {
  const fs::path dir = freshFolder("tiff_stack", "bits");
  const std::vector<std::pair<int, std::vector<std::uint32_t>>> cases = {
      {1, {0, 1, 1, 0, 1, 0, 0, 1, 1}},
      {2, {0, 1, 2, 3, 3, 2, 1, 0, 2}},
      {6, {0, 1, 2, 31, 32, 33, 62, 63, 40}},
      {4, {0, 1, 2, 7, 8, 9, 14, 15, 5}},
      {10, {0, 1, 2, 511, 512, 1000, 1022, 1023, 77}},
      {12, {0, 1, 1000, 2047, 2048, 4000, 4094, 4095, 7}}};
  for (const auto& [bits, samples] : cases) {
    CAPTURE(bits);
    const fs::path file = dir / ("b" + std::to_string(bits) + ".tif");
    writeTiffBytes(file, {grey(3, 3, bits, samples),
                          grey(3, 3, bits, std::vector<std::uint32_t>(samples.rbegin(), samples.rend()))});
    const Volume v = nyqvol::loadVolume(file);
    CHECK(v.dims() == glm::ivec3(3, 3, 2));
    std::vector<float> expected = asFloats(samples);
    expected.insert(expected.end(), samples.rbegin(), samples.rend());
    CHECK(domainValues(v) == expected);  // a 12-bit 1000 stays 1000 (OpenImageIO hands over 16003)
    CHECK_THAT(v.loadNote(), Contains(std::to_string(bits) + "-bit samples as stored"));
  }
}

TEST_CASE("a min-is-white page holds the maximum minus the stored value at every bit depth", "[tiff]") {
  const fs::path dir = freshFolder("tiff_stack", "white");
  for (int bits : {1, 2, 6, 8, 12, 16}) {
    CAPTURE(bits);
    const std::uint32_t max = (std::uint32_t(1) << bits) - 1;
    const std::vector<std::uint32_t> samples = {0, 1, max / 2, max - 1, max, 0};
    Page page = grey(3, 2, bits, samples);
    page.photometric = 0;
    writeTiffBytes(dir / "mask.tif", {page});
    std::vector<float> expected;
    for (std::uint32_t s : samples) expected.push_back(float(max - s));
    const Volume v = nyqvol::loadVolume(dir / "mask.tif");
    CHECK(domainValues(v) == expected);
    CHECK_THAT(v.loadNote(), Contains("min-is-white"));
  }
  // Min-is-black, the same samples: as stored.
  writeTiffBytes(dir / "black.tif", {grey(3, 1, 1, {1, 0, 1})});
  CHECK(domainValues(nyqvol::loadVolume(dir / "black.tif")) == std::vector<float>{1, 0, 1});
}

TEST_CASE("the Orientation tag flips, rotates or transposes each slice to the page as it is meant to be seen",
          "[tiff]") {
  const fs::path dir = freshFolder("tiff_stack", "orientation");
  // Stored rows: 1 2 3 / 4 5 6. What each orientation shows, top row first (TIFF 6.0: where the
  // stored row 0 and column 0 lie in the shown page).
  const std::map<int, std::pair<glm::ivec2, std::vector<float>>> shown = {
      {1, {{3, 2}, {1, 2, 3, 4, 5, 6}}},   // row 0 top, column 0 left
      {2, {{3, 2}, {3, 2, 1, 6, 5, 4}}},   // row 0 top, column 0 right
      {3, {{3, 2}, {6, 5, 4, 3, 2, 1}}},   // row 0 bottom, column 0 right
      {4, {{3, 2}, {4, 5, 6, 1, 2, 3}}},   // row 0 bottom, column 0 left
      {5, {{2, 3}, {1, 4, 2, 5, 3, 6}}},   // row 0 left, column 0 top
      {6, {{2, 3}, {4, 1, 5, 2, 6, 3}}},   // row 0 right, column 0 top (turn 90 degrees clockwise)
      {7, {{2, 3}, {6, 3, 5, 2, 4, 1}}},   // row 0 right, column 0 bottom
      {8, {{2, 3}, {3, 6, 2, 5, 1, 4}}}};  // row 0 left, column 0 bottom (turn 90 degrees anticlockwise)
  for (const auto& [orientation, expected] : shown) {
    CAPTURE(orientation);
    Page page = grey(3, 2, 8, {1, 2, 3, 4, 5, 6});
    page.orientation = orientation;
    writeTiffBytes(dir / "page.tif", {page, page});
    const Volume v = nyqvol::loadVolume(dir / "page.tif");
    CHECK(v.dims() == glm::ivec3(expected.first, 2));
    std::vector<float> both = expected.second;
    both.insert(both.end(), expected.second.begin(), expected.second.end());
    CHECK(domainValues(v) == both);
    if (orientation != 1) CHECK_THAT(v.loadNote(), Contains("Orientation " + std::to_string(orientation)));
  }
  // Pages of one file that turn out of step no longer agree in size.
  Page upright = grey(3, 2, 8, {1, 2, 3, 4, 5, 6});
  Page turned = upright;
  turned.orientation = 6;
  writeTiffBytes(dir / "mixed.tif", {upright, turned});
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "mixed.tif"), Contains("page 1 is 2x3") && Contains("must agree"));
}

TEST_CASE("an ImageJ hyperstack loads the chosen channel and is refused without one", "[tiff]") {
  const fs::path dir = freshFolder("tiff_stack", "imagej");
  // 2 channels x 3 slices: page = channel + 2 * slice; each page's samples name it.
  auto hyperstack = [](const std::string& description, int pages) {
    std::vector<Page> out;
    for (int p = 0; p < pages; ++p) out.push_back(grey(2, 1, 16, {std::uint32_t(100 * p), std::uint32_t(100 * p + 1)}));
    out[0].description = description;
    return out;
  };
  writeTiffBytes(dir / "hyper.tif", hyperstack("ImageJ=1.54f\nimages=6\nchannels=2\nslices=3\nhyperstack=true\n", 6));
  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / "hyper.tif"), InputError);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "hyper.tif"),
                      Contains("hyper.tif") && Contains("2 channels x 3 slices") && Contains("channel option"));
  LoadOptions second;
  second.channel = 1;
  const Volume v = nyqvol::loadVolume(dir / "hyper.tif", second);
  CHECK(v.dims() == glm::ivec3(2, 1, 3));
  CHECK(domainValues(v) == std::vector<float>{100, 101, 300, 301, 500, 501});
  CHECK_THAT(v.loadNote(), Contains("channel 1 of 2"));
  LoadOptions first;
  first.channel = 0;
  CHECK(domainValues(nyqvol::loadVolume(dir / "hyper.tif", first)) == std::vector<float>{0, 1, 200, 201, 400, 401});
  LoadOptions third;
  third.channel = 2;
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "hyper.tif", third),
                      Contains("channel 2 does not exist") && Contains("2 channels: 0 to 1"));

  // A plain stack has one channel.
  writeTiffBytes(dir / "plain.tif", hyperstack("ImageJ=1.54f\nimages=2\nslices=2\n", 2));
  CHECK(nyqvol::loadVolume(dir / "plain.tif").dims() == glm::ivec3(2, 1, 2));
  CHECK(nyqvol::loadVolume(dir / "plain.tif", first).dims() == glm::ivec3(2, 1, 2));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "plain.tif", second), Contains("1 channel: 0"));

  writeTiffBytes(dir / "movie.tif", hyperstack("ImageJ=1.54f\nimages=4\nslices=2\nframes=2\n", 4));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "movie.tif"), Contains("movie.tif") && Contains("2 frames"));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "movie.tif", first), Contains("2 frames"));

  // ImageJ's files beyond 4 GiB: one page, then the other images as raw bytes.
  writeTiffBytes(dir / "big.tif", hyperstack("ImageJ=1.54f\nimages=5\nslices=5\n", 1));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "big.tif"), Contains("images=5") && Contains("holds 1 pages"));
  writeTiffBytes(dir / "odd.tif", hyperstack("ImageJ=1.54f\nchannels=2\nslices=2\n", 3));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "odd.tif"), Contains("channels=2 x slices=2") && Contains("3 pages"));
  writeTiffBytes(dir / "bad.tif", hyperstack("ImageJ=1.54f\nchannels=two\n", 2));
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "bad.tif"), Contains("channels=two"));

  // A channel is for TIFF files only.
  writeText(dir / "v_2x1x1_uint8.raw", std::string(2, '\1'));
  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / "v_2x1x1_uint8.raw", first), std::invalid_argument);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "v_2x1x1_uint8.raw", first), Contains("a channel applies to TIFF"));
}

TEST_CASE("folders of numbered TIFF files of any one prefix load as stacks naming every slice file", "[tiff]") {
  const fs::path root = freshFolder("tiff_stack", "names");
  auto slices = [](const fs::path& dir, const std::vector<std::string>& names) {
    fs::create_directories(dir);
    for (std::size_t k = 0; k < names.size(); ++k)
      writeTiffBytes(dir / names[k], {grey(2, 1, 8, {std::uint32_t(10 * k), std::uint32_t(10 * k + 1)})});
  };
  slices(root / "plain", {"001.tif", "002.tif", "003.tif"});
  slices(root / "img", {"img0001.tiff", "img0002.tiff"});
  slices(root / "numeric", {"cut_9.TIF", "cut_10.TIF"});  // 9 before 10, any case of the extension
  const Volume plain = nyqvol::loadVolume(root / "plain");
  CHECK(plain.dims() == glm::ivec3(2, 1, 3));
  CHECK(domainValues(plain) == std::vector<float>{0, 1, 10, 11, 20, 21});
  const std::vector<fs::path> expectedFiles = {root / "plain" / "001.tif", root / "plain" / "002.tif",
                                               root / "plain" / "003.tif"};
  CHECK(plain.inputFiles() == expectedFiles);
  CHECK(nyqvol::loadVolume(root / "img").dims() == glm::ivec3(2, 1, 2));
  CHECK(domainValues(nyqvol::loadVolume(root / "numeric")) == std::vector<float>{0, 1, 10, 11});
  writeText(root / "img" / "._img0003.tiff", "macOS metadata, not a slice");  // hidden: left out
  CHECK(nyqvol::loadVolume(root / "img").dims() == glm::ivec3(2, 1, 2));

  slices(root / "gap", {"a01.tif", "a02.tif", "a04.tif"});
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(root / "gap"), Contains("gap") && Contains("slice number 3 is missing"));
  slices(root / "prefixes", {"a01.tif", "b02.tif"});
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(root / "prefixes"),
                      Contains("prefixes") && Contains("different prefixes") && Contains("'b02.tif'"));
  slices(root / "unnumbered", {"x1.tif", "overview.tif"});
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(root / "unnumbered"),
                      Contains("unnumbered") && Contains("'overview.tif' has no number"));
  slices(root / "twice", {"s1.tif", "s01.tif"});
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(root / "twice"), Contains("have the same number"));

  // A folder that also holds DICOM files stays DICOM's (its TIFF files are not slices).
  slices(root / "dicom", {"preview.tif"});
  writeText(root / "dicom" / "image.dcm", "not really DICOM");
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(root / "dicom"), Contains("DICOM") && !Contains("has no number"));
}

TEST_CASE("a slice file of a folder with several pages is refused naming its page count", "[tiff]") {
  const fs::path dir = freshFolder("tiff_stack", "multipage_slice");
  writeTiffBytes(dir / "slice_0.tif", {grey(2, 1, 8, {1, 2})});
  writeTiffBytes(dir / "slice_1.tif", {grey(2, 1, 8, {3, 4}), grey(2, 1, 8, {5, 6}), grey(2, 1, 8, {7, 8})});
  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir), InputError);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir),
                      Contains("slice_1.tif' has 3 pages; a slice file of a folder must hold one page"));
}

TEST_CASE("TIFF samples of unsupported depths and grey models are refused naming the file", "[tiff]") {
  const fs::path dir = freshFolder("tiff_stack", "unsupported");
  writeTiffBytes(dir / "b24.tif", {grey(2, 1, 24, {1, 2})});
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "b24.tif"), Contains("b24.tif") && Contains("24-bit"));
  Page mask = grey(2, 1, 8, {1, 2});
  mask.photometric = 4;  // transparency mask
  writeTiffBytes(dir / "mask.tif", {mask});
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "mask.tif"),
                      Contains("mask.tif") && Contains("PhotometricInterpretation 4"));
}
