/// @file target_bench.h
/// The target-SNR benchmark (compare_bench's "rendering to a target SNR" case): renderToTarget()
/// against a sweep of fixed plans (uniform steps and adaptive q, skipping on) on one scene, each
/// measured against a precise truth (the reference integrator at 1/64 voxel); and the error
/// estimate's accuracy over the sweep's plans from uniform step 1 to 1/4 and adaptive q 1.
#pragma once

#include "support/bench_scene.h"

#include <nyqvol/evaluation/metrics.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/render/target_snr.h>
#include <nyqvol/theory/presets.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

namespace nyqvol::test {

struct TargetBenchRow {
  double targetDb = 0.0, trueSnrDb = 0.0, estimatedSnrDb = 0.0, seconds = 0.0;
  std::string plan;
  int passes = 0;
  double fixedSeconds = 0.0;  ///< the fastest fixed plan of the sweep whose true SNR reaches the target
  std::string fixedPlan;
  double pilotSamples = 0.0, samples = 0.0, fixedSamples = 0.0;  ///< the work behind the times
  std::string rounds;  ///< pilot ladders per candidate (uniform/global/adaptive)
};

/// One fixed plan of the sweep: its true SNR, its estimate and its best time of `repeats`.
struct FixedPlan {
  std::string name;
  StepPolicy step;
  double trueSnrDb = 0.0, estimatedSnrDb = 0.0, seconds = 0.0, samples = 0.0;
  bool inEstimateRange = false;  ///< uniform 1 to 1/4 or adaptive q 1
};

/// The sweep: uniform steps 2^(-k/4) from 2 to 1/16 and adaptive q 2^(k/4) from 1/2 to 16.
inline std::vector<FixedPlan> fixedPlans() {
  std::vector<FixedPlan> plans;
  char name[64];
  for (int k = -4; k <= 16; ++k) {
    const double s = std::exp2(-k / 4.0);
    std::snprintf(name, sizeof name, "uniform step %.4g", s);
    plans.push_back({name, UniformStep{s}, 0, 0, 0, 0, s <= 1.0 && s >= 0.25});
  }
  for (int k = -4; k <= 16; ++k) {
    const double q = std::exp2(k / 4.0);
    std::snprintf(name, sizeof name, "adaptive q %.4g", q);
    plans.push_back({name, AdaptiveStep{q}, 0, 0, 0, 0, k == 0});
  }
  return plans;
}

/// Best of `repeats` (setup + render seconds, the analysis built once before).
template <class F>
double bestSeconds(int repeats, F&& run) {
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < repeats; ++i) best = std::min(best, run());
  return best;
}

struct TargetBench {
  RayCaster caster;
  Camera camera;
  int size;
  bool shaded;
  Image truth;
  TargetBench(const Scene& scene, bool shade, int px)
      : caster(scene.volume(), TransferFunction::load(resolveTransferFunction(scene.preset))),
        camera(cameraFor(caster.volume(), scene)),
        size(px),
        shaded(shade),
        truth(1, 1) {
    RenderOptions o = options(UniformStep{1.0 / 64.0});
    o.engine.integrator = Integrator::Reference;
    truth = caster.render(camera, size, size, o).image;
  }
  RenderOptions options(const StepPolicy& step) const {
    RenderOptions o;
    o.step = step;
    o.shading.enabled = shaded;
    o.estimateError = false;
    return o;
  }

  /// Every fixed plan's truth, estimate and best time.
  std::vector<FixedPlan> sweep(int repeats) const {
    std::vector<FixedPlan> plans = fixedPlans();
    for (FixedPlan& p : plans) {
      RenderOptions o = options(p.step);
      o.estimateError = true;
      const auto r = caster.render(camera, size, size, o);
      p.trueSnrDb = paperSnr(truth, r.image);
      p.estimatedSnrDb = *r.stats.estimatedSnrDb;
      p.samples = double(r.stats.samples);
      p.seconds = bestSeconds(repeats, [&] {
        const auto t = caster.render(camera, size, size, options(p.step)).stats;
        return t.setupSeconds + t.renderSeconds;
      });
    }
    return plans;
  }

  TargetBenchRow target(double db, const std::vector<FixedPlan>& plans, int repeats) const {
    TargetBenchRow row;
    row.targetDb = db;
    const TargetResult first = renderToTarget(caster, camera, size, size, options(UniformStep{}), db);
    row.trueSnrDb = paperSnr(truth, first.result.image);
    row.estimatedSnrDb = first.estimatedSnrDb;
    row.plan = targetPlanName(first.plan);
    row.passes = first.passes;
    row.pilotSamples = double(first.pilotSamples);
    row.samples = double(first.result.stats.samples);
    for (const TargetCandidate& c : first.candidates)
      row.rounds += (row.rounds.empty() ? "" : "/") + std::to_string(c.pilotRounds);
    row.seconds = bestSeconds(
        repeats, [&] { return renderToTarget(caster, camera, size, size, options(UniformStep{}), db).seconds; });
    row.fixedSeconds = std::numeric_limits<double>::infinity();
    for (const FixedPlan& p : plans)
      if (p.trueSnrDb >= db && p.seconds < row.fixedSeconds) {
        row.fixedSeconds = p.seconds;
        row.fixedPlan = p.name;
        row.fixedSamples = p.samples;
      }
    return row;
  }
};

inline void printTargetRow(const std::string& scene, const TargetBenchRow& r) {
  std::printf(
      "%-14s target %4.1f dB: %-22s true %6.2f est %6.2f passes %d  %.4f s | fastest fixed %-20s %.4f s"
      " | ratio %.2f | samples: pilots %.2f + plan %.2f of the fixed plan's | ladders %s\n",
      scene.c_str(), r.targetDb, r.plan.c_str(), r.trueSnrDb, r.estimatedSnrDb, r.passes, r.seconds,
      r.fixedPlan.c_str(), r.fixedSeconds, r.seconds / r.fixedSeconds, r.pilotSamples / r.fixedSamples,
      r.samples / r.fixedSamples, r.rounds.c_str());
}

}  // namespace nyqvol::test
