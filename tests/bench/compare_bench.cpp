// The compare sweep as a benchmark (ctest label "bench"): per data set and transfer-function
// family (gentle, sharp, banded presets), the ground truth, uniform steps, adaptive with the
// composite and with the paper's bound (and global and kraus for the gentle presets), printed as a
// table with the fronts compared at equal samples and at equal SNR. Reports go to
// <build>/bench/<name>/. Run times are printed, never asserted.
//
// NYQVOL_BENCH=small (what CI runs) renders hipip (gentle and sharp) at 32x32; anything else runs
// every data set and family at 96x96 (docs/sampling.md).
#include <nyqvol/evaluation/evaluation.h>
#include <nyqvol/theory/presets.h>

#include "support/bench_scene.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>

using namespace nyqvol;
using namespace nyqvol::test;
namespace fs = std::filesystem;

namespace {

/// Transfer-function families per data set: the gentle preset and the sharp and banded ones.
const std::vector<std::string> kFamilies = {"", "_sharp", "_banded"};

struct Outcome {
  Dominance dominance;
  FrontComparison composite, paper;  ///< each adaptive front (composite, paper's bound) against uniform's
  double uniformHalfSnr = 0, uniformHalfNonzero = 0;
  double adaptiveQ2Snr = 0, adaptiveQ2Nonzero = 0;
};

void printFront(const char* name, const FrontComparison& f) {
  std::printf(
      "%-9s vs uniform: worst gap %+.2f dB over %zu points; samples ratio at equal SNR %.3f (worst %.3f) "
      "over %.1f dB\n",
      name, f.worstSnrGap, f.pointsCompared, f.samplesRatio, f.worstSamplesRatio, f.overlapDb);
}

Outcome runScene(const Scene& scene, const std::string& family) {
  // NYQVOL_BENCH_SIZE=N renders N x N instead (a quicker full sweep).
  const char* sizeOverride = std::getenv("NYQVOL_BENCH_SIZE");
  const int size = sizeOverride ? std::max(8, std::atoi(sizeOverride)) : smallConfig() ? 32 : 96;
  const Volume volume = scene.volume();
  const std::string preset = scene.preset + family;
  const RayCaster caster(volume, TransferFunction::load(resolveTransferFunction(preset)));
  const Camera camera = cameraFor(volume, scene);
  // The fast integrator, as users render; adaptive-* take the composite bound and paper-* the
  // paper's, both one step per macro-cell. The uniform steps and q reach far enough for the
  // fronts to overlap; global and kraus only for the gentle presets (their step is uniform).
  SweepConfig config;
  config.uniformSteps = {4.0, 2.0, 1.0, 0.5, 0.25, 0.125, 0.0625};
  config.oversampling = {0.25, 0.5, 1.0, 2.0, 4.0};
  config.windows = {4};
  config.preintegratedSteps.clear();
  config.global = config.kraus = family.empty();
  if (!family.empty()) {
    // Narrow peaks: uniform reaches few dB at coarse steps and adaptive many at low q, so both
    // sweeps reach further for the fronts to overlap.
    config.uniformSteps.push_back(1.0 / 32.0);
    config.oversampling.insert(config.oversampling.begin(), {0.0625, 0.125});
  }
  // Sharp functions need finer truths (each refinement halves the step; 6 reach 1/1024).
  config.maxTruthRefinements = 6;
  const Comparison c = runComparison(caster, camera, size, size, config);
  const std::string name = scene.name + family;
  const fs::path dir = fs::path(NYQVOL_BENCH_OUT_DIR) / name;
  fs::create_directories(dir.parent_path());
  writeReport(c, {volume.name(), preset, camera, "compare_bench " + name, size, size}, dir, /*overwrite=*/true);

  std::printf("\n== %s, %s (%dx%d) truth: uniform %g, convergence %.2f dB, best sweep %.2f dB%s ==\n",
              scene.name.c_str(), preset.c_str(), size, size, c.truthStepVoxels, c.truthConvergenceSnr, c.bestSweepSnr,
              c.truthRefinements ? " (refined)" : "");
  std::printf("%-20s %9s %11s %11s %9s %8s %8s\n", "run", "step", "samples", "nonzero", "seconds", "SNR dB",
              "fast/ref");
  Outcome o;
  for (const SweepRun& r : c.runs) {
    std::printf("%-20s %9.4g %11llu %11llu %9.4f %8.2f %8.2f\n", r.label.c_str(), r.stepVoxels,
                (unsigned long long)r.stats.samples, (unsigned long long)r.stats.samplesNonzero, r.stats.renderSeconds,
                r.errors.snr, r.integratorSnr);
    if (r.label == "uniform-0.5") {
      o.uniformHalfSnr = r.errors.snr;
      o.uniformHalfNonzero = double(r.stats.samplesNonzero);
    }
    if (r.label == "adaptive-q2-W4") {
      o.adaptiveQ2Snr = r.errors.snr;
      o.adaptiveQ2Nonzero = double(r.stats.samplesNonzero);
    }
  }
  const auto uniform = modeFront(c, "uniform");
  o.dominance = frontDominates(modeFront(c, "adaptive"), uniform);
  o.composite = compareFronts(modeFront(c, "adaptive"), uniform);
  o.paper = compareFronts(modeFront(c, "paper"), uniform);
  printFront("composite", o.composite);
  printFront("paper", o.paper);
  // Wall time at equal SNR (fronts of seconds against SNR, skipping on for both).
  const auto timeFront = [&](const std::string& mode) {
    std::vector<std::pair<double, double>> points;
    for (const SweepRun& r : c.runs)
      if (r.mode == mode) points.emplace_back(r.stats.renderSeconds, r.errors.snr);
    return paretoFront(points);
  };
  const FrontComparison time = compareFronts(timeFront("adaptive"), timeFront("uniform"));
  const FrontComparison paperTime = compareFronts(timeFront("paper"), timeFront("uniform"));
  std::printf("wall time at equal SNR against uniform: composite %.3f, paper %.3f (geometric means)\n",
              time.samplesRatio, paperTime.samplesRatio);
  std::fflush(stdout);
  CHECK(c.truthGoodEnough);
  CHECK(fs::exists(dir / "index.html"));
  return o;
}

}  // namespace

