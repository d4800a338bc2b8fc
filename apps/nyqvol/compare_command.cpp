#include "compare_command.h"

#include "cli_common.h"
#include "distributed.h"
#include "number_list.h"

#include <nyqvol/core/file_identity.h>
#include <nyqvol/core/image.h>
#include <nyqvol/evaluation/evaluation.h>
#include <nyqvol/output/report_folder.h>

#include <chrono>
#include <cmath>
#include <cstdio>

namespace nyqvol::app {

void addCompareCommand(CLI::App& app, CompareArgs& compare) {
  CLI::App* compareCmd = app.add_subcommand(
      "compare", "Render a fine-step ground truth and a sweep of step policies; report SNR against samples");
  addSceneOptions(compareCmd, compare.scene, "128x128");
  compareCmd->add_option("--report", compare.report, "Report folder (index.html, results.csv/json, plots, images)")
      ->required();
  compareCmd->add_flag("--overwrite", compare.overwrite,
                       "Replace DIR when it holds an earlier nyqvol report and nothing else (never anything else)");
  compareCmd->add_option("--steps", compare.steps, "Uniform steps in voxels, comma separated ('none' for none)")
      ->delimiter(',')
      ->allow_extra_args(false)
      ->default_str(joinItems(compare.steps));
  compareCmd->add_option("--oversample", compare.oversample, "Oversampling factors q for global, kraus, adaptive")
      ->delimiter(',')
      ->allow_extra_args(false)
      ->default_str(joinItems(compare.oversample));
  compareCmd->add_option("--windows", compare.windows, "Adaptive windows W in voxels")
      ->delimiter(',')
      ->allow_extra_args(false)
      ->default_str(joinItems(compare.windows));
  compareCmd->add_option("--preintegrated-steps", compare.preSteps, "Pre-integrated steps in voxels ('none' for none)")
      ->delimiter(',')
      ->allow_extra_args(false)
      ->default_str(joinItems(compare.preSteps));
  compareCmd->add_option("--truth-step", compare.truthStep, "Ground-truth uniform step in voxels")
      ->capture_default_str();
  compareCmd
      ->add_option("--truth-refinements", compare.refinements,
                   "Halve the truth step up to this many times until it is 10 dB better than the sweep")
      ->capture_default_str();
  compareCmd->add_flag("--no-global", compare.noGlobal, "Leave out the global eq. 13 runs");
  compareCmd->add_flag("--no-kraus", compare.noKraus, "Leave out the Kraus runs");
  compareCmd->add_flag("--no-paper", compare.noPaper,
                       "Leave out the adaptive runs with the paper's bound (paper-qQ-WW; adaptive-* take the "
                       "composite one)");
  compareCmd->add_option("--min-step", compare.minStep, "Smallest step in voxels (Nyquist modes)")
      ->capture_default_str();
  compareCmd->add_option("--tf-bandwidth", compare.tfBandwidth, "Override v_g (cycles per data unit)");
  compareCmd->add_flag("--jitter", compare.jitter, "Jitter the first step of every ray");
  compareCmd->add_flag("--precise", compare.precise,
                       "Render the sweep with the reference integrator too (by default it takes the float hot loop, "
                       "and each fast run is rendered again with the reference to report the fast path's own error)");
  compareCmd->add_option("--threads", compare.threads, kThreadsHelp)->capture_default_str();
  compareCmd
      ->add_option("--max-samples", compare.maxSamples,
                   "Refuse, before rendering, a comparison whose renders (the truth with every "
                   "refinement, the sweep) may take more samples in all than this (0 = no limit)")
      ->capture_default_str();
  compareCmd->add_flag("--quiet,-q", compare.quiet, "No progress lines on stderr");
}

namespace {

/// What can be refused before the volume is loaded: the size, the report folder, mpirun.
void checkCompareArgs(const CompareArgs& a) {
  const glm::ivec2 requested = parseSize(a.scene.size);
  checkImageSize(requested.x, requested.y);
  if (a.report.empty()) throw UsageError("--report DIR is required");
  // Every rank would run the whole sweep and race for the one report folder.
  if (ranks().size > 1)
    throw UsageError("compare does not run under mpirun (" + std::to_string(ranks().size) +
                     " ranks): run it as one process; `nyqvol render` is the command that splits a volume over ranks");
  checkReportFolder(a.report, a.overwrite);  // before the sweep, not after it
}

/// The sweep the options ask for.
SweepConfig sweepConfigFromArgs(const CompareArgs& a) {
  SweepConfig config;
  config.uniformSteps = numberItems("--steps", a.steps);
  config.oversampling = numberItems("--oversample", a.oversample);
  config.windows.clear();
  for (double w : numberItems("--windows", a.windows)) {
    if (w != std::floor(w) || w < 1)
      throw UsageError("--windows '" + joinItems(a.windows) + "': windows are whole voxels >= 1");
    config.windows.push_back(int(w));
  }
  config.preintegratedSteps = numberItems("--preintegrated-steps", a.preSteps);
  config.global = !a.noGlobal;
  config.kraus = !a.noKraus;
  config.paperAdaptive = !a.noPaper;
  config.shading = shadingFromArgs(a.scene);
  config.clip = clipFromArgs(a.scene);
  config.truthStepVoxels = a.truthStep;
  config.maxTruthRefinements = a.refinements;
  config.minStepVoxels = a.minStep;
  config.tfBandwidth = a.tfBandwidth;
  config.jitter = a.jitter;
  config.threads = a.threads;
  config.maxSamples = a.maxSamples;
  config.integrator = a.precise ? Integrator::Reference : Integrator::Fast;
  return config;
}

/// The truth's convergence, one line per run, the dominance of the fronts, and the report's page.
void printComparison(const Comparison& c, const std::string& report) {
  std::printf("truth: uniform %g voxels, convergence %.2f dB vs best sweep %.2f dB (%s%s)\n", c.truthStepVoxels,
              c.truthConvergenceSnr, c.bestSweepSnr, c.truthGoodEnough ? "good enough" : "NOT good enough",
              c.truthRefinements ? ", refined automatically" : "");
  std::printf("%-22s %10s %12s %12s %9s %9s %9s %12s\n", "run", "step", "samples", "nonzero", "seconds", "SNR dB",
              "PSNR dB", "fast vs ref");
  for (const SweepRun& r : c.runs) {
    char own[32] = "-";  // not measured: the reference rendered it, or adaptive (another discretisation)
    if (!std::isnan(r.integratorSnr)) std::snprintf(own, sizeof own, "%.2f", r.integratorSnr);
    std::printf("%-22s %10.4g %12llu %12llu %9.3f %9.2f %9.2f %12s\n", r.label.c_str(), r.stepVoxels,
                (unsigned long long)r.stats.samples, (unsigned long long)r.stats.samplesNonzero, r.stats.renderSeconds,
                r.errors.snr, r.errors.psnr, own);
  }
  const Dominance d = frontDominates(modeFront(c, "adaptive"), modeFront(c, "uniform"));
  std::printf("adaptive front dominates uniform on %zu of %zu comparable points%s\n", d.dominated, d.compared,
              d.holds() ? " (dominates)" : "");
  std::printf("report: %s/index.html\n", report.c_str());
}

}  // namespace

int runCompare(const CompareArgs& a, const std::string& commandLine) {
  checkCompareArgs(a);
  SweepConfig config = sweepConfigFromArgs(a);
  const Scene scene = loadScene(a.scene);
  checkFolderHoldsNoInputs({"--report", a.report}, sceneInputs(a.scene, scene));
  if (scene.tf2d) {
    // Kraus and pre-integration are 1D constructions.
    config.kraus = false;
    config.preintegratedSteps.clear();
  }
  const RayCaster caster = scene.caster();
  const auto start = std::chrono::steady_clock::now();
  const Comparison c =
      runComparison(caster, scene.camera, scene.size.x, scene.size.y, config,
                    [&](std::size_t i, std::size_t n, const std::string& what) {
                      if (a.quiet) return;
                      const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
                      std::fprintf(stderr, "[%zu/%zu %6.1fs] %s\n", i + 1, n, t, what.c_str());
                    });
  ReportInfo info{
      scene.volume.sourcePath().string(), scene.tfName(), scene.camera, commandLine, scene.size.x, scene.size.y};
  writeReport(c, info, a.report, a.overwrite);

  printComparison(c, a.report);
  return 0;
}

}  // namespace nyqvol::app
