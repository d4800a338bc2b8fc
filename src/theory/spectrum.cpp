#include <nyqvol/core/geometry.h>
#include <nyqvol/core/numeric.h>
#include <nyqvol/data/sampler.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/theory/spectrum.h>

#include "theory/fft.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>

// FFTs: detail::Dft (fft.h), the transform the bandwidth estimate uses (bandwidth.cpp), so spectra
// here and essentialBandwidth() agree bin for bin.

namespace nyqvol {

namespace {

using Complex = std::complex<double>;

using detail::Dft;
constexpr double kTwoPi = 2.0 * kPi;

/// Ai(0) and -Ai'(0) (DLMF 9.2.3, 9.2.4): the two constants of the Maclaurin series.
constexpr double kAiryAt0 = 0.355028053887817239260;
constexpr double kMinusAiryPrimeAt0 = 0.258819403792806798405;

/// Up to |x| = 1 the Maclaurin series has no cancellation worth a digit; beyond it, Ai(x) for x > 0
/// is a small difference of O(1) sums, so the Bessel forms take over.
constexpr double kAirySeriesLimit = 1.0;

/// A Gaussian g's spectrum is measured over mu +- this many sigma: beyond it g < 1e-13.
constexpr double kGaussianCurveHalfWidthSigmas = 8.0;
/// A cosine g's spectrum is measured over this many whole periods (its line then sits on a bin).
constexpr int kCosineCurvePeriods = 16;

void requireFiniteSamples(const char* function, const std::vector<double>& x) {
  const auto bad = std::find_if(x.begin(), x.end(), [](double v) { return !std::isfinite(v); });
  if (bad != x.end())
    throw std::invalid_argument(std::string(function) + ": sample " + std::to_string(bad - x.begin()) + " is " +
                                formatShort(*bad) + " (samples must be finite)");
}

/// Central differences of samples (one-sided at the ends) for f' and f''' of a profile.
void differentiate(SampledSignal& s) {
  const std::vector<double>& f = s.values;
  const std::size_t n = f.size();
  const double h = s.spacing;
  s.slopes.assign(n, 0.0);
  s.thirdDerivatives.assign(n, 0.0);
  for (std::size_t j = 0; j < n; ++j) {
    const std::size_t a = j == 0 ? 0 : j - 1;
    const std::size_t b = j + 1 == n ? j : j + 1;
    s.slopes[j] = (f[b] - f[a]) / (double(b - a) * h);
  }
  if (n < 5) return;
  for (std::size_t j = 2; j + 2 < n; ++j)
    s.thirdDerivatives[j] = (f[j + 2] - 2.0 * f[j + 1] + 2.0 * f[j - 1] - f[j - 2]) / (2.0 * h * h * h);
  s.thirdDerivatives[0] = s.thirdDerivatives[1] = s.thirdDerivatives[2];
  s.thirdDerivatives[n - 1] = s.thirdDerivatives[n - 2] = s.thirdDerivatives[n - 3];
}

/// One channel of a transfer function in double (TransferFunction::evaluateDouble): emission is
/// the product k tau of the interpolated colour and extinction.
double evaluateTf(const TfCurve& curve, double v) {
  const TfSampleD s = curve.tf.evaluateDouble(v);
  switch (curve.channel) {
    case TfChannel::Extinction: return s.extinction;
    case TfChannel::EmissionRed: return s.color.r * s.extinction;
    case TfChannel::EmissionGreen: return s.color.g * s.extinction;
    case TfChannel::EmissionBlue: return s.color.b * s.extinction;
  }
  return s.extinction;
}

void requireCurve(const TransferCurve& g) {
  if (const auto* c = std::get_if<CosineCurve>(&g); c && !(c->frequency > 0.0 && std::isfinite(c->frequency)))
    throw std::invalid_argument("cosine transfer curve: frequency " + formatShort(c->frequency) +
                                " must be finite and > 0");
  if (const auto* c = std::get_if<GaussianCurve>(&g); c && !(c->sigma > 0.0 && std::isfinite(c->sigma)))
    throw std::invalid_argument("Gaussian transfer curve: sigma " + formatShort(c->sigma) + " must be finite and > 0");
}

/// Bin-spread cumulative rule of essentialBandwidth(): bin k >= 1 holds power[k] spread evenly
/// over (k-1, k] bin widths. Energy at or below position b (in bins).
double energyBelowBins(const std::vector<double>& power, double b) {
  double below = 0.0;
  for (std::size_t k = 1; k < power.size(); ++k) {
    if (double(k) <= b)
      below += power[k];
    else if (double(k) - 1.0 < b)
      below += power[k] * (b - double(k - 1));
    else
      break;
  }
  return below;
}

double nonDcTotal(const PowerSpectrum& s) {
  double total = 0.0;
  for (std::size_t k = 1; k < s.power.size(); ++k) total += s.power[k];
  return total;
}

}  // namespace

double AnalyticSignal::derivative(double x, int order) const {
  if (order < 0 || order > 4)
    throw std::invalid_argument("AnalyticSignal::derivative: order " + std::to_string(order) + " must be 0..4");
  double sum = order == 0 ? offset : 0.0;
  for (const Sinusoid& s : sinusoids) {
    const double w = kTwoPi * s.frequency;
    // d^n/dx^n sin(wx + phi) = w^n sin(wx + phi + n pi/2).
    sum += s.amplitude * std::pow(w, order) * std::sin(w * x + s.phase + order * 0.5 * kPi);
  }
  for (const Gaussian& g : gaussians) {
    const double u = (x - g.center) / g.sigma;
    const double e = g.amplitude * std::exp(-0.5 * u * u);
    // Probabilists' Hermite polynomials: d^n/du^n exp(-u^2/2) = (-1)^n He_n(u) exp(-u^2/2).
    double he = 1.0;
    switch (order) {
      case 1: he = -u; break;
      case 2: he = u * u - 1.0; break;
      case 3: he = -(u * u * u - 3.0 * u); break;
      case 4: he = u * u * u * u - 6.0 * u * u + 3.0; break;
      default: break;
    }
    sum += e * he / std::pow(g.sigma, order);
  }
  return sum;
}

double SampledSignal::length() const {
  const std::size_t n = values.size();
  if (n == 0) return 0.0;
  return boundary == Boundary::Periodic ? double(n) * spacing : double(n - 1) * spacing;
}

SampledSignal sampleSignal(const AnalyticSignal& f, double start, double length, int samples, Boundary boundary) {
  if (samples < 4) throw std::invalid_argument("sampleSignal: samples " + std::to_string(samples) + " must be >= 4");
  if (!(length > 0.0) || !std::isfinite(length) || !std::isfinite(start))
    throw std::invalid_argument("sampleSignal: interval start " + formatShort(start) + " length " +
                                formatShort(length) + " must be finite with length > 0");
  for (const Gaussian& g : f.gaussians)
    if (!(g.sigma > 0.0))
      throw std::invalid_argument("sampleSignal: Gaussian sigma " + formatShort(g.sigma) + " must be > 0");
  SampledSignal s;
  s.start = start;
  s.boundary = boundary;
  s.spacing = boundary == Boundary::Periodic ? length / samples : length / (samples - 1);
  s.values.resize(samples);
  s.slopes.resize(samples);
  s.thirdDerivatives.resize(samples);
  for (int j = 0; j < samples; ++j) {
    const double x = start + j * s.spacing;
    s.values[j] = f.derivative(x, 0);
    s.slopes[j] = f.derivative(x, 1);
    s.thirdDerivatives[j] = f.derivative(x, 3);
  }
  return s;
}

SampledSignal normalizedToUnitRange(const SampledSignal& f) {
  if (f.values.empty()) throw std::invalid_argument("normalizedToUnitRange: the signal has no samples");
  const auto [lo, hi] = std::minmax_element(f.values.begin(), f.values.end());
  const double range = *hi - *lo;
  if (!(range > 0.0))
    throw std::invalid_argument("normalizedToUnitRange: f is constant (" + formatShort(*lo) +
                                "); it has no range to scale");
  SampledSignal s = f;
  const double low = *lo;
  for (double& v : s.values) v = (v - low) / range;
  for (double& v : s.slopes) v /= range;
  for (double& v : s.thirdDerivatives) v /= range;
  return s;
}

RayProfile sampleRayProfile(const Volume& volume, const glm::dvec3& originIndex, const glm::dvec3& directionIndex,
                            double stepVoxels, std::size_t maxSamples) {
  const double norm = glm::length(directionIndex);
  if (!(norm > 0.0) || !std::isfinite(norm))
    throw std::invalid_argument("sampleRayProfile: ray direction (" + formatShort(directionIndex.x) + ", " +
                                formatShort(directionIndex.y) + ", " + formatShort(directionIndex.z) +
                                ") must be finite and non-zero");
  if (!(stepVoxels > 0.0) || !std::isfinite(stepVoxels))
    throw std::invalid_argument("sampleRayProfile: step " + formatShort(stepVoxels) + " voxels must be finite and > 0");
  const glm::dvec3 dir = directionIndex / norm;
  const glm::dvec3 lo(volume.indexMin());
  const glm::dvec3 hi(volume.indexMin() + volume.dims() - 1);
  const auto hit = clipRayToBox(originIndex, dir, lo, hi);
  if (!hit)
    throw std::invalid_argument("sampleRayProfile: the ray from (" + formatShort(originIndex.x) + ", " +
                                formatShort(originIndex.y) + ", " + formatShort(originIndex.z) +
                                ") misses the domain box of '" + volume.name() + "'");
  const double chord = hit->second - hit->first;
  // A step that divides the chord up to rounding should reach the exit sample. Counted in double:
  // a tiny step must be refused, not overflow the conversion.
  const double count = std::floor(chord / stepVoxels * (1.0 + 1e-12)) + 1.0;
  if (!(count <= double(maxSamples)))
    throw std::invalid_argument("sampleRayProfile: step " + formatShort(stepVoxels) +
                                " voxels (--step) over the ray's chord of " + formatShort(chord) + " voxels through '" +
                                volume.name() + "' needs " + formatShort(count) + " samples, more than the limit of " +
                                std::to_string(maxSamples) + " (--samples' range)");
  const std::size_t n = std::size_t(count);
  if (n < 5)
    throw std::invalid_argument("sampleRayProfile: the ray's chord through '" + volume.name() + "' is " +
                                formatShort(chord) + " voxels, fewer than four steps of " + formatShort(stepVoxels));
  RayProfile p;
  p.entry = originIndex + hit->first * dir;
  p.direction = dir;
  p.signal.start = 0.0;
  p.signal.spacing = stepVoxels;
  p.signal.boundary = Boundary::Windowed;
  p.signal.values.resize(n);
  const VdbSampler sampler(volume);
  for (std::size_t j = 0; j < n; ++j) {
    const glm::dvec3 x = p.entry + (double(j) * stepVoxels) * dir;
    p.signal.values[j] = double(sampler.value(x));
    p.maxGradientMagnitude = std::max(p.maxGradientMagnitude, glm::length(sampler.gradient(x)));
  }
  differentiate(p.signal);
  return p;
}

double evaluateCurve(const TransferCurve& g, double y) {
  requireCurve(g);
  return std::visit(
      [y](const auto& c) -> double {
        using C = std::decay_t<decltype(c)>;
        if constexpr (std::is_same_v<C, CosineCurve>) {
          return 0.5 * (1.0 + std::cos(kTwoPi * c.frequency * y));
        } else if constexpr (std::is_same_v<C, GaussianCurve>) {
          const double u = (y - c.center) / c.sigma;
          return std::exp(-0.5 * u * u);
        } else {
          return evaluateTf(c, y);
        }
      },
      g);
}

CurveDomain curveDomain(const TransferCurve& g) {
  requireCurve(g);
  return std::visit(
      [](const auto& c) -> CurveDomain {
        using C = std::decay_t<decltype(c)>;
        if constexpr (std::is_same_v<C, CosineCurve>) {
          return {0.0, kCosineCurvePeriods / c.frequency, Boundary::Periodic};
        } else if constexpr (std::is_same_v<C, GaussianCurve>) {
          const double w = kGaussianCurveHalfWidthSigmas * c.sigma;
          return {c.center - w, c.center + w, Boundary::Windowed};
        } else {
          // As transferFunctionBandwidth(): the domain widened to hold all points.
          const std::vector<TfPoint>& points = c.tf.points();
          double lo = std::min(c.tf.domain()[0], points.front().value);
          double hi = std::max(c.tf.domain()[1], points.back().value);
          if (!(hi > lo)) {
            lo -= 0.5;
            hi += 0.5;
          }
          return {lo, hi, Boundary::Windowed};
        }
      },
      g);
}

PowerSpectrum powerSpectrum(const std::vector<double>& x, double spacing, Boundary boundary) {
  const std::size_t n = x.size();
  const std::size_t minimum = boundary == Boundary::Periodic ? 4 : 2;
  if (n < minimum)
    throw std::invalid_argument("powerSpectrum: " + std::to_string(n) + " samples; at least " +
                                std::to_string(minimum) + " needed");
  if (!(spacing > 0.0) || !std::isfinite(spacing))
    throw std::invalid_argument("powerSpectrum: spacing " + formatShort(spacing) + " must be finite and > 0");
  requireFiniteSamples("powerSpectrum", x);

  // Differences from x[0], then the mean of the n samples removed (bandwidth.cpp's order): a
  // constant signal becomes exact zeros.
  double meanOffset = 0.0;
  for (double v : x) meanOffset += v - x[0];
  meanOffset /= double(n);

  std::vector<Complex> in;
  double meanSquare = 0.0;
  if (boundary == Boundary::Periodic) {
    in.resize(n);
    for (std::size_t j = 0; j < n; ++j) {
      in[j] = (x[j] - x[0]) - meanOffset;
      meanSquare += x[j] * x[j];
    }
    meanSquare /= double(n);
  } else {
    const std::size_t period = 2 * (n - 1);
    in.resize(period);
    for (std::size_t j = 0; j < n; ++j) {
      const double d = (x[j] - x[0]) - meanOffset;
      in[j] = d;
      if (j > 0 && j < n - 1) in[period - j] = d;
      meanSquare += ((j == 0 || j == n - 1) ? 1.0 : 2.0) * x[j] * x[j];
    }
    meanSquare /= double(period);
  }
  const std::size_t period = in.size();
  Dft dft(period);
  std::vector<Complex> out;
  dft.forward(in, out);

  PowerSpectrum s;
  s.binWidth = 1.0 / (double(period) * spacing);
  s.meanSquare = meanSquare;
  const std::size_t bins = period / 2 + 1;
  s.power.resize(bins);
  const double scale = 1.0 / (double(period) * double(period));
  for (std::size_t k = 0; k < bins; ++k) {
    // Each positive frequency with its negative twin; DC and (even period) the Nyquist bin have none.
    const double twins = (k == 0 || 2 * k == period) ? 1.0 : 2.0;
    s.power[k] = twins * std::norm(out[k]) * scale;
  }
  return s;
}

double spectrumBandwidth(const PowerSpectrum& spectrum, double energyFraction) {
  requireFraction("spectrumBandwidth: energyFraction", energyFraction);
  const std::vector<double>& power = spectrum.power;
  const double total = nonDcTotal(spectrum);
  if (!(total > kNegligiblePower * spectrum.meanSquare)) return 0.0;
  const double target = energyFraction * total;
  double cumulative = 0.0;
  for (std::size_t k = 1; k < power.size(); ++k) {
    const double next = cumulative + power[k];
    if (next >= target) return (double(k - 1) + (target - cumulative) / power[k]) * spectrum.binWidth;
    cumulative = next;
  }
  return double(power.size() - 1) * spectrum.binWidth;
}

double energyAbove(const PowerSpectrum& spectrum, double frequency) {
  const double total = nonDcTotal(spectrum);
  if (!(total > kNegligiblePower * spectrum.meanSquare)) return 0.0;
  const double below = energyBelowBins(spectrum.power, frequency / spectrum.binWidth);
  return std::max(0.0, 1.0 - below / total);
}

double signalBandwidth(const std::vector<double>& samples, double spacing, Boundary boundary, double energyFraction) {
  if (boundary == Boundary::Windowed) return essentialBandwidth(samples, spacing, energyFraction);
  requireFraction("signalBandwidth: energyFraction", energyFraction);
  return spectrumBandwidth(powerSpectrum(samples, spacing, boundary), energyFraction);
}

double samplesForBandwidth(double bandwidth, double length, double oversampling) {
  return std::ceil(2.0 * oversampling * bandwidth * length);
}

namespace {

/// @throw std::invalid_argument for options out of range or f too short or lacking slopes.
void checkComposition(const SampledSignal& f, const CompositionOptions& options) {
  requireFraction("CompositionOptions::energyFraction", options.energyFraction);
  if (options.measuredFractions.empty())
    throw std::invalid_argument("CompositionOptions::measuredFractions: give at least one fraction");
  for (double fraction : options.measuredFractions) requireFraction("CompositionOptions::measuredFractions", fraction);
  if (!(options.oversampling > 0.0) || !std::isfinite(options.oversampling))
    throw std::invalid_argument("CompositionOptions::oversampling " + formatShort(options.oversampling) +
                                ": must be finite and > 0");
  if (options.curveSamples < 16)
    throw std::invalid_argument("CompositionOptions::curveSamples " + std::to_string(options.curveSamples) +
                                ": must be >= 16");
  if (f.values.size() < 4 || f.slopes.size() != f.values.size())
    throw std::invalid_argument("analyzeComposition: f needs at least 4 samples with a slope each (got " +
                                std::to_string(f.values.size()) + " values, " + std::to_string(f.slopes.size()) +
                                " slopes)");
}

/// The data's extent, value and slope ranges, spectrum and bandwidth.
void describeData(const SampledSignal& f, const CompositionOptions& options, CompositionReport& r) {
  r.length = f.length();
  r.spacing = f.spacing;
  const auto [lo, hi] = std::minmax_element(f.values.begin(), f.values.end());
  r.valueMin = *lo;
  r.valueMax = *hi;
  const auto [sLo, sHi] = std::minmax_element(f.slopes.begin(), f.slopes.end());
  r.minSlope = *sLo;
  r.maxSlope = *sHi;
  r.maxAbsSlope = std::max(std::abs(r.minSlope), std::abs(r.maxSlope));

  r.fSpectrum = powerSpectrum(f.values, f.spacing, f.boundary);
  r.dataBandwidth = signalBandwidth(f.values, f.spacing, f.boundary, options.energyFraction);
}

/// The transfer curve's spectrum and bandwidth, from options.curveSamples samples over its domain.
/// @throw std::invalid_argument when g is constant over its domain.
void describeCurve(const TransferCurve& g, const CompositionOptions& options, CompositionReport& r) {
  const CurveDomain domain = curveDomain(g);
  const int m = options.curveSamples;
  const double gSpacing = (domain.hi - domain.lo) / (domain.boundary == Boundary::Periodic ? m : m - 1);
  std::vector<double> gSamples(m);
  for (int i = 0; i < m; ++i)
    gSamples[i] =
        evaluateCurve(g, (domain.boundary == Boundary::Windowed && i + 1 == m) ? domain.hi : domain.lo + i * gSpacing);
  r.gSpectrum = powerSpectrum(gSamples, gSpacing, domain.boundary);
  r.tfBandwidth = signalBandwidth(gSamples, gSpacing, domain.boundary, options.energyFraction);
  if (!(r.tfBandwidth > 0.0))
    throw std::invalid_argument("analyzeComposition: g is constant over its domain [" + formatShort(domain.lo) + ", " +
                                formatShort(domain.hi) + "]; it has no bandwidth to compare");
}

/// The composition h = g(f): its spectrum and its bandwidth at each measured fraction, with the
/// samples each asks for.
void measureComposition(const SampledSignal& f, const TransferCurve& g, const CompositionOptions& options,
                        CompositionReport& r) {
  r.h.resize(f.values.size());
  for (std::size_t j = 0; j < f.values.size(); ++j) r.h[j] = evaluateCurve(g, f.values[j]);
  r.hSpectrum = powerSpectrum(r.h, f.spacing, f.boundary);
  r.measuredFractions = options.measuredFractions;
  for (double fraction : options.measuredFractions) {
    const double v = signalBandwidth(r.h, f.spacing, f.boundary, fraction);
    r.measuredBandwidths.push_back(v);
    r.measuredSamples.push_back(samplesForBandwidth(v, r.length, options.oversampling));
  }
}

}  // namespace

CompositionReport analyzeComposition(const SampledSignal& f, const TransferCurve& g,
                                     const CompositionOptions& options) {
  checkComposition(f, options);
  CompositionReport r;
  describeData(f, options, r);
  describeCurve(g, options, r);

  r.eq13Bandwidth = r.tfBandwidth * r.maxAbsSlope;
  r.krausBandwidth = kPi * r.dataBandwidth * r.tfBandwidth * (r.valueMax - r.valueMin);

  measureComposition(f, g, options, r);
  r.eq13Samples = samplesForBandwidth(r.eq13Bandwidth, r.length, options.oversampling);
  r.krausSamples = samplesForBandwidth(r.krausBandwidth, r.length, options.oversampling);
  return r;
}

std::vector<std::complex<double>> frequencyMapRow(const SampledSignal& f, double l) {
  const std::size_t n = f.values.size();
  if (n < 4) throw std::invalid_argument("frequencyMapRow: f needs at least 4 samples (got " + std::to_string(n) + ")");
  if (!std::isfinite(l)) throw std::invalid_argument("frequencyMapRow: l " + formatShort(l) + " must be finite");
  std::vector<Complex> z(n);
  for (std::size_t j = 0; j < n; ++j) z[j] = std::polar(1.0, kTwoPi * l * f.values[j]);
  Dft dft(n);
  std::vector<Complex> out;
  dft.forward(z, out);
  for (Complex& c : out) c *= f.spacing;
  return out;
}

FrequencyMap frequencyMap(const SampledSignal& f, double lMax, int lRows) {
  if (!(lMax > 0.0) || !std::isfinite(lMax))
    throw std::invalid_argument("frequencyMap: lMax " + formatShort(lMax) + " must be finite and > 0");
  if (lRows < 2) throw std::invalid_argument("frequencyMap: lRows " + std::to_string(lRows) + " must be >= 2");
  const std::size_t n = f.values.size();
  if (n < 4) throw std::invalid_argument("frequencyMap: f needs at least 4 samples (got " + std::to_string(n) + ")");
  if (double(n) * double(lRows) > double(kMaxFrequencyMapCells))
    throw std::invalid_argument("frequencyMap: " + std::to_string(n) + " k bins (f's samples) x " +
                                std::to_string(lRows) + " l rows (--l-rows) is more than the limit of " +
                                std::to_string(kMaxFrequencyMapCells) + " cells; use fewer samples or rows");
  FrequencyMap map;
  map.kBins = int(n);
  map.lRows = lRows;
  map.kSpacing = 1.0 / (double(n) * f.spacing);
  map.lMax = lMax;
  const auto [sLo, sHi] = std::minmax_element(f.slopes.begin(), f.slopes.end());
  map.minSlope = *sLo;
  map.maxSlope = *sHi;
  map.magnitude.resize(n * std::size_t(lRows));
  std::vector<Complex> z(n), out;
  Dft dft(n);  // one plan for all rows
  for (int r = 0; r < lRows; ++r) {
    const double l = map.l(r);
    for (std::size_t j = 0; j < n; ++j) z[j] = std::polar(1.0, kTwoPi * l * f.values[j]);
    dft.forward(z, out);
    for (int c = 0; c < map.kBins; ++c) {
      const std::size_t m = std::size_t((c - map.kBins / 2 + map.kBins) % map.kBins);
      map.magnitude[std::size_t(r) * n + std::size_t(c)] = std::abs(out[m]) * f.spacing;
    }
  }
  return map;
}

double energyOutsideWedge(const FrequencyMap& map, const SampledSignal& f, double minRadius, double airyMargin) {
  const double f3 =
      std::max(std::abs(findBandEdge(f, true).thirdDerivative), std::abs(findBandEdge(f, false).thirdDerivative));
  double total = 0.0, outside = 0.0;
  for (int r = 0; r < map.lRows; ++r) {
    const double l = map.l(r);
    const double a = l * map.minSlope, b = l * map.maxSlope;
    const double airyUnit = std::cbrt(kPi * std::abs(l) * f3) / kTwoPi;
    const double margin = airyMargin * airyUnit + map.kSpacing;
    const double lo = std::min(a, b) - margin, hi = std::max(a, b) + margin;
    for (int c = 0; c < map.kBins; ++c) {
      const double k = map.k(c);
      if (k * k + l * l < minRadius * minRadius) continue;
      const double e = map.at(c, r) * map.at(c, r);
      total += e;
      if (k < lo || k > hi) outside += e;
    }
  }
  return total > 0.0 ? outside / total : 0.0;
}

double airyAi(double x) {
  if (std::isnan(x)) return x;
  if (std::abs(x) <= kAirySeriesLimit) {
    // Ai(x) = Ai(0) f(x) + Ai'(0) g(x), f = 1 + x^3/(2 3) + x^6/(2 3 5 6) + ...,
    // g = x + x^4/(3 4) + x^7/(3 4 6 7) + ... (DLMF 9.4.1).
    const double x3 = x * x * x;
    double tf = 1.0, tg = x, sf = 1.0, sg = x;
    for (int k = 1; k < 40; ++k) {
      tf *= x3 / ((3.0 * k - 1.0) * (3.0 * k));
      tg *= x3 / ((3.0 * k) * (3.0 * k + 1.0));
      sf += tf;
      sg += tg;
      if (std::abs(tf) + std::abs(tg) < 1e-18) break;
    }
    return kAiryAt0 * sf - kMinusAiryPrimeAt0 * sg;
  }
  const double zeta = (2.0 / 3.0) * std::pow(std::abs(x), 1.5);
  if (x > 0.0) {
    if (zeta > 700.0) return 0.0;                                          // K underflows; Ai(x) < 1e-300 there
    return std::sqrt(x / 3.0) * std::cyl_bessel_k(1.0 / 3.0, zeta) / kPi;  // DLMF 9.6.1
  }
  // Ai(-y) = (sqrt(y)/2) [J_{1/3}(zeta) - Y_{1/3}(zeta) / sqrt(3)] (DLMF 9.6.6 with
  // J_{-1/3} = J_{1/3}/2 - (sqrt 3 / 2) Y_{1/3}), since std::cyl_bessel_j needs nu >= 0.
  const double y = -x;
  return 0.5 * std::sqrt(y) * (std::cyl_bessel_j(1.0 / 3.0, zeta) - std::cyl_neumann(1.0 / 3.0, zeta) / std::sqrt(3.0));
}

BandEdge findBandEdge(const SampledSignal& f, bool upper) {
  if (f.slopes.empty() || f.thirdDerivatives.size() != f.slopes.size())
    throw std::invalid_argument("findBandEdge: f needs slopes and third derivatives at every sample");
  const auto it =
      upper ? std::max_element(f.slopes.begin(), f.slopes.end()) : std::min_element(f.slopes.begin(), f.slopes.end());
  const std::size_t j = std::size_t(it - f.slopes.begin());
  return {f.start + double(j) * f.spacing, *it, f.thirdDerivatives[j]};
}

double airyArgument(const BandEdge& edge, double k, double l) {
  const double b = kPi * l * edge.thirdDerivative;
  if (!(b != 0.0) || !std::isfinite(b))
    throw std::invalid_argument("airyArgument: l f'''(x_e) = " + formatShort(l * edge.thirdDerivative) +
                                " must be finite and non-zero for eq. 17");
  const double a = kTwoPi * (l * edge.slope - k);
  return (b > 0.0 ? a : -a) / std::cbrt(std::abs(b));
}

double airyMagnitude(const BandEdge& edge, double k, double l) {
  const double t = airyArgument(edge, k, l);
  const double b = std::abs(kPi * l * edge.thirdDerivative);
  return kTwoPi / std::cbrt(b) * std::abs(airyAi(t));
}

}  // namespace nyqvol
