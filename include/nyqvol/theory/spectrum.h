/// @file spectrum.h
/// Spectral analysis of a composition h = g(f) along one line (paper §3): test signals f, scalar
/// transfer curves g, the two bandwidth estimates against the measured one, the frequency map
/// P(k,l) of eq. 5 with its wedge (§3.2) and the Airy band-edge prediction of eq. 17 (§3.2.1).
///
/// Conventions (docs/theory.md): every frequency is in cycles per unit, without 2π — k in cycles
/// per unit of x (per voxel for a ray), l in cycles per data unit (the unit of f's values), as
/// v_g and v_f elsewhere in nyqvol. The map is
///     P(k,l) = ∫ exp(i 2π (l f(x) − k x)) dx,
/// the paper's eq. 5 with its angular wavenumbers written as 2πk and 2πl. Its stationary points
/// lie on k = l f'(x), so the wedge boundaries are the lines k = l max f' and k = l min f' (the
/// paper's slopes 1/max f' and 1/min f', tan θ = l/k, with l drawn vertically).
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/core/fwd.h>
#include <nyqvol/theory/nyquist.h>
#include <nyqvol/theory/transfer_function.h>

#include <complex>
#include <cstddef>
#include <glm/glm.hpp>
#include <variant>
#include <vector>

namespace nyqvol {

/// How a finite run of samples continues outside its interval.
enum class Boundary {
  Periodic,  ///< the samples are one period (x0 + j dx, j < N; the end point excluded): plain DFT
  Windowed,  ///< both ends are samples; spectra use the mirrored extension of essentialBandwidth()
};

/// a sin(2π ν x + φ).
struct Sinusoid {
  double amplitude = 1.0;
  double frequency = 1.0;  ///< ν, cycles per unit of x
  double phase = 0.0;      ///< φ, radians
};

/// a exp(−(x − μ)² / (2σ²)) (the paper's B(μ, σ, x) times a).
struct Gaussian {
  double amplitude = 1.0;
  double center = 0.0;  ///< μ, units of x
  double sigma = 1.0;   ///< σ > 0, units of x
};

/// f(x) = offset + Σ sinusoids + Σ Gaussians: the mixtures of the paper's Figs. 1, 2 and 4.
struct NYQVOL_API AnalyticSignal {
  double offset = 0.0;
  std::vector<Sinusoid> sinusoids;
  std::vector<Gaussian> gaussians;

  /// The order-th derivative of f at x, order 0..4 (data units per unit of x^order).
  /// @throw std::invalid_argument for another order.
  double derivative(double x, int order) const;
};

/// f sampled on a grid x_j = start + j spacing, with f' and f''' at the same points.
struct NYQVOL_API SampledSignal {
  double start = 0.0;    ///< x of sample 0
  double spacing = 1.0;  ///< dx > 0, units of x
  Boundary boundary = Boundary::Windowed;
  std::vector<double> values;            ///< f(x_j), data units
  std::vector<double> slopes;            ///< f'(x_j), data units per unit of x
  std::vector<double> thirdDerivatives;  ///< f'''(x_j), for eq. 17

