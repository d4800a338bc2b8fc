// TIFF stacks through OpenImageIO: multi-page files and folders of numbered slices.
#include "support/files.h"

#include <nyqvol/data/volume.h>

#include <catch2/catch.hpp>

#include <OpenImageIO/imageio.h>

#include <cstring>
#include <filesystem>
#include <string>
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

std::vector<float> domainValues(const Volume& v) {
  const fs::path tmp = freshFolder("tiff_stack", "values") / "copy_1x1x1_float32.raw";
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
  writeTiff(dir / "mixed" / "slice_0.tif", 2, 2, std::vector<std::vector<std::uint8_t>>{std::vector<std::uint8_t>(4, 1)},
            OIIO::TypeDesc::UINT8);
  writeTiff(dir / "mixed" / "slice_1.tif", 3, 2, std::vector<std::vector<std::uint8_t>>{std::vector<std::uint8_t>(6, 1)},
            OIIO::TypeDesc::UINT8);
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
