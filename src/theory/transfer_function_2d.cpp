#include <nyqvol/core/io.h>
#include <nyqvol/theory/transfer_function_2d.h>

#include "theory/fft.h"
#include "core/json_fields.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <complex>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <utility>

// FFTs: detail::Dft (fft.h), as in bandwidth.cpp.

namespace nyqvol {

namespace fs = std::filesystem;
using Json = nlohmann::json;

namespace {

using detail::kPi;
constexpr double kFloatMax = std::numeric_limits<float>::max();

/// Table nodes per axis: 4096^2 nodes of 16 bytes is 256 MB, far past any hand-made table; the
/// cap keeps values * gradients from overflowing and a typo from allocating gigabytes.
constexpr std::int64_t kMaxTableNodes = 4096;

/// Primitive raster nodes per axis. 256 is plenty for wide primitives; 8 nodes per smallest
/// sigma or soften width bound the bilinear error by h^2 |f''| / 8 per axis, e/512 for a
/// Gaussian (|f''| <= e / sigma^2) and 6e/512 for a smoothstep edge (|S''| <= 6); 1024 caps the
/// raster at 16 MB.
constexpr int kMinRasterNodes = 256;
constexpr int kMaxRasterNodes = 1024;
constexpr double kRasterNodesPerFeature = 8.0;
/// Raster nodes with less extinction than this (per voxel length) are stored as 0: such a tail
/// changes no pixel (exp(-1e-20 d) is 1), and in float it would be a denormal whose emission /
/// tau ratio has lost its precision.
constexpr double kNegligibleExtinction = 1e-20;

/// As bandwidth.cpp: non-DC power at or below this fraction of the mean square is round-off.
constexpr double kNegligiblePower = 1e-24;
/// Quantile grid cells per spreading width (see directionalBandwidth()).
constexpr int kCellsPerSpread = 8;
/// Slack on eq21FrequencyBound() for round-off: energies are sums of ~10^6 bins in a different
/// order per direction (~1e-13 relative), so the bound asks for 1e-9 more energy fraction than
/// the proof needs and adds 1e-9 relative to the result for the rounding of the positions (~1e-15).
/// Both are far below any physical meaning.
constexpr double kBoundFractionSlack = 1e-9;
constexpr double kBoundRoundingSlack = 1e-9;

std::string formatNumber(double x) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, r.ptr);
}

float toFloat(double x) {
  if (x > kFloatMax) return std::numeric_limits<float>::infinity();
  if (x < -kFloatMax) return -std::numeric_limits<float>::infinity();
  return static_cast<float>(x);
}

std::string prefix(const std::string& name) { return "transfer function '" + name + "': "; }

const char* const kChannel[3] = {"red", "green", "blue"};

// ---- validation (constructor: std::invalid_argument) ----

class Validator {
 public:
  explicit Validator(const std::string& name) : mName(name) {}
  [[noreturn]] void fail(const std::string& what) const { throw std::invalid_argument(prefix(mName) + what); }

  void color(const glm::vec3& c, const std::string& where) const {
    for (int k = 0; k < 3; ++k)
      if (!(c[k] >= 0.0f && c[k] <= 1.0f))
        fail(where + " has " + kChannel[k] + " " + formatNumber(double(c[k])) +
             " (colours must be in [0,1])");
  }
  void extinction(double e, const std::string& where) const {
    if (!(e >= 0.0) || !std::isfinite(e) || e > kFloatMax)
      fail(where + " has extinction " + formatNumber(e) + " (must be finite and >= 0)");
  }
  void finite(double x, const std::string& where, const std::string& field) const {
    if (!std::isfinite(x) || std::abs(x) > kFloatMax)
      fail(where + " has " + field + " " + formatNumber(x) + " (must be finite and within the float range)");
  }

 private:
  const std::string& mName;
};

void validateDomains(const std::array<double, 2>& value, const std::array<double, 2>& gradient,
                     const Validator& check) {
  const auto finite = [](double x) { return std::isfinite(x) && std::abs(x) <= kFloatMax; };
  if (!finite(value[0]) || !finite(value[1]) || !(value[0] < value[1]))
    check.fail("value_domain [" + formatNumber(value[0]) + ", " + formatNumber(value[1]) +
               "] must be finite with lo < hi");
  if (!finite(gradient[0]) || !finite(gradient[1]) || !(gradient[0] >= 0.0) || !(gradient[0] < gradient[1]))
    check.fail("gradient_domain [" + formatNumber(gradient[0]) + ", " + formatNumber(gradient[1]) +
               "] must be finite with 0 <= lo < hi (gradient magnitudes are >= 0)");
  // The raster lookup runs in float: (x - lo) * (n - 1) / (hi - lo) must stay finite for every
  // x in the domain and raster size n, so the width must be a finite float and not tiny.
  const auto widthOk = [](const std::array<double, 2>& d) {
    const double width = double(float(d[1]) - float(d[0]));
    return std::isfinite(float(d[1]) - float(d[0])) && width >= kMinDomainWidth2D;
  };
  if (!widthOk(value))
    check.fail("value_domain [" + formatNumber(value[0]) + ", " + formatNumber(value[1]) + "] must be from " +
               formatNumber(kMinDomainWidth2D) + " to " + formatNumber(kFloatMax) + " wide (as floats)");
  if (!widthOk(gradient))
    check.fail("gradient_domain [" + formatNumber(gradient[0]) + ", " + formatNumber(gradient[1]) + "] must be from " +
               formatNumber(kMinDomainWidth2D) + " to " + formatNumber(kFloatMax) + " wide (as floats)");
}