  /// The interval's length: N dx (periodic) or (N − 1) dx (windowed).
  double length() const;
};

/// Samples an analytic f (exact derivatives) on [start, start + length]: N points with the end
/// excluded (periodic) or included (windowed).
/// @throw std::invalid_argument for samples < 4, a length that is not finite and > 0, or a
///        Gaussian with sigma <= 0.
NYQVOL_API SampledSignal sampleSignal(const AnalyticSignal& f, double start, double length, int samples,
                                      Boundary boundary);

/// f rescaled to the range [0, 1] (derivatives scaled alike): the normalisation the pi v_f v_g
/// bound assumes (§3.6). @throw std::invalid_argument for a constant f.
NYQVOL_API SampledSignal normalizedToUnitRange(const SampledSignal& f);

/// A profile of a volume along one ray, and where the ray met the volume's domain box.
struct RayProfile {
  SampledSignal signal;               ///< windowed; x in voxels from the entry point
  glm::dvec3 entry{0.0};              ///< index-space entry point
  glm::dvec3 direction{0.0};          ///< unit index-space direction
  double maxGradientMagnitude = 0.0;  ///< max |∇f| at the samples (the 3D bound on |f'|), per voxel
};

/// Most samples of a signal the spectrum tools take (`nyqvol spectrum --samples`, and a volume
/// profile's chord / --step): 2^22, a few seconds of FFTs.
inline constexpr std::size_t kMaxSignalSamples = std::size_t(1) << 22;
/// Most cells (k bins x l rows) of a frequencyMap(): 2 GiB of doubles.
inline constexpr std::size_t kMaxFrequencyMapCells = std::size_t(1) << 28;

/// f along origin + t direction (index space, direction normalised), trilinear, every stepVoxels
/// from the entry into the domain box to the exit; f' and f''' by central differences of the
/// samples (one-sided at the ends).
/// @throw std::invalid_argument for a zero or non-finite direction, a step that is not > 0, a ray
///        that misses the box, one whose chord is shorter than four steps, or one that needs more
///        than maxSamples samples (checked before anything is allocated).
NYQVOL_API RayProfile sampleRayProfile(const Volume& volume, const glm::dvec3& originIndex,
                                       const glm::dvec3& directionIndex, double stepVoxels,
                                       std::size_t maxSamples = kMaxSignalSamples);

/// g(y) = (1 + cos(2π v y)) / 2: one frequency v, the analytic stand-in for a transfer function.
struct CosineCurve {
  double frequency = 8.0;  ///< v > 0, cycles per data unit
};

/// g(y) = exp(−(y − μ)² / (2 s²)): a transfer-function bump.
struct GaussianCurve {
  double center = 0.5;  ///< μ, data units
  double sigma = 0.05;  ///< s > 0, data units
};

/// What the emission–absorption integrand sees of a transfer function (docs/conventions.md).
enum class TfChannel { Extinction, EmissionRed, EmissionGreen, EmissionBlue };

/// One channel of a transfer function: tau(y), or k_c(y) tau(y) for colour c.
struct TfCurve {
  TransferFunction tf;
  TfChannel channel = TfChannel::Extinction;
};

/// g: a scalar function of data values.
using TransferCurve = std::variant<CosineCurve, GaussianCurve, TfCurve>;

/// g(y), evaluated in double (a transfer function by its piecewise-linear rule, without rounding y
/// to float). @throw std::invalid_argument for a curve whose frequency or sigma is not > 0.
NYQVOL_API double evaluateCurve(const TransferCurve& g, double y);

/// Where g's spectrum is measured: a cosine over whole periods (periodic), a Gaussian over
/// μ ± 8 s and a transfer function over its domain widened to hold its points (windowed).
struct CurveDomain {
  double lo = 0.0, hi = 1.0;
  Boundary boundary = Boundary::Windowed;
};
/// The domain of g's spectrum. @throw std::invalid_argument as evaluateCurve().
NYQVOL_API CurveDomain curveDomain(const TransferCurve& g);

/// One-sided power spectrum: bin k at k binWidth, each positive frequency counted with its negative
/// twin, summing to the mean square of the mean-removed signal (Parseval; DC removed, bin 0 ~ 0).
struct PowerSpectrum {
  double binWidth = 1.0;    ///< cycles per unit between bins
  double meanSquare = 0.0;  ///< mean square of the signal with its DC: what "negligible" is measured against
  std::vector<double> power;
  /// Frequency of bin k, cycles per unit.
  double frequency(std::size_t k) const { return double(k) * binWidth; }
};

/// The power spectrum of samples spaced `spacing` apart: the plain DFT of one period (periodic) or
/// of the mirrored extension, period 2(N − 1) samples, as essentialBandwidth() uses (windowed).
/// Any length: KissFFT, with Bluestein's chirp-z for lengths with a prime factor above 64.
/// @throw std::invalid_argument for fewer than 2 samples (4 periodic), spacing <= 0, a non-finite sample.
NYQVOL_API PowerSpectrum powerSpectrum(const std::vector<double>& samples, double spacing, Boundary boundary);

/// The smallest frequency below which energyFraction of the non-DC energy lies, by the rule of
/// essentialBandwidth() (bin k spread over ((k−1), k] bin widths); 0 for a constant signal.
/// @throw std::invalid_argument for energyFraction outside (0,1).
NYQVOL_API double spectrumBandwidth(const PowerSpectrum& spectrum, double energyFraction);

/// The fraction of the non-DC energy above `frequency` (cycles per unit), by the same rule.
NYQVOL_API double energyAbove(const PowerSpectrum& spectrum, double frequency);

/// Essential bandwidth of samples: essentialBandwidth() when windowed, spectrumBandwidth() of the
/// periodic spectrum otherwise. Cycles per unit of spacing.
NYQVOL_API double signalBandwidth(const std::vector<double>& samples, double spacing, Boundary boundary,
                                  double energyFraction);

/// Options for analyzeComposition().
struct CompositionOptions {
  double energyFraction = kDefaultEnergyFraction;      ///< for v_f and v_g, in (0,1)
  std::vector<double> measuredFractions{0.99, 0.999};  ///< for h, each in (0,1)
  double oversampling = 1.0;  ///< q for the sample counts: 2 q v samples per unit (1 = Nyquist)
  int curveSamples = 8192;    ///< samples of g over its domain (>= 16)
};

/// Estimates and measurements for h = g(f) on f's interval.
struct CompositionReport {
  double length = 0.0;                    ///< the interval, units of x
  double spacing = 0.0;                   ///< f's sample spacing; spectra reach 1 / (2 spacing)
  double valueMin = 0.0, valueMax = 0.0;  ///< range R = valueMax − valueMin of f, data units
  double minSlope = 0.0, maxSlope = 0.0;  ///< min f', max f' (signed), data units per unit of x
  double maxAbsSlope = 0.0;               ///< max |f'|
  double dataBandwidth = 0.0;             ///< v_f of f, cycles per unit of x
  double tfBandwidth = 0.0;               ///< v_g of g, cycles per data unit
  double eq13Bandwidth = 0.0;             ///< v_g max|f'| (eq. 13), cycles per unit of x
  /// pi v_f v_g R, cycles per unit of x: the earlier bound (§2.1, §3.6), which assumes f scaled to
  /// [0,1]; the factor R (f's range) makes it that bound for f in its own units.
  double krausBandwidth = 0.0;
  std::vector<double> measuredFractions;         ///< as asked
  std::vector<double> measuredBandwidths;        ///< of h at each fraction, cycles per unit of x
  double eq13Samples = 0.0, krausSamples = 0.0;  ///< ceil(2 q v length) for each estimate
  std::vector<double> measuredSamples;           ///< the same for each measured bandwidth
  std::vector<double> h;                         ///< g(f(x_j))
  PowerSpectrum fSpectrum;                       ///< cycles per unit of x
  PowerSpectrum gSpectrum;                       ///< cycles per data unit
  PowerSpectrum hSpectrum;                       ///< cycles per unit of x
};

/// Measures v_f, v_g and h's spectrum and sets the two estimates beside it.
/// @throw std::invalid_argument for bad options (naming the field) or a constant g.
NYQVOL_API CompositionReport analyzeComposition(const SampledSignal& f, const TransferCurve& g,
                                                const CompositionOptions& options = {});

/// ceil(2 q v length): samples over an interval at q times the Nyquist rate of bandwidth v.
NYQVOL_API double samplesForBandwidth(double bandwidth, double length, double oversampling);

/// P(k, l) for one l (cycles per data unit) at the DFT bins k_m = m / (N dx), m = 0..N−1 (m >= N/2
/// are the negative k_m − 1/dx): dx Σ_j exp(i 2π (l f(x_j) − k_m (x_j − x_0))), the discretised
/// eq. 5 of §3.1 (the phase of x_0 dropped; the magnitude does not depend on it).
NYQVOL_API std::vector<std::complex<double>> frequencyMapRow(const SampledSignal& f, double l);

/// |P(k,l)| on a grid: columns k = (c − kBins/2) kSpacing, rows l = −lMax + r 2 lMax / (lRows − 1).
struct FrequencyMap {
  int kBins = 0, lRows = 0;
  double kSpacing = 0.0;                  ///< 1 / (N dx), cycles per unit of x
  double lMax = 0.0;                      ///< cycles per data unit
  double minSlope = 0.0, maxSlope = 0.0;  ///< the wedge lines k = l min f' and k = l max f'
  std::vector<double> magnitude;          ///< |P|, row-major: magnitude[r kBins + c]

