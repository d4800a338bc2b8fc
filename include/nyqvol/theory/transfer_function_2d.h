/// @file transfer_function_2d.h
/// 2D transfer functions over (data value v, gradient magnitude g = |grad f|) — the Levoy /
/// Kindlmann–Durkin / Kniss domain — and their bandwidths for the paper's §3.5 step (eq. 21).
///
/// File format (JSON; also in docs/conventions.md, "2D transfer function file"):
/// @code
/// { "kind": "2d",                               // required: tells it from a 1D file
///   "description": "...",                       // optional, ignored
///   "value_domain": [lo, hi],                   // required, finite, lo < hi (data units)
///   "gradient_domain": [g0, g1],                // required, 0 <= g0 < g1 (data units per voxel)
///                                               // each from 1e-30 to FLT_MAX wide
///   "points": [ {"value": v, "color": [r,g,b], "extinction": e}, ... ],   // optional
///   "table": { "values": nv, "gradients": ng,  // optional; nv, ng in [1, 4096]
///              "color": [[r,g,b], ...],        // nv*ng entries, value index fastest
///              "extinction": [e, ...] },       // nv*ng entries, same order
///   "primitives": [                            // optional
///     {"type": "gaussian", "center": [v, g], "sigma": [sv, sg], "color": [r,g,b], "extinction": e},
///     {"type": "box", "min": [v0, g0], "max": [v1, g1], "color": [r,g,b], "extinction": e,
///      "soften": s or [sv, sg]} ] }            // soften optional, default 0 (hard edges)
/// @endcode
/// At least one of "points", "table", "primitives" must be present; unknown fields are errors.
/// Colours are linear RGB in [0,1]; extinctions are >= 0 per voxel length (docs/conventions.md).
///
/// Meaning. The function is defined on the rectangle D = value_domain x gradient_domain and
/// extended beyond it by clamping (v, g) into D, as a 1D function is constant beyond its ends.
/// It is a sum of layers, each with a colour c_i(v,g) and an extinction tau_i(v,g):
/// - points: the 1D piecewise-linear rule of transfer_function.h in v, constant in g (points
///   must lie inside value_domain);
/// - table: nodes (i, j) at v = lo + i (hi-lo)/(nv-1), g = g0 + j (g1-g0)/(ng-1) (a single node
///   along an axis means constant along it); colour and extinction each interpolated
///   bilinearly, clamped at the edges;
/// - gaussian: tau = e exp(-((v-cv)/sv)^2 / 2 - ((g-cg)/sg)^2 / 2), colour constant (peak e at
///   the centre; sigma in data units and gradient units, > 0);
/// - box: tau = e w(v; v0, v1, sv) w(g; g0, g1, sg) with w(x; a, b, s) = S((x-a)/s + 1/2)
///   S((b-x)/s + 1/2), S the smoothstep 3t^2 - 2t^3 clamped to [0,1]: edges centred on the box
///   sides, s wide; s = 0 is a hard edge (w = 1 on [a, b], 0 outside). A single soften number
///   is used for both axes, in each axis's own units. min < max on both axes.
/// Layers combine as media that share a voxel: extinctions add and emissions add,
///   tau = sum_i tau_i,   colour = sum_i tau_i c_i / tau   (emission k tau = sum_i tau_i c_i).
/// Where at most one layer has tau_i > 0 the colour is that layer's own; where tau = 0 it is the
/// points layer's colour, else the table's, else black (invisible either way).
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/theory/nyquist.h>
#include <nyqvol/theory/transfer_function.h>

#include <array>
#include <filesystem>
#include <glm/glm.hpp>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace nyqvol {

/// Narrowest value or gradient domain of a 2D function: its float raster lookup scales by
/// (nodes - 1) / width, which must stay finite for up to 4096 nodes.
inline constexpr double kMinDomainWidth2D = 1e-30;

/// A regular grid of colour + extinction nodes over the whole domain (value index fastest).
struct TfTable2D {
  int values = 0;                  ///< nodes along v, >= 1
  int gradients = 0;               ///< nodes along g, >= 1
  std::vector<glm::vec3> color;    ///< values * gradients entries, linear RGB in [0,1]
  std::vector<double> extinction;  ///< values * gradients entries, >= 0 per voxel length
};

/// An axis-aligned Gaussian bump of peak extinction e at its centre.
struct TfGaussian2D {
  glm::dvec2 center{0.0};   ///< (value, gradient magnitude)
  glm::dvec2 sigma{1.0};    ///< standard deviations (data units, gradient units), > 0
  glm::vec3 color{1.0f};    ///< linear RGB in [0,1]
  double extinction = 0.0;  ///< peak tau >= 0, per voxel length
};

/// An axis-aligned box with optionally smoothstep-softened edges.
struct TfBox2D {
  glm::dvec2 min{0.0};      ///< (value, gradient) of the lower corner
  glm::dvec2 max{1.0};      ///< upper corner, > min on both axes
  glm::vec3 color{1.0f};    ///< linear RGB in [0,1]
  double extinction = 0.0;  ///< tau >= 0 inside, per voxel length
  glm::dvec2 soften{0.0};   ///< edge widths (data units, gradient units), >= 0
};