void validateLayers(const TfLayers2D& layers, const std::array<double, 2>& valueDomain,
                    const Validator& check) {
  if (layers.points) {
    const std::vector<TfPoint>& points = layers.points->points();
    for (std::size_t i = 0; i < points.size(); ++i)
      if (points[i].value < valueDomain[0] || points[i].value > valueDomain[1])
        check.fail("point " + std::to_string(i) + " has value " + formatNumber(points[i].value) +
                   " outside value_domain [" + formatNumber(valueDomain[0]) + ", " +
                   formatNumber(valueDomain[1]) + "]");
  }
  if (layers.table) {
    const TfTable2D& t = *layers.table;
    if (t.values < 1 || t.values > kMaxTableNodes || t.gradients < 1 || t.gradients > kMaxTableNodes)
      check.fail("table: values " + std::to_string(t.values) + " and gradients " +
                 std::to_string(t.gradients) + " must each be in [1, " + std::to_string(kMaxTableNodes) +
                 "]");
    const std::size_t nodes = std::size_t(t.values) * std::size_t(t.gradients);
    if (t.color.size() != nodes)
      check.fail("table: 'color' has " + std::to_string(t.color.size()) +
                 " entries (needs values * gradients = " + std::to_string(nodes) + ")");
    if (t.extinction.size() != nodes)
      check.fail("table: 'extinction' has " + std::to_string(t.extinction.size()) +
                 " entries (needs values * gradients = " + std::to_string(nodes) + ")");
    for (std::size_t n = 0; n < nodes; ++n) {
      const std::string where = "table: entry " + std::to_string(n) + " (value node " +
                                std::to_string(n % std::size_t(t.values)) + ", gradient node " +
                                std::to_string(n / std::size_t(t.values)) + ")";
      check.color(t.color[n], where);
      check.extinction(t.extinction[n], where);
    }
  }
  for (std::size_t i = 0; i < layers.primitives.size(); ++i) {
    if (const auto* g = std::get_if<TfGaussian2D>(&layers.primitives[i])) {
      const std::string where = "primitive " + std::to_string(i) + " (gaussian)";
      check.finite(g->center.x, where, "center[0]");
      check.finite(g->center.y, where, "center[1]");
      for (int k = 0; k < 2; ++k)
        if (!(g->sigma[k] > 0.0) || !std::isfinite(g->sigma[k]))
          check.fail(where + " has sigma[" + std::to_string(k) + "] " + formatNumber(g->sigma[k]) +
                     " (must be finite and > 0)");
      check.color(g->color, where);
      check.extinction(g->extinction, where);
    } else {
      const TfBox2D& b = std::get<TfBox2D>(layers.primitives[i]);
      const std::string where = "primitive " + std::to_string(i) + " (box)";
      for (int k = 0; k < 2; ++k) {
        check.finite(b.min[k], where, "min[" + std::to_string(k) + "]");
        check.finite(b.max[k], where, "max[" + std::to_string(k) + "]");
        if (!(b.min[k] < b.max[k]))
          check.fail(where + " has min[" + std::to_string(k) + "] " + formatNumber(b.min[k]) + " >= max[" +
                     std::to_string(k) + "] " + formatNumber(b.max[k]) + " (needs min < max)");
        if (!(b.soften[k] >= 0.0) || !std::isfinite(b.soften[k]))
          check.fail(where + " has soften[" + std::to_string(k) + "] " + formatNumber(b.soften[k]) +
                     " (must be finite and >= 0)");
      }
      check.color(b.color, where);
      check.extinction(b.extinction, where);
    }
  }
}

// ---- exact evaluation (double) ----

/// Colour and extinction of one layer, or a running sum of layers by the file's rule.
struct SampleD {
  double tau = 0.0;
  glm::dvec3 emission{0.0};  // sum tau_i c_i
  glm::dvec3 single{0.0};    // the colour when at most one layer has tau_i > 0
  glm::dvec3 fallback{0.0};  // the colour where tau = 0
  int layers = 0;
  bool haveFallback = false;

  void add(double t, const glm::dvec3& c) {
    if (!(t > 0.0)) return;
    tau += t;
    emission += t * c;
    single = c;
    ++layers;
  }
  void offerFallback(const glm::dvec3& c) {
    if (!haveFallback) fallback = c;
    haveFallback = true;
  }
  glm::dvec3 color() const {
    if (layers == 0) return fallback;
    if (layers == 1) return single;
    return glm::clamp(emission / tau, 0.0, 1.0);
  }
};

/// The piecewise-linear rule of TransferFunction (upper_bound: at a step the right-hand point
/// wins; constant beyond the ends) in double, as bandwidth.cpp evaluates it for the same reason:
/// rounding values to float first would put spurious steps into the spectrum.
void pointsAt(const std::vector<TfPoint>& points, double v, double& tau, glm::dvec3& color) {
  const auto it = std::upper_bound(points.begin(), points.end(), v,
                                   [](double value, const TfPoint& p) { return value < p.value; });
  const auto at = [&](const TfPoint& p) {
    tau = p.extinction;
    color = glm::dvec3(p.color);
  };
  if (it == points.begin()) return at(points.front());
  if (it == points.end()) return at(points.back());
  const TfPoint& a = *(it - 1);
  const TfPoint& b = *it;
  const double t = (v - a.value) / (b.value - a.value);
  tau = a.extinction + t * (b.extinction - a.extinction);
  color = glm::dvec3(a.color) + t * (glm::dvec3(b.color) - glm::dvec3(a.color));
}

/// Node index and weight of x (already inside [lo, hi]) on n nodes spanning [lo, hi].
struct AxisPosD {
  std::size_t i0, i1;
  double t;
};
AxisPosD axisPosD(double x, double lo, double hi, int n) {
  if (n == 1) return {0, 0, 0.0};
  double f = (x - lo) / (hi - lo) * double(n - 1);
  f = std::clamp(f, 0.0, double(n - 1));
  const std::size_t i = std::min(std::size_t(f), std::size_t(n - 2));
  return {i, i + 1, f - double(i)};
}

