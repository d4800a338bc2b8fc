// The compare sweep as a benchmark (ctest label "bench"): per data set, the ground truth, uniform
// steps, global, kraus and adaptive over q and W, printed as a table with the Pareto relations.
// Reports go to <build>/bench/<name>/. Run times are printed, never asserted.
//
// NYQVOL_BENCH=small (what CI runs) renders hipip only at 32x32; anything else runs every data
// set at 96x96 and asserts the quality relations recorded in kExpected (measured; see README).
#include <nyqvol/evaluation/evaluation.h>
#include <nyqvol/theory/presets.h>

#include "support/bench_scene.h"

#include <catch2/catch.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>

using namespace nyqvol;
using namespace nyqvol::test;
namespace fs = std::filesystem;

namespace {

struct Outcome {
  Dominance dominance;
  double uniformHalfSnr = 0, uniformHalfNonzero = 0;
  double adaptiveQ2Snr = 0, adaptiveQ2Nonzero = 0, adaptiveQ2Seconds = 0;
  std::optional<double> uniformNonzeroAtQ2Snr, uniformSecondsAtQ2Snr;
  std::optional<double> adaptiveNonzeroAtHalfSnr;
};

Outcome runScene(const Scene& scene) {
  const int size = smallConfig() ? 32 : 96;
  const Volume volume = scene.volume();
  const RayCaster caster(volume, TransferFunction::load(resolveTransferFunction(scene.preset)));
  const Camera camera = cameraFor(volume, scene);
  // The paper's claims are about its rules: the sweep on the reference integrator, where adaptive
  // is the §4.1 two-lookup march (the fast path's per-cell bound is coarser; speed_bench
  // measures it).
  SweepConfig config;
  config.integrator = Integrator::Reference;
  if (smallConfig()) config.windows = {4};
  const Comparison c = runComparison(caster, camera, size, size, config);
  const fs::path dir = fs::path(NYQVOL_BENCH_OUT_DIR) / scene.name;
  fs::create_directories(dir.parent_path());
  writeReport(c, {volume.name(), scene.preset, camera, "compare_bench " + scene.name, size, size}, dir,
              /*overwrite=*/true);

  std::printf("\n== %s (%dx%d) truth: uniform %g, convergence %.2f dB, best sweep %.2f dB%s ==\n",
              scene.name.c_str(), size, size, c.truthStepVoxels, c.truthConvergenceSnr, c.bestSweepSnr,
              c.truthRefinements ? " (refined)" : "");
  std::printf("%-20s %9s %11s %11s %9s %8s\n", "run", "step", "samples", "nonzero", "seconds", "SNR dB");
  Outcome o;
  for (const SweepRun& r : c.runs) {
    std::printf("%-20s %9.4g %11llu %11llu %9.4f %8.2f\n", r.label.c_str(), r.stepVoxels,
                (unsigned long long)r.stats.samples, (unsigned long long)r.stats.samplesNonzero,
                r.stats.renderSeconds, r.errors.snr);
    if (r.label == "uniform-0.5") {
      o.uniformHalfSnr = r.errors.snr;
      o.uniformHalfNonzero = double(r.stats.samplesNonzero);
    }
    if (r.label == "adaptive-q2-W4") {
      o.adaptiveQ2Snr = r.errors.snr;
      o.adaptiveQ2Nonzero = double(r.stats.samplesNonzero);
      o.adaptiveQ2Seconds = r.stats.renderSeconds;
    }
  }
  const auto uniform = modeFront(c, "uniform"), adaptive = modeFront(c, "adaptive");
  o.dominance = frontDominates(adaptive, uniform);
  o.uniformNonzeroAtQ2Snr = samplesForSnr(uniform, o.adaptiveQ2Snr);
  o.adaptiveNonzeroAtHalfSnr = samplesForSnr(adaptive, o.uniformHalfSnr);
  std::vector<std::pair<double, double>> uniformTime;
  for (const SweepRun& r : c.runs)
    if (r.mode == "uniform") uniformTime.emplace_back(r.stats.renderSeconds, r.errors.snr);
  o.uniformSecondsAtQ2Snr = samplesForSnr(paretoFront(uniformTime), o.adaptiveQ2Snr);
  std::printf("adaptive front dominates uniform on %zu of %zu comparable points%s\n", o.dominance.dominated,
              o.dominance.compared, o.dominance.holds() ? " (dominates)" : "");
  std::printf("adaptive q=2 W=4: %.2f dB with %.0f nonzero samples; uniform 0.5: %.2f dB with %.0f\n",
              o.adaptiveQ2Snr, o.adaptiveQ2Nonzero, o.uniformHalfSnr, o.uniformHalfNonzero);
  if (o.uniformNonzeroAtQ2Snr)
    std::printf("uniform needs %.0f nonzero samples (%.2fx) and %.4f s (%.2fx) for adaptive q=2's SNR\n",
                *o.uniformNonzeroAtQ2Snr, *o.uniformNonzeroAtQ2Snr / o.adaptiveQ2Nonzero,
                o.uniformSecondsAtQ2Snr.value_or(0.0), o.uniformSecondsAtQ2Snr.value_or(0.0) / o.adaptiveQ2Seconds);
  if (o.adaptiveNonzeroAtHalfSnr)
    std::printf("adaptive front reaches uniform 0.5's SNR with %.0f nonzero samples (%.0f%% of uniform's)\n",
                *o.adaptiveNonzeroAtHalfSnr, 100.0 * *o.adaptiveNonzeroAtHalfSnr / o.uniformHalfNonzero);
  std::fflush(stdout);
  CHECK(c.truthGoodEnough);
  CHECK(fs::exists(dir / "index.html"));
  return o;
}

}  // namespace