  double k(int column) const { return double(column - kBins / 2) * kSpacing; }
  double l(int row) const { return -lMax + double(row) * 2.0 * lMax / double(lRows - 1); }
  double at(int column, int row) const {
    return magnitude[std::size_t(row) * std::size_t(kBins) + std::size_t(column)];
  }
};

/// The map for l in [−lMax, lMax] over lRows rows. Columns cover the DFT's period in k, centred on 0.
/// @throw std::invalid_argument for lMax not > 0, lRows < 2, or more than kMaxFrequencyMapCells
///        cells (f's samples times lRows), before anything is allocated.
NYQVOL_API FrequencyMap frequencyMap(const SampledSignal& f, double lMax, int lRows);

/// Fraction of |P|² over the rows and columns with k² + l² >= minRadius² that lies outside the
/// predicted region between k = l min f' and k = l max f', widened on each side by airyMargin
/// units of eq. 17's Airy argument t (one unit is |b|^{1/3} / 2π in k, b = π |l| max|f'''_e| over
/// both edges) plus one bin. The map must not wrap: lMax max|f'| below 1 / (2 dx).
NYQVOL_API double energyOutsideWedge(const FrequencyMap& map, const SampledSignal& f, double minRadius,
                                     double airyMargin);

/// Ai(x), the Airy function: its Maclaurin series for |x| <= 1, Bessel functions beyond
/// (K_{1/3} for x > 0; J_{1/3} and Y_{1/3} for x < 0). Relative error ~1e-13 where Ai is not small.
NYQVOL_API double airyAi(double x);

/// A band edge of the wedge: the sample where f' is largest (upper) or smallest (lower).
struct BandEdge {
  double x = 0.0;                ///< x_e
  double slope = 0.0;            ///< f'(x_e)
  double thirdDerivative = 0.0;  ///< f'''(x_e), != 0 for eq. 17 to apply
};
/// The upper (max f') or lower (min f') band edge of f.
NYQVOL_API BandEdge findBandEdge(const SampledSignal& f, bool upper);

/// The Airy argument of eq. 17 at (k, l): t = sgn(b) 2π (l f'_e − k) / |b|^{1/3}, b = π l f'''_e;
/// t = 0 on the edge k = l f'_e, t > 0 outside the wedge. @throw std::invalid_argument for b = 0.
NYQVOL_API double airyArgument(const BandEdge& edge, double k, double l);
/// |P(k,l)| predicted by eq. 17: 2π |b|^{−1/3} |Ai(t)|. @throw std::invalid_argument for b = 0.
NYQVOL_API double airyMagnitude(const BandEdge& edge, double k, double l);

}  // namespace nyqvol
