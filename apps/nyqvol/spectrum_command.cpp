// `nyqvol spectrum`: options, printing and pictures only; the analysis is spectrum.h's.
#include "spectrum_command.h"

#include "number_list.h"

#include <nyqvol/core/file_identity.h>
#include <nyqvol/core/image.h>
#include <nyqvol/core/io.h>
#include <nyqvol/core/numeric.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/output/colormap.h>
#include <nyqvol/output/image_io.h>
#include <nyqvol/output/plot.h>
#include <nyqvol/theory/presets.h>
#include <nyqvol/theory/spectrum.h>
#include <nyqvol/theory/transfer_function.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace nyqvol::app {

namespace {

/// The map picture is pooled down to at most this many pixels a side (a profile of 8192 samples
/// would otherwise be 8192 columns wide).
constexpr int kMapMaxWidth = 1024;
constexpr int kMapMaxHeight = 768;
/// Decades of |P| the map's colour scale spans below its largest value.
constexpr double kMapDecades = 4.0;
/// Default lMax: the wedge's outer edge at this share of the k Nyquist frequency, so that the map
/// shows the whole wedge without the DFT's wrap in k.
constexpr double kDefaultMapFill = 0.75;
/// The Airy row: as high an l as keeps the band edge and its tail (t <= 4) below Nyquist.
constexpr double kDefaultAiryFill = 0.8;
/// The Airy plot's range of t (Fig. 3 shows about the same).
constexpr double kAiryTMin = -10.0, kAiryTMax = 4.0;
/// The log plot of the spectra reaches down to this share of their largest bin (round-off floor).
constexpr double kPlotFloor = 1e-14;

struct SpectrumArgs {
  std::string preset;
  std::vector<std::string> sines;
  std::vector<std::string> gausses;
  double offset = 0.0;
  std::string interval;
  std::optional<int> samples;  ///< unset: the preset's
  std::string boundary;
  bool normalize = false;
  std::string volume;
  std::string ray;
  double step = 1.0 / 16.0;
  std::string g;
  double gFrequency = 8.0;
  double gCenter = 0.5;
  double gSigma = 0.05;
  std::string tf;
  std::string channel = "extinction";
  double fraction = kDefaultEnergyFraction;
  std::vector<std::string> fractions = {"0.99", "0.999"};
  double oversample = 1.0;
  std::string map;
  double lMax = 0.0;
  int lRows = 513;
  std::string spectra;
  std::string airy;
  double airyL = 0.0;
  std::string signal;
  bool json = false;
};

SpectrumArgs gArgs;

/// `values`, read from `text`, unless there are fewer than minCount or more than maxCount.
std::vector<double> checkedCount(const std::string& option, const std::string& text, std::vector<double> values,
                                 std::size_t minCount, std::size_t maxCount) {
  if (values.size() < minCount || values.size() > maxCount)
    throw std::invalid_argument(option + " '" + text + "': expected " +
                                (minCount == maxCount ? std::to_string(minCount)
                                                      : std::to_string(minCount) + " to " + std::to_string(maxCount)) +
                                " comma-separated numbers");
  return values;
}

std::vector<double> parseNumbers(const std::string& option, const std::string& text, std::size_t minCount,
                                 std::size_t maxCount) {
  return checkedCount(option, text, splitNumbers(option, text, ','), minCount, maxCount);
}

/// A named f of the paper's figures, its interval and boundary.
struct Preset {
  AnalyticSignal f;
  double x0, x1;
  Boundary boundary;
  int samples;
  bool normalize;
};

Preset presetNamed(const std::string& name) {
  Preset p;
  if (name == "sine") {  // Fig. 4: the lower frequency of Fig. 1 alone
    p.f.offset = 0.5;
    p.f.sinusoids = {{0.5, 1.0, 0.0}};
    p = {p.f, 0.0, 4.0, Boundary::Periodic, 4096, false};
  } else if (name == "mixture") {  // Fig. 1: plus a weak tone ten times higher
    p.f.sinusoids = {{1.0, 1.0, 0.0}, {0.12, 10.0, 0.0}};
    p = {p.f, 0.0, 4.0, Boundary::Periodic, 8192, true};
  } else if (name == "gaussian") {  // Fig. 2(a): B(0, 1, x)
    p.f.gaussians = {{1.0, 0.0, 1.0}};
    p = {p.f, -8.0, 8.0, Boundary::Periodic, 1024, false};
  } else if (name == "gaussians") {  // Fig. 2(c): a non-normalised mixture of two
    p.f.gaussians = {{1.0, -1.5, 1.0}, {0.6, 2.0, 0.5}};
    p = {p.f, -8.0, 8.0, Boundary::Periodic, 1024, false};
  } else {
    throw std::invalid_argument("--preset '" + name + "': must be sine, mixture, gaussian or gaussians");
  }
  return p;
}

Boundary boundaryNamed(const std::string& name) {
  if (name == "periodic") return Boundary::Periodic;
  if (name == "windowed") return Boundary::Windowed;
  throw std::invalid_argument("--boundary '" + name + "': must be periodic or windowed");
}

TfChannel channelNamed(const std::string& name) {
  if (name == "extinction") return TfChannel::Extinction;
  if (name == "red") return TfChannel::EmissionRed;
  if (name == "green") return TfChannel::EmissionGreen;
  if (name == "blue") return TfChannel::EmissionBlue;
  throw std::invalid_argument("--channel '" + name + "': must be extinction, red, green or blue");
}

/// f as asked: a volume profile, the listed sinusoids and Gaussians, or a preset.
struct Input {
  SampledSignal f;
  std::string description;
  std::optional<RayProfile> ray;
  std::optional<AnalyticSignal> analytic;
};

/// f along --ray through --volume: trilinear samples every --step voxels.
Input volumeProfile(const SpectrumArgs& a) {
  Input in;
  if (a.ray.empty()) throw std::invalid_argument("--volume needs --ray X,Y,Z,DX,DY,DZ (index space)");
  if (!a.preset.empty() || !a.sines.empty() || !a.gausses.empty())
    throw std::invalid_argument("--volume cannot be combined with --preset, --sine or --gauss");
  if (a.samples || !a.interval.empty() || !a.boundary.empty())
    throw std::invalid_argument(
        "--volume cannot be combined with --samples, --interval or --boundary (a "
        "profile spans the ray's chord every --step)");
  const auto r = parseNumbers("--ray", a.ray, 6, 6);
  const Volume volume = loadVolume(a.volume);
  // Every file of the volume (each slice of a stack or series, both halves of a pair).
  checkOutputsAreNotInputs({{"--map", a.map}, {"--spectra", a.spectra}, {"--airy", a.airy}, {"--signal", a.signal}},
                           inputRoles("--volume", volume.inputFiles()));
  in.ray = sampleRayProfile(volume, {r[0], r[1], r[2]}, {r[3], r[4], r[5]}, a.step);
  in.f = in.ray->signal;
  std::ostringstream d;
  d << volume.name() << " along (" << r[0] << "," << r[1] << "," << r[2] << ") + t (" << r[3] << "," << r[4] << ","
    << r[5] << "), " << in.f.values.size() << " trilinear samples every " << a.step << " voxel";
  in.description = d.str();
  if (a.normalize) {
    in.f = normalizedToUnitRange(in.f);
    in.description += ", scaled to [0, 1]";
  }
  return in;
}

/// The analytic f: the --sine and --gauss terms (`name` "custom f"), or --preset (default mixture).
Preset presetFromArgs(const SpectrumArgs& a, std::string& name) {
  const bool custom = !a.sines.empty() || !a.gausses.empty();
  if (custom && !a.preset.empty()) throw std::invalid_argument("--preset cannot be combined with --sine or --gauss");
  Preset p;
  if (custom) {
    p = {AnalyticSignal{}, 0.0, 4.0, Boundary::Periodic, 4096, false};
    p.f.offset = a.offset;
    for (const std::string& s : a.sines) {
      const auto v = parseNumbers("--sine", s, 2, 3);
      p.f.sinusoids.push_back({v[0], v[1], v.size() > 2 ? v[2] : 0.0});
    }
    for (const std::string& s : a.gausses) {
      const auto v = parseNumbers("--gauss", s, 3, 3);
      if (!(v[2] > 0.0)) throw std::invalid_argument("--gauss '" + s + "': sigma must be > 0");
      p.f.gaussians.push_back({v[0], v[1], v[2]});
    }
    name = "custom f";
  } else {
    name = a.preset.empty() ? "mixture" : a.preset;
    p = presetNamed(name);
    name += " preset";
  }
  return p;
}

/// The analytic f sampled over --interval at --samples with --boundary (the preset's by default).
Input analyticInput(const SpectrumArgs& a) {
  Input in;
  std::string name;
  Preset p = presetFromArgs(a, name);
  if (!a.interval.empty()) {
    const auto v = parseNumbers("--interval", a.interval, 2, 2);
    if (!(v[1] > v[0])) throw std::invalid_argument("--interval '" + a.interval + "': needs X0 < X1");
    p.x0 = v[0];
    p.x1 = v[1];
  }
  if (a.samples) {
    if (*a.samples < 16 || std::size_t(*a.samples) > kMaxSignalSamples)
      throw std::invalid_argument("--samples " + std::to_string(*a.samples) + ": must be 16 .. " +
                                  std::to_string(kMaxSignalSamples));
    p.samples = *a.samples;
  }
  if (!a.boundary.empty()) p.boundary = boundaryNamed(a.boundary);
  in.f = sampleSignal(p.f, p.x0, p.x1 - p.x0, p.samples, p.boundary);
  in.analytic = p.f;
  std::ostringstream d;
  d << name << ": " << p.samples << " samples on [" << p.x0 << ", " << p.x1
    << (p.boundary == Boundary::Periodic ? ") periodic" : "] windowed");
  if (p.normalize || a.normalize) {
    in.f = normalizedToUnitRange(in.f);
    d << ", scaled to [0, 1]";
  }
  in.description = d.str();
  return in;
}

Input buildSignal(const SpectrumArgs& a) {
  if (!a.volume.empty()) return volumeProfile(a);
  if (!a.ray.empty()) throw std::invalid_argument("--ray needs --volume");
  return analyticInput(a);
}

TransferCurve buildCurve(const SpectrumArgs& a, std::string& description) {
  std::string kind = a.g.empty() ? (a.tf.empty() ? "cos" : "tf") : a.g;
  if (kind == "tf" || !a.tf.empty()) {
    if (kind != "tf") throw std::invalid_argument("--tf needs --g tf (or no --g)");
    if (a.tf.empty()) throw std::invalid_argument("--g tf needs --tf FILE or a preset name");
    TfCurve c{TransferFunction::load(resolveTransferFunction(a.tf)), channelNamed(a.channel)};
    description = "transfer function '" + c.tf.name() + "', channel " + a.channel +
                  (a.channel == "extinction" ? " tau" : " k tau");
    return c;
  }
  std::ostringstream d;
  if (kind == "cos") {
    if (!(a.gFrequency > 0.0))
      throw std::invalid_argument("--g-freq " + std::to_string(a.gFrequency) + ": must be > 0");
    d << "(1 + cos(2 pi " << a.gFrequency << " y)) / 2";
    description = d.str();
    return CosineCurve{a.gFrequency};
  }
  if (kind == "gauss") {
    if (!(a.gSigma > 0.0)) throw std::invalid_argument("--g-sigma " + std::to_string(a.gSigma) + ": must be > 0");
    d << "exp(-(y - " << a.gCenter << ")^2 / (2 " << a.gSigma << "^2))";
    description = d.str();
    return GaussianCurve{a.gCenter, a.gSigma};
  }
  throw std::invalid_argument("--g '" + kind + "': must be cos, gauss or tf");
}

/// log|P| with the predicted wedge lines k = l min f' and k = l max f' drawn over it; k to the
/// right, l up, the origin in the middle.
Image mapImage(const FrequencyMap& map) {
  const int pool = (map.kBins + kMapMaxWidth - 1) / kMapMaxWidth;
  const int rowPool = (map.lRows + kMapMaxHeight - 1) / kMapMaxHeight;
  const int width = map.kBins / pool, height = map.lRows / rowPool;
  double peak = 0.0;
  for (double m : map.magnitude) peak = std::max(peak, m);
  const double top = std::log10(std::max(peak, std::numeric_limits<double>::min()));
  Image image(width, height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      double m = 0.0;
      for (int r = 0; r < rowPool; ++r)
        for (int c = 0; c < pool; ++c) m = std::max(m, map.at(x * pool + c, (height - 1 - y) * rowPool + r));
      const double t = (std::log10(std::max(m, 1e-300)) - (top - kMapDecades)) / kMapDecades;
      image.at(x, y) = glm::vec4(infernoColour(t), 1.0f);
    }
  // Pixel column of wavenumber k, row of l.
  const auto column = [&](double k) { return (k / map.kSpacing + map.kBins / 2) / pool; };
  const glm::vec4 cyan(0.0f, 1.0f, 1.0f, 1.0f), grey(0.25f, 0.25f, 0.25f, 1.0f);
  const int axisX = int(std::floor(column(0.0)));
  for (int y = 0; y < height; y += 2) image.at(std::clamp(axisX, 0, width - 1), y) = grey;
  for (int x = 0; x < width; x += 2) image.at(x, height / 2) = grey;
  for (int y = 0; y < height; ++y) {
    const double l = map.l((height - 1 - y) * rowPool);
    for (double slope : {map.minSlope, map.maxSlope}) {
      // Two pixels wide, dashed, so the line reads against the map without hiding its edge.
      const int x = int(std::floor(column(l * slope)));
      if ((y / 4) % 2 == 0)
        for (int dx = 0; dx < 2; ++dx)
          if (x + dx >= 0 && x + dx < width) image.at(x + dx, y) = cyan;
    }
  }
  return image;
}

Plot spectraPlot(const CompositionReport& r) {
  Plot plot;
  plot.title = "Spectra of f, g and h = g(f) with the two bounds";
  plot.xLabel = "frequency (cycles per unit of x; g: cycles per data unit)";
  plot.yLabel = "power per bin (share of the mean square)";
  plot.logY = true;
  const double xMax = 1.3 * std::max({r.krausBandwidth, r.eq13Bandwidth, r.measuredBandwidths.back()});
  double peak = 0.0;
  for (const PowerSpectrum* s : {&r.fSpectrum, &r.gSpectrum, &r.hSpectrum})
    for (std::size_t k = 1; k < s->power.size(); ++k) peak = std::max(peak, s->power[k]);
  // Line spectra are zero between their lines: clamp to the floor so that each line is drawn as
  // a spike from it rather than vanishing as an isolated point of a log plot.
  const double floor = kPlotFloor * std::max(peak, std::numeric_limits<double>::min());
  plot.xMin = 0.0;
  plot.xMax = xMax;
  plot.yMin = floor;
  plot.yMax = 2.0 * peak;
  const auto series = [&](const std::string& label, const PowerSpectrum& s, const std::string& colour) {
    PlotSeries p;
    p.label = label;
    p.color = colour;
    p.markers = false;
    for (std::size_t k = 1; k < s.power.size() && s.frequency(k) <= xMax; ++k) {
      p.x.push_back(s.frequency(k));
      p.y.push_back(std::max(s.power[k], floor));
    }
    return p;
  };
  plot.series.push_back(series("|F|^2 (data f)", r.fSpectrum, "#1f77b4"));
  plot.series.push_back(series("|G|^2 (transfer g)", r.gSpectrum, "#2ca02c"));
  plot.series.push_back(series("|H|^2 (h = g(f))", r.hSpectrum, "#d62728"));
  // The bounds as vertical series, so that their labels go to the legend and cannot overlap.
  const auto bound = [&](const std::string& label, double v, const std::string& colour) {
    std::ostringstream text;
    text << label << " = " << formatShort(v);
    return PlotSeries{text.str(), {v, v}, {floor, 2.0 * peak}, colour, true, false, true};
  };
  plot.series.push_back(bound("v_g max|f'| (eq. 13)", r.eq13Bandwidth, "#000000"));
  plot.series.push_back(bound("pi v_f v_g R (earlier bound)", r.krausBandwidth, "#9467bd"));
  plot.series.push_back(bound("h measured, " + formatShort(100.0 * r.measuredFractions.front()) + "%",
                              r.measuredBandwidths.front(), "#ff7f0e"));
  return plot;
}

/// f and h along x, each scaled to [0, 1] (their units differ), with h's samples at the eq. 13
/// and the pi v_f v_g rates (Fig. 1 c, d).
Plot signalPlot(const SampledSignal& f, const CompositionReport& r, double oversampling) {
  Plot plot;
  plot.title = "f and h = g(f), each scaled to [0, 1]; dots: samples at 2 q v";
  plot.xLabel = "x";
  plot.yLabel = "scaled value";
  const auto [hLo, hHi] = std::minmax_element(r.h.begin(), r.h.end());
  const double hMin = *hLo, hRange = std::max(*hHi - *hLo, 1e-300);
  const double fMin = r.valueMin, fRange = std::max(r.valueMax - r.valueMin, 1e-300);
  const auto hScaled = [&](std::size_t j) { return (r.h[j] - hMin) / hRange; };
  PlotSeries fs{"f", {}, {}, "#1f77b4", true, false, false};
  PlotSeries hs{"h = g(f)", {}, {}, "#d62728", true, false, false};
  for (std::size_t j = 0; j < f.values.size(); ++j) {
    const double x = f.start + double(j) * f.spacing;
    fs.x.push_back(x);
    fs.y.push_back((f.values[j] - fMin) / fRange);
    hs.x.push_back(x);
    hs.y.push_back(hScaled(j));
  }
  plot.series.push_back(fs);
  plot.series.push_back(hs);
  const auto samples = [&](const std::string& label, double bandwidth, const std::string& colour, double lift) {
    PlotSeries s{label, {}, {}, colour, false, true, false};
    if (!(bandwidth > 0.0)) return s;
    const double step = 1.0 / (2.0 * oversampling * bandwidth);
    for (double x = 0.0; x <= r.length; x += step) {
      const std::size_t j = std::min(f.values.size() - 1, std::size_t(std::lround(x / f.spacing)));
      s.x.push_back(f.start + double(j) * f.spacing);
      s.y.push_back(hScaled(j) + lift);
    }
    return s;
  };
  std::ostringstream eq13, kraus;
  eq13 << "eq. 13 samples (" << r.eq13Samples << ")";
  kraus << "pi v_f v_g R samples (" << r.krausSamples << "), lifted 0.1";
  plot.series.push_back(samples(eq13.str(), r.eq13Bandwidth, "#000000", 0.0));
  plot.series.push_back(samples(kraus.str(), r.krausBandwidth, "#9467bd", 0.1));
  return plot;
}

/// Computed |P(k, l)| along one row, against eq. 17, both divided by 2 pi |b|^{-1/3}: the Airy
/// function's own scale (Fig. 3).
struct AiryComparison {
  double l = 0.0;
  BandEdge edge;
  double scale = 0.0;                     ///< 2 pi |b|^{-1/3}
  std::vector<double> t, computed, airy;  ///< at the row's bins with t in the plotted range
  double worstNearEdge = 0.0;             ///< max |computed - |Ai|| over t in [-2, 2], in Ai units
};

AiryComparison airyComparison(const SampledSignal& f, double l) {
  AiryComparison a;
  a.l = l;
  a.edge = findBandEdge(f, true);
  a.scale = 2.0 * kPi / std::cbrt(std::abs(kPi * l * a.edge.thirdDerivative));
  const std::vector<std::complex<double>> row = frequencyMapRow(f, l);
  const double kSpacing = 1.0 / (double(row.size()) * f.spacing);
  for (std::size_t m = 0; m < row.size(); ++m) {
    const double k = (m < row.size() / 2 ? double(m) : double(m) - double(row.size())) * kSpacing;
    const double t = airyArgument(a.edge, k, l);
    if (t < kAiryTMin || t > kAiryTMax) continue;
    a.t.push_back(t);
    a.computed.push_back(std::abs(row[m]) / a.scale);
    a.airy.push_back(std::abs(airyAi(t)));
    if (std::abs(t) <= 2.0) a.worstNearEdge = std::max(a.worstNearEdge, std::abs(a.computed.back() - a.airy.back()));
  }
  // Bins in order of t for the polyline.
  std::vector<std::size_t> order(a.t.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) { return a.t[x] < a.t[y]; });
  AiryComparison sorted = a;
  for (std::size_t i = 0; i < order.size(); ++i) {
    sorted.t[i] = a.t[order[i]];
    sorted.computed[i] = a.computed[order[i]];
    sorted.airy[i] = a.airy[order[i]];
  }
  return sorted;
}

