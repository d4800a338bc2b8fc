#include <nyqvol/core/io.h>
#include <nyqvol/core/numeric.h>
#include <nyqvol/theory/transfer_function.h>

#include <nlohmann/json.hpp>

#include "core/json_fields.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>

namespace nyqvol {

namespace fs = std::filesystem;
using Json = nlohmann::json;

namespace {

/// double -> float without the undefined behaviour of converting an out-of-range value: those
/// become infinities, which validation then rejects with a message.
float toFloat(double x) {
  constexpr double kMax = std::numeric_limits<float>::max();
  if (x > kMax) return std::numeric_limits<float>::infinity();
  if (x < -kMax) return -std::numeric_limits<float>::infinity();
  return static_cast<float>(x);
}

std::string prefix(const std::string& name) { return "transfer function '" + name + "': "; }

void validate(const std::vector<TfPoint>& points, const std::array<double, 2>& domain, const std::string& name) {
  const auto fail = [&](const std::string& what) { throw std::invalid_argument(prefix(name) + what); };
  if (points.empty()) fail("needs at least one point");
  constexpr double kFloatMax = std::numeric_limits<float>::max();
  static const char* const kChannel[3] = {"red", "green", "blue"};
  for (std::size_t i = 0; i < points.size(); ++i) {
    const TfPoint& p = points[i];
    const std::string at = "point " + std::to_string(i);
    // The lookup runs on float copies of the values, so they must fit a float.
    if (!std::isfinite(p.value) || std::abs(p.value) > kFloatMax)
      fail(at + " has value " + formatNumber(p.value) + " (must be finite and within the float range)");
    if (i > 0 && p.value < points[i - 1].value)
      fail("points must be sorted by value (" + at + " has " + formatNumber(p.value) + " after " +
           formatNumber(points[i - 1].value) + ")");
    // The lookup interpolates with t = (v - a) / (b - a) in float: b - a must be finite.
    if (i > 0 && !std::isfinite(float(p.value) - float(points[i - 1].value)))
      fail(at + " is " + formatNumber(p.value - points[i - 1].value) + " from the point before it (at most " +
           formatNumber(kFloatMax) + ", the float range)");
    for (int c = 0; c < 3; ++c)
      if (!(p.color[c] >= 0.0f && p.color[c] <= 1.0f))
        fail(at + " has " + kChannel[c] + " " + formatNumber(p.color[c]) + " (colours must be in [0,1])");
    if (!(p.extinction >= 0.0) || !std::isfinite(p.extinction) || p.extinction > kFloatMax)
      fail(at + " has extinction " + formatNumber(p.extinction) + " (must be finite and >= 0)");
  }
  if (!std::isfinite(domain[0]) || !std::isfinite(domain[1]) || !(domain[0] < domain[1]))
    fail("domain [" + formatNumber(domain[0]) + ", " + formatNumber(domain[1]) + "] must be finite with lo < hi");
}

}  // namespace

TransferFunction::TransferFunction(std::vector<TfPoint> points, std::array<double, 2> domain, std::string name)
    : mPoints(std::move(points)), mDomain(domain), mName(std::move(name)) {
  validate(mPoints, mDomain, mName);
  buildLookup();
}

void TransferFunction::buildLookup() {
  mValues.clear();
  mExtinctions.clear();
  for (const TfPoint& p : mPoints) {
    mValues.push_back(static_cast<float>(p.value));
    mExtinctions.push_back(static_cast<float>(p.extinction));
  }
  // About four buckets per point keeps the scan to a step or two; at least one bucket.
  const std::size_t buckets = std::max<std::size_t>(1, 4 * mValues.size());
  const double span = double(mValues.back()) - double(mValues.front());
  mBucketScale = span > 0.0 ? double(buckets) / span : 0.0;
  mBucketStart.assign(buckets, 0);
  std::vector<std::uint32_t> count(buckets + 1, 0);
  for (float v : mValues) ++count[bucketOf(v) + 1];
  for (std::size_t b = 1; b < buckets; ++b) count[b] += count[b - 1];
  for (std::size_t b = 0; b < buckets; ++b) mBucketStart[b] = count[b];
  mNonzeroBefore.assign(mPoints.size() + 1, 0);
  for (std::size_t i = 0; i < mPoints.size(); ++i)
    mNonzeroBefore[i + 1] = mNonzeroBefore[i] + (mPoints[i].extinction > 0.0 ? 1u : 0u);
}

bool TransferFunction::zeroExtinctionOver(float lo, float hi) const {
  if (extinction(lo) != 0.0f || extinction(hi) != 0.0f) return false;
  // Points with value in [lo, hi]: from lower_bound(lo) (= upper_bound of the float below lo)
  // to upper_bound(hi).
  const std::size_t first = upperIndex(std::nextafter(lo, -std::numeric_limits<float>::infinity()));
  const std::size_t last = upperIndex(hi);
  return last <= first || mNonzeroBefore[last] == mNonzeroBefore[first];
}

TransferFunction TransferFunction::parse(std::string_view jsonText, const std::string& sourceName) {
  const std::string at = prefix(sourceName);
  const Json j = detail::parseJson(jsonText, at);
  if (!j.is_object()) throw InputError(at + "must be a JSON object with a 'points' array");
  // A 1D function is named by its fields; "kind" is how other kinds announce themselves (2d).
  detail::refuseUnknownFields(j, {"description", "domain", "points", "shading"}, at);

  const Json& jpoints = detail::requireField(j, "points", at);
  if (!jpoints.is_array()) throw InputError(at + "'points' must be an array");

  std::vector<TfPoint> points;
  points.reserve(jpoints.size());
  for (std::size_t i = 0; i < jpoints.size(); ++i) {
    const Json& jp = jpoints[i];
    const std::string where = at + "point " + std::to_string(i) + ": ";
    if (!jp.is_object()) throw InputError(where + "must be an object");
    detail::refuseUnknownFields(jp, {"value", "color", "extinction"}, where);
    TfPoint p;
    p.value = detail::requireNumber(jp, "value", where);
    const std::array<double, 3> color = detail::requireNumbers<3>(jp, "color", where, "[r,g,b]");
    for (int c = 0; c < 3; ++c) p.color[c] = toFloat(color[std::size_t(c)]);
    p.extinction = detail::requireNumber(jp, "extinction", where);
    points.push_back(p);
  }

  std::array<double, 2> domain{};
  const auto domainIt = j.find("domain");
  if (domainIt != j.end()) {
    domain = detail::numbersOf<2>(*domainIt, "'domain'", at, "[lo, hi]");
  } else if (!points.empty()) {
    const double lo = points.front().value;
    const double hi = points.back().value;
    // A single point (or a lone step) spans no range: give it a unit-wide one around it.
    domain = lo < hi ? std::array<double, 2>{lo, hi} : std::array<double, 2>{lo - 0.5, lo + 0.5};
  }
  // With no points the constructor reports the real problem, not the default domain.
  if (points.empty() && domainIt == j.end()) domain = {0.0, 1.0};
  TransferFunction tf(std::move(points), domain, sourceName);
  const auto shadingIt = j.find("shading");
  if (shadingIt == j.end()) return tf;
  const std::string where = at + "'shading': ";
  if (!shadingIt->is_object()) throw InputError(where + "must be an object");
  detail::refuseUnknownFields(*shadingIt, {"ambient", "diffuse", "specular", "shininess", "gradient_threshold"}, where);
  Material m;
  const auto number = [&](const char* key, double& out) {
    if (shadingIt->contains(key)) out = detail::requireNumber(*shadingIt, key, where);
  };
  number("ambient", m.ambient);
  number("diffuse", m.diffuse);
  number("specular", m.specular);
  number("shininess", m.shininess);
  std::optional<double> threshold;
  if (shadingIt->contains("gradient_threshold"))
    threshold = detail::requireNumber(*shadingIt, "gradient_threshold", where);
  try {
    return tf.withMaterial(m).withGradientThreshold(threshold);
  } catch (const std::invalid_argument& e) {
    throw InputError(at + e.what());
  }
}

void checkMaterial(const Material& m) {
  const auto check = [](double x, double lo, double hi, const char* what) {
    if (!(x >= lo && x <= hi))  // also refuses NaN and infinities
      throw std::invalid_argument(std::string("shading ") + what + " " + formatNumber(x) + ": must be a number from " +
                                  formatNumber(lo) + " to " + formatNumber(hi));
  };
  check(m.ambient, 0.0, kMaxMaterialCoefficient, "ambient");
  check(m.diffuse, 0.0, kMaxMaterialCoefficient, "diffuse");
  check(m.specular, 0.0, kMaxMaterialCoefficient, "specular");
  check(m.shininess, 1.0, kMaxShininess, "shininess");
}

TransferFunction TransferFunction::withMaterial(std::optional<Material> material) const {
  if (material) checkMaterial(*material);
  TransferFunction copy = *this;
  copy.mMaterial = material;
  return copy;
}

TransferFunction TransferFunction::withGradientThreshold(std::optional<double> threshold) const {
  if (threshold && !(*threshold >= 0.0 && std::isfinite(*threshold)))
    throw std::invalid_argument("shading gradient_threshold " + formatNumber(*threshold) +
                                ": must be a finite number >= 0 (a fraction of the data range per voxel)");
  TransferFunction copy = *this;
  copy.mGradientThreshold = threshold;
  return copy;
}

TransferFunction TransferFunction::load(const fs::path& path) { return parse(readFile(path), path.string()); }

TfSampleD TransferFunction::evaluateDouble(double v) const {
  const auto it = std::upper_bound(mPoints.begin(), mPoints.end(), v,
                                   [](double value, const TfPoint& p) { return value < p.value; });
  const auto at = [](const TfPoint& p) { return TfSampleD{glm::dvec3(p.color), p.extinction}; };
  if (it == mPoints.begin()) return at(mPoints.front());
  if (it == mPoints.end()) return at(mPoints.back());
  const TfPoint& a = *(it - 1);
  const TfPoint& b = *it;
  const double t = (v - a.value) / (b.value - a.value);  // b.value > a.value: upper_bound
  TfSampleD s;
  for (int c = 0; c < 3; ++c) s.color[c] = double(a.color[c]) + t * (double(b.color[c]) - double(a.color[c]));
  s.extinction = a.extinction + t * (b.extinction - a.extinction);
  return s;
}

double TransferFunction::maxExtinction() const {
  // Piecewise linear: the maximum sits on a point.
  double m = 0.0;
  for (const TfPoint& p : mPoints) m = std::max(m, p.extinction);
  return m;
}

glm::vec3 TransferFunction::maxColor() const {
  glm::vec3 m(0.0f);
  for (const TfPoint& p : mPoints) m = glm::max(m, p.color);
  return m;
}

std::string TransferFunction::toJson() const {
  std::string s =
      "{\n  \"domain\": [" + formatNumber(mDomain[0]) + ", " + formatNumber(mDomain[1]) + "],\n  \"points\": [\n";
  for (std::size_t i = 0; i < mPoints.size(); ++i) {
    const TfPoint& p = mPoints[i];
    s += "    {\"value\": " + formatNumber(p.value) + ", \"color\": [" + formatNumber(p.color.r) + ", " +
         formatNumber(p.color.g) + ", " + formatNumber(p.color.b) + "], \"extinction\": " + formatNumber(p.extinction) +
         "}";
    s += i + 1 < mPoints.size() ? ",\n" : "\n";
  }
  s += "  ]";
  if (mMaterial)
    s += ",\n  \"shading\": {\"ambient\": " + formatNumber(mMaterial->ambient) +
         ", \"diffuse\": " + formatNumber(mMaterial->diffuse) + ", \"specular\": " + formatNumber(mMaterial->specular) +
         ", \"shininess\": " + formatNumber(mMaterial->shininess) +
         (mGradientThreshold ? ", \"gradient_threshold\": " + formatNumber(*mGradientThreshold) : "") + "}";
  s += "\n}\n";
  return s;
}

}  // namespace nyqvol
