// The compare report (evaluation.h: resultColumns, resultsJson, writeReport): results.csv,
// results.json, the images, the plots and index.html of a Comparison, written into a report
// folder (report_folder.h). The sweep itself is in evaluation.cpp.
#include <nyqvol/core/io.h>
#include <nyqvol/core/numeric.h>
#include <nyqvol/evaluation/evaluation.h>
#include <nyqvol/output/image_io.h>
#include <nyqvol/output/plot.h>
#include <nyqvol/output/report_folder.h>
#include <nyqvol/output/stats_json.h>

#include "render/camera/camera_json.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>

namespace nyqvol {

namespace fs = std::filesystem;

namespace {

double finiteOr(double x, double fallback) { return std::isfinite(x) ? x : fallback; }

/// JSON has no infinity: the SNR of identical images (infinite) is written as null, so that every
/// value of a numeric field is a number or null (docs/conventions.md).
nlohmann::json jsonNumber(double x) {
  if (std::isfinite(x)) return x;
  return nullptr;
}

}  // namespace

const std::vector<std::string>& resultColumns() {
  static const std::vector<std::string> kColumns = {
      "mode",    "label",  "step_voxels",      "oversampling", "window_voxels", "samples",       "samples_nonzero",
      "seconds", "snr_db", "estimated_snr_db", "psnr_db",      "rmse",          "max_abs_error", "mean_step_voxels"};
  return kColumns;
}

namespace {

std::string csvRow(const SweepRun& r) {
  std::ostringstream o;
  o << r.mode << ',' << r.label << ',' << formatShort(r.stepVoxels) << ',' << formatShort(r.oversampling) << ','
    << r.windowVoxels << ',' << r.stats.samples << ',' << r.stats.samplesNonzero << ','
    << formatShort(r.stats.renderSeconds) << ',' << formatShort(r.errors.snr) << ','
    << (r.stats.estimatedSnrDb ? formatShort(*r.stats.estimatedSnrDb) : std::string()) << ','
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
Plot sweepPlot(const Comparison& c, const std::string& title, const std::string& xLabel, double (*x)(const SweepRun&)) {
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
  plot.markers.push_back(
      {false, c.truthConvergenceSnr,
       "truth convergence (" + formatShort(c.truthStepVoxels) + " vs " + formatShort(c.truthStepVoxels / 2) + ")", ""});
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
  return {{"mode", r.mode},
          {"label", r.label},
          {"step_voxels", r.stepVoxels},
          {"oversampling", r.oversampling},
          {"window_voxels", r.windowVoxels},
          {"samples", r.stats.samples},
          {"samples_nonzero", r.stats.samplesNonzero},
          {"seconds", r.stats.renderSeconds},
          {"snr_db", jsonNumber(r.errors.snr)},
          {"estimated_snr_db", r.stats.estimatedSnrDb ? jsonNumber(*r.stats.estimatedSnrDb) : nullptr},
          {"psnr_db", jsonNumber(r.errors.psnr)},
          {"rmse", r.errors.rmse},
          {"max_abs_error", r.errors.maxAbsError},
          {"mean_step_voxels", r.stats.meanStepVoxels},
          {"integrator", r.stats.integrator},
          {"integrator_snr_db", jsonNumber(r.integratorSnr)},
          {"stats", nlohmann::json(statsJson(r.stats))}};
}

}  // namespace

std::string resultsJson(const Comparison& c, const ReportInfo& info) {
  const Dominance dom = frontDominates(modeFront(c, "adaptive"), modeFront(c, "uniform"));
  nlohmann::ordered_json j;
  j["scene"] = {{"volume", info.volume},
                {"transfer_function", info.transferFunction},
                {"camera", info.camera ? detail::cameraJson(*info.camera) : nlohmann::json()},
                {"width", info.width},
                {"height", info.height},
                {"command", info.commandLine}};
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
  j["adaptive_dominates_uniform"] = {
      {"uniform_points_compared", dom.compared}, {"dominated", dom.dominated}, {"holds", dom.holds()}};
  return j.dump(2) + "\n";
}

namespace {

void writePlots(const Comparison& c, const fs::path& tmp) {
  writePlot(sweepPlot(c, "SNR against samples with tau > 0 (paper Fig. 6)", "samples_nonzero",
                      [](const SweepRun& r) { return double(r.stats.samplesNonzero); }),
            tmp / "snr_vs_samples.svg");
  writePlot(sweepPlot(c, "SNR against render time", "seconds", [](const SweepRun& r) { return r.stats.renderSeconds; }),
            tmp / "snr_vs_seconds.svg");
}

/// The page's head and its paragraphs on the scene, the truth and the fronts.
void writeHtmlSummary(std::ostream& h, const Comparison& c, const ReportInfo& info, const Dominance& dom) {
  h << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>nyqvol compare: " << htmlEscape(info.volume)
    << "</title>\n<style>body{font-family:sans-serif;margin:2em;max-width:1400px}"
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
    << formatShort(c.truthConvergenceSnr) << " dB</b>, best sweep result " << formatShort(c.bestSweepSnr) << " dB — "
    << (c.truthGoodEnough ? "good enough" : "<b>NOT</b> good enough") << " (CONVENTIONS: at least "
    << formatShort(kTruthMarginDb) << " dB better).</p>\n";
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
