// nyqvol render under mpirun (issue 19, part 2; built with NYQVOL_MPI): 2 and 4 ranks give the
// single-process image to float rounding and its sample counts exactly (uniform, global, kraus,
// shaded, adaptive with both bounds, pre-integration), the paper's bound on the reference
// integrator is refused on every rank at once, and a rank that dies ends the run instead of hanging it.
#include "support/cli_run.h"
#include "support/images.h"
#include "support/synthetic_ct.h"

#include <nyqvol/output/image_io.h>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

using nyqvol::test::CliRun;
using nyqvol::test::dataFile;
using nyqvol::test::runCli;
using nyqvol::test::slurp;

namespace {

namespace fs = std::filesystem;

fs::path scratch(const std::string& name) { return nyqvol::test::freshFolder("cli_mpi", name); }

/// mpirun with as many ranks as asked on this one machine (root allowed: CI runs as root).
std::string mpirun(int ranks) {
  return "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1 timeout 120 '" +
         std::string(NYQVOL_MPIEXEC) + "' --oversubscribe -np " + std::to_string(ranks);
}

/// The parent of a process, from /proc/<pid>/stat (0 if unreadable).
pid_t parentOf(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t close = s.rfind(')');
  if (close == std::string::npos) return 0;
  std::istringstream fields(s.substr(close + 2));
  std::string state;
  long ppid = 0;
  fields >> state >> ppid;
  return pid_t(ppid);
}

/// Whether `ancestor` is pid's parent, grandparent, ... (mpirun's ranks are its children).
bool descendsFrom(pid_t pid, pid_t ancestor) {
  for (int depth = 0; depth < 6 && pid > 1; ++depth) {
    pid = parentOf(pid);
    if (pid == ancestor) return true;
  }
  return false;
}

float largestDifference(const nyqvol::Image& a, const nyqvol::Image& b) {
  float worst = 0.0f;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x)
      for (int c = 0; c < 4; ++c) worst = std::max(worst, std::abs(a.at(x, y)[c] - b.at(x, y)[c]));
  return worst;
}

}  // namespace

TEST_CASE("mpirun -np 2 and 4 nyqvol render give the single-process image to float rounding", "[cli][mpi]") {
  const fs::path dir = scratch("images");
  const std::string volume = dataFile("tooth_103x94x161_uint8.raw");
  for (const std::string policy :
       {"--sampling uniform --step 0.5", "--sampling global", "--sampling kraus", "--sampling uniform --shading on",
        "--sampling adaptive", "--sampling adaptive --adaptive-bound paper", "--sampling preintegrated"}) {
    INFO(policy);
    const std::string common = "render '" + volume + "' --tf tooth --size 96x96 --view 60,20 --threads 1 " + policy;
    const CliRun one = runCli(
        common + " --out '" + (dir / "one.exr").string() + "' --stats '" + (dir / "one.json").string() + "'", dir);
    REQUIRE(one.status == 0);
    const nyqvol::Image single = nyqvol::readImage(dir / "one.exr");
    const auto singleStats = nlohmann::json::parse(slurp(dir / "one.json")).at("stats");
    // Binary swap (the default) for 2 and 4 ranks; for the first policy also 3 ranks (swap
    // generalised past powers of two) and the direct send to rank 0.
    const bool first = policy == "--sampling uniform --step 0.5";
    std::vector<std::pair<int, std::string>> runs = {{2, "swap"}, {4, "swap"}};
    if (first) runs.insert(runs.end(), {{3, "swap"}, {2, "direct"}, {3, "direct"}});
    for (const auto& [ranks, composite] : runs) {
      INFO(ranks << " ranks, " << composite);
      const fs::path exr = dir / ("mpi" + std::to_string(ranks) + ".exr"),
                     json = dir / ("mpi" + std::to_string(ranks) + ".json");
      const CliRun r =
          runCli(common + " --composite " + composite + " --out '" + exr.string() + "' --stats '" + json.string() + "'",
                 dir, mpirun(ranks));
      INFO(r.err);
      REQUIRE(r.status == 0);
      CHECK(r.out.find("sort-last over " + std::to_string(ranks) + " ranks") != std::string::npos);
      const auto stats = nlohmann::json::parse(slurp(json)).at("stats");
      // Every segment composited once: the counts add up exactly, except that pre-integration
      // samples a segment's front afresh after the segments another rank owns.
      if (policy == "--sampling preintegrated")
        CHECK(stats.at("samples").get<std::uint64_t>() >= singleStats.at("samples").get<std::uint64_t>());
      else
        CHECK(stats.at("samples") == singleStats.at("samples"));
      CHECK(stats.at("samples_nonzero") == singleStats.at("samples_nonzero"));
      CHECK(stats.at("ranks") == ranks);
      CHECK(stats.at("composite") == composite);
      // Binary swap: a rank sends its image's size at most (a power of two: exactly, but for
      // rank 0); direct: every rank its whole image.
      const double image = 96.0 * 96.0 * 16.0;
      if (composite == "direct")
        CHECK(stats.at("composite_bytes_per_rank").get<double>() == image);
      else
        CHECK(stats.at("composite_bytes_per_rank").get<double>() <= 1.5 * image);
      CHECK(largestDifference(nyqvol::readImage(exr), single) <= 4e-6f);
    }
  }
  CHECK(nlohmann::json::parse(slurp(dir / "one.json")).at("stats").at("ranks") == 1);
}