Plot airyPlot(const AiryComparison& a) {
  Plot plot;
  std::ostringstream title;
  title << "Band edge of P(k, l) at l = " << a.l << " against eq. 17";
  plot.title = title.str();
  plot.xLabel = "t = 2 pi (k - l f'(x_e)) / |pi l f'''(x_e)|^(1/3)";
  plot.yLabel = "|P| / (2 pi |pi l f'''|^(-1/3))";
  PlotSeries fine{"Ai(t)", {}, {}, "#7f7f7f", true, false, true};
  for (int i = 0; i <= 700; ++i) {
    const double t = kAiryTMin + (kAiryTMax - kAiryTMin) * i / 700.0;
    fine.x.push_back(t);
    fine.y.push_back(airyAi(t));
  }
  PlotSeries computed{"|P(k, l)| computed (DFT)", a.t, a.computed, "#d62728", false, true, false};
  PlotSeries predicted{"|Ai(t)| (eq. 17)", a.t, a.airy, "#000000", true, false, false};
  plot.series = {fine, predicted, computed};
  plot.markers.push_back({true, 0.0, "band edge k = l max f'", "#1f77b4"});
  return plot;
}

}  // namespace

CLI::App* addSpectrumCommand(CLI::App& app) {
  SpectrumArgs& a = gArgs;
  CLI::App* cmd = app.add_subcommand(
      "spectrum",
      "Spectral analysis of h = g(f) along a line (paper section 3): v_g max|f'| (eq. 13) and pi v_f v_g "
      "against the measured bandwidth; P(k,l) map, spectra and Airy pictures");
  cmd->add_option("--preset", a.preset,
                  "f: sine (Fig. 4), mixture (Fig. 1, the default), gaussian (Fig. 2a), "
                  "gaussians (Fig. 2c)");
  cmd->add_option("--sine", a.sines, "f: add a sin(2 pi nu x + phase), as 'a,nu[,phase]' (repeatable)");
  cmd->add_option("--gauss", a.gausses, "f: add a exp(-(x-mu)^2/(2 sigma^2)), as 'a,mu,sigma' (repeatable)");
  cmd->add_option("--offset", a.offset, "f: constant added to --sine/--gauss terms")->capture_default_str();
  cmd->add_option("--interval", a.interval, "f: the interval 'x0,x1' (default: the preset's; [0,4] for --sine)");
  cmd->add_option("--samples", a.samples, "f: samples over the interval, 16 .. 4194304 (default: the preset's)");
  cmd->add_option("--boundary", a.boundary, "f: periodic (the samples are one period) or windowed (mirrored)");
  cmd->add_flag("--normalize", a.normalize, "Scale f to [0,1] (presets sine and gaussian(s) keep their range)");
  cmd->add_option("--volume", a.volume, "f: a profile through this volume (.vdb, .nrrd, NAME_XxYxZ_TYPE.raw)");
  cmd->add_option("--ray", a.ray, "With --volume: the ray 'x,y,z,dx,dy,dz' in index space (voxels)");
  cmd->add_option("--step", a.step,
                  "With --volume: trilinear sample spacing along the ray, voxels (at most 4194304 samples "
                  "along the ray's chord, as --samples)")
      ->capture_default_str();
  cmd->add_option("--g", a.g, "g: cos ((1+cos(2 pi v y))/2), gauss (a bump) or tf (default: tf with --tf, else cos)");
  cmd->add_option("--g-freq", a.gFrequency, "g cos: frequency v, cycles per data unit")->capture_default_str();
  cmd->add_option("--g-center", a.gCenter, "g gauss: centre, data units")->capture_default_str();
  cmd->add_option("--g-sigma", a.gSigma, "g gauss: width, data units")->capture_default_str();
  cmd->add_option("--tf", a.tf, "g: a transfer function (JSON file or preset name)");
  cmd->add_option("--channel", a.channel, "g tf: extinction, or emission k tau of red, green or blue")
      ->capture_default_str();
  cmd->add_option("--fraction", a.fraction, "Energy fraction for v_f and v_g")->capture_default_str();
  cmd->add_option("--fractions", a.fractions, "Energy fractions at which h's bandwidth is measured")
      ->delimiter(',')
      ->allow_extra_args(false)
      ->default_str(joinItems(a.fractions));
  cmd->add_option("--oversample", a.oversample, "q for the sample counts: 2 q v samples per unit (1 = Nyquist)")
      ->capture_default_str();
  cmd->add_option("--map", a.map, "Write the frequency map |P(k,l)| with the predicted wedge lines (PNG)");
  cmd->add_option("--l-max", a.lMax, "Map: largest |l|, cycles per data unit (default: the wedge fills 3/4 of k)");
  cmd->add_option("--l-rows", a.lRows, "Map: rows of l")->capture_default_str();
  cmd->add_option("--spectra", a.spectra, "Write the spectra of f, g and h with the bounds marked (SVG)");
  cmd->add_option("--airy", a.airy, "Write the band-edge profile of P against eq. 17's Airy function (SVG)");
  cmd->add_option("--airy-l", a.airyL, "Airy: the row l, cycles per data unit (default: as high as fits)");
  cmd->add_option("--signal", a.signal, "Write f and h with the samples of both estimates (SVG)");
  cmd->add_flag("--json", a.json, "Print JSON instead of text");
  return cmd;
}

