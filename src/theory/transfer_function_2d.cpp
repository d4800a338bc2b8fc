#include <nyqvol/core/io.h>
#include <nyqvol/core/numeric.h>
#include <nyqvol/theory/transfer_function_2d.h>

#include "core/json_fields.h"
#include "theory/transfer_function_2d_layers.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <utility>

// The type: validation, JSON, the lookup rasters and evaluation. The spectral analysis (bandwidths,
// eq. 21) is in transfer_function_2d_bandwidth.cpp.

namespace nyqvol {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using detail::SampleD;

namespace {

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

float toFloat(double x) {
  if (x > kFloatMax) return std::numeric_limits<float>::infinity();
  if (x < -kFloatMax) return -std::numeric_limits<float>::infinity();
  return static_cast<float>(x);
}

std::string prefix(const std::string& name) { return "transfer function '" + name + "': "; }

const char* const kChannel[3] = {"red", "green", "blue"};

class Validator {
 public:
  explicit Validator(const std::string& name) : mName(name) {}
  [[noreturn]] void fail(const std::string& what) const { throw std::invalid_argument(prefix(mName) + what); }

  void color(const glm::vec3& c, const std::string& where) const {
    for (int k = 0; k < 3; ++k)
      if (!(c[k] >= 0.0f && c[k] <= 1.0f))
        fail(where + " has " + kChannel[k] + " " + formatNumber(double(c[k])) + " (colours must be in [0,1])");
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

void validateLayers(const TfLayers2D& layers, const std::array<double, 2>& valueDomain, const Validator& check) {
  if (layers.points) {
    const std::vector<TfPoint>& points = layers.points->points();
    for (std::size_t i = 0; i < points.size(); ++i)
      if (points[i].value < valueDomain[0] || points[i].value > valueDomain[1])
        check.fail("point " + std::to_string(i) + " has value " + formatNumber(points[i].value) +
                   " outside value_domain [" + formatNumber(valueDomain[0]) + ", " + formatNumber(valueDomain[1]) +
                   "]");
  }
  if (layers.table) {
    const TfTable2D& t = *layers.table;
    if (t.values < 1 || t.values > kMaxTableNodes || t.gradients < 1 || t.gradients > kMaxTableNodes)
      check.fail("table: values " + std::to_string(t.values) + " and gradients " + std::to_string(t.gradients) +
                 " must each be in [1, " + std::to_string(kMaxTableNodes) + "]");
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
  return b.extinction * boxWeight(v, b.min.x, b.max.x, b.soften.x) * boxWeight(g, b.min.y, b.max.y, b.soften.y);
}

glm::dvec3 primitiveColor(const TfPrimitive2D& p) {
  return std::visit([](const auto& q) { return glm::dvec3(q.color); }, p);
}

}  // namespace

SampleD detail::evaluateLayers(const TfLayers2D& layers, const std::array<double, 2>& vd,
                               const std::array<double, 2>& gd, double v, double g) {
  SampleD s;
  if (layers.points) {
    // In double (not the float lookup): rounding values to float first would put spurious steps
    // into the spectrum.
    const TfSampleD p = layers.points->evaluateDouble(v);
    s.add(p.extinction, p.color);
    s.offerFallback(p.color);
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

namespace {

double clampTo(double x, const std::array<double, 2>& d) { return x > d[0] ? (x < d[1] ? x : d[1]) : d[0]; }
float clampTo(float x, float lo, float hi) { return x > lo ? (x < hi ? x : hi) : lo; }  // NaN -> lo

using detail::numbersOf;
using detail::refuseUnknownFields;
using detail::requireField;
using detail::requireNumber;

glm::dvec2 pairOf(const Json& j, const std::string& what, const std::string& at) {
  const std::array<double, 2> d = numbersOf<2>(j, what, at);
  return {d[0], d[1]};
}

glm::dvec2 pairField(const Json& obj, const char* key, const char* shape, const std::string& at) {
  const std::array<double, 2> d = detail::requireNumbers<2>(obj, key, at, shape);
  return {d[0], d[1]};
}

glm::vec3 colorOf(const Json& j, const std::string& what, const std::string& at) {
  const std::array<double, 3> c = numbersOf<3>(j, what, at, "[r,g,b]");
  return {toFloat(c[0]), toFloat(c[1]), toFloat(c[2])};
}

std::array<double, 2> domainField(const Json& obj, const char* key, const std::string& at) {
  return detail::requireNumbers<2>(obj, key, at, "[lo, hi]");
}

/// A node count of the table: an integer in [1, kMaxTableNodes].
int tableCount(const Json& table, const char* key, const std::string& at) {
  const Json& c = requireField(table, key, at);
  if (!c.is_number_integer()) throw InputError(at + "'" + key + "' must be an integer");
  const std::int64_t n =
      c.is_number_unsigned()
          ? std::int64_t(std::min<std::uint64_t>(c.get<std::uint64_t>(), std::uint64_t(kMaxTableNodes) + 1))
          : c.get<std::int64_t>();
  if (n < 1 || n > kMaxTableNodes)
    throw std::invalid_argument(at + "'" + key + "' is " + c.dump() + " (must be in [1, " +
                                std::to_string(kMaxTableNodes) + "])");
  return int(n);
}

TfTable2D parseTable(const Json& j, const std::string& name) {
  const std::string at = prefix(name) + "table: ";
  if (!j.is_object()) throw InputError(prefix(name) + "'table' must be an object");
  refuseUnknownFields(j, {"values", "gradients", "color", "extinction"}, at);
  TfTable2D t;
  t.values = tableCount(j, "values", at);
  t.gradients = tableCount(j, "gradients", at);
  const Json& colors = requireField(j, "color", at);
  if (!colors.is_array()) throw InputError(at + "'color' must be an array of [r,g,b] entries");
  t.color.reserve(colors.size());
  for (std::size_t n = 0; n < colors.size(); ++n)
    t.color.push_back(colorOf(colors[n], "color " + std::to_string(n), at));
  const Json& ext = requireField(j, "extinction", at);
  if (!ext.is_array()) throw InputError(at + "'extinction' must be an array of numbers");
  t.extinction.reserve(ext.size());
  for (std::size_t n = 0; n < ext.size(); ++n) {
    if (!ext[n].is_number()) throw InputError(at + "extinction " + std::to_string(n) + " must be a number");
    t.extinction.push_back(ext[n].get<double>());
  }
  return t;
}

TfPrimitive2D parsePrimitive(const Json& j, std::size_t index, const std::string& name) {
  const std::string at = prefix(name) + "primitive " + std::to_string(index) + ": ";
  if (!j.is_object()) throw InputError(at + "must be an object");
  const Json& type = requireField(j, "type", at);
  if (!type.is_string()) throw InputError(at + "'type' must be a string (gaussian or box)");
  const std::string kind = type.get<std::string>();
  if (kind == "gaussian") {
    const std::string where = prefix(name) + "primitive " + std::to_string(index) + " (gaussian): ";
    refuseUnknownFields(j, {"type", "center", "sigma", "color", "extinction"}, where);
    TfGaussian2D g;
    g.center = pairField(j, "center", "[v, g]", where);
    g.sigma = pairField(j, "sigma", "[sv, sg]", where);
    g.color = colorOf(requireField(j, "color", where), "'color'", where);
    g.extinction = requireNumber(j, "extinction", where);
    return g;
  }
  if (kind == "box") {
    const std::string where = prefix(name) + "primitive " + std::to_string(index) + " (box): ";
    refuseUnknownFields(j, {"type", "min", "max", "color", "extinction", "soften"}, where);
    TfBox2D b;
    b.min = pairField(j, "min", "[v0, g0]", where);
    b.max = pairField(j, "max", "[v1, g1]", where);
    b.color = colorOf(requireField(j, "color", where), "'color'", where);
    b.extinction = requireNumber(j, "extinction", where);
    if (const auto it = j.find("soften"); it != j.end()) {
      if (it->is_number())
        b.soften = glm::dvec2(it->get<double>());
      else
        b.soften = pairOf(*it, "'soften' (a number or [sv, sg])", where);
    }
    return b;
  }
  throw InputError(at + "unknown type '" + kind + "' (allowed: gaussian, box)");
}

}  // namespace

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

TransferFunction2D::TransferFunction2D(std::array<double, 2> valueDomain, std::array<double, 2> gradientDomain,
                                       TfLayers2D layers, std::string name)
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
          grid->nodes[std::size_t(i) + std::size_t(nv) * std::size_t(j)] = glm::vec4(glm::vec3(emission), float(tau));
        }
      }
    });
    for (const glm::vec4& node : grid->nodes) grid->maxTau = std::max(grid->maxTau, node.w);
    mPrimitives = std::move(grid);
  }
}

