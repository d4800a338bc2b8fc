#include <nyqvol/core/data_directory.h>
#include <nyqvol/core/fwd.h>
#include <nyqvol/theory/presets.h>
#include <nyqvol/theory/transfer_function.h>

#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <string>

using namespace nyqvol;
namespace fs = std::filesystem;

TEST_CASE("the presets are the data folder's tf files, sorted, and each one loads", "[presets]") {
  const fs::path data = dataDirectory();
  REQUIRE(fs::is_directory(data / "tf"));
  const auto names = transferFunctionPresets();
  CHECK(std::is_sorted(names.begin(), names.end()));
  for (const char* wanted : {"tooth", "tooth_shaded", "hipip_sharp", "ct_soft"})
    CHECK(std::find(names.begin(), names.end(), wanted) != names.end());
  for (const std::string& name : names) {
    const fs::path file = resolveTransferFunction(name);
    CHECK(file == data / "tf" / (name + ".json"));
    if (name.size() > 3 && name.compare(name.size() - 3, 3, "_2d") == 0) continue;  // 2D functions
    CHECK_NOTHROW(TransferFunction::load(file));
  }
}

TEST_CASE("a volume's preset is the longest preset name that starts its name", "[presets]") {
  CHECK(presetForVolumeName("tooth_103x94x161_uint8") == "tooth");
  CHECK(presetForVolumeName("tooth_shaded_copy") == "tooth_shaded");
  CHECK(presetForVolumeName("nothing_like_it").empty());
}

TEST_CASE("an existing file resolves to itself, and an unknown name lists the presets", "[presets]") {
  const fs::path file = dataDirectory() / "tf" / "tooth.json";
  CHECK(resolveTransferFunction(file.string()) == file);
  try {
    resolveTransferFunction("no_such_preset");
    FAIL("resolved");
  } catch (const InputError& e) {
    const std::string m = e.what();
    CHECK(m.find("no_such_preset") != std::string::npos);
    CHECK(m.find("tooth") != std::string::npos);
  }
}
