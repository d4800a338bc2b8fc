// The command line's contract: results on success; on bad input one line on stderr naming the
// file or option, exit status 2, and no output file left behind.
#include "support/cli_run.h"
#include "support/sanitizers.h"

#include <nyqvol/data/vdb_grid.h>
#include <nyqvol/data/volume.h>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <string>

namespace fs = std::filesystem;
using nyqvol::test::CliRun;
using nyqvol::test::dataFile;
using nyqvol::test::runCli;
using nyqvol::test::slurp;
using nyqvol::test::writeText;

namespace {

fs::path scratch(const std::string& name) { return nyqvol::test::freshFolder("cli", name); }

/// A failed command: refused (status 2, one line naming `mention`), and the folder left empty.
void requireInputError(const CliRun& r, const std::string& mention, const fs::path& dir) {
  nyqvol::test::requireRefused(r, mention);
  CHECK(fs::is_empty(dir));
}

}  // namespace

TEST_CASE("nyqvol --version and --help exit 0", "[cli]") {
  const fs::path dir = scratch("version");
  const CliRun v = runCli("--version", dir);
  CHECK(v.status == 0);
  CHECK(v.out.find("nyqvol") != std::string::npos);
  CHECK(v.out.find("ray packets (--simd): ") != std::string::npos);
  CHECK(runCli("render --help", dir).status == 0);
  CHECK(runCli("info --help", dir).status == 0);
}

TEST_CASE("nyqvol render writes the image and statistics of the tooth", "[cli]") {
  const fs::path dir = scratch("render");
  const CliRun r = runCli("render " + dataFile("tooth_103x94x161_uint8.raw") + " --size 48x40 --step 1 --out '" +
                              (dir / "tooth.png").string() + "' --stats '" + (dir / "tooth.json").string() + "'",
                          dir);
  INFO(r.err);
  REQUIRE(r.status == 0);
  REQUIRE(fs::exists(dir / "tooth.png"));
  const auto stats = nlohmann::json::parse(slurp(dir / "tooth.json"));
  CHECK(stats["transfer_function"].get<std::string>().find("tf/tooth.json") != std::string::npos);
  CHECK(stats["stats"]["rays"] == 48 * 40);
  CHECK(stats["stats"]["samples_nonzero"].get<long>() > 0);
  CHECK(stats["stats"]["mode"] == "uniform");
}

TEST_CASE("nyqvol info reports dims, spacing and grids", "[cli]") {
  const fs::path dir = scratch("info");
  const CliRun r = runCli("info --json " + dataFile("headsq.nhdr"), dir);
  INFO(r.err);
  REQUIRE(r.status == 0);
  const auto j = nlohmann::json::parse(r.out);
  CHECK(j["dims"] == nlohmann::json({64, 64, 93}));
  CHECK(j["spacing"][0].get<double>() == Approx(3.2).epsilon(1e-12));
  CHECK(j["spacing"][2].get<double>() == Approx(1.5).epsilon(1e-12));
  const CliRun cloud = runCli("info --json " + dataFile("wdas_cloud_sixteenth.vdb"), dir);
  REQUIRE(cloud.status == 0);
  const auto c = nlohmann::json::parse(cloud.out);
  CHECK(c["grid"] == "density");
  CHECK(c["dims"] == nlohmann::json({126, 86, 154}));
}

