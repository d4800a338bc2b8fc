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

namespace {
/// The concurrent creator of the race test: lands its own report in the window between the
/// committing folder's last check and its move.
void landCompetingReport(const fs::path& target) {
  setReportMoveHook(nullptr);  // the competitor's own commit must not recurse
  writeReport(target, "the other command's report", false);
}
}  // namespace

TEST_CASE("a report made without overwrite never replaces one another command landed meanwhile", "[report_folder]") {
  const fs::path root = freshDir("report_folder_race");
  const fs::path dir = root / "report";
  {
    ReportFolder mine(dir, false);
    std::ofstream(mine.staging() / "index.html") << "mine";
    setReportMoveHook(landCompetingReport);
    REQUIRE_THROWS_WITH(mine.commit(),
                        Catch::Contains("was created by another command") && Catch::Contains("refusing to replace it"));
    setReportMoveHook(nullptr);
  }
  CHECK(read(dir / "index.html") == "the other command's report");
  // Nothing of the refused report is left beside it.
  std::size_t entries = 0;
  for (const auto& e : fs::directory_iterator(root)) {
    ++entries;
    CHECK(e.path().filename() == "report");
  }
  CHECK(entries == 1);
}

TEST_CASE("a report folder whose name is 250 bytes long is written (its temporaries fit the name limit)",
          "[report_folder]") {
  const fs::path root = freshDir("report_folder_long");
  const fs::path dir = root / std::string(250, 'r');
  writeReport(dir, "long", false);
  CHECK(read(dir / "index.html") == "long");
  writeReport(dir, "again", true);
  CHECK(read(dir / "index.html") == "again");
}