double smoothstep01(double t) {
  t = std::clamp(t, 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

/// The box profile w(x; a, b, s) of the file comment.
double boxWeight(double x, double a, double b, double s) {
  if (s == 0.0) return (x >= a && x <= b) ? 1.0 : 0.0;
  return smoothstep01((x - a) / s + 0.5) * smoothstep01((b - x) / s + 0.5);
}

double primitiveTau(const TfPrimitive2D& p, double v, double g) {
  if (const auto* gauss = std::get_if<TfGaussian2D>(&p)) {
    const double dv = (v - gauss->center.x) / gauss->sigma.x;
    const double dg = (g - gauss->center.y) / gauss->sigma.y;
    return gauss->extinction * std::exp(-0.5 * (dv * dv + dg * dg));
  }
  const TfBox2D& b = std::get<TfBox2D>(p);
  if (b.extinction == 0.0) return 0.0;
  return b.extinction * boxWeight(v, b.min.x, b.max.x, b.soften.x) *
         boxWeight(g, b.min.y, b.max.y, b.soften.y);
}

glm::dvec3 primitiveColor(const TfPrimitive2D& p) {
  return std::visit([](const auto& q) { return glm::dvec3(q.color); }, p);
}

/// Exact layers at (v, g), both already clamped into D.
SampleD evaluateLayers(const TfLayers2D& layers, const std::array<double, 2>& vd,
                       const std::array<double, 2>& gd, double v, double g) {
  SampleD s;
  if (layers.points) {
    double tau = 0.0;
    glm::dvec3 c(0.0);
    pointsAt(layers.points->points(), v, tau, c);
    s.add(tau, c);
    s.offerFallback(c);
  }
  if (layers.table) {
    const TfTable2D& t = *layers.table;
    const AxisPosD a = axisPosD(v, vd[0], vd[1], t.values);
    const AxisPosD b = axisPosD(g, gd[0], gd[1], t.gradients);
    const std::size_t nv = std::size_t(t.values);
    const auto node = [&](std::size_t i, std::size_t j) { return i + nv * j; };
    const auto lerp2 = [&](auto get) {
      const auto x0 = get(node(a.i0, b.i0)) + a.t * (get(node(a.i1, b.i0)) - get(node(a.i0, b.i0)));
      const auto x1 = get(node(a.i0, b.i1)) + a.t * (get(node(a.i1, b.i1)) - get(node(a.i0, b.i1)));
      return x0 + b.t * (x1 - x0);
    };
    const double tau = lerp2([&](std::size_t n) { return t.extinction[n]; });
    const glm::dvec3 c = lerp2([&](std::size_t n) { return glm::dvec3(t.color[n]); });
    s.add(tau, c);
    s.offerFallback(c);
  }
  for (const TfPrimitive2D& p : layers.primitives) s.add(primitiveTau(p, v, g), primitiveColor(p));
  return s;
}

double clampTo(double x, const std::array<double, 2>& d) { return x > d[0] ? (x < d[1] ? x : d[1]) : d[0]; }
float clampTo(float x, float lo, float hi) { return x > lo ? (x < hi ? x : hi) : lo; }  // NaN -> lo

// ---- JSON helpers (parse: InputError) ----

[[noreturn]] void inputFail(const std::string& name, const std::string& what) {
  throw InputError(prefix(name) + what);
}

void rejectUnknown(const Json& obj, std::initializer_list<const char*> allowed, const std::string& where,
                   const std::string& name) {
  if (const std::string problem = detail::unknownField(obj, allowed); !problem.empty()) inputFail(name, where + problem);
}

const Json& require(const Json& obj, const char* key, const std::string& where, const std::string& name) {
  const auto it = obj.find(key);
  if (it == obj.end()) inputFail(name, where + "missing field '" + key + "'");
  return *it;
}

double numberField(const Json& obj, const char* key, const std::string& where, const std::string& name) {
  const Json& j = require(obj, key, where, name);
  if (!j.is_number()) inputFail(name, where + "'" + key + "' must be a number");
  return j.get<double>();
}

bool isNumberArray(const Json& j, std::size_t n) {
  return j.is_array() && j.size() == n &&
         std::all_of(j.begin(), j.end(), [](const Json& x) { return x.is_number(); });
}

glm::dvec2 pairOf(const Json& j, const std::string& what, const std::string& where, const std::string& name) {
  if (!isNumberArray(j, 2)) inputFail(name, where + what + " must be an array of 2 numbers");
  return {j[0].get<double>(), j[1].get<double>()};
}

glm::dvec2 pairField(const Json& obj, const char* key, const char* shape, const std::string& where,
                     const std::string& name) {
  return pairOf(require(obj, key, where, name), std::string("'") + key + "' " + shape, where, name);
}

glm::vec3 colorOf(const Json& j, const std::string& what, const std::string& where, const std::string& name) {
  if (!isNumberArray(j, 3)) inputFail(name, where + what + " must be an array of 3 numbers [r,g,b]");
  return {toFloat(j[0].get<double>()), toFloat(j[1].get<double>()), toFloat(j[2].get<double>())};
}

std::array<double, 2> domainField(const Json& obj, const char* key, const std::string& name) {
  const glm::dvec2 d = pairOf(require(obj, key, "", name), std::string("'") + key + "' [lo, hi]", "", name);
  return {d.x, d.y};
}

TfTable2D parseTable(const Json& j, const std::string& name) {
  const std::string where = "table: ";
  if (!j.is_object()) inputFail(name, "'table' must be an object");
  rejectUnknown(j, {"values", "gradients", "color", "extinction"}, where, name);
  TfTable2D t;
  const auto count = [&](const char* key) {
    const Json& c = require(j, key, where, name);
    if (!c.is_number_integer()) inputFail(name, where + "'" + key + "' must be an integer");
    const std::int64_t n =
        c.is_number_unsigned()
            ? std::int64_t(std::min<std::uint64_t>(c.get<std::uint64_t>(), std::uint64_t(kMaxTableNodes) + 1))
            : c.get<std::int64_t>();
    if (n < 1 || n > kMaxTableNodes)
      throw std::invalid_argument(prefix(name) + where + "'" + key + "' is " + c.dump() +
                                  " (must be in [1, " + std::to_string(kMaxTableNodes) + "])");
    return int(n);
  };
  t.values = count("values");
  t.gradients = count("gradients");
  const Json& colors = require(j, "color", where, name);
  if (!colors.is_array()) inputFail(name, where + "'color' must be an array of [r,g,b] entries");
  t.color.reserve(colors.size());
  for (std::size_t n = 0; n < colors.size(); ++n)
    t.color.push_back(colorOf(colors[n], "color " + std::to_string(n), where, name));
  const Json& ext = require(j, "extinction", where, name);
  if (!ext.is_array()) inputFail(name, where + "'extinction' must be an array of numbers");
  t.extinction.reserve(ext.size());
  for (std::size_t n = 0; n < ext.size(); ++n) {
    if (!ext[n].is_number()) inputFail(name, where + "extinction " + std::to_string(n) + " must be a number");
    t.extinction.push_back(ext[n].get<double>());
  }
  return t;
}

TfPrimitive2D parsePrimitive(const Json& j, std::size_t index, const std::string& name) {
  std::string where = "primitive " + std::to_string(index) + ": ";
  if (!j.is_object()) inputFail(name, where + "must be an object");
  const Json& type = require(j, "type", where, name);
  if (!type.is_string()) inputFail(name, where + "'type' must be a string (gaussian or box)");
  const std::string kind = type.get<std::string>();
  if (kind == "gaussian") {
    where = "primitive " + std::to_string(index) + " (gaussian): ";
    rejectUnknown(j, {"type", "center", "sigma", "color", "extinction"}, where, name);
    TfGaussian2D g;
    g.center = pairField(j, "center", "[v, g]", where, name);
    g.sigma = pairField(j, "sigma", "[sv, sg]", where, name);
    g.color = colorOf(require(j, "color", where, name), "'color'", where, name);
    g.extinction = numberField(j, "extinction", where, name);
    return g;
  }
  if (kind == "box") {
    where = "primitive " + std::to_string(index) + " (box): ";
    rejectUnknown(j, {"type", "min", "max", "color", "extinction", "soften"}, where, name);
    TfBox2D b;
    b.min = pairField(j, "min", "[v0, g0]", where, name);
    b.max = pairField(j, "max", "[v1, g1]", where, name);
    b.color = colorOf(require(j, "color", where, name), "'color'", where, name);
    b.extinction = numberField(j, "extinction", where, name);
    if (const auto it = j.find("soften"); it != j.end()) {
      if (it->is_number())
        b.soften = glm::dvec2(it->get<double>());
      else
        b.soften = pairOf(*it, "'soften' (a number or [sv, sg])", where, name);
    }
    return b;
  }
  inputFail(name, where + "unknown type '" + kind + "' (allowed: gaussian, box)");
}

}  // namespace

// ---- lookup grids ----

/// Float nodes over D, interpolated bilinearly with clamping. For the table a node holds
/// (colour, tau); for the primitive raster (emission, tau), so that the sum of primitives is
/// interpolated as a sum and its colour is emission / tau.
struct TransferFunction2D::Grid {
  int nv = 1;
  int ng = 1;
  float lo[2] = {0.0f, 0.0f};
  float hi[2] = {1.0f, 1.0f};
  float scale[2] = {0.0f, 0.0f};  // (n-1) / (hi-lo)
  std::vector<glm::vec4> nodes;   // nv * ng, value index fastest
  float maxTau = 0.0f;

  Grid(int valueNodes, int gradientNodes, const std::array<double, 2>& vd, const std::array<double, 2>& gd)
      : nv(valueNodes), ng(gradientNodes), nodes(std::size_t(valueNodes) * std::size_t(gradientNodes)) {
    lo[0] = float(vd[0]);
    hi[0] = float(vd[1]);
    lo[1] = float(gd[0]);
    hi[1] = float(gd[1]);
    scale[0] = nv > 1 ? float(double(nv - 1) / (vd[1] - vd[0])) : 0.0f;
    scale[1] = ng > 1 ? float(double(ng - 1) / (gd[1] - gd[0])) : 0.0f;
  }

  glm::vec4 lookup(float v, float g) const {
    int i[2];
    float t[2];
    const float x[2] = {clampTo(v, lo[0], hi[0]), clampTo(g, lo[1], hi[1])};
    const int n[2] = {nv, ng};
    for (int k = 0; k < 2; ++k) {
      const float f = (x[k] - lo[k]) * scale[k];  // >= 0: x was clamped
      i[k] = std::min(int(f), std::max(n[k] - 2, 0));
      t[k] = std::min(f - float(i[k]), 1.0f);
    }
    const std::size_t row0 = std::size_t(i[1]) * std::size_t(nv);
    const std::size_t row1 = ng > 1 ? row0 + std::size_t(nv) : row0;
    const std::size_t c0 = std::size_t(i[0]);
    const std::size_t c1 = nv > 1 ? c0 + 1 : c0;
    const glm::vec4 a = nodes[row0 + c0] + t[0] * (nodes[row0 + c1] - nodes[row0 + c0]);
    const glm::vec4 b = nodes[row1 + c0] + t[0] * (nodes[row1 + c1] - nodes[row1 + c0]);
    return a + t[1] * (b - a);
  }
};

namespace {

/// Raster nodes along one axis of the primitive raster: 8 per smallest feature (sigma, or the
/// soften width of an edge inside the domain; a hard edge inside it asks for the cap).
int rasterNodes(const std::vector<TfPrimitive2D>& primitives, int axis, const std::array<double, 2>& d) {
  double feature = std::numeric_limits<double>::infinity();
  for (const TfPrimitive2D& p : primitives) {
    if (const auto* g = std::get_if<TfGaussian2D>(&p)) {
      feature = std::min(feature, g->sigma[axis]);
      continue;
    }
    const TfBox2D& b = std::get<TfBox2D>(p);
    for (const double edge : {b.min[axis], b.max[axis]})
      if (edge + 0.5 * b.soften[axis] > d[0] && edge - 0.5 * b.soften[axis] < d[1])
        feature = std::min(feature, b.soften[axis]);
  }
  if (!(feature > 0.0)) return kMaxRasterNodes;
  const double wanted = std::ceil(kRasterNodesPerFeature * (d[1] - d[0]) / feature) + 1.0;
  return int(std::clamp(wanted, double(kMinRasterNodes), double(kMaxRasterNodes)));
}

}  // namespace

// ---- bandwidth cache ----

/// Power spectra of the four channels, built once on the first bandwidth query.
struct TransferFunction2D::BandwidthCache {
  std::once_flag once;
  int n = 0;          // samples per axis; bins a, b = 0 .. n-1 of the quadrant
  double binV = 0.0;  // frequency spacing along v, cycles per data unit
  double binG = 0.0;  // along g, cycles per gradient unit
  std::array<bool, 4> active{};
  std::array<double, 4> total{};            // non-DC energy per channel
  std::array<std::vector<double>, 4> half;  // per quadrant bin a + n b: half its energy (all sign twins)
  std::mutex mutex;
  std::map<std::array<double, 3>, double> quantiles;  // (|l_v|, |l_g|, fraction) -> v_l
};

const TransferFunction2D::BandwidthCache& TransferFunction2D::cache() const {
  BandwidthCache& c = *mCache;
  // Isolated: while this thread waits inside the nested parallel loops it must not pick up an
  // outer task (say another direction of eq21Frequency) that would re-enter call_once.
  std::call_once(c.once, [&] {
    tbb::this_task_arena::isolate([&] {
      const std::size_t n = std::size_t(kBandwidthSamples);
      const std::size_t period = 2 * (n - 1);
      const double hv = (mValueDomain[1] - mValueDomain[0]) / double(n - 1);
      const double hg = (mGradientDomain[1] - mGradientDomain[0]) / double(n - 1);
      c.n = int(n);
      c.binV = 1.0 / (double(period) * hv);
      c.binG = 1.0 / (double(period) * hg);

      // Samples of tau and k_c tau (what the emission-absorption integrand sees) on the raster,
      // exactly (no primitive raster), value index fastest.
      std::array<std::vector<double>, 4> signal;
      for (auto& s : signal) s.resize(n * n);
      tbb::parallel_for(
          tbb::blocked_range<std::size_t>(0, n), [&](const tbb::blocked_range<std::size_t>& rows) {
            for (std::size_t j = rows.begin(); j != rows.end(); ++j) {
              const double g = j + 1 == n ? mGradientDomain[1] : mGradientDomain[0] + double(j) * hg;
              for (std::size_t i = 0; i < n; ++i) {
                const double v = i + 1 == n ? mValueDomain[1] : mValueDomain[0] + double(i) * hv;
                const SampleD s = evaluateLayers(mLayers, mValueDomain, mGradientDomain, v, g);
                signal[0][i + n * j] = s.tau;
                for (int k = 0; k < 3; ++k) signal[1 + k][i + n * j] = s.emission[k];
              }
            }
          });

      using Complex = std::complex<double>;
      for (int ch = 0; ch < 4; ++ch) {
        const std::vector<double>& x = signal[ch];
        // Mean square of the whole-sample symmetric extension (interior samples appear twice per
        // axis): the reference against which non-DC power is negligible, as in 1D.
        double reference = 0.0;
        for (std::size_t j = 0; j < n; ++j) {
          const double wj = (j == 0 || j + 1 == n) ? 1.0 : 2.0;
          for (std::size_t i = 0; i < n; ++i) {
            const double wi = (i == 0 || i + 1 == n) ? 1.0 : 2.0;
            reference += wi * wj * x[i + n * j] * x[i + n * j];
          }
        }
        reference /= double(period) * double(period);

        // Rows: the extension is even along v, so rows j and period-j are equal; transform the n
        // distinct ones and keep bins 0 .. n-1 (the rest are their mirror images).
        std::vector<Complex> rows(n * n);
        tbb::parallel_for(
            tbb::blocked_range<std::size_t>(0, n), [&](const tbb::blocked_range<std::size_t>& r) {
              detail::Dft dft(period);  // one per task: not thread safe
              std::vector<Complex> in(period), out(period);
              for (std::size_t j = r.begin(); j != r.end(); ++j) {
                // Differences from the first sample: a constant channel becomes exact zeros.
                for (std::size_t i = 0; i < n; ++i) {
                  const double d = x[i + n * j] - x[0];
                  in[i] = d;
                  if (i > 0 && i + 1 < n) in[period - i] = d;
                }
                dft.forward(in.data(), out.data());
                std::copy(out.begin(), out.begin() + std::ptrdiff_t(n), rows.begin() + std::ptrdiff_t(n * j));
              }
            });
        std::vector<double> power(n * n);
        const double scale = 1.0 / (double(period) * double(period) * double(period) * double(period));
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n),
                          [&](const tbb::blocked_range<std::size_t>& r) {
                            detail::Dft dft(period);  // one per task: not thread safe
                            std::vector<Complex> in(period), out(period);
                            for (std::size_t a = r.begin(); a != r.end(); ++a) {
                              for (std::size_t j = 0; j < n; ++j) {
                                in[j] = rows[a + n * j];
                                if (j > 0 && j + 1 < n) in[period - j] = rows[a + n * j];
                              }
                              dft.forward(in.data(), out.data());
                              for (std::size_t b = 0; b < n; ++b)
                                power[a + n * b] = std::norm(out[b]) * scale;
                            }
                          });
        // Quadrant bin (a, b) stands for its sign twins (+-a, +-b): 1 for a = 0 or the Nyquist bin,
        // else 2, per axis. The twins project onto two values |a l_v dk_v +- b l_g dk_g|, half each.
        std::vector<double>& half = c.half[ch];
        half.assign(n * n, 0.0);
        double total = 0.0;
        for (std::size_t b = 0; b < n; ++b) {
          const double mb = (b == 0 || b + 1 == n) ? 1.0 : 2.0;
          for (std::size_t a = 0; a < n; ++a) {
            if (a == 0 && b == 0) continue;  // DC
            const double ma = (a == 0 || a + 1 == n) ? 1.0 : 2.0;
            const double e = ma * mb * power[a + n * b];
            half[a + n * b] = 0.5 * e;
            total += e;
          }
        }
        c.total[ch] = total;
        c.active[ch] = total > kNegligiblePower * reference;
        if (!c.active[ch]) std::vector<double>().swap(half);
      }
    });
  });
  return c;
}

