// Issue 12, the output side: hostile-user cases run against the nyqvol program.
#include "support/cli_run.h"

#include <catch2/catch.hpp>

using namespace nyqvol::test;

#include <nlohmann/json.hpp>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <string>
#include <thread>

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

namespace fs = std::filesystem;

namespace {

const std::string kVolume = dataFile("hipip_64x64x64_uint8.raw");
/// A compare that takes a second: a tiny image, one run of each kind, a coarse truth.
const std::string kQuickCompare =
    " --size 8x8 --steps 1 --oversample 1 --windows 4 --preintegrated-steps none "
    "--no-global --no-kraus --truth-step 0.25 --truth-refinements 0 --quiet";

std::string compareInto(const fs::path& report) {
  return "compare '" + kVolume + "'" + kQuickCompare + " --report '" + report.string() + "'";
}

/// Hidden temporaries (.NAME.tmp-*, .NAME.old-*) left in `dir`, as a space-separated list.
std::string temporariesIn(const fs::path& dir) {
  std::string found;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (n.find(".tmp-") != std::string::npos || n.find(".old-") != std::string::npos) found += n + " ";
  }
  return found;
}

}  // namespace

TEST_CASE("compare --report refuses a folder holding the user's files, with or without --overwrite", "[stress][cli]") {
  const fs::path dir = freshFolder("safety-output", "report-user-folder");
  const fs::path thesis = dir / "thesis" / "thesis.tex";
  fs::create_directories(thesis.parent_path());
  writeText(thesis, "years of work");
  for (const std::string& flags : {std::string(), std::string(" --overwrite")}) {
    for (const std::string& spelling : {std::string("thesis"), std::string("thesis/"), std::string("thesis/.")}) {
      const CliRun r = runCli(compareInto(dir / spelling) + flags, dir);
      INFO("--report " << spelling << flags);
      requireRefused(r, "thesis");
      CHECK(slurp(thesis) == "years of work");
      CHECK(listFolder(dir / "thesis") == "thesis.tex");
      CHECK(temporariesIn(dir).empty());
    }
  }
  // The working folder itself ("--report ." while it holds the input) is refused the same way.
  const fs::path work = dir / "thesis";
  const CliRun r = runCli("compare '" + kVolume + "'" + kQuickCompare + " --overwrite --report .", dir,
                          "cd '" + work.string() + "' &&");
  requireRefused(r, "thesis");
  CHECK(slurp(thesis) == "years of work");
}

TEST_CASE("compare --report writes a new folder, refuses to replace it, and replaces it only with --overwrite",
          "[stress][cli]") {
  const fs::path dir = freshFolder("safety-output", "report-replace");
  const fs::path report = dir / "report";
  {
    const CliRun r = runCli(compareInto(report), dir);
    INFO(r.err);
    REQUIRE(r.status == 0);
  }
  CHECK(fs::is_regular_file(report / ".nyqvol-report"));
  const std::string firstListing = listFolder(report);
  requireRefused(runCli(compareInto(report), dir), "--overwrite");
  CHECK(listFolder(report) == firstListing);
  {
    const CliRun r = runCli(compareInto(report) + " --overwrite", dir);
    INFO(r.err);
    CHECK(r.status == 0);
    CHECK(listFolder(report) == firstListing);
    CHECK(temporariesIn(dir).empty());
  }
  // A file the user put into the report makes it theirs: never deleted, not even with --overwrite.
  writeText(report / "images" / "notes.txt", "mine");
  requireRefused(runCli(compareInto(report) + " --overwrite", dir), "notes.txt");
  CHECK(slurp(report / "images" / "notes.txt") == "mine");
  // An empty folder is as good as none.
  fs::create_directory(dir / "empty");
  CHECK(runCli(compareInto(dir / "empty"), dir).status == 0);
  CHECK(fs::exists(dir / "empty" / "index.html"));
}

TEST_CASE("results.json writes an infinite SNR as null, not as a string", "[stress][cli]") {
  const fs::path dir = freshFolder("safety-output", "report-inf");
  // A uniform run at the truth's own step is the truth bit for bit: SNR is infinite.
  const CliRun r =
      runCli("compare '" + kVolume +
                 "' --size 8x8 --steps 0.25 --oversample none --windows 4 "
                 "--preintegrated-steps none --no-global --no-kraus --truth-step 0.25 --truth-refinements 0 "
                 "--precise --quiet --report '" +
                 (dir / "r").string() + "'",
             dir);
  INFO(r.err);
  REQUIRE(r.status == 0);
  const auto j = nlohmann::json::parse(slurp(dir / "r" / "results.json"));
  REQUIRE(j["runs"].size() == 1);
  CHECK(j["runs"][0]["snr_db"].is_null());
  CHECK(j["runs"][0]["psnr_db"].is_null());
}

