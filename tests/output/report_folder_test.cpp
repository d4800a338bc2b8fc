#include <nyqvol/core/fwd.h>
#include <nyqvol/output/report_folder.h>

#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

using namespace nyqvol;
namespace fs = std::filesystem;

namespace {

fs::path freshDir(const std::string& name) {
  const fs::path dir = fs::path(NYQVOL_TEST_TMP_DIR) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

void writeReport(const fs::path& dir, const std::string& text, bool overwrite) {
  ReportFolder folder(dir, overwrite);
  std::ofstream(folder.staging() / "index.html") << text;
  folder.commit();
}

std::string read(const fs::path& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace

TEST_CASE("a report folder is made new, replaces only an earlier report and only when asked", "[report_folder]") {
  const fs::path root = freshDir("report_folder");
  const fs::path dir = root / "report";
  writeReport(dir, "first", false);
  CHECK(read(dir / "index.html") == "first");
  CHECK(fs::exists(dir / kReportMarkerName));
  // An earlier report: refused without overwrite, replaced with it.
  CHECK_THROWS_AS(checkReportFolder(dir, false), InputError);
  writeReport(dir, "second", true);
  CHECK(read(dir / "index.html") == "second");
  // A file nyqvol did not write makes the folder the user's: never replaced.
  std::ofstream(dir / "notes.txt") << "mine";
  CHECK_THROWS_AS(checkReportFolder(dir, true), InputError);
  CHECK(read(dir / "notes.txt") == "mine");
  // An empty folder may receive a report; a missing parent may not.
  fs::create_directories(root / "empty");
  CHECK_NOTHROW(checkReportFolder(root / "empty", false));
  CHECK_THROWS_AS(checkReportFolder(root / "missing" / "report", false), InputError);
}

TEST_CASE("a report folder destroyed without commit leaves nothing behind", "[report_folder]") {
  const fs::path root = freshDir("report_folder_abandoned");
  fs::path staging;
  {
    ReportFolder folder(root / "report", false);
    staging = folder.staging();
    std::ofstream(staging / "index.html") << "partial";
  }
  CHECK(!fs::exists(staging));
  CHECK(!fs::exists(root / "report"));
}