double TransferFunction2D::quantileAlong(double lv, double lg, double energyFraction) const {
  const BandwidthCache& c = cache();
  const std::array<double, 3> key{lv, lg, energyFraction};
  {
    std::lock_guard<std::mutex> lock(mCache->mutex);
    const auto it = mCache->quantiles.find(key);
    if (it != mCache->quantiles.end()) return it->second;
  }

  // Each bin's energy is spread evenly over (s - W, s], W = |l_v| dk_v + |l_g| dk_g, s its
  // projection |k . l|, the part below 0 folded onto 0. Along an axis this is the 1D rule of
  // essentialBin (bin k over (k-1, k]); in general it keeps, per bin, X_l <= |l_v| X_v + |l_g| X_g
  // for the spread positions, on which eq21FrequencyBound() rests. Positions are measured in
  // cells of W / kCellsPerSpread. The cumulative energy E(t) is piecewise linear with slope
  // changes (events) at s - W (+) and s (-): pass 1 accumulates them per cell, which makes E
  // exact at the cell boundaries and finds the cell where E crosses the target; pass 2 collects
  // the events inside that cell and solves for the crossing exactly (along an axis the events
  // sit on cell boundaries and pass 1 is already exact).
  const std::size_t n = std::size_t(c.n);
  const double spread = lv * c.binV + lg * c.binG;
  const double wv = kCellsPerSpread * lv * c.binV / spread;  // cells per bin index along v
  const double wg = kCellsPerSpread * lg * c.binG / spread;
  const std::size_t lastCell = std::size_t(kCellsPerSpread) * (n - 1);  // s <= this, up to rounding
  const std::size_t cells = lastCell + 3;
  const auto endCell = [&](double s) { return std::min(std::size_t(s), lastCell); };
  // Calls f(end position s in cells, energy) for both projections of every non-empty bin.
  const auto forEachRamp = [&](const std::vector<double>& half, auto&& f) {
    for (std::size_t b = 0; b < n; ++b) {
      const double pg = double(b) * wg;
      for (std::size_t a = 0; a < n; ++a) {
        const double e = half[a + n * b];
        if (e == 0.0) continue;
        const double pv = double(a) * wv;
        f(pv + pg, e);
        f(std::abs(pv - pg), e);
      }
    }
  };
  constexpr double kSlope = 1.0 / kCellsPerSpread;  // per unit energy: a ramp rises by 1 over W

  struct Crossing {
    bool atZero = true;    // E(0) already reaches the target
    std::size_t cell = 0;  // else E(cell) < target <= E(cell + 1)
    double value = 0.0;    // E(cell)
    double slope = 0.0;    // E'(cell+)  before the events inside the cell
    double target = 0.0;
  };
  std::array<Crossing, 4> crossing{};
  std::size_t highestCell = 0;
  bool any = false;
  for (int ch = 0; ch < 4; ++ch) {
    if (!c.active[ch]) continue;
    std::vector<double> dSlope(cells, 0.0), dValue(cells, 0.0);
    double value0 = 0.0;  // E(0)
    double slope0 = 0.0;  // E'(0+) from ramps that start below 0
    forEachRamp(c.half[ch], [&](double s, double energy) {
      const double sigma = energy * kSlope;
      const std::size_t j = endCell(s);
      const double frac = double(j + 1) - s;
      dSlope[j + 1] -= sigma;
      dValue[j + 1] -= sigma * frac;
      if (j >= std::size_t(kCellsPerSpread)) {
        dSlope[j + 1 - kCellsPerSpread] += sigma;
        dValue[j + 1 - kCellsPerSpread] += sigma * frac;
      } else {
        value0 += sigma * (double(kCellsPerSpread) - s);
        slope0 += sigma;
      }
    });
    Crossing& x = crossing[ch];
    x.target = energyFraction * c.total[ch];
    if (value0 < x.target) {
      x.atZero = false;
      double e0 = value0;
      double slope = slope0;
      x.cell = cells - 2;  // round-off fallback: the end of the grid
      for (std::size_t m = 0; m + 1 < cells; ++m) {
        const double e1 = e0 + slope + dValue[m + 1];
        if (e1 >= x.target) {
          x.cell = m;
          x.value = e0;
          x.slope = slope;
          break;
        }
        slope += dSlope[m + 1];
        e0 = e1;
      }
      highestCell = std::max(highestCell, x.cell);
    }
    any = true;
  }

  double best = 0.0;
  if (any) {
    for (int ch = 0; ch < 4; ++ch) {
      const Crossing& x = crossing[ch];
      // A channel crossing in a cell below the highest one cannot give the maximum.
      if (!c.active[ch] || x.atZero || x.cell < highestCell) continue;
      const double lo = double(x.cell);
      const double hi = lo + 1.0;
      std::vector<std::pair<double, double>> events;  // (position, slope change) inside the cell
      forEachRamp(c.half[ch], [&](double s, double energy) {
        const double sigma = energy * kSlope;
        const std::size_t j = endCell(s);
        if (j == x.cell) events.emplace_back(s, -sigma);
        if (j >= std::size_t(kCellsPerSpread) && j - kCellsPerSpread == x.cell)
          events.emplace_back(s - kCellsPerSpread, sigma);
      });
      std::sort(events.begin(), events.end());
      double t = lo;
      double e = x.value;
      double slope = x.slope;
      double quantile = hi;
      bool found = false;
      for (const auto& [position, change] : events) {
        const double next = e + slope * (position - t);
        if (next >= x.target && slope > 0.0) {
          quantile = t + (x.target - e) / slope;
          found = true;
          break;
        }
        e = next;
        t = position;
        slope += change;
      }
      if (!found && slope > 0.0) quantile = std::min(hi, t + (x.target - e) / slope);
      best = std::max(best, std::clamp(quantile, lo, hi) * spread / kCellsPerSpread);
    }
  }

  std::lock_guard<std::mutex> lock(mCache->mutex);
  mCache->quantiles.emplace(key, best);
  return best;
}