TEST_CASE("under mpirun each rank reads only its slab of a mapped raw file, and the image is the same", "[cli][mpi]") {
  const fs::path dir = scratch("slabs");
  const fs::path raw = dir / "ct_96x96x512_uint8.raw";
  nyqvol::test::writeSyntheticCtRaw(raw, glm::ivec3(96, 96, 512));
  const double fileBytes = 96.0 * 96.0 * 512.0;
  for (const std::string policy :
       {"--sampling uniform --step 0.5", "--sampling preintegrated", "--sampling adaptive"}) {
    INFO(policy);
    const std::string common =
        "render '" + raw.string() + "' --tf tooth --size 64x64 --view 30,20 --threads 1 " + policy;
    const CliRun one = runCli(common + " --map always --out '" + (dir / "one.exr").string() + "' --stats '" +
                                  (dir / "one.json").string() + "'",
                              dir);
    REQUIRE(one.status == 0);
    const auto singleStats = nlohmann::json::parse(slurp(dir / "one.json")).at("stats");
    CHECK(singleStats.at("mapped_resident_bytes").get<double>() >= 0.9 * fileBytes);  // the load scans it all
    for (int ranks : {2, 4}) {
      INFO(ranks << " ranks");
      const fs::path exr = dir / "mpi.exr", json = dir / "mpi.json";
      // No --map: under mpirun the ranks map the file whatever its size.
      const CliRun r =
          runCli(common + " --out '" + exr.string() + "' --stats '" + json.string() + "'", dir, mpirun(ranks));
      INFO(r.err);
      REQUIRE(r.status == 0);
      const auto stats = nlohmann::json::parse(slurp(json)).at("stats");
      CHECK(stats.at("mapped").get<bool>());
      CHECK(stats.at("samples_nonzero") == singleStats.at("samples_nonzero"));
      CHECK(largestDifference(nyqvol::readImage(exr), nyqvol::readImage(dir / "one.exr")) <= 4e-6f);
      // The most any rank read: its slab (1/ranks), a cell either side and the kernel's read-
      // around; the adaptive plan spans the whole volume, so there every rank reads it all.
      const double read = stats.at("mapped_resident_bytes").get<double>() / fileBytes;
      if (policy == "--sampling adaptive")
        CHECK(read >= 0.9);
      else
        CHECK(read <= 1.0 / ranks + 0.15);
    }
  }
}