TEST_CASE("an output that is an input or another output is refused, by identity not spelling", "[stress][cli]") {
  const fs::path dir = freshFolder("safety-output", "identity");
  const fs::path volume = dir / "vol_8x8x8_uint8.raw";
  std::string bytes(512, '\0');
  for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = char(i * 7);
  writeText(volume, bytes);
  const fs::path tf = dir / "tf.json", camera = dir / "camera.json";
  const std::string tfText = R"({"domain": [0, 255], "points": [{"value": 0, "color": [1, 1, 1], "extinction": 0.1}]})";
  const std::string cameraText = R"({"eye": [3.5, 3.5, -30], "target": [3.5, 3.5, 3.5], "up": [0, 1, 0]})";
  writeText(tf, tfText);
  writeText(camera, cameraText);
  fs::create_hard_link(tf, dir / "tf-hardlink.json");
  fs::create_symlink(volume, dir / "vol-link.raw");
  const std::string scene = "render '" + volume.string() + "' --tf '" + tf.string() + "' --camera '" + camera.string() +
                            "' --size 4x4 --quiet";
  struct Case {
    std::string flags, mention;
  };
  const std::vector<Case> cases = {
      {"--out out.png --stats '" + volume.string() + "'", "the volume"},
      {"--out out.png --stats '" + (dir / "." / "vol-link.raw").string() + "'", "the volume"},
      {"--out out.png --stats '" + tf.string() + "'", "the transfer function"},
      {"--out out.png --stats '" + (dir / "tf-hardlink.json").string() + "'", "the transfer function"},
      {"--out out.png --stats '" + camera.string() + "'", "the camera"},
      {"--out '" + (dir / "x.png").string() + "' --stats '" + (dir / "sub" / ".." / "x.png").string() + "'",
       "two outputs"},
  };
  fs::create_directory(dir / "sub");
  for (const Case& c : cases) {
    INFO(c.flags);
    const CliRun r = runCli(scene + " " + c.flags, dir, "cd '" + dir.string() + "' &&");
    requireRefused(r, c.mention);
    CHECK(slurp(volume) == bytes);
    CHECK(slurp(tf) == tfText);
    CHECK(slurp(camera) == cameraText);
    CHECK_FALSE(fs::exists(dir / "out.png"));
    CHECK_FALSE(fs::exists(dir / "x.png"));
  }
  // A detached NRRD header's data file is an input too.
  fs::copy_file(dataFile("headsq.nhdr"), dir / "headsq.nhdr");
  fs::copy_file(dataFile("headsq_64x64x93_int16.raw"), dir / "headsq_64x64x93_int16.raw");
  const std::string rawBefore = slurp(dir / "headsq_64x64x93_int16.raw");
  requireRefused(runCli("render headsq.nhdr --size 4x4 --quiet --out o.png --stats headsq_64x64x93_int16.raw", dir,
                        "cd '" + dir.string() + "' &&"),
                 "data file");
  CHECK(slurp(dir / "headsq_64x64x93_int16.raw") == rawBefore);
  CHECK_FALSE(fs::exists(dir / "o.png"));
  // Distinct files are fine.
  CHECK(runCli(scene + " --out out.png --stats out.json", dir, "cd '" + dir.string() + "' &&").status == 0);
}

TEST_CASE("unknown keys in transfer-function and camera JSON are refused, naming the key", "[stress][cli]") {
  const fs::path dir = freshFolder("safety-output", "unknown-keys");
  const std::string point = R"({"value": 0, "color": [1, 1, 1], "extinction": 0.1})";
  struct Case {
    std::string tf, camera, mention;
  };
  const std::string goodTf = R"({"domain": [0, 255], "points": [)" + point + "]}";
  const std::string goodCamera = R"({"eye": [30, 30, -100], "target": [32, 32, 32], "up": [0, 1, 0]})";
  const std::vector<Case> cases = {
      {R"({"domain": [0, 255], "points": [)" + point + R"(], "gaussians": []})", goodCamera, "gaussians"},
      {R"({"points": [{"value": 0, "color": [1, 1, 1], "extinction": 0.1, "opacity": 1}]})", goodCamera, "opacity"},
      {R"({"kind": "1d", "points": [)" + point + "]}", goodCamera, "kind"},
      {goodTf, R"({"eye": [30, 30, -100], "target": [32, 32, 32], "fov": 10})", "fov"},
      {goodTf,
       R"({"projection": "orthographic", "eye": [30, 30, -100], "target": [32, 32, 32], "height": 80, "fov_y_deg": 10})",
       "fov_y_deg"},
  };
  for (const Case& c : cases) {
    INFO(c.tf << " / " << c.camera);
    writeText(dir / "tf.json", c.tf);
    writeText(dir / "camera.json", c.camera);
    const CliRun r = runCli("render '" + kVolume + "' --tf tf.json --camera camera.json --size 4x4 --quiet --out o.png",
                            dir, "cd '" + dir.string() + "' &&");
    requireRefused(r, "'" + c.mention + "'");
    CHECK_FALSE(fs::exists(dir / "o.png"));
  }
}