TransferFunction2D::TransferFunction2D(const TransferFunction& valueOnly, std::array<double, 2> gradientDomain)
    : TransferFunction2D({std::min(valueOnly.domain()[0], valueOnly.points().front().value),
                          std::max(valueOnly.domain()[1], valueOnly.points().back().value)},
                         gradientDomain, TfLayers2D{valueOnly, std::nullopt, {}}, valueOnly.name()) {}

TransferFunction2D TransferFunction2D::parse(std::string_view jsonText, const std::string& sourceName) {
  const std::string& name = sourceName;
  const std::string at = prefix(name);
  const Json j = detail::parseJson(jsonText, at);
  if (!j.is_object()) throw InputError(at + "must be a JSON object with \"kind\": \"2d\"");
  const Json& kind = requireField(j, "kind", at);
  if (!kind.is_string() || kind.get<std::string>() != "2d")
    throw InputError(at + "'kind' must be \"2d\" for a 2D transfer function (got " + kind.dump() + ")");
  refuseUnknownFields(j, {"kind", "description", "value_domain", "gradient_domain", "points", "table", "primitives"},
                      at);
  const std::array<double, 2> valueDomain = domainField(j, "value_domain", at);
  const std::array<double, 2> gradientDomain = domainField(j, "gradient_domain", at);
  // The domains first: the points layer below is parsed against value_domain.
  validateDomains(valueDomain, gradientDomain, Validator(name));

  const bool hasPoints = j.contains("points");
  const bool hasTable = j.contains("table");
  const bool hasPrimitives = j.contains("primitives");
  if (!hasPoints && !hasTable && !hasPrimitives)
    throw InputError(at + "needs at least one of 'points', 'table', 'primitives'");

  TfLayers2D layers;
  if (hasPoints) {
    // The 1D format's own parser, so that points read and fail exactly as in a 1D file.
    const Json oneD = {{"domain", {valueDomain[0], valueDomain[1]}}, {"points", j["points"]}};
    layers.points = TransferFunction::parse(oneD.dump(), name);
  }
  if (hasTable) layers.table = parseTable(j["table"], name);
  if (hasPrimitives) {
    const Json& prims = j["primitives"];
    if (!prims.is_array()) throw InputError(at + "'primitives' must be an array");
    for (std::size_t i = 0; i < prims.size(); ++i) layers.primitives.push_back(parsePrimitive(prims[i], i, name));
  }
  return TransferFunction2D(valueDomain, gradientDomain, std::move(layers), name);
}

TransferFunction2D TransferFunction2D::load(const fs::path& path) { return parse(readFile(path), path.string()); }

bool TransferFunction2D::isTwoDimensional(std::string_view jsonText) {
  const Json j = Json::parse(jsonText.begin(), jsonText.end(), nullptr, /*allow_exceptions=*/false);
  if (!j.is_object()) return false;  // also the discarded value of malformed text
  const auto it = j.find("kind");
  return it != j.end() && it->is_string() && it->get<std::string>() == "2d";
}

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
  const SampleD s = detail::evaluateLayers(mLayers, mValueDomain, mGradientDomain, clampTo(value, mValueDomain),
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

}  // namespace nyqvol
