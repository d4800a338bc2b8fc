#include <nyqvol/core/io.h>
#include <nyqvol/core/memory.h>
#include <nyqvol/core/numeric.h>
#include <nyqvol/evaluation/evaluation.h>
#include <nyqvol/output/image_io.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

namespace nyqvol {

namespace fs = std::filesystem;

namespace {

/// Options of a sweep render (the sweep's integrator), or with `integrator` set, of a truth render
/// (always the reference integrator).
RenderOptions optionsFor(const SweepConfig& config, StepPolicy policy,
                         std::optional<Integrator> integrator = std::nullopt) {
  RenderOptions o;
  o.step = policy;
  o.engine.integrator = integrator ? *integrator : config.integrator;
  o.execution.threads = config.threads;
  o.tfBandwidth = config.tfBandwidth;
  o.jitter = config.jitter;
  o.shading = config.shading;
  o.clip = config.clip;
  o.execution.maxSamples = config.maxSamples;
  // The truth chain and the integrator's reference renders estimate nothing.
  o.estimateError = !integrator && config.estimateError;
  return o;
}

/// The renders of a comparison: the truth chain (the truth at step s, its convergence render at
/// s/2, one more at half the last step per refinement) and the sweep; `run(i)` gives the sweep's
/// i-th label and policy. Refuses, naming the options, work over config.maxSamples or memory over
/// what is available, before anything renders.
template <class Run>
void checkComparisonWork(const RayCaster& caster, const Camera& camera, int width, int height,
                         const SweepConfig& config, std::size_t runs, const Run& run) {
  const int chainRenders = config.maxTruthRefinements + 2;
  const std::size_t renders = std::size_t(chainRenders) + runs;
  // Memory: every image the comparison keeps, with the largest derived data of one render (the
  // caster's cache holds it for later ones); writeReport() adds an error image and a PNG copy.
  const double pixels = double(width) * double(height);
  double largestRender = 0.0;
  for (std::size_t i = 0; i < runs; ++i)
    largestRender = std::max(largestRender, caster.memoryEstimate(width, height, optionsFor(config, run(i).second)));
  checkMemory(largestRender + double(runs + 1) * pixels * sizeof(glm::vec4) + pixels * (sizeof(glm::vec4) + 4.0),
              "comparison at " + std::to_string(width) + "x" + std::to_string(height) + ": " +
                  std::to_string(runs + 2) + " images kept for the report");
  if (!(config.maxSamples > 0.0) || std::isinf(config.maxSamples)) return;
  // Work: the quick bound first (no pass over the pixels, nothing built); the tight one if needed.
  struct Total {
    double all = 0.0, chain = 0.0, largestRun = 0.0;
    std::string largestLabel;
  };
  std::vector<RenderOptions> options;  // the chain's renders, then the sweep's
  for (int k = 0; k < chainRenders; ++k)
    options.push_back(optionsFor(config, UniformStep{std::ldexp(config.truthStepVoxels, -k)}, Integrator::Reference));
  for (std::size_t i = 0; i < runs; ++i) options.push_back(optionsFor(config, run(i).second));
  const auto total = [&](RayCaster::Bound precision) {
    const std::vector<double> n = caster.sampleBounds(camera, width, height, options, precision);
    Total t;
    for (int k = 0; k < chainRenders; ++k) t.chain += n[std::size_t(k)];
    t.all = t.chain;
    for (std::size_t i = 0; i < runs; ++i) {
      const double r = n[std::size_t(chainRenders) + i];
      // A fast run measured against the reference renders twice.
      t.all += config.integrator == Integrator::Fast && config.measureIntegrator ? 2.0 * r : r;
      if (r > t.largestRun) {
        t.largestRun = r;
        t.largestLabel = run(i).first;
      }
    }
    return t;
  };
  Total t = total(RayCaster::Bound::Quick);
  if (t.all <= config.maxSamples) return;
  t = total(RayCaster::Bound::Tight);
  char chain[64], largest[64];
  std::snprintf(chain, sizeof chain, "%.3g", t.chain);
  std::snprintf(largest, sizeof largest, "%.3g", t.largestRun);
  checkSamples(t.all, config.maxSamples,
               "comparison of " + std::to_string(renders) + " renders at " + std::to_string(width) + "x" +
                   std::to_string(height) + " (truth step " + formatShort(config.truthStepVoxels) +
                   " voxels, --truth-step, with up to " + std::to_string(config.maxTruthRefinements) +
                   " refinements, --truth-refinements: about " + chain + " samples" +
                   (runs ? "; largest sweep run '" + t.largestLabel + "': about " + largest + " samples" : "") + ")");
}

void checkSweepConfig(const SweepConfig& config) {
  if (!(config.truthStepVoxels > 0.0) || !std::isfinite(config.truthStepVoxels))
    throw std::invalid_argument("truth step " + formatShort(config.truthStepVoxels) + ": must be positive");
  for (double s : config.uniformSteps)
    if (!(s > 0.0) || !std::isfinite(s))
      throw std::invalid_argument("uniform step " + formatShort(s) + ": must be positive and finite");
  if (config.maxTruthRefinements < 0 || config.maxTruthRefinements > kMaxTruthRefinements)
    throw std::invalid_argument("truth refinements " + std::to_string(config.maxTruthRefinements) +
                                " (SweepConfig::maxTruthRefinements, --truth-refinements): must be 0 to " +
                                std::to_string(kMaxTruthRefinements) + " (each doubles the truth's work)");
}

/// One render of the sweep, before it runs.
struct Planned {
  std::string mode, label;
  StepPolicy policy;
  double q = 0;
  int window = 0;
};

/// The sweep's renders in the order they run (and appear in the report).
std::vector<Planned> planSweep(const SweepConfig& config, bool shaded) {
  std::vector<Planned> plan;
  for (double s : config.uniformSteps) plan.push_back({"uniform", "uniform-" + formatShort(s), UniformStep{s}});
  if (!shaded)
    for (double s : config.preintegratedSteps)
      plan.push_back({"preintegrated", "preintegrated-" + formatShort(s), PreintegratedStep{s}});
  for (double q : config.oversampling) {
    if (config.global)
      plan.push_back({"global", "global-q" + formatShort(q), GlobalNyquistStep{q, config.minStepVoxels}, q});
    if (config.kraus) plan.push_back({"kraus", "kraus-q" + formatShort(q), KrausStep{q, config.minStepVoxels}, q});
    for (int w : config.windows)
      plan.push_back({"adaptive", "adaptive-q" + formatShort(q) + "-W" + std::to_string(w),
                      AdaptiveStep{q, w, config.minStepVoxels, AdaptiveBound::Composite}, q, w});
    if (config.paperAdaptive)
      for (int w : config.windows)
        plan.push_back({"paper", "paper-q" + formatShort(q) + "-W" + std::to_string(w),
                        AdaptiveStep{q, w, config.minStepVoxels, AdaptiveBound::Paper}, q, w});
  }
  if (plan.empty()) throw std::invalid_argument("the sweep is empty: give uniform steps or oversampling factors");
  return plan;
}

/// The comparison's renders, counted for the progress callback.
struct ComparisonRenderer {
  const RayCaster& caster;
  const Camera& camera;
  int width, height;
  const SweepConfig& config;
  const SweepProgress& progress;
  std::size_t total;  ///< the renders announced: the sweep's, the truth and its convergence
  std::size_t index = 0;

