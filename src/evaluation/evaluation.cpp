#include <nyqvol/evaluation/evaluation.h>
#include <nyqvol/output/image_io.h>
#include <nyqvol/core/memory.h>
#include <nyqvol/core/numeric.h>
#include <nyqvol/core/io.h>
#include <nyqvol/output/plot.h>
#include <nyqvol/output/report_folder.h>

#include "render/camera/camera_json.h"

#include <nlohmann/json.hpp>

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
  o.integrator = integrator ? *integrator : config.integrator;
  o.threads = config.threads;
  o.tfBandwidth = config.tfBandwidth;
  o.jitter = config.jitter;
  o.shading = config.shading;
  o.clip = config.clip;
  o.maxSamples = config.maxSamples;
  return o;
}

double finiteOr(double x, double fallback) { return std::isfinite(x) ? x : fallback; }

/// JSON has no infinity: the SNR of identical images (infinite) is written as null, so that every
/// value of a numeric field is a number or null (docs/conventions.md).
nlohmann::json jsonNumber(double x) {
  if (std::isfinite(x)) return x;
  return nullptr;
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

  const std::size_t total = plan.size() + 2;
  std::size_t index = 0;
  auto render = [&](const std::string& what, StepPolicy policy, std::optional<Integrator> integrator = std::nullopt) {
    if (progress) progress(index, total, what);
    ++index;
    return caster.render(camera, width, height, optionsFor(config, policy, integrator));
  };

  Comparison c;
  c.truthStepVoxels = config.truthStepVoxels;
  auto truth = render("ground truth, uniform " + formatShort(c.truthStepVoxels), UniformStep{c.truthStepVoxels},
                      Integrator::Reference);
  c.truth = std::move(truth.image);
  c.truthStats = truth.stats;
  for (const Planned& p : plan) {
    auto r = render(p.label, p.policy);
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
      if (progress) progress(index - 1, total, p.label + " (reference integrator, for the fast path's own error)");
      const auto reference = caster.render(camera, width, height, optionsFor(config, p.policy, Integrator::Reference));
      run.integratorSnr = paperSnr(reference.image, r.image);
    }
    run.stepVoxels = p.mode == "adaptive" || p.mode == "paper" ? r.stats.meanStepVoxels : r.stats.stepVoxels;
    run.image = std::move(r.image);
    c.runs.push_back(std::move(run));
  }
  auto half = render("truth convergence, uniform " + formatShort(c.truthStepVoxels / 2),
                     UniformStep{c.truthStepVoxels / 2}, Integrator::Reference);
  auto score = [&] {
    c.bestSweepSnr = -std::numeric_limits<double>::infinity();
    for (SweepRun& run : c.runs) {
      run.errors = compareImages(c.truth, run.image);
      c.bestSweepSnr = std::max(c.bestSweepSnr, run.errors.snr);
    }
    c.truthConvergenceSnr = paperSnr(half.image, c.truth);
    c.truthGoodEnough = c.truthConvergenceSnr >= c.bestSweepSnr + kTruthMarginDb;
  };
  score();
  while (!c.truthGoodEnough && c.truthRefinements < config.maxTruthRefinements) {
    // The half-step render becomes the truth; its own convergence needs a render at half again.
    c.truthStepVoxels /= 2;
    c.truth = std::move(half.image);
    c.truthStats = half.stats;
    ++c.truthRefinements;
    if (progress) progress(index, index + 1, "refining the truth: uniform " + formatShort(c.truthStepVoxels / 2));
    ++index;
    half = caster.render(camera, width, height,
                         optionsFor(config, UniformStep{c.truthStepVoxels / 2}, Integrator::Reference));
    score();
  }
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
  int count = 0;
  for (double snr = lo; snr <= hi + 1e-9; snr += kGridDb) {
    const auto na = samplesForSnr(a, std::min(snr, hi)), nb = samplesForSnr(b, std::min(snr, hi));
    if (!na || !nb || !(*nb > 0.0)) continue;
    const double ratio = *na / *nb;
    logSum += std::log(ratio);
    ++count;
    c.worstSamplesRatio = count == 1 ? ratio : std::max(c.worstSamplesRatio, ratio);
  }
  if (count > 0) c.samplesRatio = std::exp(logSum / count);
  return c;
}