TEST_CASE("bad input gives one line naming the problem, status 2 and no output", "[cli]") {
  const fs::path in = scratch("bad-input");
  const fs::path dir = scratch("bad-output");
  const std::string out =
      " --size 16x16 --out '" + (dir / "x.png").string() + "' --stats '" + (dir / "x.json").string() + "'";
  const std::string tooth = dataFile("tooth_103x94x161_uint8.raw");

  SECTION("a missing volume") {
    requireInputError(runCli("render /no/such_4x4x4_uint8.raw" + out, dir), "/no/such_4x4x4_uint8.raw", dir);
  }
  SECTION("a truncated raw file") {
    const fs::path cut = in / "cut_4x4x4_uint8.raw";
    writeText(cut, std::string(63, 'a'));
    requireInputError(runCli("render '" + cut.string() + "' --tf tooth" + out, dir), "cut_4x4x4_uint8.raw", dir);
  }
  SECTION("a .vdb whose leaf chunk claims more bytes than its buffer holds") {
    // OpenVDB 10 itself would write past the buffer (src/data/openvdb_chunks.cpp): nyqvol's
    // checked chunk reader runs in the CLI too, and its message says so.
    const fs::path damaged = in / "damaged.vdb";
    fs::copy_file(fs::path(NYQVOL_TEST_DATA_DIR).parent_path() / "tests" / "fuzz_regressions" / "fuzz_vdb" /
                      "crash-blosc-stored-chunk-overflow",
                  damaged, fs::copy_options::overwrite_existing);
    const CliRun r = runCli("render '" + damaged.string() + "'" + out, dir);
    requireInputError(r, "damaged.vdb", dir);
    CHECK(r.err.find("damaged blosc chunk: stored uncompressed with 6144 bytes where 2048 bytes were expected") !=
          std::string::npos);
  }
  SECTION("malformed transfer-function JSON") {
    const fs::path tf = in / "broken.json";
    writeText(tf, "{ \"points\": [ {\"value\": 1, ");
    requireInputError(runCli("render " + tooth + " --tf '" + tf.string() + "'" + out, dir), "broken.json", dir);
  }
  SECTION("unsorted transfer-function points") {
    const fs::path tf = in / "unsorted.json";
    writeText(tf, R"({"points": [{"value": 80, "color": [1,1,1], "extinction": 0.1},
                                 {"value": 40, "color": [1,1,1], "extinction": 0.1}]})");
    requireInputError(runCli("render " + tooth + " --tf '" + tf.string() + "'" + out, dir), "unsorted.json", dir);
  }
  SECTION("bad shading, light and clip options") {
    requireInputError(runCli("render " + tooth + " --tf tooth --shading 0.3,0.7" + out, dir), "--shading", dir);
    requireInputError(runCli("render " + tooth + " --tf tooth --shading 0.3,-1,0,8" + out, dir), "--shading", dir);
    requireInputError(runCli("render " + tooth + " --tf tooth --shading on --shading-step maybe" + out, dir),
                      "--shading-step", dir);
    requireInputError(runCli("render " + tooth + " --tf tooth --gradient-threshold -1" + out, dir),
                      "--gradient-threshold -1: must be finite and >= 0", dir);
    requireInputError(runCli("render " + tooth + " --tf tooth --normals sobel" + out, dir),
                      "--normals 'sobel': must be auto, central or precomputed", dir);
    requireInputError(runCli("render " + tooth + " --tf tooth --light 0,0,0" + out, dir), "--light", dir);
    requireInputError(runCli("render " + tooth + " --tf tooth --clip-plane 0,0,0,1" + out, dir), "--clip-plane", dir);
    requireInputError(runCli("render " + tooth + " --tf tooth --clip-box 1,2,3" + out, dir), "--clip-box", dir);
    requireInputError(runCli("render " + tooth + " --tf tooth --adaptive-bound best" + out, dir), "--adaptive-bound",
                      dir);
    requireInputError(runCli("render " + tooth + " --tf tooth --adaptive-refine pow3" + out, dir),
                      "--adaptive-refine 'pow3': must be auto, none, or a list of", dir);
  }
  SECTION("a shading material with an unknown field") {
    const fs::path tf = in / "gloss.json";
    writeText(tf, R"({"points": [{"value": 0, "color": [1,1,1], "extinction": 0.1}],
                      "shading": {"ambient": 0.2, "gloss": 3}})");
    requireInputError(runCli("render " + tooth + " --tf '" + tf.string() + "'" + out, dir), "gloss", dir);
  }
  SECTION("an unknown preset") {
    requireInputError(runCli("render " + tooth + " --tf no_such_preset" + out, dir), "no_such_preset", dir);
  }
  SECTION("a camera whose up vector is parallel to the view direction") {
    const fs::path cam = in / "cam.json";
    writeText(cam, R"({"projection": "perspective", "eye": [50,50,-200], "target": [50,50,80],
                       "up": [0,0,1], "fov_y_deg": 30})");
    requireInputError(runCli("render " + tooth + " --camera '" + cam.string() + "'" + out, dir), "cam.json", dir);
  }
  SECTION("a zero-size image") {
    requireInputError(runCli("render " + tooth + " --size 0x16 --out '" + (dir / "x.png").string() + "'", dir),
                      "--size", dir);
  }
  SECTION("an output path in a missing folder") {
    requireInputError(
        runCli("render " + tooth + " --size 8x8 --out '" + (dir / "missing" / "x.png").string() + "'", dir), "missing",
        dir);
  }
  SECTION("an unsupported image extension") {
    requireInputError(runCli("render " + tooth + " --size 8x8 --out '" + (dir / "x.bmpx").string() + "'", dir),
                      "x.bmpx", dir);
  }
  SECTION("a bad step") { requireInputError(runCli("render " + tooth + " --step -1" + out, dir), "step", dir); }
  SECTION("an unknown option") {
    requireInputError(runCli("render " + tooth + " --frobnicate" + out, dir), "frobnicate", dir);
  }
}

