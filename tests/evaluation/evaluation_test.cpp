#include <nyqvol/core/io.h>
#include <nyqvol/evaluation/evaluation.h>
#include <nyqvol/theory/presets.h>

#include "support/files.h"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>
#include <vector>

using namespace nyqvol;
namespace fs = std::filesystem;

namespace {

TransferFunction mlTf() {
  return TransferFunction(
      {{0.2, {0.1f, 0.3f, 1.0f}, 0.0}, {0.5, {1.0f, 0.8f, 0.3f}, 0.4}, {0.8, {1.0f, 1.0f, 1.0f}, 0.05}}, {0.0, 1.0},
      "ml");
}

Volume bundled(const std::string& name) { return loadVolume(test::dataFile(name)); }

}  // namespace

TEST_CASE("the Pareto front keeps only points that no other point beats", "[evaluation]") {
  const auto front = paretoFront({{100, 10}, {50, 12}, {200, 11}, {300, 20}, {300, 19}, {400, 15}});
  REQUIRE(front.size() == 2);
  CHECK(front[0] == std::make_pair(50.0, 12.0));
  CHECK(front[1] == std::make_pair(300.0, 20.0));
}

TEST_CASE("front dominance and samples at equal SNR interpolate in log samples", "[evaluation]") {
  const std::vector<std::pair<double, double>> a = {{100, 20}, {1000, 40}};
  const std::vector<std::pair<double, double>> b = {{50, 25}, {100, 15}, {316.227766, 29}, {2000, 50}};
  const Dominance d = frontDominates(a, b);
  CHECK(d.compared == 2);   // 50 and 2000 lie outside a's range
  CHECK(d.dominated == 2);  // a at sqrt(100*1000) is 30 >= 29
  CHECK(d.holds());
  CHECK(frontDominates(b, a).compared == 2);
  const auto n = samplesForSnr(a, 30.0);
  REQUIRE(n);
  CHECK(*n == Approx(std::sqrt(100.0 * 1000.0)).epsilon(1e-12));
  CHECK_FALSE(samplesForSnr(a, 41.0));
  CHECK(*samplesForSnr(a, 10.0) == 100.0);
}

TEST_CASE("compareFronts measures the SNR gap at equal samples and the samples ratio at equal SNR", "[evaluation]") {
  // b: 10 dB per decade of samples; a: the same front 3 dB higher.
  const std::vector<std::pair<double, double>> b{{100, 20}, {1000, 30}, {10000, 40}};
  const std::vector<std::pair<double, double>> a{{100, 23}, {1000, 33}, {10000, 43}};
  const FrontComparison up = compareFronts(a, b);
  CHECK(up.pointsCompared == 3);
  CHECK(up.worstSnrGap == Approx(3.0));
  CHECK(up.overlapDb == Approx(17.0));  // 23 .. 40
  // 3 dB at 10 dB per decade: a needs 10^-0.3 of b's samples everywhere.
  CHECK(up.samplesRatio == Approx(std::pow(10.0, -0.3)).epsilon(1e-9));
  CHECK(up.worstSamplesRatio == Approx(std::pow(10.0, -0.3)).epsilon(1e-9));
  const FrontComparison down = compareFronts(b, a);
  CHECK(down.worstSnrGap == Approx(-3.0));
  CHECK(down.samplesRatio == Approx(std::pow(10.0, 0.3)).epsilon(1e-9));
  CHECK(up.medianSamplesRatio == Approx(std::pow(10.0, -0.3)).epsilon(1e-9));
  // Disjoint SNR ranges: nothing to compare at equal SNR.
  const FrontComparison apart = compareFronts({{10, 1}, {20, 2}}, b);
  CHECK(apart.overlapDb == 0.0);
  CHECK(std::isnan(apart.samplesRatio));
  CHECK(std::isnan(apart.medianSamplesRatio));
}

TEST_CASE("compareFronts' median samples ratio is the median over the 0.25 dB grid of the shared range",
          "[evaluation]") {
  // A front whose ratio to b varies along the SNR range, so the median and the mean differ.
  const std::vector<std::pair<double, double>> b{{100, 20}, {1000, 30}, {10000, 40}};
  const std::vector<std::pair<double, double>> a{{80, 20}, {300, 29}, {9000, 40}};
  std::vector<double> ratios;  // the slow obvious way: every grid point, sorted
  for (double snr = 20.0; snr <= 40.0 + 1e-9; snr += 0.25)
    ratios.push_back(*samplesForSnr(a, snr) / *samplesForSnr(b, snr));
  std::sort(ratios.begin(), ratios.end());
  REQUIRE(ratios.size() % 2 == 1);
  const FrontComparison c = compareFronts(a, b);
  CHECK(c.medianSamplesRatio == Approx(ratios[ratios.size() / 2]).epsilon(1e-12));
  CHECK(c.medianSamplesRatio != Approx(c.samplesRatio).epsilon(1e-3));
}