TEST_CASE("a background colour must be three numbers from 0 to 1 (--background)", "[stress][cli]") {
  const fs::path dir = freshFolder("safety-output", "background");
  for (const std::string bg : {"nan,0,0", "inf,0,0", "0,-0.1,0", "0,0,1.5", "1e400,0,0"}) {
    INFO(bg);
    const CliRun r = runCli(
        "render '" + kVolume + "' --size 4x4 --quiet --background " + bg + " --out '" + (dir / "o.png").string() + "'",
        dir);
    requireRefused(r, "--background");
    CHECK(listFolder(dir).empty());
  }
  CHECK(runCli(
            "render '" + kVolume + "' --size 4x4 --quiet --background 0,0.5,1 --out '" + (dir / "o.png").string() + "'",
            dir)
            .status == 0);
}

TEST_CASE("a file-size limit fails the write cleanly: exit 2 and no temporary left", "[stress][cli]") {
  const fs::path dir = freshFolder("safety-output", "ulimit-f");
  // 8 blocks of 512 bytes: the 512x512 EXR and PNG are far larger, the statistics JSON is not.
  for (const std::string& out : {std::string("o.exr"), std::string("o.png")}) {
    const CliRun r = runCli("render '" + kVolume + "' --size 512x512 --quiet --out " + out + " --stats o.json", dir,
                            "cd '" + dir.string() + "' && ulimit -f 8 &&");
    INFO(out);
    requireRefused(r, out);
    CHECK(listFolder(dir).empty());
  }
}

namespace {

/// Starts a long render, waits until it is rendering (its handlers installed, 0.3 s of CPU used),
/// sends `sig` and returns the exit status (-1 when it did not stop within 10 s).
int interruptedRender(int sig, const fs::path& out) {
  const pid_t child = ::fork();
  if (child == 0) {
    const int nullFd = ::open("/dev/null", O_WRONLY);
    ::dup2(nullFd, 1);
    ::dup2(nullFd, 2);
    const std::string png = (out / "x.png").string(), stats = (out / "x.json").string();
    ::execl(NYQVOL_CLI_PATH, NYQVOL_CLI_PATH, "render", kVolume.c_str(), "--size", "2048x2048", "--step", "0.02",
            "--no-skip", "--threads", "2", "--quiet", "--out", png.c_str(), "--stats", stats.c_str(),
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  const auto since = std::chrono::steady_clock::now();
  // Synchronise on the child's state: its handler for `sig` is installed (SigCgt) and it has worked.
  for (int i = 0; i < 3000; ++i) {
    std::ifstream status("/proc/" + std::to_string(child) + "/status");
    std::string line;
    unsigned long long caught = 0;
    while (std::getline(status, line))
      if (line.rfind("SigCgt:", 0) == 0) caught = std::stoull(line.substr(7), nullptr, 16);
    const bool ready = (caught & (1ull << (sig - 1))) != 0 &&
                       std::chrono::steady_clock::now() - since > std::chrono::milliseconds(300);
    if (ready) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ::kill(child, sig);
  int status = 0;
  for (int i = 0; i < 200; ++i) {
    if (::waitpid(child, &status, WNOHANG) == child) return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ::kill(child, SIGKILL);
  ::waitpid(child, &status, 0);
  return -1;
}

}  // namespace

TEST_CASE("SIGHUP during a render exits 129 and leaves no output file", "[stress][cli]") {
  const fs::path out = freshFolder("safety-output", "sighup");
  CHECK(interruptedRender(SIGHUP, out) == 128 + SIGHUP);
  CHECK(listFolder(out).empty());
}