// ---- construction ----

TransferFunction2D::TransferFunction2D(std::array<double, 2> valueDomain,
                                       std::array<double, 2> gradientDomain, TfLayers2D layers,
                                       std::string name)
    : mValueDomain(valueDomain),
      mGradientDomain(gradientDomain),
      mLayers(std::move(layers)),
      mName(std::move(name)),
      mCache(std::make_shared<BandwidthCache>()) {
  const Validator check(mName);
  validateDomains(mValueDomain, mGradientDomain, check);
  validateLayers(mLayers, mValueDomain, check);

  if (mLayers.table) {
    const TfTable2D& t = *mLayers.table;
    auto grid = std::make_shared<Grid>(t.values, t.gradients, mValueDomain, mGradientDomain);
    for (std::size_t k = 0; k < grid->nodes.size(); ++k) {
      grid->nodes[k] = glm::vec4(t.color[k], float(t.extinction[k]));
      grid->maxTau = std::max(grid->maxTau, float(t.extinction[k]));
    }
    mTable = std::move(grid);
  }
  if (!mLayers.primitives.empty()) {
    const int nv = rasterNodes(mLayers.primitives, 0, mValueDomain);
    const int ng = rasterNodes(mLayers.primitives, 1, mGradientDomain);
    auto grid = std::make_shared<Grid>(nv, ng, mValueDomain, mGradientDomain);
    const double hv = (mValueDomain[1] - mValueDomain[0]) / double(nv - 1);
    const double hg = (mGradientDomain[1] - mGradientDomain[0]) / double(ng - 1);
    tbb::parallel_for(tbb::blocked_range<int>(0, ng), [&](const tbb::blocked_range<int>& rows) {
      for (int j = rows.begin(); j != rows.end(); ++j) {
        const double g = j + 1 == ng ? mGradientDomain[1] : mGradientDomain[0] + double(j) * hg;
        for (int i = 0; i < nv; ++i) {
          const double v = i + 1 == nv ? mValueDomain[1] : mValueDomain[0] + double(i) * hv;
          double tau = 0.0;
          glm::dvec3 emission(0.0);
          for (const TfPrimitive2D& p : mLayers.primitives) {
            const double t = primitiveTau(p, v, g);
            tau += t;
            emission += t * primitiveColor(p);
          }
          if (tau < kNegligibleExtinction) {
            tau = 0.0;
            emission = glm::dvec3(0.0);
          }
          grid->nodes[std::size_t(i) + std::size_t(nv) * std::size_t(j)] =
              glm::vec4(glm::vec3(emission), float(tau));
        }
      }
    });
    for (const glm::vec4& node : grid->nodes) grid->maxTau = std::max(grid->maxTau, node.w);
    mPrimitives = std::move(grid);
  }
}