TEST_CASE("compare sweep on hipip", "[bench]") {
  const Outcome o = runScene(hipipScene());
  if (smallConfig()) return;
  // Measured at 96x96 (README): the adaptive front dominates and reaches uniform 0.5's SNR with
  // fewer samples; at q = 2 itself it is more accurate than uniform 0.5 but takes more samples.
  CHECK(o.dominance.holds());
  REQUIRE(o.adaptiveNonzeroAtHalfSnr);
  CHECK(*o.adaptiveNonzeroAtHalfSnr < o.uniformHalfNonzero);
  CHECK(o.adaptiveQ2Snr >= o.uniformHalfSnr);
}

TEST_CASE("compare sweep on the tooth", "[bench]") {
  if (smallConfig()) return;
  const Outcome o = runScene(toothScene());
  // Measured (README): on this noisy CT the adaptive front does not dominate uniform's; q = 2 is
  // more accurate than uniform 0.5 but takes more samples. Only the latter is asserted.
  CHECK(o.adaptiveQ2Snr >= o.uniformHalfSnr);
}

TEST_CASE("compare sweep on neghip", "[bench]") {
  if (smallConfig()) return;
  runScene(neghipScene());
}

TEST_CASE("compare sweep on headsq", "[bench]") {
  if (smallConfig()) return;
  runScene(headsqScene());
}

TEST_CASE("compare sweep on the cloud", "[bench]") {
  if (smallConfig()) return;
  const Outcome o = runScene(cloudScene());
  // Measured (README): dominates; q = 2 is more accurate than uniform 0.5.
  CHECK(o.dominance.holds());
  CHECK(o.adaptiveQ2Snr >= o.uniformHalfSnr);
}

TEST_CASE("compare sweep on Marschner-Lobb 41^3", "[bench]") {
  if (smallConfig()) return;
  runScene(marschnerLobbScene(41));
}

TEST_CASE("compare sweep on Marschner-Lobb 128^3", "[bench]") {
  if (smallConfig()) return;
  // Measured (README): the front dominates on 2 of 3 points (3 of 3 before adaptive skipping moved
  // its sample positions), and q = 2 is *less* accurate than uniform 0.5 here; nothing to assert.
  runScene(marschnerLobbScene(128));
}