/// The analytic primitives of the 2D format.
using TfPrimitive2D = std::variant<TfGaussian2D, TfBox2D>;

/// The layers a 2D transfer function sums (see the file comment for the rule).
struct TfLayers2D {
  std::optional<TransferFunction> points;  ///< varies with the value only
  std::optional<TfTable2D> table;
  std::vector<TfPrimitive2D> primitives;
};

/// Colour + extinction over (value, gradient magnitude); file format and rule in the file comment.
///
/// Lookup: the points layer and the table are evaluated directly (float). The primitives are
/// summed once at construction into a bilinear raster of (tau, emission) over D with, per axis,
/// 256 to 1024 nodes: enough for 8 nodes per smallest sigma or soften width where the cap
/// allows, which keeps the interpolation error below about 0.4% (Gaussians) or 2.4% (softened
/// boxes) of the primitive's peak extinction. A hard box edge becomes a ramp one raster cell
/// wide (1/1023 of the domain). evaluateExact() is the reference without the raster.
///
/// Bandwidths: the four channels tau, k_r tau, k_g tau, k_b tau are sampled exactly on a
/// kBandwidthSamples x kBandwidthSamples raster over D, mirrored in both axes (the 1D rule of
/// nyquist.h, per axis) and transformed once, on the first bandwidth query; the power spectra
/// are kept (about 8 MB) and shared by copies.
/// @note Immutable; thread safe (the lazily built spectrum is guarded).
class NYQVOL_API TransferFunction2D {
 public:
  /// Raster samples per axis for the bandwidth spectra (period 2 (N-1) = 1024, a power of two).
  static constexpr int kBandwidthSamples = 513;

  /// @param valueDomain D's value range (data units), finite, lo < hi.
  /// @param gradientDomain D's gradient-magnitude range (data units per voxel), 0 <= lo < hi.
  /// @param layers validated as the file comment says; points must lie inside valueDomain.
  /// @param name used in messages.
  /// @throw std::invalid_argument "transfer function '<name>': ..." naming the layer, the index,
  ///        the field and the bad value.
  TransferFunction2D(std::array<double, 2> valueDomain, std::array<double, 2> gradientDomain, TfLayers2D layers,
                     std::string name);

  /// A function of the value only, equal to valueOnly for every g (operator() returns exactly
  /// valueOnly(v)). Its value domain is valueOnly's domain widened to hold all its points, as
  /// transferFunctionBandwidth() uses. @param gradientDomain only bounds D (data units per voxel).
  explicit TransferFunction2D(const TransferFunction& valueOnly, std::array<double, 2> gradientDomain = {0.0, 1.0});

  /// Parses the JSON format. @param sourceName names the text in messages (usually the file).
  /// @throw InputError for malformed JSON, missing, unknown or ill-typed fields; std::invalid_argument
  ///        for invalid values (both start "transfer function '<sourceName>': ").
  static TransferFunction2D parse(std::string_view jsonText, const std::string& sourceName);
  /// Reads and parses a file. @throw InputError if it cannot be read, plus what parse() throws.
  static TransferFunction2D load(const std::filesystem::path& path);
  /// True when the text is a JSON object whose "kind" is "2d"; false otherwise, malformed JSON
  /// included (so a caller can hand anything else to TransferFunction::parse for its message).
  static bool isTwoDimensional(std::string_view jsonText);

  /// Colour and extinction at (value in data units, gradient magnitude in data units per voxel).
  TfSample operator()(float value, float gradient) const;
  /// The same without the primitive raster, in double, rounded to float at the end: the slow
  /// reference for operator().
  TfSample evaluateExact(double value, double gradient) const;

  std::array<double, 2> valueDomain() const { return mValueDomain; }
  std::array<double, 2> gradientDomain() const { return mGradientDomain; }
  const std::string& name() const { return mName; }
  const TfLayers2D& layers() const { return mLayers; }
  /// An upper bound on the extinction operator() returns (per voxel length): the sum of the
  /// layers' maxima, exact when a single layer is present.
  double maxExtinction() const;
  /// Per-channel bound on the colours operator() returns: the largest over the layers (a blend
  /// of layer colours never exceeds it).
  glm::vec3 maxColor() const;