TEST_CASE("nyqvol render --sampling adaptive works on every bundled data set", "[cli]") {
  const fs::path dir = scratch("adaptive");
  for (const std::string volume :
       {"tooth_103x94x161_uint8.raw", "hipip_64x64x64_uint8.raw", "neghip_64x64x64_uint8.raw",
        "nucleon_41x41x41_uint8.raw", "headsq.nhdr", "wdas_cloud_sixteenth.vdb"}) {
    const fs::path stats = dir / (volume + ".json");
    const CliRun r = runCli("render " + dataFile(volume) + " --sampling adaptive --size 24x24 --out '" +
                                (dir / (volume + ".png")).string() + "' --stats '" + stats.string() + "'",
                            dir);
    INFO(volume << ": " << r.err);
    REQUIRE(r.status == 0);
    const auto j = nlohmann::json::parse(slurp(stats));
    CHECK(j["stats"]["mode"] == "adaptive");
    CHECK(j["stats"]["tf_bandwidth"].get<double>() > 0.0);
    CHECK(j["stats"]["smallest_step_voxels"].get<double>() >= 0.01);
    CHECK(j["stats"]["mean_step_voxels"].get<double>() <= 4.0);
  }
}

TEST_CASE("nyqvol render of a sparse .vdb whose dense copy would exceed 1 GiB reads its chunked copy", "[cli]") {
  // Two small float balls 820 voxels apart: an 841^3 box, 2.2 GiB as a dense float copy.
  const fs::path dir = scratch("chunked");
  auto grid = openvdb::FloatGrid::create(0.0f);
  auto acc = grid->getAccessor();
  for (int c = 0; c < 2; ++c)
    for (int k = -10; k <= 10; ++k)
      for (int j = -10; j <= 10; ++j)
        for (int i = -10; i <= 10; ++i)
          if (i * i + j * j + k * k <= 100) acc.setValue(openvdb::Coord(i + 820 * c, j + 820 * c, k + 820 * c), 0.75f);
  grid->setName("density");
  const fs::path vdb = dir / "far.vdb";
  nyqvol::writeVdb(nyqvol::volumeFromGrid(grid, "far"), vdb);
  const auto render = [&](const std::string& args) {
    return runCli("render '" + vdb.string() + "' --tf wdas_cloud --size 24x24 --out '" + (dir / "far.png").string() +
                      "' --stats '" + (dir / "far.json").string() + "' " + args,
                  dir);
  };
  for (const std::string sampling : {"uniform", "global", "adaptive --adaptive-bound paper"}) {
    fs::remove(dir / "far.json");
    const CliRun r = render("--sampling " + sampling);
    INFO(sampling << ": " << r.err);
    REQUIRE(r.status == 0);
    const auto j = nlohmann::json::parse(slurp(dir / "far.json"));
    CHECK(j["stats"]["sampler"] == "chunked");
    CHECK(j["stats"]["integrator"] == "fast");
    CHECK(j["stats"]["skipping"] == true);
  }
  // v_f is measured on the dense copy: kraus is refused with one line naming the file, no output.
  fs::remove(dir / "far.png");
  fs::remove(dir / "far.json");
  const CliRun kraus = render("--sampling kraus");
  nyqvol::test::requireRefused(kraus, "far");
  CHECK(kraus.err.find("dense copy") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "far.png"));
  CHECK_FALSE(fs::exists(dir / "far.json"));
}

TEST_CASE("nyqvol info --tf prints the Nyquist estimates", "[cli]") {
  const fs::path dir = scratch("info-tf");
  const CliRun r =
      runCli("info --json " + dataFile("hipip_64x64x64_uint8.raw") + " --tf hipip --oversample 2 --window 4", dir);
  INFO(r.err);
  REQUIRE(r.status == 0);
  const auto n = nlohmann::json::parse(r.out)["nyquist"];
  const double vg = n["tf_bandwidth"], m = n["max_gradient"];
  CHECK(n["v_h"].get<double>() == Approx(vg * m).epsilon(1e-12));
  CHECK(n["global_step_voxels"].get<double>() == Approx(1.0 / (4.0 * vg * m)).epsilon(1e-12));
  CHECK(n["predicted_samples_per_ray"]["adaptive"].get<double>() <
        n["predicted_samples_per_ray"]["global"].get<double>());
  const CliRun text = runCli("info " + dataFile("hipip_64x64x64_uint8.raw") + " --tf hipip", dir);
  CHECK(text.status == 0);
  CHECK(text.out.find("v_g") != std::string::npos);
  CHECK(text.out.find("kraus step") != std::string::npos);
  requireInputError(runCli("render " + dataFile("hipip_64x64x64_uint8.raw") + " --sampling magic --size 4x4", dir),
                    "--sampling", dir);
}

