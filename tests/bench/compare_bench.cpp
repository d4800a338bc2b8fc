// The compare sweep as a benchmark (ctest label "bench"): per data set and transfer-function
// family (gentle, sharp, banded presets), the ground truth, uniform steps, adaptive with the
// composite and with the paper's bound (and global and kraus for the gentle presets), printed as a
// table with the fronts compared at equal samples and at equal SNR. Reports go to
// <build>/bench/<name>/. Run times are printed, never asserted. The claims the README and
// docs/sampling.md make from it (the default adaptive sampling's median samples ratio against
// uniform at equal SNR and its worst SNR gap, per case) are checked (claims(), below), and the
// hold-out volumes (support/holdout_volumes.h) run beside the bundled data.
//
// NYQVOL_BENCH=small (what CI runs) renders hipip (gentle and sharp) at 32x32; anything else runs
// every data set, family and hold-out at 64x64 (NYQVOL_BENCH_SIZE=N for N x N; claims are checked
// at their own size only).
#include <nyqvol/evaluation/evaluation.h>
#include <nyqvol/theory/presets.h>

#include "support/bench_scene.h"
#include "support/holdout_volumes.h"
#include "support/target_bench.h"

#include <nyqvol/evaluation/metrics.h>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <vector>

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

/// The image side: NYQVOL_BENCH_SIZE=N renders N x N instead (a quicker or finer full sweep).
int benchSize() {
  const char* sizeOverride = std::getenv("NYQVOL_BENCH_SIZE");
  return sizeOverride ? std::max(8, std::atoi(sizeOverride)) : smallConfig() ? 32 : 64;
}

/// The sweep of a case (runCase) and of the refinement study: sharp and banded functions (any
/// family but the gentle one) reach further.
SweepConfig sweepConfig(bool gentle) {
  // The fast integrator, as users render; adaptive-* take the composite bound and paper-* the
  // paper's, both one step per macro-cell. The uniform steps and q reach far enough for the
  // fronts to overlap; global and kraus only for the gentle presets (their step is uniform).
  SweepConfig config;
  config.uniformSteps = {4.0, 2.0, 1.0, 0.5, 0.25, 0.125, 0.0625};
  config.oversampling = {0.25, 0.5, 1.0, 2.0, 4.0};
  config.windows = {4};
  config.preintegratedSteps.clear();
  config.global = config.kraus = gentle;
  if (!gentle) {
    // Narrow peaks: uniform reaches few dB at coarse steps and adaptive many at low q, so both
    // sweeps reach further for the fronts to overlap.
    config.uniformSteps.push_back(1.0 / 32.0);
    config.oversampling.insert(config.oversampling.begin(), {0.0625, 0.125});
  }
  // Sharp functions need finer truths (each refinement halves the step; 6 reach 1/1024).
  config.maxTruthRefinements = 6;
  return config;
}

Outcome runCase(const std::string& name, const RayCaster& caster, const std::string& preset, const Camera& camera,
                bool gentle);

Outcome runScene(const Scene& scene, const std::string& family) {
  const Volume volume = scene.volume();
  const std::string preset = scene.preset + family;
  const RayCaster caster(volume, TransferFunction::load(resolveTransferFunction(preset)));
  return runCase(scene.name + family, caster, preset, cameraFor(volume, scene), family.empty());
}

/// The side-by-side figures of a case against uniform (adaptiveFigures) and the claims they
/// are checked against (checkClaims), defined below.
struct AdaptiveFigures;
AdaptiveFigures adaptiveFigures(const Comparison& c, const std::string& mode);
void checkClaims(const std::string& name, int size, const Comparison& c);

