#include <nyqvol/core/data_directory.h>
#include <nyqvol/core/io.h>
#include <nyqvol/theory/transfer_function.h>

#include <nlohmann/json.hpp>

#include "core/json_fields.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <system_error>

namespace nyqvol {

namespace fs = std::filesystem;
using Json = nlohmann::json;

namespace {

/// Shortest text that reads back to the same double, so toJson() round-trips exactly.
std::string formatNumber(double x) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, r.ptr);
}

/// Shortest text that reads back to the same float: colours are stored as float, and printing
/// them as double would show 0.800000011920929 for 0.8.
std::string formatNumber(float x) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, r.ptr);
}

/// double -> float without the undefined behaviour of converting an out-of-range value: those
/// become infinities, which validation then rejects with a message.
float toFloat(double x) {
  constexpr double kMax = std::numeric_limits<float>::max();
  if (x > kMax) return std::numeric_limits<float>::infinity();
  if (x < -kMax) return -std::numeric_limits<float>::infinity();
  return static_cast<float>(x);
}

std::string prefix(const std::string& name) { return "transfer function '" + name + "': "; }

void validate(const std::vector<TfPoint>& points, const std::array<double, 2>& domain,
              const std::string& name) {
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
    fail("domain [" + formatNumber(domain[0]) + ", " + formatNumber(domain[1]) +
         "] must be finite with lo < hi");
}

double requireNumber(const Json& obj, const char* key, const std::string& where, const std::string& name) {
  const auto it = obj.find(key);
  if (it == obj.end()) throw InputError(prefix(name) + where + "missing field '" + key + "'");
  if (!it->is_number()) throw InputError(prefix(name) + where + "'" + key + "' must be a number");
  return it->get<double>();
}

fs::path presetFolder() { return dataDirectory() / "tf"; }

}  // namespace

TransferFunction::TransferFunction(std::vector<TfPoint> points, std::array<double, 2> domain,
                                   std::string name)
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
  Json j;
  try {
    j = Json::parse(jsonText.begin(), jsonText.end());
  } catch (const Json::exception& e) {
    throw InputError(prefix(sourceName) + "malformed JSON: " + e.what());
  }
  if (!j.is_object()) throw InputError(prefix(sourceName) + "must be a JSON object with a 'points' array");
  // A 1D function is named by its fields; "kind" is how other kinds announce themselves (2d).
  if (const std::string problem = detail::unknownField(j, {"description", "domain", "points"}); !problem.empty())
    throw InputError(prefix(sourceName) + problem);

  const auto pointsIt = j.find("points");
  if (pointsIt == j.end()) throw InputError(prefix(sourceName) + "missing field 'points'");
  if (!pointsIt->is_array()) throw InputError(prefix(sourceName) + "'points' must be an array");

  std::vector<TfPoint> points;
  points.reserve(pointsIt->size());
  for (std::size_t i = 0; i < pointsIt->size(); ++i) {
    const Json& jp = (*pointsIt)[i];
    const std::string where = "point " + std::to_string(i) + ": ";
    if (!jp.is_object()) throw InputError(prefix(sourceName) + where + "must be an object");
    if (const std::string problem = detail::unknownField(jp, {"value", "color", "extinction"}); !problem.empty())
      throw InputError(prefix(sourceName) + where + problem);
    TfPoint p;
    p.value = requireNumber(jp, "value", where, sourceName);
    const auto colorIt = jp.find("color");
    if (colorIt == jp.end()) throw InputError(prefix(sourceName) + where + "missing field 'color'");
    if (!colorIt->is_array() || colorIt->size() != 3 ||
        !std::all_of(colorIt->begin(), colorIt->end(), [](const Json& c) { return c.is_number(); }))
      throw InputError(prefix(sourceName) + where + "'color' must be an array of 3 numbers [r,g,b]");
    for (int c = 0; c < 3; ++c) p.color[c] = toFloat((*colorIt)[c].get<double>());
    p.extinction = requireNumber(jp, "extinction", where, sourceName);
    points.push_back(p);
  }

  std::array<double, 2> domain{};
  const auto domainIt = j.find("domain");
  if (domainIt != j.end()) {
    if (!domainIt->is_array() || domainIt->size() != 2 || !(*domainIt)[0].is_number() ||
        !(*domainIt)[1].is_number())
      throw InputError(prefix(sourceName) + "'domain' must be an array of 2 numbers [lo, hi]");
    domain = {(*domainIt)[0].get<double>(), (*domainIt)[1].get<double>()};
  } else if (!points.empty()) {
    const double lo = points.front().value;
    const double hi = points.back().value;
    // A single point (or a lone step) spans no range: give it a unit-wide one around it.
    domain = lo < hi ? std::array<double, 2>{lo, hi} : std::array<double, 2>{lo - 0.5, lo + 0.5};
  }
  // With no points the constructor reports the real problem, not the default domain.
  if (points.empty() && domainIt == j.end()) domain = {0.0, 1.0};
  return TransferFunction(std::move(points), domain, sourceName);
}

TransferFunction TransferFunction::load(const fs::path& path) {
  return parse(readFile(path), path.string());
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
  std::string s = "{\n  \"domain\": [" + formatNumber(mDomain[0]) + ", " + formatNumber(mDomain[1]) +
                  "],\n  \"points\": [\n";
  for (std::size_t i = 0; i < mPoints.size(); ++i) {
    const TfPoint& p = mPoints[i];
    s += "    {\"value\": " + formatNumber(p.value) + ", \"color\": [" + formatNumber(p.color.r) + ", " +
         formatNumber(p.color.g) + ", " + formatNumber(p.color.b) + "], \"extinction\": " +
         formatNumber(p.extinction) + "}";
    s += i + 1 < mPoints.size() ? ",\n" : "\n";
  }
  s += "  ]\n}\n";
  return s;
}

std::vector<std::string> transferFunctionPresets() {
  std::vector<std::string> names;
  std::error_code ec;
  const fs::path folder = presetFolder();
  if (!fs::is_directory(folder, ec)) return names;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    const fs::path& p = it->path();
    if (p.extension() == ".json" && it->is_regular_file(ec)) names.push_back(p.stem().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

fs::path resolveTransferFunction(const std::string& fileOrPreset) {
  std::error_code ec;
  if (!fileOrPreset.empty() && fs::is_regular_file(fileOrPreset, ec)) return fs::path(fileOrPreset);
  // A preset is a bare name; anything with a folder in it was meant as a file.
  if (!fileOrPreset.empty() && fileOrPreset.find('/') == std::string::npos) {
    const fs::path folder = presetFolder();
    fs::path candidate = folder / (fileOrPreset + ".json");
    if (fs::is_regular_file(candidate, ec)) return candidate;
    candidate = folder / fileOrPreset;  // "bone.json" also names the preset "bone"
    if (fs::path(fileOrPreset).extension() == ".json" && fs::is_regular_file(candidate, ec)) return candidate;
  }
  std::string list;
  for (const std::string& name : transferFunctionPresets()) list += (list.empty() ? "" : ", ") + name;
  if (list.empty()) list = "none in '" + presetFolder().string() + "'";
  throw InputError(prefix(fileOrPreset) + "no such file or preset (presets: " + list + ")");
}

std::string presetForVolumeName(const std::string& volumeName) {
  std::string best;
  for (const std::string& name : transferFunctionPresets()) {
    if (name.size() <= best.size() || volumeName.compare(0, name.size(), name) != 0) continue;
    if (volumeName.size() == name.size() || volumeName[name.size()] == '_') best = name;
  }
  return best;
}

}  // namespace nyqvol