  /// v_l: the essential frequency along the direction l in the (v, g) plane, at energyFraction of
  /// the non-DC energy, the largest over the four channels. The plane's length is measured with
  /// one data unit along v and one gradient unit (data unit per voxel) along g as equal lengths,
  /// so v_l is in cycles per such unit along l; along (1,0) cycles per data unit, along (0,1)
  /// cycles per gradient unit. It is the 99% point of |k . l| over the 2D power spectrum P(k),
  /// i.e. of the power spectra of the function's restrictions to lines along l, averaged over
  /// all such lines. Each spectrum bin is spread evenly over the interval of width
  /// |l_v| dk_v + |l_g| dk_g ending at its |k . l| (the part below 0 folded onto 0; the 1D rule
  /// of nyquist.h along an axis), and the quantile of that piecewise-linear cumulative energy
  /// is solved exactly. dk = 1 / (2 (N-1) h) for N = kBandwidthSamples samples h apart.
  /// @param direction need not be unit length; only its line matters (v_l = v_{-l}).
  /// @throw std::invalid_argument for a zero or non-finite direction, energyFraction outside (0,1).
  double directionalBandwidth(glm::dvec2 direction, double energyFraction = kDefaultEnergyFraction) const;
  /// {v_l along (1,0) in cycles per data unit, along (0,1) in cycles per gradient unit}.
  std::array<double, 2> axisBandwidths(double energyFraction = kDefaultEnergyFraction) const;

  /// Eq. 21: max over unit l of v_l * max_x |l . f'(x)|, in cycles per voxel, with f' = (df/ds,
  /// d|grad f|/ds) along the ray. Only maxDvDs >= |df/ds| (data units per voxel) and maxDgDs >=
  /// |d|grad f|/ds| (data units per voxel^2) are known, so max_x |l . f'| is bounded by
  /// |l_v| maxDvDs + |l_g| maxDgDs (triangle inequality). l runs over `directions` angles
  /// j pi / directions, j = 0 .. directions-1, of the half circle (j = 0 is the value axis: with
  /// maxDgDs = 0 and a value-only function this is eq. 13's v_g * maxDvDs).
  /// @throw std::invalid_argument for a negative or non-finite maximum, directions < 1.
  double eq21Frequency(double maxDvDs, double maxDgDs, int directions = 90) const;
  /// A tighter reading of eq. 21 with only the maxima known, in cycles per voxel: the largest
  /// |f'| v_{f'/|f'|} over the derivative box |df/ds| <= maxDvDs, |d|grad f|/ds| <= maxDgDs, i.e.
  /// max over l of v_l * r(l), r(l) = min(maxDvDs / |l_v|, maxDgDs / |l_g|) the reach of the box
  /// along l. Eq. 21 pairs every l with |l_v| m1 + |l_g| m2 >= r(l) instead, so it also charges
  /// directions that no f' can take: a value-only function under a pure gradient change
  /// (maxDvDs = 0) gets eq21Frequency = v_v maxDgDs / 2 here but 0 from this. Samples the same
  /// angles as eq21Frequency plus the box's corner direction, where r peaks. Never above
  /// eq21FrequencyBound(); equal to eq21Frequency for maxDgDs = 0 or maxDvDs = 0 on the axes.
  /// @throw std::invalid_argument as eq21Frequency.
  double boxFrequency(double maxDvDs, double maxDgDs, int directions = 90) const;
  /// A bound B >= eq21Frequency(maxDvDs, maxDgDs, n) for every n, and >= the maximum over all
  /// unit l (no direction sampling), in cycles per voxel: with A, G the axis bandwidths at the
  /// fraction (1+p)/2 (p = kDefaultEnergyFraction; 0.995),
  /// B = max over theta in [0, pi/2] of (A cos + G sin)(m1 cos + m2 sin)
  ///   = ((A m1 + G m2) + sqrt((A m1 - G m2)^2 + (A m2 + G m1)^2)) / 2,  m1 = maxDvDs, m2 = maxDgDs.
  /// Why it holds: every bin's spread position obeys X_l <= |l_v| X_v + |l_g| X_g (since
  /// |k . l| <= |l_v||k_v| + |l_g||k_g|), so the energy beyond |l_v| A + |l_g| G along l is at
  /// most the energy beyond A along v plus that beyond G along g, (1-p)/2 each: v_l(p) <=
  /// |l_v| A + |l_g| G for every unit l, and v_l (|l_v| m1 + |l_g| m2) <= the product maximised
  /// over theta. Quantiles are exact (no grid error), so no further margin is needed beyond
  /// round-off slack. Cost: two axis quantiles, no direction loop. It exceeds eq21Frequency by
  /// the change of fraction 0.99 -> 0.995 and by pairing the worst direction for the spectrum
  /// with the worst for f'; for m2 = 0 and a value-only function it is eq. 13 at 0.995.
  /// @throw std::invalid_argument as eq21Frequency.
  double eq21FrequencyBound(double maxDvDs, double maxDgDs) const;

 private:
  struct Grid;
  struct BandwidthCache;

  const BandwidthCache& cache() const;
  /// Largest channel quantile along (|l_v|, |l_g|) (both >= 0, unit length).
  double quantileAlong(double lv, double lg, double energyFraction) const;

  std::array<double, 2> mValueDomain;
  std::array<double, 2> mGradientDomain;
  TfLayers2D mLayers;
  std::string mName;
  std::shared_ptr<const Grid> mTable;       // the table as float nodes (colour, tau); null without one
  std::shared_ptr<const Grid> mPrimitives;  // the primitives' raster (emission, tau); null without them
  std::shared_ptr<BandwidthCache> mCache;
};

}  // namespace nyqvol