Outcome runCase(const std::string& name, const RayCaster& caster, const std::string& preset, const Camera& camera,
                bool gentle) {
  const int size = benchSize();
  const Volume& volume = caster.volume();
  const SweepConfig config = sweepConfig(gentle);
  const Comparison c = runComparison(caster, camera, size, size, config);
  const fs::path dir = fs::path(NYQVOL_BENCH_OUT_DIR) / name;
  fs::create_directories(dir.parent_path());
  writeReport(c, {volume.name(), preset, camera, "compare_bench " + name, size, size}, dir, /*overwrite=*/true);

  std::printf("\n== %s, %s (%dx%d) truth: uniform %g, convergence %.2f dB, best sweep %.2f dB%s ==\n", name.c_str(),
              preset.c_str(), size, size, c.truthStepVoxels, c.truthConvergenceSnr, c.bestSweepSnr,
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
  checkClaims(name, size, c);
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

// ---------------------------------------------------------------------------------------------
// The claims the README and docs/sampling.md make from this bench, checked against its figures,
// and the hold-out volumes (tests/support/holdout_volumes.h) no step rule was tuned on.

namespace {

/// A front's samples against another's at equal SNR, over the SNR range both cover (a grid of
/// 0.25 dB, samples interpolated in log samples, as compareFronts()): the median ratio, and the
/// worst SNR gap at b's points (compareFronts()).
struct RatioFigures {
  double median = std::numeric_limits<double>::quiet_NaN();
  double mean = std::numeric_limits<double>::quiet_NaN();  ///< geometric
  double worstGap = std::numeric_limits<double>::quiet_NaN();
  double overlapDb = 0.0;
};

RatioFigures ratioFigures(const std::vector<std::pair<double, double>>& a,
                          const std::vector<std::pair<double, double>>& b) {
  RatioFigures out;
  const FrontComparison f = compareFronts(a, b);
  out.mean = f.samplesRatio;
  out.worstGap = f.worstSnrGap;
  out.overlapDb = f.overlapDb;
  out.median = f.medianSamplesRatio;
  return out;
}

/// A case's adaptive mode against uniform: samples with tau > 0 and wall time.
struct AdaptiveFigures {
  RatioFigures samples, seconds;
};

AdaptiveFigures adaptiveFigures(const Comparison& c, const std::string& mode) {
  const auto timeFront = [&](const std::string& m) {
    std::vector<std::pair<double, double>> points;
    for (const SweepRun& r : c.runs)
      if (r.mode == m) points.emplace_back(r.stats.renderSeconds, r.errors.snr);
    return paretoFront(points);
  };
  return {ratioFigures(modeFront(c, mode), modeFront(c, "uniform")),
          ratioFigures(timeFront(mode), timeFront("uniform"))};
}

/// One claim: at image size `size`, the default adaptive sampling (mode "adaptive") of case
/// `name` needs at most `ratio` times uniform's samples with tau > 0 at equal SNR (the median over
/// the shared SNR range), and its front is nowhere more than -gapDb below uniform's.
struct Claim {
  std::string name;
  int size;
  double ratio;
  double gapDb;
};

/// The claims, as the README and docs/sampling.md state them (the measured figure rounded up to
/// the next 0.01, the gap down to the next 0.1 dB): sample counts and SNRs are deterministic, so
/// a change to a step rule that moves a figure past its claim fails here, and the text must be
/// changed with the figure. NYQVOL_BENCH=small checks the 32x32 ones.
const std::vector<Claim>& claims() {
  // Measured 2026-12-24 (docs/sampling.md, "Both bounds against uniform stepping").
  static const std::vector<Claim> all = {
      {"hipip", 32, 0.83, 1.1},
      {"hipip_sharp", 32, 0.83, -0.1},
      {"headsq", 64, 1.12, -1.2},
      {"headsq_banded", 64, 0.94, -0.1},
      {"headsq_shaded", 64, 1.16, -1.3},
      {"headsq_sharp", 64, 1.01, -0.4},
      {"hipip", 64, 0.80, 1.0},
      {"hipip_banded", 64, 0.65, 0.9},
      {"hipip_sharp", 64, 0.78, -0.2},
      {"holdout_ct", 64, 0.96, 0.0},
      {"holdout_ct_sharp", 64, 1.00, -0.5},
      {"holdout_flame", 64, 0.60, 4.4},
      {"holdout_flame_sharp", 64, 0.96, -0.1},
      {"holdout_mr", 64, 1.00, 0.0},
      {"holdout_mr_sharp", 64, 0.85, 0.0},
      {"holdout_turbulence", 64, 1.01, -0.6},
      {"holdout_turbulence_sharp", 64, 0.95, 0.1},
      {"marschner_lobb_41", 64, 1.11, -1.1},
      {"marschner_lobb_41_banded", 64, 1.00, -0.2},
      {"marschner_lobb_41_sharp", 64, 0.99, 0.0},
      {"neghip", 64, 0.86, 0.9},
      {"neghip_banded", 64, 0.78, 0.1},
      {"neghip_sharp", 64, 0.82, 0.0},
      {"nucleon", 64, 0.82, 1.4},
      {"nucleon_banded", 64, 0.87, 0.3},
      {"nucleon_sharp", 64, 0.99, -0.3},
      {"tooth", 64, 0.97, 0.2},
      {"tooth_banded", 64, 0.93, -0.1},
      {"tooth_shaded", 64, 1.07, -1.1},
      {"tooth_sharp", 64, 1.00, -0.4},
      {"wdas_cloud", 64, 0.84, 1.1},
      {"wdas_cloud_banded", 64, 0.94, 0.2},
      {"wdas_cloud_sharp", 64, 0.97, -0.4},
  };
  return all;
}

void checkClaims(const std::string& name, int size, const Comparison& c) {
  const AdaptiveFigures f = adaptiveFigures(c, "adaptive");
  const AdaptiveFigures p = adaptiveFigures(c, "paper");
  std::printf(
      "claims %s %d: adaptive samples median %.3f, worst gap %+.2f dB, time median %.3f; paper samples "
      "median %.3f, worst gap %+.2f dB\n",
      name.c_str(), size, f.samples.median, f.samples.worstGap, f.seconds.median, p.samples.median, p.samples.worstGap);
  for (const Claim& claim : claims()) {
    if (claim.name != name || claim.size != size) continue;
    INFO(name << " at " << size << "x" << size << ": the stated median samples ratio " << claim.ratio
              << " and worst gap " << claim.gapDb << " dB");
    CHECK(f.samples.median <= claim.ratio);
    CHECK(f.samples.worstGap >= claim.gapDb);
  }
}

/// A hold-out's case: its gentle or sharp function, the orbit view the bundled potentials take.
void runHoldout(const HoldoutVolume& h, bool gentle) {
  const RayCaster caster(h.volume, gentle ? h.gentle : h.sharp);
  const Scene view{h.name, {}, "", 30, 20, {0, 1, 0}};
  runCase(h.name + (gentle ? "" : "_sharp"), caster, gentle ? h.gentle.name() : h.sharp.name(),
          cameraFor(h.volume, view), gentle);
}

}  // namespace

TEST_CASE("compare sweep on the hold-out volumes", "[bench]") {
  if (smallConfig()) return;
  for (const std::string& name : holdoutNames()) {
    const HoldoutVolume h = holdoutByName(name);
    runHoldout(h, true);
    runHoldout(h, false);
  }
}

// The refinement study (docs/theory.md, "Refinements of the per-cell steps"): not run by ctest
// (a hidden tag). `compare_bench "[.study]"` renders each case's truth and uniform sweep once,
// then the composite bound with each set of refinements over the sweep's q, and prints the
// median samples and time ratios against uniform. NYQVOL_STUDY=name/name picks cases (bundled
// "hipip", "tooth_sharp", ... or hold-outs "holdout_ct", "holdout_mr_sharp", ...) and
// NYQVOL_STUDY_VARIANTS=list/list the refinement lists (parseAdaptiveRefinements()).
namespace {

struct StudyCase {
  std::string name;
  std::shared_ptr<RayCaster> caster;
  Camera camera;
  bool gentle;
};

StudyCase studyCase(const std::string& name) {
  const bool sharp = name.size() > 6 && name.substr(name.size() - 6) == "_sharp";
  const std::string base = sharp ? name.substr(0, name.size() - 6) : name;
  if (base.rfind("holdout_", 0) == 0) {
    HoldoutVolume h = holdoutByName(base);
    const Scene view{h.name, {}, "", 30, 20, {0, 1, 0}};
    const Camera camera = cameraFor(h.volume, view);
    auto caster = std::make_shared<RayCaster>(h.volume, sharp ? h.sharp : h.gentle);
    return {name, caster, camera, !sharp};
  }
  std::map<std::string, Scene> scenes = {{"hipip", hipipScene()},   {"tooth", toothScene()},
                                         {"neghip", neghipScene()}, {"headsq", headsqScene()},
                                         {"cloud", cloudScene()},   {"marschner_lobb", marschnerLobbScene(41)}};
  const Scene& scene = scenes.at(base);
  const Volume volume = scene.volume();
  auto caster = std::make_shared<RayCaster>(
      volume, TransferFunction::load(resolveTransferFunction(scene.preset + (sharp ? "_sharp" : ""))));
  return {name, caster, cameraFor(volume, scene), !sharp};
}

/// Best of three single-thread render times (seconds) and the image of one render.
RayCaster::Result timedRender(const StudyCase& s, int size, RenderOptions options) {
  options.estimateError = false;
  options.execution.threads = 1;
  RayCaster::Result best = s.caster->render(s.camera, size, size, options);
  for (int i = 0; i < 2; ++i) {
    RayCaster::Result r = s.caster->render(s.camera, size, size, options);
    if (r.stats.renderSeconds < best.stats.renderSeconds) best = std::move(r);
  }
  return best;
}

void runStudy(const StudyCase& s, const std::vector<std::string>& variants) {
  const int size = benchSize();
  SweepConfig config = sweepConfig(s.gentle);
  config.global = config.kraus = false;
  config.paperAdaptive = false;
  config.measureIntegrator = false;
  config.estimateError = false;
  config.oversampling = {0.5};  // the truth and uniform's runs are what the study takes from it
  const Comparison c = runComparison(*s.caster, s.camera, size, size, config);
  std::vector<std::pair<double, double>> uniformSamples, uniformSeconds;
  for (double step : config.uniformSteps) {
    RenderOptions options;
    options.step = UniformStep{step};
    const RayCaster::Result r = timedRender(s, size, options);
    const double snr = paperSnr(c.truth, r.image);
    uniformSamples.emplace_back(double(r.stats.samplesNonzero), snr);
    uniformSeconds.emplace_back(r.stats.renderSeconds, snr);
  }
  const auto uniformS = paretoFront(uniformSamples), uniformT = paretoFront(uniformSeconds);
  std::vector<double> qs = sweepConfig(s.gentle).oversampling;
  qs.push_back(8.0);
  for (const std::string& variant : variants) {
    std::vector<std::pair<double, double>> samples, seconds;
    for (const AdaptiveBound bound : {AdaptiveBound::Composite}) {
      for (double q : qs) {
        AdaptiveStep step{q, 4, kDefaultMinStepVoxels, bound};
        parseAdaptiveRefinements(variant, step);
        RenderOptions options;
        options.step = step;
        const RayCaster::Result r = timedRender(s, size, options);
        const double snr = paperSnr(c.truth, r.image);
        samples.emplace_back(double(r.stats.samplesNonzero), snr);
        seconds.emplace_back(r.stats.renderSeconds, snr);
      }
    }
    const RatioFigures n = ratioFigures(paretoFront(samples), uniformS);
    const RatioFigures t = ratioFigures(paretoFront(seconds), uniformT);
    std::printf("study %-26s %-34s samples median %.3f mean %.3f gap %+.2f dB over %.1f dB | time median %.3f\n",
                s.name.c_str(), variant.c_str(), n.median, n.mean, n.worstGap, n.overlapDb, t.median);
    std::fflush(stdout);
  }
}

std::vector<std::string> splitList(const std::string& list) {
  std::vector<std::string> out;
  std::size_t at = 0;
  while (at <= list.size()) {
    const std::size_t bar = list.find('/', at);
    out.push_back(list.substr(at, bar == std::string::npos ? std::string::npos : bar - at));
    if (bar == std::string::npos) break;
    at = bar + 1;
  }
  return out;
}

}  // namespace

TEST_CASE("refinements of the adaptive steps against uniform", "[.study]") {
  const char* cases = std::getenv("NYQVOL_STUDY");
  const char* variants = std::getenv("NYQVOL_STUDY_VARIANTS");
  const std::vector<std::string> names =
      splitList(cases ? cases
                      : "hipip/hipip_sharp/tooth/tooth_sharp/holdout_ct/holdout_ct_sharp/holdout_mr/"
                        "holdout_mr_sharp/holdout_turbulence/holdout_turbulence_sharp/holdout_flame/"
                        "holdout_flame_sharp");
  const std::vector<std::string> list =
      splitList(variants ? variants
                         : "none/auto/balance/transmittance/balance,transmittance/pow2/balance,pow2/"
                           "cell-band/amplitude");
  for (const std::string& name : names) runStudy(studyCase(name), list);
}

TEST_CASE("rendering to a target SNR against the fastest fixed plan of a sweep", "[bench]") {
  // The plan renderToTarget() chooses for 35 and 45 dB against a sweep of uniform steps and
  // adaptive q (skipping on), each against the reference at 1/64 voxel (support/target_bench.h); and
  // the error estimate of the sweep's plans from uniform step 1 to 1/4 and adaptive q 1.
  const int size = smallConfig() ? 64 : 256;
  std::vector<std::pair<Scene, bool>> scenes = {{toothScene(), false}};
  if (!smallConfig()) scenes.insert(scenes.end(), {{toothScene(), true}, {hipipScene(), false}});
  for (const auto& [scene, shaded] : scenes) {
    const TargetBench bench(scene, shaded, size);
    const std::vector<FixedPlan> plans = bench.sweep(3);
    for (const FixedPlan& p : plans)
      if (p.inEstimateRange) {
        INFO(scene.name << ", " << p.name << ": true " << p.trueSnrDb << ", estimate " << p.estimatedSnrDb);
        CHECK(std::abs(p.estimatedSnrDb - p.trueSnrDb) <= 1.5);
      }
    for (const double db : {35.0, 45.0}) {
      const TargetBenchRow row = bench.target(db, plans, 3);
      printTargetRow(scene.name + (shaded ? " shaded" : ""), row);
      CHECK(row.trueSnrDb >= db - 1.0);
    }
  }
}