TransferFunction2D::TransferFunction2D(const TransferFunction& valueOnly,
                                       std::array<double, 2> gradientDomain)
    : TransferFunction2D({std::min(valueOnly.domain()[0], valueOnly.points().front().value),
                          std::max(valueOnly.domain()[1], valueOnly.points().back().value)},
                         gradientDomain, TfLayers2D{valueOnly, std::nullopt, {}}, valueOnly.name()) {}

TransferFunction2D TransferFunction2D::parse(std::string_view jsonText, const std::string& sourceName) {
  const std::string& name = sourceName;
  Json j;
  try {
    j = Json::parse(jsonText.begin(), jsonText.end());
  } catch (const Json::exception& e) {
    inputFail(name, std::string("malformed JSON: ") + e.what());
  }
  if (!j.is_object()) inputFail(name, "must be a JSON object with \"kind\": \"2d\"");
  const Json& kind = require(j, "kind", "", name);
  if (!kind.is_string() || kind.get<std::string>() != "2d")
    inputFail(name, "'kind' must be \"2d\" for a 2D transfer function (got " + kind.dump() + ")");
  rejectUnknown(j,
                {"kind", "description", "value_domain", "gradient_domain", "points", "table", "primitives"},
                "", name);
  const std::array<double, 2> valueDomain = domainField(j, "value_domain", name);
  const std::array<double, 2> gradientDomain = domainField(j, "gradient_domain", name);
  // The domains first: the points layer below is parsed against value_domain.
  validateDomains(valueDomain, gradientDomain, Validator(name));

  const bool hasPoints = j.contains("points");
  const bool hasTable = j.contains("table");
  const bool hasPrimitives = j.contains("primitives");
  if (!hasPoints && !hasTable && !hasPrimitives)
    inputFail(name, "needs at least one of 'points', 'table', 'primitives'");

  TfLayers2D layers;
  if (hasPoints) {
    // The 1D format's own parser, so that points read and fail exactly as in a 1D file.
    const Json oneD = {{"domain", {valueDomain[0], valueDomain[1]}}, {"points", j["points"]}};
    layers.points = TransferFunction::parse(oneD.dump(), name);
  }
  if (hasTable) layers.table = parseTable(j["table"], name);
  if (hasPrimitives) {
    const Json& prims = j["primitives"];
    if (!prims.is_array()) inputFail(name, "'primitives' must be an array");
    for (std::size_t i = 0; i < prims.size(); ++i)
      layers.primitives.push_back(parsePrimitive(prims[i], i, name));
  }
  return TransferFunction2D(valueDomain, gradientDomain, std::move(layers), name);
}