TEST_CASE("compare on a tiny synthetic volume writes every file it promises", "[evaluation]") {
  const RayCaster caster(makeMarschnerLobb(16), mlTf());
  const Camera camera = Camera::orbit({0, 0, 0}, {15, 15, 15}, 30.0, 20.0, 1.0);
  SweepConfig config;
  config.uniformSteps = {2.0, 1.0, 0.5};
  config.oversampling = {1.0, 2.0};
  config.windows = {2, 4};
  config.preintegratedSteps = {1.0};
  config.truthStepVoxels = 1.0 / 8.0;
  std::size_t calls = 0;
  const Comparison c =
      runComparison(caster, camera, 12, 10, config, [&](std::size_t, std::size_t, const std::string&) { ++calls; });
  // Uniform, pre-integrated, and per q: global, kraus, adaptive (composite bound) and paper for each W.
  CHECK(c.runs.size() == 3 + 1 + 2 * (1 + 1 + 2 + 2));
  std::size_t paper = 0, composite = 0;
  for (const SweepRun& r : c.runs) {
    if (r.mode == "adaptive") {
      ++composite;
      CHECK(r.stats.adaptiveBound == "composite");
    }
    if (r.mode != "paper") continue;
    ++paper;
    CHECK(r.stats.adaptiveBound == "paper");
    CHECK(r.label.rfind("paper-q", 0) == 0);
  }
  CHECK(paper == 4);
  CHECK(composite == 4);
  CHECK(calls >= c.runs.size() + 2);
  const fs::path dir = fs::path(NYQVOL_TEST_TMP_DIR) / "evaluation" / "report";
  fs::remove_all(dir);  // a report is written only into a new (or empty) folder
  fs::create_directories(dir.parent_path());
  // The temporary folder goes through the temporary-file hooks (the CLI's SIGINT handler removes
  // what they register): registered before anything is written, released after the rename.
  static std::vector<std::pair<char, fs::path>> hookCalls;
  static bool folderFullWhenReleased = false;
  hookCalls.clear();
  setTemporaryFileHooks([](const fs::path& p) { hookCalls.emplace_back('+', p); },
                        [](const fs::path& p) {
                          hookCalls.emplace_back('-', p);
                          if (p.filename().string().rfind(".report.tmp-", 0) == 0)
                            folderFullWhenReleased =
                                !fs::exists(p) && fs::exists(p.parent_path() / "report" / "index.html");
                        });
  writeReport(c, {"ml16", "ml", camera, "test", 12, 10}, dir);
  setTemporaryFileHooks(nullptr, nullptr);
  REQUIRE(hookCalls.size() >= 2);
  CHECK(hookCalls.front().first == '+');
  CHECK(hookCalls.front().second.filename().string().rfind(".report.tmp-", 0) == 0);
  CHECK(hookCalls.back().first == '-');
  CHECK(hookCalls.back().second == hookCalls.front().second);
  CHECK(folderFullWhenReleased);  // released only once renamed into place
  for (const char* f :
       {"index.html", "results.csv", "results.json", "snr_vs_samples.svg", "snr_vs_seconds.svg", "images/truth.png"})
    CHECK(fs::exists(dir / f));
  for (const SweepRun& r : c.runs) {
    CHECK(fs::exists(dir / "images" / (r.label + ".png")));
    CHECK(fs::exists(dir / "errors" / (r.label + ".png")));
  }
  // The CSV has the documented columns and one row per run, with numbers where numbers belong.
  std::istringstream csv(test::slurp(dir / "results.csv"));
  std::string header;
  std::getline(csv, header);
  std::string expected;
  for (const auto& col : resultColumns()) expected += (expected.empty() ? "" : ",") + col;
  CHECK(header == expected);
  std::size_t rows = 0;
  for (std::string line; std::getline(csv, line); ++rows) {
    std::vector<std::string> cells;
    std::stringstream row(line);
    for (std::string cell; std::getline(row, cell, ',');) cells.push_back(cell);
    REQUIRE(cells.size() == resultColumns().size());
    CHECK(std::stod(cells[5]) > 0);             // samples
    CHECK(std::isfinite(std::stod(cells[8])));  // snr_db
  }
  CHECK(rows == c.runs.size());
  const auto j = nlohmann::json::parse(test::slurp(dir / "results.json"));
  CHECK(j["runs"].size() == c.runs.size());
  CHECK(j["truth"]["step_voxels"].get<double>() == c.truthStepVoxels);
  CHECK(j == nlohmann::json::parse(resultsJson(c, {"ml16", "ml", camera, "test", 12, 10})));  // the file is resultsJson
  CHECK(j["runs"][0]["label"] == c.runs[0].label);
  CHECK(j["runs"][0]["samples"] == c.runs[0].stats.samples);
  // no temporary folder is left beside the report
  for (const auto& e : fs::directory_iterator(dir.parent_path()))
    CHECK(e.path().filename().string().find(".tmp-") == std::string::npos);
  // a report into a missing parent fails with a clear error
  CHECK_THROWS_AS(writeReport(c, {}, dir / "no" / "such"), InputError);
}