TEST_CASE("compare sweep on hipip", "[bench]") {
  for (const std::string& family : kFamilies) {
    if (smallConfig() && family == "_banded") continue;
    runScene(hipipScene(), family);
  }
}

TEST_CASE("compare sweep on the tooth", "[bench]") {
  if (smallConfig()) return;
  for (const std::string& family : kFamilies) runScene(toothScene(), family);
}

TEST_CASE("compare sweep on neghip", "[bench]") {
  if (smallConfig()) return;
  for (const std::string& family : kFamilies) runScene(neghipScene(), family);
}

TEST_CASE("compare sweep on headsq", "[bench]") {
  if (smallConfig()) return;
  for (const std::string& family : kFamilies) runScene(headsqScene(), family);
}

TEST_CASE("compare sweep on the cloud", "[bench]") {
  if (smallConfig()) return;
  for (const std::string& family : kFamilies) runScene(cloudScene(), family);
}

TEST_CASE("compare sweep on nucleon", "[bench]") {
  if (smallConfig()) return;
  for (const std::string& family : kFamilies)
    runScene(bundledScene("nucleon", "nucleon_41x41x41_uint8.raw", "nucleon", 30, 20, {0, 1, 0}), family);
}

TEST_CASE("compare sweep on shaded scenes", "[bench]") {
  // Gradient shading (issue 16): the shaded presets' material turns it on for every render of the
  // sweep, truths included; the fronts show what the unshaded step bounds leave out (docs/sampling.md).
  if (smallConfig()) return;
  Scene tooth = toothScene(), head = headsqScene();
  tooth.name = tooth.preset = "tooth_shaded";
  head.name = head.preset = "headsq_shaded";
  runScene(tooth, "");
  runScene(head, "");
}

TEST_CASE("compare sweep on Marschner-Lobb 41^3", "[bench]") {
  if (smallConfig()) return;
  for (const std::string& family : kFamilies) runScene(marschnerLobbScene(41), family);
}
