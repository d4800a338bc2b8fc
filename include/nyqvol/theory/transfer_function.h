/// @file transfer_function.h
/// 1D transfer functions: data value -> colour k(v) (linear RGB) and extinction tau(v) per voxel length.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/core/fwd.h>

#include <glm/glm.hpp>

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace nyqvol {

/// One control point of a piecewise-linear transfer function.
struct TfPoint {
  double value = 0.0;       ///< data value (file units)
  glm::vec3 color{0.0f};    ///< linear RGB in [0,1]
  double extinction = 0.0;  ///< tau >= 0, per voxel length
};

/// Blinn–Phong material of a transfer function: the "shading" object of its JSON (docs/conventions.md,
/// "Shading"). The shaded emission is k(v) (ambient + diffuse |n.l| + specular |n.h|^shininess).
struct Material {
  double ambient = 0.3;     ///< >= 0
  double diffuse = 0.7;     ///< >= 0
  double specular = 0.2;    ///< >= 0
  double shininess = 24.0;  ///< >= 1
  bool operator==(const Material& o) const {
    return ambient == o.ambient && diffuse == o.diffuse && specular == o.specular && shininess == o.shininess;
  }
};

/// Largest ambient, diffuse or specular coefficient: a lit sample is at most 3 x 16 times its
/// colour, far beyond any material (1 is a white surface's), yet no typo of 1e30 reaches the image.
inline constexpr double kMaxMaterialCoefficient = 16.0;
/// Largest Blinn-Phong exponent (VTK caps it at 128; beyond 4096 the highlight is below a pixel).
inline constexpr double kMaxShininess = 4096.0;

/// @throw std::invalid_argument for a coefficient outside [0, kMaxMaterialCoefficient], a
/// shininess outside [1, kMaxShininess] or any non-finite value, naming the field
/// ("shading diffuse -1: must be a number from 0 to 16").
NYQVOL_API void checkMaterial(const Material& material);

/// Colour and extinction at one data value.
struct TfSample {
  glm::vec3 color{0.0f};
  float extinction = 0.0f;
};

/// Colour and extinction at one data value in double precision (TransferFunction::evaluateDouble).
struct TfSampleD {
  glm::dvec3 color{0.0};
  double extinction = 0.0;
};

/// Piecewise linear colour + extinction between points sorted by value, constant beyond the ends
/// (the JSON format of docs/conventions.md).
/// @note Immutable; thread safe.
class NYQVOL_API TransferFunction {
 public:
  /// @param points at least one, sorted by value (equal values allowed: a step), finite,
  ///        colours in [0,1], extinction >= 0.
  /// @param domain the data range the function is designed for (informational; lo < hi).
  /// @param name used in messages and statistics.
  /// @throw std::invalid_argument naming the function, the point and what is wrong.
  TransferFunction(std::vector<TfPoint> points, std::array<double, 2> domain, std::string name);

  /// Parses the JSON format. @param sourceName names the text in messages (usually the file).
  /// @throw InputError for malformed JSON or missing/ill-typed fields; std::invalid_argument for
  ///        invalid points (both messages start with "transfer function '<sourceName>': ").
  static TransferFunction parse(std::string_view jsonText, const std::string& sourceName);
  /// Reads and parses a file. @throw InputError if it cannot be read, plus what parse() throws.
  static TransferFunction load(const std::filesystem::path& path);

  /// Colour and extinction at data value v (NaN reads as the last point, as upper_bound gives).
  TfSample operator()(float v) const {
    const std::size_t i = upperIndex(v);
    if (i == 0) return {mPoints.front().color, mExtinctions.front()};
    if (i == mValues.size()) return {mPoints.back().color, mExtinctions.back()};
    // mValues[i] > mValues[i-1] here (upper_bound), so the division is safe.
    const float t = (v - mValues[i - 1]) / (mValues[i] - mValues[i - 1]);
    const glm::vec3& ca = mPoints[i - 1].color;
    return {ca + t * (mPoints[i].color - ca), mExtinctions[i - 1] + t * (mExtinctions[i] - mExtinctions[i - 1])};
  }
  /// The same rule in double, without rounding v to float first: what the bandwidth and
  /// spectrum analyses sample, since a narrow function far from 0 would otherwise turn into a
  /// staircase whose steps are spurious high frequencies. At a step the right-hand point wins
  /// (upper_bound); constant beyond the ends. O(log n).
  TfSampleD evaluateDouble(double v) const;
  /// Extinction alone at data value v.
  float extinction(float v) const {
    const std::size_t i = upperIndex(v);
    if (i == 0) return mExtinctions.front();
    if (i == mValues.size()) return mExtinctions.back();
    const float t = (v - mValues[i - 1]) / (mValues[i] - mValues[i - 1]);
    return mExtinctions[i - 1] + t * (mExtinctions[i] - mExtinctions[i - 1]);
  }
  /// True when tau(v) = 0 for every v in [lo, hi] (exact for the float evaluation above, given
  /// lo <= hi): tau vanishes at both ends and no point inside has extinction > 0. O(1): two
  /// bucketed index lookups and a prefix count. Used to classify macro-cells for skipping.
  bool zeroExtinctionOver(float lo, float hi) const;
  /// Index of the first point whose value is greater than v (std::upper_bound), in O(1) through
  /// a bucket table over the points' range.
  std::size_t upperIndex(float v) const {
    const std::size_t n = mValues.size();
    if (!(v >= mValues.front())) return v < mValues.front() ? 0 : n;  // below, or NaN
    if (v >= mValues.back()) return n;
    std::size_t i = mBucketStart[bucketOf(v)];
    while (i < n && mValues[i] <= v) ++i;
    return i;
  }

  const std::vector<TfPoint>& points() const { return mPoints; }
  std::array<double, 2> domain() const { return mDomain; }
  const std::string& name() const { return mName; }
  /// The material for gradient shading, when the function's JSON has a "shading" object (or one
  /// was set); none means unshaded unless a render asks for shading.
  const std::optional<Material>& material() const { return mMaterial; }
  /// The same function with this material (or none).
  /// @throw std::invalid_argument for a negative coefficient or shininess below 1 (or not finite).
  TransferFunction withMaterial(std::optional<Material> material) const;
  /// The "gradient_threshold" of the JSON's "shading" object: where the shading fade starts, a
  /// fraction of the data range per voxel (ShadingOptions::gradientThreshold's meaning); none:
  /// the render's option, else the volume's noise, decides.
  const std::optional<double>& gradientThreshold() const { return mGradientThreshold; }
  /// The same function with this gradient threshold (or none); toJson() writes it in the
  /// "shading" object, so only along with a material.
  /// @throw std::invalid_argument for a negative or non-finite threshold.
  TransferFunction withGradientThreshold(std::optional<double> threshold) const;
  /// Largest extinction over all values.
  double maxExtinction() const;
  /// Per-channel largest colour over all values.
  glm::vec3 maxColor() const;
  /// The JSON text of this function (parse(toJson()) gives an equal function).
  std::string toJson() const;

 private:
  /// Monotone in v for front <= v <= back. In double: differences of floats and their scale stay
  /// finite (in float, a span below ~1e-38 made the scale infinite and 0 * inf a NaN, and a span
  /// near 2 * FLT_MAX overflowed).
  std::size_t bucketOf(float v) const {
    const double x = (double(v) - double(mValues.front())) * mBucketScale;
    return x >= double(mBucketStart.size() - 1) ? mBucketStart.size() - 1 : std::size_t(x);
  }
  void buildLookup();

  std::vector<TfPoint> mPoints;
  std::vector<float> mValues;       // mPoints[i].value as float, for the lookup
  std::vector<float> mExtinctions;  // mPoints[i].extinction as float
  // mBucketStart[b] = number of points whose bucket is below b, so it never passes upper_bound(v)
  // for a v in bucket b (bucketOf is monotone); a short scan finishes the search exactly.
  std::vector<std::uint32_t> mBucketStart;
  double mBucketScale = 0.0;
  std::vector<std::uint32_t> mNonzeroBefore;  // points before index i with extinction > 0
  std::array<double, 2> mDomain;
  std::string mName;
  std::optional<Material> mMaterial;
  std::optional<double> mGradientThreshold;
};

}  // namespace nyqvol
