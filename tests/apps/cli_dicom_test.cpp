// The command line on DICOM inputs: the series list of `info`, `--series`, and a CT series
// rendered with its CT preset (pydicom's test files; skipped when python3-pydicom is absent).
#include "support/cli_run.h"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>

namespace fs = std::filesystem;
using nyqvol::test::CliRun;
using nyqvol::test::dataFile;
using nyqvol::test::runCli;
using nyqvol::test::slurp;

namespace {

const fs::path kPydicom = "/usr/lib/python3/dist-packages/pydicom/data/test_files";

bool havePydicom() {
  if (fs::is_directory(kPydicom)) return true;
  WARN("skipped: " << kPydicom << " is absent (install python3-pydicom)");
  return false;
}

fs::path scratch(const std::string& name) { return nyqvol::test::freshFolder("cli_dicom", name); }

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

}  // namespace

TEST_CASE("nyqvol info lists the series of a DICOM folder and loads one with --series", "[cli][dicom]") {
  if (!havePydicom()) return;
  const fs::path dir = scratch("info");
  const fs::path folder = kPydicom / "dicomdirtests/98892001";
  const CliRun list = runCli("info " + q(folder), dir);
  INFO(list.err);
  REQUIRE(list.status == 0);
  CHECK(list.out.find("DICOM series   2") != std::string::npos);
  CHECK(list.out.find("--series") != std::string::npos);
  CHECK(list.out.find("not loadable") != std::string::npos);  // CT2N: two orientations

  const CliRun j = runCli("info --json " + q(folder), dir);
  REQUIRE(j.status == 0);
  const auto series = nlohmann::json::parse(j.out)["dicom_series"];
  REQUIRE(series.size() == 2);
  std::string uid;
  for (const auto& s : series)
    if (s["files"] == 5) uid = s["uid"];
  REQUIRE(!uid.empty());

  const CliRun one = runCli("info --json --series " + uid + " " + q(folder), dir);
  INFO(one.err);
  REQUIRE(one.status == 0);
  const auto v = nlohmann::json::parse(one.out);
  CHECK(v["dims"] == nlohmann::json({16, 16, 5}));
  CHECK(v["spacing"][2].get<double>() == Approx(2.5).epsilon(1e-9));
  CHECK(v["value_range"][0].get<double>() == -888.0);

  nyqvol::test::requireRefused(runCli("render " + q(folder) + " --out " + q(dir / "x.png"), dir), "--series");
  CHECK(!fs::exists(dir / "x.png"));
  nyqvol::test::requireRefused(runCli("info --series 1.2 " + dataFile("nucleon_41x41x41_uint8.raw"), dir), "DICOM");
}

TEST_CASE("a CT series renders with the ct_soft preset by default and its physical aspect", "[cli][dicom]") {
  if (!havePydicom()) return;
  const fs::path dir = scratch("render");
  const fs::path series = kPydicom / "dicomdirtests/98892001/CT5N";
  const CliRun r = runCli("render " + q(series) + " --size 40x40 --step 0.5 --view 0,0 --out " + q(dir / "ct.png") +
                              " --stats " + q(dir / "ct.json"),
                          dir);
  INFO(r.err);
  REQUIRE(r.status == 0);
  REQUIRE(fs::exists(dir / "ct.png"));
  const auto stats = nlohmann::json::parse(slurp(dir / "ct.json"));
  CHECK(stats["transfer_function"].get<std::string>().find("ct_soft") != std::string::npos);
  CHECK(stats["stats"]["samples_nonzero"].get<long>() > 0);
  for (const char* preset : {"ct_bone", "ct_lung"}) {
    const CliRun p = runCli(
        "render " + q(series) + " --tf " + preset + " --size 24x24 --out " + q(dir / (std::string(preset) + ".png")),
        dir);
    INFO(preset << ": " << p.err);
    CHECK(p.status == 0);
  }
}