TEST_CASE("the ground truth is at least 10 dB better than the sweep on the tooth and hipip", "[evaluation]") {
  for (const std::string name : {"hipip_64x64x64_uint8.raw", "tooth_103x94x161_uint8.raw"}) {
    const Volume v = bundled(name);
    const RayCaster caster(v, TransferFunction::load(resolveTransferFunction(presetForVolumeName(v.name()))));
    const glm::dvec3 hi = glm::dvec3(v.indexMin() + v.dims() - 1);
    const Camera camera = Camera::orbit(glm::dvec3(v.indexMin()), hi, 30.0, 20.0, 1.0);
    SweepConfig config;
    config.windows = {4};
    const Comparison c = runComparison(caster, camera, 24, 24, config);
    INFO(name << ": truth step " << c.truthStepVoxels << ", convergence " << c.truthConvergenceSnr << " dB, best "
              << c.bestSweepSnr << " dB, refinements " << c.truthRefinements);
    CHECK(c.truthGoodEnough);
    CHECK(c.truthConvergenceSnr >= c.bestSweepSnr + kTruthMarginDb);
    // The report states it when the truth had to be refined.
    CHECK(c.truthStepVoxels == Approx(config.truthStepVoxels / std::pow(2.0, c.truthRefinements)).epsilon(1e-12));
  }
}

TEST_CASE("uniform stepping converges at second order on smooth data", "[evaluation]") {
  // Marschner-Lobb through a band-limited (finely tabulated Gaussian) transfer function.
  std::vector<TfPoint> points;
  for (int i = 0; i <= 256; ++i) {
    const double v = i / 256.0;
    points.push_back({v, {float(v), 0.5f, float(1.0 - v)}, 0.3 * std::exp(-0.5 * std::pow((v - 0.5) / 0.15, 2.0))});
  }
  const RayCaster caster(makeMarschnerLobb(41), TransferFunction(points, {0.0, 1.0}, "smooth"));
  const Camera camera = Camera::orbit({0, 0, 0}, {40, 40, 40}, 30.0, 20.0, 1.0);
  RenderOptions o;
  o.step = UniformStep{1.0 / 64.0};
  const Image truth = caster.render(camera, 32, 32, o).image;
  std::vector<double> steps = {1.0, 0.5, 0.25}, errors;
  for (double s : steps) {
    o.step = UniformStep{s};
    errors.push_back(compareImages(truth, caster.render(camera, 32, 32, o).image).rmse);
  }
  const double order1 = std::log2(errors[0] / errors[1]), order2 = std::log2(errors[1] / errors[2]);
  INFO("rmse " << errors[0] << ", " << errors[1] << ", " << errors[2] << "; orders " << order1 << ", " << order2);
  // The midpoint rule is second order; allow for the pre-asymptotic range at step 1.
  CHECK(order2 > 1.7);
  CHECK(order2 < 2.3);
  CHECK(order1 > 1.5);
}

TEST_CASE("compare reports each run's estimated SNR beside its true SNR and the truth estimates nothing",
          "[evaluation]") {
  const RayCaster caster(loadVolume(test::dataFile("hipip_64x64x64_uint8.raw")),
                         TransferFunction::load(resolveTransferFunction("hipip")));
  const Camera camera = Camera::orbit(caster.volume(), 30.0, 20.0, 1.0);
  SweepConfig config;
  config.uniformSteps = {1.0, 0.5};
  config.oversampling = {1.0};
  config.windows = {4};
  config.preintegratedSteps = {};
  config.kraus = false;
  config.paperAdaptive = false;
  config.truthStepVoxels = 1.0 / 32.0;
  const Comparison c = runComparison(caster, camera, 32, 32, config, {});
  CHECK_FALSE(c.truthStats.estimatedSnrDb);
  const auto j = nlohmann::json::parse(resultsJson(c, {"hipip", "hipip", camera, "test", 32, 32}));
  REQUIRE(j["runs"].size() == c.runs.size());
  for (std::size_t i = 0; i < c.runs.size(); ++i) {
    const SweepRun& r = c.runs[i];
    INFO(r.label);
    REQUIRE(r.stats.estimatedSnrDb);
    CHECK(std::abs(*r.stats.estimatedSnrDb - r.errors.snr) <= 3.0);
    CHECK(j["runs"][i]["estimated_snr_db"].get<double>() == *r.stats.estimatedSnrDb);
  }
  // Off, the runs carry no estimate and the report's field is null.
  config.estimateError = false;
  config.uniformSteps = {1.0};
  config.oversampling = {};
  const Comparison off = runComparison(caster, camera, 32, 32, config, {});
  REQUIRE(off.runs.size() == 1);
  CHECK_FALSE(off.runs[0].stats.estimatedSnrDb);
  CHECK(
      nlohmann::json::parse(resultsJson(off, {"hipip", "hipip", camera, "test", 32, 32}))["runs"][0]["estimated_snr_db"]
          .is_null());
}