namespace {

/// Every output checked before any work (a failing command leaves no file behind), and the
/// options that need no signal.
void checkSpectrumArgs(const SpectrumArgs& a) {
  // Check every output before any work (a failing command leaves no file behind).
  if (!a.map.empty()) checkImageOutputPath(a.map);
  for (const std::string* path : {&a.spectra, &a.airy, &a.signal})
    if (!path->empty()) checkOutputFolder(*path);
  {
    std::vector<RolePath> inputs{{"--volume", a.volume}};
    try {
      if (!a.tf.empty()) inputs.push_back({"--tf", resolveTransferFunction(a.tf)});
    } catch (const std::exception&) {
      // An unknown name is reported where the function is loaded; a missing file cannot be replaced.
    }
    checkOutputsAreNotInputs({{"--map", a.map}, {"--spectra", a.spectra}, {"--airy", a.airy}, {"--signal", a.signal}},
                             inputs);
  }
  if (a.lRows < 2 || a.lRows > 4096)
    throw std::invalid_argument("--l-rows " + std::to_string(a.lRows) + ": must be 2 .. 4096");
  if (a.lMax < 0.0) throw std::invalid_argument("--l-max " + formatShort(a.lMax) + ": must be > 0");
  if (a.airyL < 0.0) throw std::invalid_argument("--airy-l " + formatShort(a.airyL) + ": must be > 0");
}

/// What the command found: the signal, the analysis and the optional pictures' data.
struct SpectrumResult {
  Input in;
  std::string gDescription;
  CompositionReport r;
  double nyquist = 0.0;
  double ratio = 0.0;  ///< pi v_f v_g R over v_g max|f'|
  std::optional<FrequencyMap> map;
  std::optional<AiryComparison> airy;
};

SpectrumResult analyze(const SpectrumArgs& a) {
  CompositionOptions options;
  options.energyFraction = a.fraction;
  const std::string fractionText = joinItems(a.fractions);
  std::vector<double> fractions;
  for (const std::string& item : a.fractions) fractions.push_back(numberItem("--fractions", fractionText, item));
  options.measuredFractions = checkedCount("--fractions", fractionText, fractions, 1, 16);
  options.oversampling = a.oversample;
  SpectrumResult out;
  out.in = buildSignal(a);
  const Input& in = out.in;
  if (!a.map.empty() && double(in.f.values.size()) * double(a.lRows) > double(kMaxFrequencyMapCells))
    throw std::invalid_argument("--map: " + std::to_string(in.f.values.size()) + " samples of f x " +
                                std::to_string(a.lRows) + " rows (--l-rows) is more than the limit of " +
                                std::to_string(kMaxFrequencyMapCells) + " map cells; use fewer --samples or --l-rows");
  const TransferCurve g = buildCurve(a, out.gDescription);
  out.r = analyzeComposition(in.f, g, options);
  const CompositionReport& r = out.r;

  out.nyquist = 1.0 / (2.0 * in.f.spacing);
  const double maxAbsSlope = std::max(r.maxAbsSlope, 1e-300);
  if (!a.map.empty()) {
    const double lMax = a.lMax > 0.0 ? a.lMax : kDefaultMapFill * out.nyquist / maxAbsSlope;
    out.map = frequencyMap(in.f, lMax, a.lRows);
  }
  if (!a.airy.empty()) {
    const double l = a.airyL > 0.0 ? a.airyL : kDefaultAiryFill * out.nyquist / maxAbsSlope;
    out.airy = airyComparison(in.f, l);
  }
  out.ratio = r.eq13Bandwidth > 0.0 ? r.krausBandwidth / r.eq13Bandwidth : 0.0;
  return out;
}

void writePictures(const SpectrumArgs& a, const SpectrumResult& s) {
  if (s.map) writeImage(mapImage(*s.map), a.map);
  if (!a.spectra.empty()) writePlot(spectraPlot(s.r), a.spectra);
  if (s.airy) writePlot(airyPlot(*s.airy), a.airy);
  if (!a.signal.empty()) writePlot(signalPlot(s.in.f, s.r, a.oversample), a.signal);
}

void printJson(const SpectrumArgs& a, const SpectrumResult& s) {
  const Input& in = s.in;
  const CompositionReport& r = s.r;
  const std::string& gDescription = s.gDescription;
  const double nyquist = s.nyquist, ratio = s.ratio;
  const std::optional<FrequencyMap>& map = s.map;
  const std::optional<AiryComparison>& airy = s.airy;
  nlohmann::ordered_json j;
  j["f"] = in.description;
  j["g"] = gDescription;
  j["length"] = r.length;
  j["spacing"] = r.spacing;
  j["nyquist_frequency"] = nyquist;
  j["value_range"] = {r.valueMin, r.valueMax};
  j["slope_range"] = {r.minSlope, r.maxSlope};
  j["max_abs_slope"] = r.maxAbsSlope;
  if (in.ray) {
    j["ray_entry"] = {in.ray->entry.x, in.ray->entry.y, in.ray->entry.z};
    j["ray_direction"] = {in.ray->direction.x, in.ray->direction.y, in.ray->direction.z};
    j["max_gradient_magnitude"] = in.ray->maxGradientMagnitude;
  }
  j["energy_fraction"] = a.fraction;
  j["data_bandwidth"] = r.dataBandwidth;
  j["tf_bandwidth"] = r.tfBandwidth;
  j["oversampling"] = a.oversample;
  j["eq13"] = {{"bandwidth", r.eq13Bandwidth}, {"samples", r.eq13Samples}};
  j["kraus"] = {{"bandwidth", r.krausBandwidth}, {"samples", r.krausSamples}};
  nlohmann::ordered_json measured = nlohmann::json::array();
  for (std::size_t i = 0; i < r.measuredFractions.size(); ++i)
    measured.push_back({{"fraction", r.measuredFractions[i]},
                        {"bandwidth", r.measuredBandwidths[i]},
                        {"samples", r.measuredSamples[i]}});
  j["measured"] = measured;
  j["kraus_over_eq13"] = ratio;
  j["energy_above_eq13"] = energyAbove(r.hSpectrum, r.eq13Bandwidth);
  j["energy_above_kraus"] = energyAbove(r.hSpectrum, r.krausBandwidth);
  if (map)
    j["map"] = {{"file", a.map},
                {"l_max", map->lMax},
                {"rows", map->lRows},
                {"k_bins", map->kBins},
                {"wedge_slopes", {map->minSlope, map->maxSlope}}};
  if (airy)
    j["airy"] = {{"file", a.airy},
                 {"l", airy->l},
                 {"x_e", airy->edge.x},
                 {"slope", airy->edge.slope},
                 {"third_derivative", airy->edge.thirdDerivative},
                 {"worst_near_edge", airy->worstNearEdge}};
  std::cout << j.dump(2) << "\n";
}

void printText(const SpectrumArgs& a, const SpectrumResult& s) {
  const Input& in = s.in;
  const CompositionReport& r = s.r;
  const double nyquist = s.nyquist;
  const std::optional<FrequencyMap>& map = s.map;
  const std::optional<AiryComparison>& airy = s.airy;
  std::printf("f              %s\n", in.description.c_str());
  std::printf("g              %s\n", s.gDescription.c_str());
  std::printf("range of f     %s .. %s (R = %s)\n", formatShort(r.valueMin).c_str(), formatShort(r.valueMax).c_str(),
              formatShort(r.valueMax - r.valueMin).c_str());
  std::printf("f'             %s .. %s (max|f'| = %s per unit of x)\n", formatShort(r.minSlope).c_str(),
              formatShort(r.maxSlope).c_str(), formatShort(r.maxAbsSlope).c_str());
  if (in.ray)
    std::printf("max|grad f|    %s per voxel at the samples (the 3D bound the renderer uses)\n",
                formatShort(in.ray->maxGradientMagnitude).c_str());
  std::printf("v_f            %s cycles per unit of x (%s%% of f's energy)\n", formatShort(r.dataBandwidth).c_str(),
              formatShort(100.0 * a.fraction).c_str());
  std::printf("v_g            %s cycles per data unit (%s%% of g's energy)\n", formatShort(r.tfBandwidth).c_str(),
              formatShort(100.0 * a.fraction).c_str());
  std::printf("\nover the interval of %s (q = %s: 2 q v samples per unit)\n", formatShort(r.length).c_str(),
              formatShort(a.oversample).c_str());
  std::printf("eq. 13         v_g max|f'|   %12s  -> %8.0f samples\n", formatShort(r.eq13Bandwidth).c_str(),
              r.eq13Samples);
  std::printf("earlier bound  pi v_f v_g R  %12s  -> %8.0f samples\n", formatShort(r.krausBandwidth).c_str(),
              r.krausSamples);
  for (std::size_t i = 0; i < r.measuredFractions.size(); ++i) {
    const std::string label = "h at " + formatShort(100.0 * r.measuredFractions[i]) + "%";
    std::printf("measured       %-13s %12s  -> %8.0f samples\n", label.c_str(),
                formatShort(r.measuredBandwidths[i]).c_str(), r.measuredSamples[i]);
  }
  std::printf("ratio          pi v_f v_g R / (v_g max|f'|) = %s\n", formatShort(s.ratio).c_str());
  std::printf("h's energy     above eq. 13: %s   above pi v_f v_g R: %s\n",
              formatShort(energyAbove(r.hSpectrum, r.eq13Bandwidth)).c_str(),
              formatShort(energyAbove(r.hSpectrum, r.krausBandwidth)).c_str());
  if (r.measuredBandwidths.back() > 0.8 * nyquist)
    std::printf("note           h's bandwidth is near the sampling's Nyquist frequency %s: sample f finer\n",
                formatShort(nyquist).c_str());
  if (map)
    std::printf("map            %s: l in [-%s, %s], %d rows x %d k bins, wedge k = l * [%s, %s]\n", a.map.c_str(),
                formatShort(map->lMax).c_str(), formatShort(map->lMax).c_str(), map->lRows, map->kBins,
                formatShort(map->minSlope).c_str(), formatShort(map->maxSlope).c_str());
  if (airy)
    std::printf(
        "airy           %s: l = %s, x_e = %s, f'(x_e) = %s, f'''(x_e) = %s, max |P/scale - |Ai|| = %s on "
        "|t| <= 2\n",
        a.airy.c_str(), formatShort(airy->l).c_str(), formatShort(airy->edge.x).c_str(),
        formatShort(airy->edge.slope).c_str(), formatShort(airy->edge.thirdDerivative).c_str(),
        formatShort(airy->worstNearEdge).c_str());
  if (!a.spectra.empty()) std::printf("spectra        %s\n", a.spectra.c_str());
  if (!a.signal.empty()) std::printf("signal         %s\n", a.signal.c_str());
}

}  // namespace

int runSpectrumCommand() {
  const SpectrumArgs& a = gArgs;
  checkSpectrumArgs(a);
  const SpectrumResult s = analyze(a);
  writePictures(a, s);
  if (a.json)
    printJson(a, s);
  else
    printText(a, s);
  return 0;
}

}  // namespace nyqvol::app