TransferFunction2D TransferFunction2D::load(const fs::path& path) {
  return parse(readFile(path), path.string());
}

bool TransferFunction2D::isTwoDimensional(std::string_view jsonText) {
  const Json j = Json::parse(jsonText.begin(), jsonText.end(), nullptr, /*allow_exceptions=*/false);
  if (!j.is_object()) return false;  // also the discarded value of malformed text
  const auto it = j.find("kind");
  return it != j.end() && it->is_string() && it->get<std::string>() == "2d";
}

// ---- evaluation ----

TfSample TransferFunction2D::operator()(float value, float gradient) const {
  // The layer rule of the file comment in float; the common single-layer cases return that
  // layer's sample untouched.
  float tau = 0.0f;
  glm::vec3 emission(0.0f);
  glm::vec3 single(0.0f);
  glm::vec3 fallback(0.0f);
  bool haveFallback = false;
  int layers = 0;
  const auto add = [&](float t, const glm::vec3& c) {
    if (!(t > 0.0f)) return;
    tau += t;
    emission += t * c;
    single = c;
    ++layers;
  };
  const float v = clampTo(value, float(mValueDomain[0]), float(mValueDomain[1]));
  if (mLayers.points) {
    const TfSample s = (*mLayers.points)(v);
    if (!mTable && !mPrimitives) return s;
    add(s.extinction, s.color);
    fallback = s.color;
    haveFallback = true;
  }
  if (mTable) {
    const glm::vec4 node = mTable->lookup(v, gradient);
    add(node.w, glm::vec3(node));
    if (!haveFallback) fallback = glm::vec3(node);
  }
  if (mPrimitives) {
    const glm::vec4 node = mPrimitives->lookup(v, gradient);
    if (node.w > 0.0f) {
      tau += node.w;
      emission += glm::vec3(node);
      single = glm::vec3(node) / node.w;
      ++layers;
    }
  }
  if (layers == 0) return {fallback, 0.0f};
  if (layers == 1) return {glm::clamp(single, 0.0f, 1.0f), tau};
  return {glm::clamp(emission / tau, 0.0f, 1.0f), tau};
}

TfSample TransferFunction2D::evaluateExact(double value, double gradient) const {
  const SampleD s = evaluateLayers(mLayers, mValueDomain, mGradientDomain, clampTo(value, mValueDomain),
                                   clampTo(gradient, mGradientDomain));
  return {glm::vec3(s.color()), float(s.tau)};
}

double TransferFunction2D::maxExtinction() const {
  double m = 0.0;
  if (mLayers.points) m += mLayers.points->maxExtinction();
  if (mTable) m += double(mTable->maxTau);
  if (mPrimitives) m += double(mPrimitives->maxTau);
  return m;
}

glm::vec3 TransferFunction2D::maxColor() const {
  glm::vec3 m(0.0f);
  if (mLayers.points) m = glm::max(m, mLayers.points->maxColor());
  if (mLayers.table)
    for (const glm::vec3& c : mLayers.table->color) m = glm::max(m, c);
  for (const TfPrimitive2D& p : mLayers.primitives) m = glm::max(m, glm::vec3(primitiveColor(p)));
  return m;
}