  /// The next render, announced as `what`.
  RayCaster::Result render(const std::string& what, StepPolicy policy,
                           std::optional<Integrator> integrator = std::nullopt) {
    if (progress) progress(index, total, what);
    ++index;
    return renderUncounted(policy, integrator);
  }
  RayCaster::Result renderUncounted(StepPolicy policy, std::optional<Integrator> integrator = std::nullopt) const {
    return caster.render(camera, width, height, optionsFor(config, policy, integrator));
  }
};

/// Renders one planned run of the sweep (and, when measured, its reference for the fast path's
/// own error).
SweepRun sweepRun(ComparisonRenderer& renderer, const Planned& p) {
  const SweepConfig& config = renderer.config;
  auto r = renderer.render(p.label, p.policy);
  SweepRun run;
  run.mode = p.mode;
  run.label = p.label;
  run.oversampling = p.q;
  run.windowVoxels = p.window;
  run.stats = r.stats;
  // The paper's adaptive rule is left out: its reference follows the two-lookup rule, another
  // discretisation than the fast path's per-cell one, so the difference would not be the float
  // error (that is measured over the same segments in tests/render/fast_march_test.cpp). The
  // composite bound walks the same cells on both integrators.
  if (config.measureIntegrator && r.stats.integrator == "fast" && p.mode != "paper") {
    if (renderer.progress)
      renderer.progress(renderer.index - 1, renderer.total,
                        p.label + " (reference integrator, for the fast path's own error)");
    const auto reference = renderer.renderUncounted(p.policy, Integrator::Reference);
    run.integratorSnr = paperSnr(reference.image, r.image);
  }
  run.stepVoxels = p.mode == "adaptive" || p.mode == "paper" ? r.stats.meanStepVoxels : r.stats.stepVoxels;
  run.image = std::move(r.image);
  return run;
}

/// Scores the runs against the truth and the truth against its convergence render `half`.
void scoreComparison(Comparison& c, const Image& half) {
  c.bestSweepSnr = -std::numeric_limits<double>::infinity();
  for (SweepRun& run : c.runs) {
    run.errors = compareImages(c.truth, run.image);
    c.bestSweepSnr = std::max(c.bestSweepSnr, run.errors.snr);
  }
  c.truthConvergenceSnr = paperSnr(half, c.truth);
  c.truthGoodEnough = c.truthConvergenceSnr >= c.bestSweepSnr + kTruthMarginDb;
}

/// Halves the truth step while the truth is not good enough and refinements are left.
void refineTruth(ComparisonRenderer& renderer, Comparison& c, RayCaster::Result& half) {
  while (!c.truthGoodEnough && c.truthRefinements < renderer.config.maxTruthRefinements) {
    // The half-step render becomes the truth; its own convergence needs a render at half again.
    c.truthStepVoxels /= 2;
    c.truth = std::move(half.image);
    c.truthStats = half.stats;
    ++c.truthRefinements;
    if (renderer.progress)
      renderer.progress(renderer.index, renderer.index + 1,
                        "refining the truth: uniform " + formatShort(c.truthStepVoxels / 2));
    ++renderer.index;
    half = renderer.renderUncounted(UniformStep{c.truthStepVoxels / 2}, Integrator::Reference);
    scoreComparison(c, half.image);
  }
}

}  // namespace

Comparison runComparison(const RayCaster& caster, const Camera& camera, int width, int height,
                         const SweepConfig& config, const SweepProgress& progress) {
  checkSweepConfig(config);
  const bool shaded =
      config.shading.enabled.value_or(!caster.transferFunction2D() && caster.transferFunction().material());
  const std::vector<Planned> plan = planSweep(config, shaded);
  for (const Planned& p : plan) validate(optionsFor(config, p.policy));
  checkComparisonWork(caster, camera, width, height, config, plan.size(),
                      [&](std::size_t i) { return std::make_pair(plan[i].label, plan[i].policy); });

  ComparisonRenderer renderer{caster, camera, width, height, config, progress, plan.size() + 2};
  Comparison c;
  c.truthStepVoxels = config.truthStepVoxels;
  auto truth = renderer.render("ground truth, uniform " + formatShort(c.truthStepVoxels),
                               UniformStep{c.truthStepVoxels}, Integrator::Reference);
  c.truth = std::move(truth.image);
  c.truthStats = truth.stats;
  for (const Planned& p : plan) c.runs.push_back(sweepRun(renderer, p));
  auto half = renderer.render("truth convergence, uniform " + formatShort(c.truthStepVoxels / 2),
                              UniformStep{c.truthStepVoxels / 2}, Integrator::Reference);
  scoreComparison(c, half.image);
  refineTruth(renderer, c, half);
  return c;
}

std::vector<std::pair<double, double>> paretoFront(std::vector<std::pair<double, double>> points) {
  points.erase(std::remove_if(points.begin(), points.end(),
                              [](const auto& p) { return !std::isfinite(p.first) || std::isnan(p.second); }),
               points.end());
  std::sort(points.begin(), points.end(), [](const auto& a, const auto& b) {
    return a.first < b.first || (a.first == b.first && a.second > b.second);
  });
  std::vector<std::pair<double, double>> front;
  for (const auto& p : points)
    if (front.empty() || p.second > front.back().second) front.push_back(p);
  return front;
}

namespace {

/// SNR of a front at n samples, linear in log n between its points; nullopt outside its range.
std::optional<double> frontSnrAt(const std::vector<std::pair<double, double>>& front, double n) {
  if (front.empty() || n < front.front().first || n > front.back().first) return std::nullopt;
  for (std::size_t i = 0; i + 1 < front.size(); ++i) {
    const auto& [n0, s0] = front[i];
    const auto& [n1, s1] = front[i + 1];
    if (n >= n0 && n <= n1) {
      if (n1 == n0) return std::max(s0, s1);
      const double t = (std::log(n) - std::log(n0)) / (std::log(n1) - std::log(n0));
      return s0 + t * (s1 - s0);
    }
  }
  return front.back().second;
}

}  // namespace

Dominance frontDominates(const std::vector<std::pair<double, double>>& a,
                         const std::vector<std::pair<double, double>>& b) {
  Dominance d;
  for (const auto& [n, snr] : b) {
    const auto s = frontSnrAt(a, n);
    if (!s) continue;
    ++d.compared;
    d.dominated += *s >= snr;
  }
  return d;
}

std::optional<double> samplesForSnr(const std::vector<std::pair<double, double>>& front, double snr) {
  for (std::size_t i = 0; i < front.size(); ++i) {
    if (front[i].second < snr) continue;
    if (i == 0) return front[0].first;
    const auto& [n0, s0] = front[i - 1];
    const auto& [n1, s1] = front[i];
    if (!std::isfinite(s1)) return n1;
    const double t = (snr - s0) / (s1 - s0);
    return std::exp(std::log(n0) + t * (std::log(n1) - std::log(n0)));
  }
  return std::nullopt;
}

FrontComparison compareFronts(const std::vector<std::pair<double, double>>& a,
                              const std::vector<std::pair<double, double>>& b) {
  FrontComparison c;
  for (const auto& [n, snr] : b) {
    const auto s = frontSnrAt(a, n);
    if (!s) continue;
    ++c.pointsCompared;
    const double gap = *s - snr;
    c.worstSnrGap = c.pointsCompared == 1 ? gap : std::min(c.worstSnrGap, gap);
  }
  // The SNR range each front covers (its points rise in SNR with samples), finite ends only.
  const auto range = [](const std::vector<std::pair<double, double>>& f) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const auto& p : f)
      if (std::isfinite(p.second)) {
        lo = std::min(lo, p.second);
        hi = std::max(hi, p.second);
      }
    return std::make_pair(lo, hi);
  };
  const auto [alo, ahi] = range(a);
  const auto [blo, bhi] = range(b);
  const double lo = std::max(alo, blo), hi = std::min(ahi, bhi);
  if (!(hi >= lo)) return c;
  c.overlapDb = hi - lo;
  constexpr double kGridDb = 0.25;
  double logSum = 0.0;
  std::vector<double> ratios;
  for (double snr = lo; snr <= hi + 1e-9; snr += kGridDb) {
    const auto na = samplesForSnr(a, std::min(snr, hi)), nb = samplesForSnr(b, std::min(snr, hi));
    if (!na || !nb || !(*nb > 0.0)) continue;
    const double ratio = *na / *nb;
    logSum += std::log(ratio);
    ratios.push_back(ratio);
    c.worstSamplesRatio = ratios.size() == 1 ? ratio : std::max(c.worstSamplesRatio, ratio);
  }
  if (ratios.empty()) return c;
  c.samplesRatio = std::exp(logSum / double(ratios.size()));
  std::sort(ratios.begin(), ratios.end());
  const std::size_t n = ratios.size();
  c.medianSamplesRatio = n % 2 ? ratios[n / 2] : 0.5 * (ratios[n / 2 - 1] + ratios[n / 2]);
  return c;
}

std::vector<std::pair<double, double>> modeFront(const Comparison& comparison, const std::string& mode) {
  std::vector<std::pair<double, double>> points;
  for (const SweepRun& r : comparison.runs)
    if (r.mode == mode) points.emplace_back(double(r.stats.samplesNonzero), r.errors.snr);
  return paretoFront(points);
}

}  // namespace nyqvol