TEST_CASE("under mpirun a NaN in one rank's slab ends the run naming the file and the voxel", "[cli][mpi]") {
  const fs::path dir = scratch("nan");
  const fs::path raw = dir / "f_16x16x64_float32.raw";
  std::vector<float> v(16 * 16 * 64, 0.25f);
  v[(60 * 16 + 3) * 16 + 5] = std::nanf("");  // voxel (5, 3, 60): the upper rank's slab
  std::ofstream(raw, std::ios::binary).write(reinterpret_cast<const char*>(v.data()), std::streamsize(v.size() * 4));
  const CliRun r = runCli(
      "render '" + raw.string() + "' --tf tooth --size 16x16 --out '" + (dir / "x.png").string() + "'", dir, mpirun(2));
  INFO(r.err);
  CHECK(r.status == 2);  // the input error's status, as in one process
  CHECK(r.err.find("f_16x16x64_float32.raw': voxel (5,3,60) is nan") != std::string::npos);
  CHECK(r.err.find("(rank 1 of 2)") != std::string::npos);  // found by the rank whose slab holds it
  CHECK_FALSE(fs::exists(dir / "x.png"));
}

TEST_CASE("mpirun nyqvol render refuses what sort-last cannot do on every rank at once, with exit 2", "[cli][mpi]") {
  const fs::path dir = scratch("refused");
  const CliRun r = runCli("render '" + dataFile("tooth_103x94x161_uint8.raw") +
                              "' --tf tooth --size 32x32 --sampling adaptive --adaptive-bound paper --precise --out '" +
                              (dir / "x.png").string() + "'",
                          dir, mpirun(2));
  INFO(r.err);
  CHECK(r.status == 2);
  CHECK(r.err.find("walks the max-filtered grid") != std::string::npos);
  CHECK(r.err.find("(rank ") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "x.png"));
}

TEST_CASE("mpirun nyqvol compare is refused on every rank instead of running the sweep once per rank", "[cli][mpi]") {
  const fs::path dir = scratch("compare");
  const CliRun r = runCli("compare '" + dataFile("hipip_64x64x64_uint8.raw") +
                              "' --size 8x8 --steps 1 --quiet --report '" + (dir / "report").string() + "'",
                          dir, mpirun(2));
  INFO(r.err);
  CHECK(r.status == 2);
  CHECK(r.err.find("compare does not run under mpirun") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "report"));
}

TEST_CASE("a rank that dies ends mpirun nyqvol render with a failure, not a hang", "[cli][mpi]") {
  const fs::path dir = scratch("killed");
  const std::string log = (dir / "stderr.txt").string();
  const std::string cmd = mpirun(2) + " '" + std::string(NYQVOL_CLI_PATH) + "' render '" +
                          dataFile("tooth_103x94x161_uint8.raw") +
                          "' --tf tooth --size 512x512 --step 0.002 --threads 1 " + "--quiet --out '" +
                          (dir / "x.png").string() + "' 2>'" + log + "'";
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    ::setpgid(0, 0);
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // Find a rank (a nyqvol process in the run's process group) that has been rendering a while.
  pid_t rank = 0;
  for (int i = 0; i < 600 && rank == 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    for (const auto& e : fs::directory_iterator("/proc")) {
      const std::string name = e.path().filename().string();
      if (name.find_first_not_of("0123456789") != std::string::npos) continue;
      const pid_t pid = std::stoi(name);
      if (!descendsFrom(pid, child)) continue;
      std::ifstream comm(e.path() / "comm");
      std::string c;
      std::getline(comm, c);
      if (c != "nyqvol") continue;
      std::ifstream stat(e.path() / "stat");
      std::string s((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
      std::istringstream fields(s.substr(s.rfind(')') + 2));
      std::string f;
      unsigned long long utime = 0;
      for (int k = 3; k <= 14 && fields >> f; ++k)
        if (k == 14) utime = std::stoull(f);
      if (double(utime) / double(::sysconf(_SC_CLK_TCK)) >= 0.3) rank = pid;
    }
  }
  REQUIRE(rank != 0);
  ::kill(rank, SIGKILL);
  int status = 0;
  pid_t waited = 0;
  for (int i = 0; i < 600 && waited == 0; ++i) {  // 30 s
    waited = ::waitpid(child, &status, WNOHANG);
    if (waited == 0) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  if (waited == 0) {
    ::kill(-child, SIGKILL);
    ::waitpid(child, &status, 0);
    FAIL("mpirun did not end within 30 s of a rank's death");
  }
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) != 0);
  CHECK_FALSE(fs::exists(dir / "x.png"));
  const std::string err = slurp(log);
  INFO(err);
  CHECK(err.find("signal 9") != std::string::npos);  // mpirun says which rank died and how
}