std::vector<std::pair<double, double>> modeFront(const Comparison& comparison, const std::string& mode) {
  std::vector<std::pair<double, double>> points;
  for (const SweepRun& r : comparison.runs)
    if (r.mode == mode) points.emplace_back(double(r.stats.samplesNonzero), r.errors.snr);
  return paretoFront(points);
}

const std::vector<std::string>& resultColumns() {
  static const std::vector<std::string> kColumns = {
      "mode",    "label",           "step_voxels", "oversampling", "window_voxels", "samples",
      "samples_nonzero", "seconds", "snr_db",      "psnr_db",      "rmse",          "max_abs_error",
      "mean_step_voxels"};
  return kColumns;
}

namespace {

std::string csvRow(const SweepRun& r) {
  std::ostringstream o;
  o << r.mode << ',' << r.label << ',' << formatShort(r.stepVoxels) << ',' << formatShort(r.oversampling) << ','
    << r.windowVoxels << ',' << r.stats.samples << ',' << r.stats.samplesNonzero << ','
    << formatShort(r.stats.renderSeconds) << ',' << formatShort(r.errors.snr) << ','
    << formatShort(r.errors.psnr) << ',' << formatShort(r.errors.rmse) << ',' << formatShort(r.errors.maxAbsError)
    << ',' << formatShort(r.stats.meanStepVoxels);
  return o.str();
}

std::string htmlEscape(const std::string& s) {
  std::string out;
  for (char ch : s) {
    switch (ch) {
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '&': out += "&amp;"; break;
      case '"': out += "&quot;"; break;
      default: out += ch;
    }
  }
  return out;
}

/// One series per mode (adaptive: per window, joining the q values), x from `x`.
Plot sweepPlot(const Comparison& c, const std::string& title, const std::string& xLabel,
               double (*x)(const SweepRun&)) {
  Plot plot;
  plot.title = title;
  plot.xLabel = xLabel;
  plot.yLabel = "paper SNR (dB) against the ground truth";
  plot.logX = true;
  std::map<std::string, PlotSeries> series;
  std::vector<std::string> order;
  for (const SweepRun& r : c.runs) {
    const std::string key =
        r.mode == "adaptive" || r.mode == "paper" ? r.mode + " W=" + std::to_string(r.windowVoxels) : r.mode;
    if (!series.count(key)) {
      order.push_back(key);
      series[key].label = key;
      series[key].dashed = r.mode == "kraus";
    }
    series[key].x.push_back(x(r));
    series[key].y.push_back(finiteOr(r.errors.snr, std::numeric_limits<double>::quiet_NaN()));
  }
  for (const std::string& key : order) {
    PlotSeries s = series[key];
    // Join points in order of x so each line reads left to right.
    std::vector<std::size_t> idx(s.x.size());
    for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = i;
    std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return s.x[a] < s.x[b]; });
    PlotSeries sorted = s;
    for (std::size_t i = 0; i < idx.size(); ++i) {
      sorted.x[i] = s.x[idx[i]];
      sorted.y[i] = s.y[idx[i]];
    }
    plot.series.push_back(sorted);
  }
  plot.markers.push_back({false, c.truthConvergenceSnr, "truth convergence (" + formatShort(c.truthStepVoxels) +
                                                            " vs " + formatShort(c.truthStepVoxels / 2) + ")", ""});
  return plot;
}

/// The shared error scale: the largest error of the uniform step-0.5 run if there is one (the
/// paper's reference), else of all runs, so brighter means worse than that reference.
double sharedErrorScale(const Comparison& c) {
  double scale = 0.0;
  for (const SweepRun& r : c.runs)
    if (r.label == "uniform-0.5") scale = r.errors.maxAbsError;
  if (scale <= 0.0)
    for (const SweepRun& r : c.runs) scale = std::max(scale, r.errors.maxAbsError);
  return scale;
}