TEST_CASE("nyqvol compare writes the report and prints the summary table", "[cli]") {
  const fs::path dir = scratch("compare");
  const fs::path report = dir / "report";
  const CliRun r = runCli("compare " + dataFile("nucleon_41x41x41_uint8.raw") +
                              " --size 12x12 --steps 2,1 --oversample 1,2 --windows 4 --truth-step 0.125 --report '" +
                              report.string() + "'",
                          dir);
  INFO(r.err);
  REQUIRE(r.status == 0);
  for (const char* f : {"index.html", "results.csv", "results.json", "snr_vs_samples.svg", "snr_vs_seconds.svg"})
    CHECK(fs::exists(report / f));
  CHECK(r.out.find("adaptive-q2-W4") != std::string::npos);
  CHECK(r.err.find("ground truth") != std::string::npos);  // progress lines
  const fs::path bad = scratch("compare-bad");
  requireInputError(runCli("compare " + dataFile("nucleon_41x41x41_uint8.raw") + " --size 8x8 --report '" +
                               (bad / "missing" / "report").string() + "'",
                           bad),
                    "missing", bad);
}

TEST_CASE("nyqvol spectrum prints the estimates and writes its pictures", "[cli]") {
  const fs::path dir = scratch("spectrum");
  const CliRun r = runCli("spectrum --preset mixture --json --spectra '" + (dir / "spectra.svg").string() + "'", dir);
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK(fs::exists(dir / "spectra.svg"));
  CHECK_NOTHROW(nlohmann::json::parse(r.out));
  const fs::path bad = scratch("spectrum-bad");
  requireInputError(runCli("spectrum --preset no_such_preset", bad), "no_such_preset", bad);
}

TEST_CASE(
    "nyqvol render reads a raw file too large to load under the address-space limit through a memory map, "
    "keeps its per-cell tables beside the output, and refuses --map never up front",
    "[cli]") {
#if defined(__SANITIZE_ADDRESS__) || NYQVOL_HAS_FEATURE(address_sanitizer)
  WARN(
      "skipped under AddressSanitizer: its shadow memory reserves ~15 TB of address space, so no "
      "sanitized program starts under ulimit -v; the normal build runs this case");
  return;
#endif
  // A sparse 1.08 GB file (holes take no disk) holding a bright slab: loading it into memory
  // takes ~9 GiB (bytes, floats, tree), far past the 3 GB limit the runs get; mapped, the file's
  // pages are read in place and only the per-cell tables (~20 MB) are allocated.
  const fs::path dir = scratch("mapped_large");
  const fs::path raw = dir / "slab_1040x1040x1000_uint8.raw";
  {
    std::ofstream f(raw, std::ios::binary);
    f.seekp(std::streamoff(500) * 1040 * 1040);
    const std::string slab(std::size_t(1040) * 1040 * 6, char(200));
    f.write(slab.data(), std::streamsize(slab.size()));
    f.seekp(std::streamoff(1040) * 1040 * 1000 - 1);
    f.put('\0');
  }
  REQUIRE(fs::file_size(raw) == std::uintmax_t(1040) * 1040 * 1000);
  const std::string limit = "ulimit -v 3000000;";
  const std::string args = "render '" + raw.string() + "' --tf tooth --size 32x32 --view 0,60 --memory-budget 1G ";
  const CliRun first =
      runCli(args + "--out '" + (dir / "a.png").string() + "' --stats '" + (dir / "a.json").string() + "'", dir, limit);
  INFO(first.err);
  REQUIRE(first.status == 0);
  const auto stats = nlohmann::json::parse(slurp(dir / "a.json")).at("stats");
  CHECK(stats.at("mapped").get<bool>());
  CHECK(stats.at("sampler") == "chunked");
  CHECK(stats.at("cell_cache") == "written");
  CHECK(stats.at("samples_nonzero").get<double>() > 0.0);
  CHECK(first.out.find("memory map") != std::string::npos);
  const CliRun second =
      runCli(args + "--out '" + (dir / "b.png").string() + "' --stats '" + (dir / "b.json").string() + "'", dir, limit);
  REQUIRE(second.status == 0);
  CHECK(nlohmann::json::parse(slurp(dir / "b.json")).at("stats").at("cell_cache") == "read");
  CHECK(slurp(dir / "a.png") == slurp(dir / "b.png"));

  const CliRun never = runCli(args + "--map never --out '" + (dir / "c.png").string() + "'", dir, limit);
  nyqvol::test::requireRefused(never, "--map always");
  CHECK_FALSE(fs::exists(dir / "c.png"));
  fs::remove(raw);
}