// ---- bandwidths ----

namespace {

void requireFraction(const char* function, double energyFraction) {
  if (!(energyFraction > 0.0 && energyFraction < 1.0))
    throw std::invalid_argument(std::string(function) +
                                ": energyFraction must lie in (0, 1), exclusive (got " +
                                formatNumber(energyFraction) + ")");
}

void requireMaxima(const char* function, double m1, double m2) {
  for (const double m : {m1, m2})
    if (!(m >= 0.0) || !std::isfinite(m))
      throw std::invalid_argument(std::string(function) +
                                  ": derivative maxima must be finite and >= 0 (got " + formatNumber(m1) +
                                  ", " + formatNumber(m2) + ")");
}

}  // namespace

double TransferFunction2D::directionalBandwidth(glm::dvec2 direction, double energyFraction) const {
  requireFraction("directionalBandwidth", energyFraction);
  const double length = std::hypot(direction.x, direction.y);
  if (!(length > 0.0) || !std::isfinite(length))
    throw std::invalid_argument("directionalBandwidth: direction (" + formatNumber(direction.x) + ", " +
                                formatNumber(direction.y) + ") must be finite and non-zero");
  // The mirrored spectrum is even in each axis, so only |l_v|, |l_g| matter.
  return quantileAlong(std::abs(direction.x) / length, std::abs(direction.y) / length, energyFraction);
}

std::array<double, 2> TransferFunction2D::axisBandwidths(double energyFraction) const {
  requireFraction("axisBandwidths", energyFraction);
  return {quantileAlong(1.0, 0.0, energyFraction), quantileAlong(0.0, 1.0, energyFraction)};
}

double TransferFunction2D::eq21Frequency(double maxDvDs, double maxDgDs, int directions) const {
  requireMaxima("eq21Frequency", maxDvDs, maxDgDs);
  if (directions < 1)
    throw std::invalid_argument("eq21Frequency: directions must be at least 1 (got " +
                                std::to_string(directions) + ")");
  // Angle j pi / n and pi - j pi / n give the same |l_v|, |l_g|: fold to j' = min(j, n - j) in
  // integers so both hit one cache entry.
  const int distinct = directions / 2 + 1;
  cache();  // built before the loop, not inside one of its tasks
  std::vector<double> candidate(std::size_t(distinct), 0.0);
  tbb::parallel_for(tbb::blocked_range<int>(0, distinct, 1), [&](const tbb::blocked_range<int>& r) {
    for (int j = r.begin(); j != r.end(); ++j) {
      const double theta = kPi * double(j) / double(directions);
      // The axes exactly, so they share the cache entries of axisBandwidths().
      const bool vAxis = j == 0;
      const bool gAxis = 2 * j == directions;
      const double lv = vAxis ? 1.0 : gAxis ? 0.0 : std::abs(std::cos(theta));
      const double lg = vAxis ? 0.0 : gAxis ? 1.0 : std::abs(std::sin(theta));
      const double reach = lv * maxDvDs + lg * maxDgDs;  // >= max_x |l . f'(x)|
      candidate[std::size_t(j)] = reach > 0.0 ? quantileAlong(lv, lg, kDefaultEnergyFraction) * reach : 0.0;
    }
  });
  return *std::max_element(candidate.begin(), candidate.end());
}

double TransferFunction2D::boxFrequency(double maxDvDs, double maxDgDs, int directions) const {
  requireMaxima("boxFrequency", maxDvDs, maxDgDs);
  if (directions < 1)
    throw std::invalid_argument("boxFrequency: directions must be at least 1 (got " +
                                std::to_string(directions) + ")");
  if (maxDvDs == 0.0 && maxDgDs == 0.0) return 0.0;
  cache();  // built before the loop, not inside one of its tasks
  const int distinct = directions / 2 + 1;
  // Index `distinct` is the corner direction (m1, m2) / |(m1, m2)|.
  std::vector<double> candidate(std::size_t(distinct) + 1, 0.0);
  tbb::parallel_for(tbb::blocked_range<int>(0, distinct + 1, 1), [&](const tbb::blocked_range<int>& r) {
    for (int j = r.begin(); j != r.end(); ++j) {
      double lv, lg;
      if (j == distinct) {
        const double norm = std::hypot(maxDvDs, maxDgDs);
        lv = maxDvDs / norm;
        lg = maxDgDs / norm;
      } else {
        const double theta = kPi * double(j) / double(directions);
        const bool vAxis = j == 0;
        const bool gAxis = 2 * j == directions;
        lv = vAxis ? 1.0 : gAxis ? 0.0 : std::abs(std::cos(theta));
        lg = vAxis ? 0.0 : gAxis ? 1.0 : std::abs(std::sin(theta));
      }
      const double inf = std::numeric_limits<double>::infinity();
      const double reach = std::min(lv > 0.0 ? maxDvDs / lv : inf, lg > 0.0 ? maxDgDs / lg : inf);
      candidate[std::size_t(j)] = reach > 0.0 ? quantileAlong(lv, lg, kDefaultEnergyFraction) * reach : 0.0;
    }
  });
  return *std::max_element(candidate.begin(), candidate.end());
}

double TransferFunction2D::eq21FrequencyBound(double maxDvDs, double maxDgDs) const {
  requireMaxima("eq21FrequencyBound", maxDvDs, maxDgDs);
  const BandwidthCache& c = cache();
  if (std::none_of(c.active.begin(), c.active.end(), [](bool a) { return a; })) return 0.0;
  // The 1 - p beyond v_l split evenly between the two axes, plus a hair so that the energy the
  // proof guarantees at the bound exceeds the target by far more than summation round-off.
  const double fraction = 0.5 * (1.0 + kDefaultEnergyFraction) + kBoundFractionSlack;
  const double a = quantileAlong(1.0, 0.0, fraction);
  const double g = quantileAlong(0.0, 1.0, fraction);
  const double m1 = maxDvDs;
  const double m2 = maxDgDs;
  const double bound = 0.5 * ((a * m1 + g * m2) + std::hypot(a * m1 - g * m2, a * m2 + g * m1));
  return bound * (1.0 + kBoundRoundingSlack);
}

}  // namespace nyqvol