void writeImages(const Comparison& c, const fs::path& tmp, double scale) {
  fs::create_directories(tmp / "images");
  fs::create_directories(tmp / "errors");
  writeImage(c.truth, tmp / "images" / "truth.png");
  for (const SweepRun& r : c.runs) {
    writeImage(r.image, tmp / "images" / (r.label + ".png"));
    writeImage(errorImage(c.truth, r.image, scale), tmp / "errors" / (r.label + ".png"));
  }
}

void writeCsv(const Comparison& c, const fs::path& path) {
  std::string csv;
  for (std::size_t i = 0; i < resultColumns().size(); ++i) csv += (i ? "," : "") + resultColumns()[i];
  csv += "\n";
  for (const SweepRun& r : c.runs) csv += csvRow(r) + "\n";
  writeTextFile(path, csv);
}

nlohmann::json runJson(const SweepRun& r) {
  return {{"mode", r.mode}, {"label", r.label}, {"step_voxels", r.stepVoxels},
          {"oversampling", r.oversampling}, {"window_voxels", r.windowVoxels},
          {"samples", r.stats.samples}, {"samples_nonzero", r.stats.samplesNonzero},
          {"seconds", r.stats.renderSeconds}, {"snr_db", jsonNumber(r.errors.snr)},
          {"psnr_db", jsonNumber(r.errors.psnr)}, {"rmse", r.errors.rmse},
          {"max_abs_error", r.errors.maxAbsError}, {"mean_step_voxels", r.stats.meanStepVoxels},
          {"integrator", r.stats.integrator}, {"integrator_snr_db", jsonNumber(r.integratorSnr)},
          {"stats", nlohmann::json::parse(r.stats.toJson())}};
}

}  // namespace

std::string resultsJson(const Comparison& c, const ReportInfo& info) {
  const Dominance dom = frontDominates(modeFront(c, "adaptive"), modeFront(c, "uniform"));
  nlohmann::ordered_json j;
  j["scene"] = {{"volume", info.volume}, {"transfer_function", info.transferFunction},
                {"camera", info.camera ? detail::cameraJson(*info.camera) : nlohmann::json()},
                {"width", info.width}, {"height", info.height}, {"command", info.commandLine}};
  j["truth"] = {{"step_voxels", c.truthStepVoxels},
                {"convergence_snr_db", jsonNumber(c.truthConvergenceSnr)},
                {"refinements", c.truthRefinements},
                {"good_enough", c.truthGoodEnough},
                {"best_sweep_snr_db", jsonNumber(c.bestSweepSnr)},
                {"margin_db", kTruthMarginDb},
                {"samples", c.truthStats.samples},
                {"seconds", c.truthStats.renderSeconds}};
  nlohmann::json runs = nlohmann::json::array();
  for (const SweepRun& r : c.runs) runs.push_back(runJson(r));
  j["runs"] = runs;
  j["adaptive_dominates_uniform"] = {{"uniform_points_compared", dom.compared},
                                     {"dominated", dom.dominated}, {"holds", dom.holds()}};
  return j.dump(2) + "\n";
}

namespace {

void writePlots(const Comparison& c, const fs::path& tmp) {
  writePlot(sweepPlot(c, "SNR against samples with tau > 0 (paper Fig. 6)", "samples_nonzero",
                      [](const SweepRun& r) { return double(r.stats.samplesNonzero); }),
            tmp / "snr_vs_samples.svg");
  writePlot(sweepPlot(c, "SNR against render time", "seconds",
                      [](const SweepRun& r) { return r.stats.renderSeconds; }),
            tmp / "snr_vs_seconds.svg");
}

/// The page's head and its paragraphs on the scene, the truth and the fronts.
void writeHtmlSummary(std::ostream& h, const Comparison& c, const ReportInfo& info, const Dominance& dom) {
  h << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>nyqvol compare: "
    << htmlEscape(info.volume) << "</title>\n<style>body{font-family:sans-serif;margin:2em;max-width:1400px}"
       "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}"
       "th{background:#eee}td.l{text-align:left}.grid{display:flex;flex-wrap:wrap;gap:12px}"
       ".cell{text-align:center;font-size:12px}.cell img{background:#000;display:block;width:"
    << std::min(info.width, 256) << "px;image-rendering:pixelated}</style></head><body>\n";
  h << "<h1>nyqvol compare</h1>\n<p>Volume <b>" << htmlEscape(info.volume) << "</b>, transfer function <b>"
    << htmlEscape(info.transferFunction) << "</b>, " << info.width << "x" << info.height << " pixels.<br>"
    << "Command: <code>" << htmlEscape(info.commandLine) << "</code></p>\n";
  h << "<p>Ground truth: uniform step " << formatShort(c.truthStepVoxels) << " voxels"
    << (c.truthRefinements ? " (refined " + std::to_string(c.truthRefinements) + "x automatically)" : "")
    << "; its convergence against step " << formatShort(c.truthStepVoxels / 2) << ": <b>"
    << formatShort(c.truthConvergenceSnr) << " dB</b>, best sweep result " << formatShort(c.bestSweepSnr)
    << " dB — " << (c.truthGoodEnough ? "good enough" : "<b>NOT</b> good enough")
    << " (CONVENTIONS: at least " << formatShort(kTruthMarginDb) << " dB better).</p>\n";
  h << "<p>Adaptive front dominates uniform's on " << dom.dominated << " of " << dom.compared
    << " comparable uniform points" << (dom.holds() ? " (dominates)." : ".") << "</p>\n";
  h << "<div class=\"grid\"><img src=\"snr_vs_samples.svg\" width=\"640\"><img src=\"snr_vs_seconds.svg\" "
       "width=\"640\"></div>\n";
}

/// The runs' table (the CSV's rows) and the grid of renders over their error images.
void writeHtmlRuns(std::ostream& h, const Comparison& c, double scale) {
  h << "<h2>Runs</h2>\n<table><tr>";
  for (const std::string& col : resultColumns()) h << "<th>" << col << "</th>";
  h << "</tr>\n";
  for (const SweepRun& r : c.runs) {
    std::stringstream row(csvRow(r));
    std::string cell;
    h << "<tr>";
    for (int i = 0; std::getline(row, cell, ','); ++i) h << (i < 2 ? "<td class=\"l\">" : "<td>") << cell << "</td>";
    h << "</tr>\n";
  }
  h << "</table>\n<h2>Images</h2>\n<p>Each render above its error image (max over channels of |truth - "
       "render|, false colour; one scale for all: light yellow = "
    << formatShort(scale) << " or more).</p>\n<div class=\"grid\">\n";
  h << "<div class=\"cell\"><img src=\"images/truth.png\">truth (" << formatShort(c.truthStepVoxels) << ")</div>\n";
  for (const SweepRun& r : c.runs)
    h << "<div class=\"cell\"><img src=\"images/" << r.label << ".png\"><img src=\"errors/" << r.label << ".png\">"
      << htmlEscape(r.label) << "<br>" << r.stats.samplesNonzero << " samples, " << formatShort(r.errors.snr)
      << " dB</div>\n";
  h << "</div>\n</body></html>\n";
}

}  // namespace

void writeReport(const Comparison& c, const ReportInfo& info, const fs::path& dirIn, bool overwrite) {
  ReportFolder folder(dirIn, overwrite);
  const fs::path& tmp = folder.staging();
  try {
    const double scale = sharedErrorScale(c);
    writeImages(c, tmp, scale);
    writeCsv(c, tmp / "results.csv");
    const Dominance dom = frontDominates(modeFront(c, "adaptive"), modeFront(c, "uniform"));
    writeTextFile(tmp / "results.json", resultsJson(c, info));
    writePlots(c, tmp);
    std::ostringstream h;
    writeHtmlSummary(h, c, info, dom);
    writeHtmlRuns(h, c, scale);
    writeTextFile(tmp / "index.html", h.str());
    folder.commit();
  } catch (const std::exception& e) {
    if (dynamic_cast<const InputError*>(&e)) throw;
    throw InputError("report folder '" + dirIn.string() + "': " + e.what());
  }
}

}  // namespace nyqvol
