#include <nyqvol/core/io.h>
#include <nyqvol/theory/nyquist.h>
#include <nyqvol/theory/presets.h>
#include <nyqvol/theory/transfer_function.h>
#include <nyqvol/theory/transfer_function_2d.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace fs = std::filesystem;
using namespace nyqvol;

namespace {

constexpr double kPi = 3.14159265358979323846;

/// Table and points lookups run in float: a few ulps of relative error around values of order 1.
constexpr double kFloatEpsilon = 1e-5;
/// The same rounding in absolute terms, near zero.
constexpr double kFloatMargin = 1e-6;
/// The bandwidth raster has 513 samples per axis against transferFunctionBandwidth's 8192, so
/// the spectra differ in resolution and aliasing; measured within 0.05% for the presets.
constexpr double kRasterBandwidthEpsilon = 0.02;
/// A value-only function has no energy along g except round-off; any bandwidth along g must be
/// far below one spectrum bin (1 / (2 * 80) = 0.006 cycles per gradient unit here).
constexpr double kNoBandwidthMargin = 1e-9;
/// Both sides are the same double computation (the v-axis quantile times m1).
constexpr double kSameComputationEpsilon = 1e-12;
/// A Gaussian's discrete spectrum against the continuous closed form: the 1D bin rule (bin k
/// spread over (k-1, k]) and the zero-frequency column bias the quantile down by about half a
/// bin, ~1/50 of the bandwidth at these sigmas; measured 0.4-3%.
constexpr double kGaussianClosedFormEpsilon = 0.05;
/// The primitive raster's bilinear error (header: e/256 for Gaussians, 6e/256 bound for the
/// softened boxes' smoothstep edges, both per unit peak extinction), with room for float.
constexpr double kRasterGaussianError = 0.005;
constexpr double kRasterSoftBoxError = 0.03;
/// Two-sided 99% point of the standard normal: Phi^-1(0.995).
constexpr double kNormal99 = 2.5758293035489004;

TfPoint point(double value, glm::vec3 color, double extinction) {
  TfPoint p;
  p.value = value;
  p.color = color;
  p.extinction = extinction;
  return p;
}

std::string data(const std::string& name) { return std::string(NYQVOL_TEST_DATA_DIR) + "/" + name; }

/// Every layer kind in one file.
const char* const kFullExample = R"({
  "kind": "2d", "description": "test",
  "value_domain": [0, 255], "gradient_domain": [0, 80],
  "points": [ {"value": 0, "color": [0,0,0], "extinction": 0},
              {"value": 255, "color": [1,1,1], "extinction": 0.1} ],
  "table": { "values": 2, "gradients": 2,
             "color": [[1,0,0], [0,1,0], [0,0,1], [1,1,1]],
             "extinction": [0, 0.1, 0.2, 0.3] },
  "primitives": [
    {"type": "gaussian", "center": [128, 40], "sigma": [10, 5], "color": [1, 0.5, 0], "extinction": 0.5},
    {"type": "box", "min": [50, 10], "max": [100, 30], "color": [0, 0.5, 1], "extinction": 0.25, "soften": 4},
    {"type": "box", "min": [150, 10], "max": [200, 30], "color": [0, 1, 0], "extinction": 0.25, "soften": [6, 2]} ] })";

/// A JSON 2D function on the tooth-like domain with the given layer fields.
std::string withLayers(const std::string& layers) {
  return R"({"kind": "2d", "value_domain": [0, 255], "gradient_domain": [0, 80], )" + layers + "}";
}

std::string gaussianJson(const std::string& sigma, const std::string& color = "[1,1,1]",
                         const std::string& extinction = "1") {
  return withLayers(R"("primitives": [{"type": "gaussian", "center": [100, 20], "sigma": )" + sigma + R"(, "color": )" +
                    color + R"(, "extinction": )" + extinction + "}]");
}

TransferFunction2D singleGaussian(glm::dvec2 center, glm::dvec2 sigma, std::array<double, 2> vd,
                                  std::array<double, 2> gd) {
  TfGaussian2D g;
  g.center = center;
  g.sigma = sigma;
  g.color = glm::vec3(1.0f);
  g.extinction = 1.0;
  TfLayers2D layers;
  layers.primitives.push_back(g);
  return TransferFunction2D(vd, gd, std::move(layers), "gaussian");
}

/// A random function mixing Gaussians, boxes (hard and soft), sometimes a table and points.
TransferFunction2D randomFunction(std::mt19937& rng, int index) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double vlo = -100.0 + 200.0 * u(rng);
  const double vhi = vlo + 10.0 + 1000.0 * u(rng);
  const double ghi = 1.0 + 300.0 * u(rng);
  const std::array<double, 2> vd{vlo, vhi};
  const std::array<double, 2> gd{0.0, ghi};
  const auto color = [&] { return glm::vec3(float(u(rng)), float(u(rng)), float(u(rng))); };
  TfLayers2D layers;
  const int gaussians = 1 + int(3 * u(rng));
  for (int i = 0; i < gaussians; ++i) {
    TfGaussian2D g;
    g.center = {vlo + (vhi - vlo) * u(rng), ghi * u(rng)};
    g.sigma = {(vhi - vlo) * (0.01 + 0.1 * u(rng)), ghi * (0.01 + 0.1 * u(rng))};
    g.color = color();
    g.extinction = u(rng);
    layers.primitives.push_back(g);
  }
  const int boxes = int(3 * u(rng));
  for (int i = 0; i < boxes; ++i) {
    TfBox2D b;
    const double v0 = vlo + (vhi - vlo) * u(rng);
    const double g0 = ghi * u(rng);
    b.min = {v0, g0};
    b.max = {v0 + (vhi - vlo) * (0.02 + 0.3 * u(rng)), g0 + ghi * (0.05 + 0.5 * u(rng))};
    b.soften = u(rng) < 0.3 ? glm::dvec2(0.0) : glm::dvec2((vhi - vlo) * 0.05 * u(rng), ghi * 0.05 * u(rng));
    b.color = color();
    b.extinction = u(rng);
    layers.primitives.push_back(b);
  }
  if (u(rng) < 0.4) {
    TfTable2D t;
    t.values = 2 + int(4 * u(rng));
    t.gradients = 1 + int(4 * u(rng));
    for (int k = 0; k < t.values * t.gradients; ++k) {
      t.color.push_back(color());
      t.extinction.push_back(0.2 * u(rng));
    }
    layers.table = t;
  }
  if (u(rng) < 0.3)
    layers.points = TransferFunction(
        {point(vlo, color(), 0.0), point(0.5 * (vlo + vhi), color(), u(rng)), point(vhi, color(), 0.0)}, vd, "points");
  return TransferFunction2D(vd, gd, std::move(layers), "random " + std::to_string(index));
}

}  // namespace

TEST_CASE("a 2D transfer function file with every layer kind parses", "[transfer_function_2d]") {
  const TransferFunction2D tf = TransferFunction2D::parse(kFullExample, "full.json");
  CHECK(tf.name() == "full.json");
  CHECK(tf.valueDomain() == std::array<double, 2>{0.0, 255.0});
  CHECK(tf.gradientDomain() == std::array<double, 2>{0.0, 80.0});
  REQUIRE(tf.layers().points);
  CHECK(tf.layers().points->points().size() == 2);
  REQUIRE(tf.layers().table);
  CHECK(tf.layers().table->values == 2);
  CHECK(tf.layers().table->gradients == 2);
  REQUIRE(tf.layers().primitives.size() == 3);
  CHECK(std::holds_alternative<TfGaussian2D>(tf.layers().primitives[0]));
  const TfBox2D& box = std::get<TfBox2D>(tf.layers().primitives[1]);
  CHECK(box.soften == glm::dvec2(4.0, 4.0));  // one number softens both axes
  CHECK(std::get<TfBox2D>(tf.layers().primitives[2]).soften == glm::dvec2(6.0, 2.0));
  CHECK(std::get<TfBox2D>(tf.layers().primitives[2]).color == glm::vec3(0.0f, 1.0f, 0.0f));
}

TEST_CASE("malformed 2D transfer function files are input errors that name the field", "[transfer_function_2d]") {
  const auto rejects = [](const std::string& text, const std::string& needle) {
    INFO(text);
    REQUIRE_THROWS_AS(TransferFunction2D::parse(text, "bad.json"), InputError);
    try {
      TransferFunction2D::parse(text, "bad.json");
    } catch (const InputError& e) {
      const std::string msg = e.what();
      CHECK(msg.rfind("transfer function 'bad.json': ", 0) == 0);
      CHECK_THAT(msg, Catch::Contains(needle));
    }
  };
  rejects("{ not json", "malformed JSON");
  rejects("[1, 2]", "JSON object");
  rejects(R"({"value_domain": [0,1], "gradient_domain": [0,1], "primitives": []})", "kind");
  rejects(R"({"kind": "1d", "value_domain": [0,1], "gradient_domain": [0,1], "primitives": []})", "kind");
  rejects(R"({"kind": "2d", "gradient_domain": [0,1], "primitives": []})", "value_domain");
  rejects(R"({"kind": "2d", "value_domain": [0], "gradient_domain": [0,1], "primitives": []})", "value_domain");
  rejects(R"({"kind": "2d", "value_domain": [0,1], "gradient_domain": "x", "primitives": []})", "gradient_domain");
  rejects(R"({"kind": "2d", "value_domain": [0,1], "gradient_domain": [0,1]})", "at least one of");
  rejects(withLayers(R"("primitives": [], "primitive": [])"), "unknown field 'primitive'");
  rejects(withLayers(R"("primitives": {})"), "'primitives' must be an array");
  rejects(withLayers(R"("primitives": [3])"), "primitive 0: must be an object");
  rejects(withLayers(R"("primitives": [{"center": [1,2]}])"), "primitive 0: missing field 'type'");
  rejects(withLayers(R"("primitives": [{"type": "cone"}])"), "unknown type 'cone'");
  rejects(gaussianJson("[1]"), "'sigma'");
  rejects(gaussianJson("[1, 2]", "[1, 1]"), "'color'");
  rejects(gaussianJson("[1, 2]", "[1, 1, 1]", "\"lots\""), "'extinction' must be a number");
  rejects(withLayers(R"("primitives": [{"type": "gaussian", "center": [1,2], "sigma": [1,1], "colour": [1,1,1],
                                        "extinction": 1}])"),
          "primitive 0 (gaussian): unknown field 'colour'");
  rejects(withLayers(R"("primitives": [{"type": "box", "min": [1,2], "max": [3,4], "color": [1,1,1],
                                        "extinction": 1, "soften": "soft"}])"),
          "'soften'");
  rejects(withLayers(R"("primitives": [{"type": "box", "min": [1,2], "color": [1,1,1], "extinction": 1}])"),
          "primitive 0 (box): missing field 'max'");
  rejects(withLayers(R"("table": [])"), "'table' must be an object");
  rejects(withLayers(R"("table": {"values": 1.5, "gradients": 1, "color": [[0,0,0]], "extinction": [0]})"),
          "'values' must be an integer");
  rejects(withLayers(R"("table": {"values": 1, "gradients": 1, "color": [0,0,0], "extinction": [0]})"), "color 0");
  rejects(withLayers(R"("table": {"values": 1, "gradients": 1, "color": [[0,0,0]], "extinction": [null]})"),
          "extinction 0");
  rejects(withLayers(R"("table": {"values": 1, "gradients": 1, "color": [[0,0,0]]})"), "missing field 'extinction'");
  rejects(withLayers(R"("points": [{"value": 3, "color": [0,0,0]}])"), "missing field 'extinction'");
}

TEST_CASE("invalid values in a 2D transfer function are rejected with std::invalid_argument",
          "[transfer_function_2d]") {
  const auto rejects = [](const std::string& text, const std::string& needle) {
    INFO(text);
    REQUIRE_THROWS_AS(TransferFunction2D::parse(text, "bad.json"), std::invalid_argument);
    try {
      TransferFunction2D::parse(text, "bad.json");
    } catch (const std::invalid_argument& e) {
      const std::string msg = e.what();
      CHECK(msg.rfind("transfer function 'bad.json': ", 0) == 0);
      CHECK_THAT(msg, Catch::Contains(needle));
    }
  };
  // Domains.
  rejects(R"({"kind": "2d", "value_domain": [5, 5], "gradient_domain": [0, 1], "primitives": []})", "value_domain");
  rejects(R"({"kind": "2d", "value_domain": [0, 1], "gradient_domain": [-1, 1], "primitives": []})", "gradient_domain");
  rejects(R"({"kind": "2d", "value_domain": [0, 1], "gradient_domain": [2, 1], "primitives": []})", "gradient_domain");
  // Widths the float raster cannot scale by (an infinite scale made NaN indices: a crash).
  rejects(R"({"kind": "2d", "value_domain": [0, 1e-40], "gradient_domain": [0, 1], "primitives": []})",
          "value_domain [0, 1e-40] must be from 1e-30");
  rejects(R"({"kind": "2d", "value_domain": [0, 1], "gradient_domain": [0, 1e-35], "primitives": []})",
          "gradient_domain");
  rejects(R"({"kind": "2d", "value_domain": [-3e38, 3e38], "gradient_domain": [0, 1], "primitives": []})",
          "wide (as floats)");
  // Table sizes and entries.
  rejects(withLayers(R"("table": {"values": 0, "gradients": 1, "color": [], "extinction": []})"), "'values' is 0");
  rejects(withLayers(R"("table": {"values": 5000, "gradients": 1, "color": [], "extinction": []})"), "[1, 4096]");
  rejects(withLayers(R"("table": {"values": 2, "gradients": 2, "color": [[0,0,0]], "extinction": [0,0,0,0]})"),
          "'color' has 1 entries (needs values * gradients = 4)");
  rejects(withLayers(R"("table": {"values": 2, "gradients": 1, "color": [[0,0,0],[0,0,0]], "extinction": [0]})"),
          "'extinction' has 1 entries");
  rejects(withLayers(R"("table": {"values": 2, "gradients": 1, "color": [[0,0,0],[0,1.5,0]], "extinction": [0,0]})"),
          "entry 1 (value node 1, gradient node 0) has green 1.5");
  rejects(withLayers(R"("table": {"values": 1, "gradients": 2, "color": [[0,0,0],[0,0,0]], "extinction": [0,-1]})"),
          "entry 1 (value node 0, gradient node 1) has extinction -1");
  // Primitives.
  rejects(gaussianJson("[1, 0]"), "primitive 0 (gaussian) has sigma[1] 0");
  rejects(gaussianJson("[1, 1]", "[1, 1, 2]"), "blue 2");
  rejects(gaussianJson("[1, 1]", "[1, 1, 1]", "-0.5"), "extinction -0.5");
  rejects(withLayers(R"("primitives": [{"type": "box", "min": [10, 2], "max": [5, 4], "color": [1,1,1],
                                        "extinction": 1}])"),
          "primitive 0 (box) has min[0] 10 >= max[0] 5");
  rejects(withLayers(R"("primitives": [{"type": "box", "min": [1, 2], "max": [5, 4], "color": [1,1,1],
                                        "extinction": 1, "soften": [1, -2]}])"),
          "soften[1] -2");
  // Points outside the value domain, and the 1D parser's own checks.
  rejects(withLayers(R"("points": [{"value": 300, "color": [0,0,0], "extinction": 0}])"),
          "point 0 has value 300 outside value_domain");
  rejects(withLayers(R"("points": [{"value": 3, "color": [0,0,0], "extinction": -1}])"), "extinction -1");

  // The constructor validates programmatic layers the same way.
  TfLayers2D bad;
  bad.table = TfTable2D{2, 2, {glm::vec3(0.0f)}, {0.0, 0.0, 0.0, 0.0}};
  CHECK_THROWS_AS(TransferFunction2D({0.0, 1.0}, {0.0, 1.0}, bad, "t"), std::invalid_argument);
  CHECK_THROWS_AS(TransferFunction2D({0.0, 1.0}, {0.0, std::nan("")}, TfLayers2D{}, "t"), std::invalid_argument);
}

TEST_CASE("loading a missing 2D transfer function file is an input error", "[transfer_function_2d]") {
  REQUIRE_THROWS_AS(TransferFunction2D::load(fs::path(NYQVOL_TEST_TMP_DIR) / "no_such_tf_2d.json"), InputError);
}

TEST_CASE("isTwoDimensional tells 2D files from 1D files by their kind", "[transfer_function_2d]") {
  CHECK(TransferFunction2D::isTwoDimensional(kFullExample));
  CHECK(TransferFunction2D::isTwoDimensional(R"({"kind": "2d"})"));
  CHECK_FALSE(TransferFunction2D::isTwoDimensional(R"({"points": [{"value": 0, "color": [0,0,0], "extinction": 0}]})"));
  CHECK_FALSE(TransferFunction2D::isTwoDimensional(R"({"kind": "1d"})"));
  CHECK_FALSE(TransferFunction2D::isTwoDimensional(R"({"kind": 2})"));
  CHECK_FALSE(TransferFunction2D::isTwoDimensional("[\"2d\"]"));
  CHECK_FALSE(TransferFunction2D::isTwoDimensional("{ not json"));
  CHECK_FALSE(TransferFunction2D::isTwoDimensional(""));
}

TEST_CASE("a bilinear table is exact at its nodes and linear between them", "[transfer_function_2d]") {
  // 3 x 2 nodes over [10, 30] x [0, 4]: nodes at v = 10, 20, 30 and g = 0, 4.
  TfTable2D t;
  t.values = 3;
  t.gradients = 2;
  t.color = {{0.0f, 0.1f, 0.2f}, {0.3f, 0.4f, 0.5f}, {0.6f, 0.7f, 0.8f},
             {1.0f, 0.9f, 0.8f}, {0.5f, 0.5f, 0.5f}, {0.0f, 0.2f, 1.0f}};
  t.extinction = {0.0, 1.0, 2.0, 4.0, 3.0, 0.5};
  TfLayers2D layers;
  layers.table = t;
  const TransferFunction2D tf({10.0, 30.0}, {0.0, 4.0}, layers, "table");

  const auto node = [&](int i, int j) { return std::size_t(i + 3 * j); };
  for (int j = 0; j < 2; ++j)
    for (int i = 0; i < 3; ++i) {
      const TfSample s = tf(float(10 + 10 * i), float(4 * j));
      INFO("node " << i << ", " << j);
      CHECK(s.extinction == Approx(t.extinction[node(i, j)]).epsilon(kFloatEpsilon).margin(kFloatMargin));
      for (int c = 0; c < 3; ++c)
        CHECK(s.color[c] == Approx(t.color[node(i, j)][c]).epsilon(kFloatEpsilon).margin(kFloatMargin));
    }

  // Bilinear: linear along each axis between nodes, the product form inside a cell. (Colours
  // are each layer's own here: a single layer is returned as it is, not re-blended.)
  for (const double fv : {0.0, 0.25, 0.5, 0.9})
    for (const double fg : {0.0, 0.3, 0.75, 1.0}) {
      const double v = 20.0 + 10.0 * fv;
      const double g = 4.0 * fg;
      const auto bilerp = [&](double a00, double a10, double a01, double a11) {
        return (1 - fg) * ((1 - fv) * a00 + fv * a10) + fg * ((1 - fv) * a01 + fv * a11);
      };
      const double tau = bilerp(t.extinction[node(1, 0)], t.extinction[node(2, 0)], t.extinction[node(1, 1)],
                                t.extinction[node(2, 1)]);
      const TfSample s = tf(float(v), float(g));
      INFO("v " << v << " g " << g);
      CHECK(s.extinction == Approx(tau).epsilon(kFloatEpsilon).margin(kFloatMargin));
      const double red =
          bilerp(t.color[node(1, 0)].r, t.color[node(2, 0)].r, t.color[node(1, 1)].r, t.color[node(2, 1)].r);
      if (tau > 0.0) CHECK(s.color.r == Approx(red).epsilon(kFloatEpsilon).margin(kFloatMargin));
      const TfSample exact = tf.evaluateExact(v, g);
      CHECK(exact.extinction == Approx(tau).epsilon(kFloatEpsilon).margin(kFloatMargin));
    }

  // Beyond the domain the table clamps to its edges.
  CHECK(tf(-100.0f, 2.0f).extinction == Approx(tf(10.0f, 2.0f).extinction).epsilon(kFloatEpsilon));
  CHECK(tf(25.0f, 1e6f).extinction == Approx(tf(25.0f, 4.0f).extinction).epsilon(kFloatEpsilon));
  CHECK(tf(1e9f, -5.0f).extinction == Approx(t.extinction[node(2, 0)]).epsilon(kFloatEpsilon));
  CHECK(std::isfinite(tf(std::nanf(""), std::nanf("")).extinction));
}

TEST_CASE("a table with one node along an axis is constant along it", "[transfer_function_2d]") {
  TfLayers2D layers;
  layers.table = TfTable2D{1, 3, {glm::vec3(0.2f), glm::vec3(0.4f), glm::vec3(0.6f)}, {1.0, 2.0, 3.0}};
  const TransferFunction2D tf({0.0, 1.0}, {0.0, 2.0}, layers, "column");
  for (const float v : {-1.0f, 0.0f, 0.3f, 1.0f, 7.0f}) {
    CHECK(tf(v, 0.0f).extinction == Approx(1.0).epsilon(kFloatEpsilon));
    CHECK(tf(v, 0.5f).extinction == Approx(1.5).epsilon(kFloatEpsilon));
    CHECK(tf(v, 2.0f).extinction == Approx(3.0).epsilon(kFloatEpsilon));
  }
  CHECK(tf.axisBandwidths()[0] == Approx(0.0).margin(kNoBandwidthMargin));
  CHECK(tf.axisBandwidths()[1] > 0.0);
}

TEST_CASE("layers add extinction and blend colour weighted by extinction", "[transfer_function_2d]") {
  // A constant red table under a blue Gaussian: at the Gaussian's centre tau = 0.2 + 0.6 and the
  // colour is (0.2 red + 0.6 blue) / 0.8.
  TfLayers2D layers;
  layers.table = TfTable2D{1, 1, {glm::vec3(1.0f, 0.0f, 0.0f)}, {0.2}};
  TfGaussian2D g;
  g.center = {50.0, 10.0};
  g.sigma = {5.0, 2.0};
  g.color = {0.0f, 0.0f, 1.0f};
  g.extinction = 0.6;
  layers.primitives.push_back(g);
  const TransferFunction2D tf({0.0, 100.0}, {0.0, 20.0}, layers, "mix");

  const TfSample exact = tf.evaluateExact(50.0, 10.0);
  CHECK(exact.extinction == Approx(0.8).epsilon(kFloatEpsilon));
  CHECK(exact.color.r == Approx(0.25).epsilon(kFloatEpsilon));
  CHECK(exact.color.g == Approx(0.0).margin(kFloatMargin));
  CHECK(exact.color.b == Approx(0.75).epsilon(kFloatEpsilon));
  const TfSample fast = tf(50.0f, 10.0f);  // a raster node sits within 1/8 sigma
  CHECK(fast.extinction == Approx(0.8).margin(kRasterGaussianError * g.extinction));
  CHECK(fast.color.b == Approx(0.75).margin(kRasterGaussianError));

  // Far from the Gaussian only the table remains, colour and all.
  const TfSample far = tf.evaluateExact(0.0, 20.0);
  CHECK(far.extinction == Approx(0.2).epsilon(kFloatEpsilon));
  CHECK(far.color.r == Approx(1.0).epsilon(kFloatEpsilon));

  CHECK(tf.maxExtinction() >= fast.extinction);
  CHECK(tf.maxColor() == glm::vec3(1.0f, 0.0f, 1.0f));
}

TEST_CASE("a hard box is exactly its rectangle and a soft box has smoothstep edges", "[transfer_function_2d]") {
  TfBox2D hard;
  hard.min = {10.0, 2.0};
  hard.max = {20.0, 4.0};
  hard.extinction = 0.5;
  TfBox2D soft = hard;
  soft.soften = {4.0, 1.0};
  TfLayers2D a, b;
  a.primitives.push_back(hard);
  b.primitives.push_back(soft);
  const TransferFunction2D h({0.0, 30.0}, {0.0, 6.0}, a, "hard");
  const TransferFunction2D s({0.0, 30.0}, {0.0, 6.0}, b, "soft");
  CHECK(h.evaluateExact(10.0, 2.0).extinction == Approx(0.5).epsilon(kFloatEpsilon));  // edges belong to it
  CHECK(h.evaluateExact(20.0, 4.0).extinction == Approx(0.5).epsilon(kFloatEpsilon));
  CHECK(h.evaluateExact(9.99, 3.0).extinction == 0.0f);
  CHECK(h.evaluateExact(15.0, 4.01).extinction == 0.0f);
  // Half way up each edge at the side, a quarter at a corner, full at 2 soften widths inside.
  CHECK(s.evaluateExact(10.0, 3.0).extinction == Approx(0.25).epsilon(kFloatEpsilon));
  CHECK(s.evaluateExact(10.0, 2.0).extinction == Approx(0.125).epsilon(kFloatEpsilon));
  CHECK(s.evaluateExact(15.0, 3.0).extinction == Approx(0.5).epsilon(kFloatEpsilon));
  CHECK(s.evaluateExact(8.0, 3.0).extinction == 0.0f);
}

TEST_CASE("the primitive raster matches exact evaluation within its stated accuracy", "[transfer_function_2d]") {
  TfGaussian2D g;
  g.center = {128.0, 40.0};
  g.sigma = {6.0, 2.0};
  g.color = {1.0f, 0.5f, 0.25f};
  g.extinction = 1.0;
  TfBox2D box;
  box.min = {30.0, 10.0};
  box.max = {60.0, 30.0};
  box.soften = {5.0, 3.0};
  box.color = {0.2f, 0.4f, 0.6f};
  box.extinction = 2.0;
  TfLayers2D gl, bl;
  gl.primitives.push_back(g);
  bl.primitives.push_back(box);
  const TransferFunction2D gaussian({0.0, 255.0}, {0.0, 80.0}, gl, "g");
  const TransferFunction2D soft({0.0, 255.0}, {0.0, 80.0}, bl, "b");

  std::mt19937 rng(7);
  std::uniform_real_distribution<double> v(0.0, 255.0), gr(0.0, 80.0);
  double worstGaussian = 0.0;
  double worstBox = 0.0;
  for (int i = 0; i < 20000; ++i) {
    // Half the samples near the features, where the error lives.
    const double x = i % 2 ? v(rng) : (i % 4 ? 128.0 + (v(rng) - 127.5) / 8.0 : 45.0 + (v(rng) - 127.5) / 6.0);
    const double y = i % 2 ? gr(rng) : (i % 4 ? 40.0 + (gr(rng) - 40.0) / 6.0 : 20.0 + (gr(rng) - 40.0) / 3.0);
    worstGaussian =
        std::max(worstGaussian,
                 double(std::abs(gaussian(float(x), float(y)).extinction - gaussian.evaluateExact(x, y).extinction)));
    worstBox =
        std::max(worstBox, double(std::abs(soft(float(x), float(y)).extinction - soft.evaluateExact(x, y).extinction)));
  }
  CHECK(worstGaussian <= kRasterGaussianError * g.extinction);
  CHECK(worstBox <= kRasterSoftBoxError * box.extinction);
  // Colour of a single primitive is its own wherever it is visible.
  const TfSample c = gaussian(130.0f, 41.0f);
  CHECK(c.color.g == Approx(0.5).epsilon(kFloatEpsilon));
}

TEST_CASE("a 2D function built from a 1D one equals it for every gradient", "[transfer_function_2d]") {
  const TransferFunction oneD = TransferFunction::load(data("tf/tooth.json"));
  const TransferFunction2D tf(oneD, {0.0, 80.0});
  CHECK(tf.name() == oneD.name());
  CHECK(tf.valueDomain() == std::array<double, 2>{0.0, 255.0});
  for (float v = -10.0f; v <= 265.0f; v += 0.37f)
    for (const float g : {0.0f, 3.5f, 40.0f, 80.0f, 500.0f}) {
      const TfSample a = tf(v, g);
      const TfSample b = oneD(v);
      INFO("v " << v << " g " << g);
      REQUIRE(a.extinction == b.extinction);
      REQUIRE(a.color == b.color);
      const TfSample exact = tf.evaluateExact(v, g);
      REQUIRE(exact.extinction == Approx(b.extinction).epsilon(kFloatEpsilon).margin(kFloatMargin));
    }
  CHECK(tf.maxExtinction() == oneD.maxExtinction());
  CHECK(tf.maxColor() == oneD.maxColor());
}

TEST_CASE("a value-only function has the 1D bandwidth along v and none along g", "[transfer_function_2d]") {
  for (const char* preset : {"tf/tooth.json", "tf/headsq.json"}) {
    const TransferFunction oneD = TransferFunction::load(data(preset));
    const TransferFunction2D tf(oneD, {0.0, 80.0});
    const std::array<double, 2> axes = tf.axisBandwidths();
    INFO(preset);
    CHECK(axes[0] == Approx(transferFunctionBandwidth(oneD)).epsilon(kRasterBandwidthEpsilon));
    CHECK(axes[1] == Approx(0.0).margin(kNoBandwidthMargin));
    CHECK(tf.directionalBandwidth({-3.0, 0.0}) == axes[0]);  // only the line of l matters
  }
}

TEST_CASE("eq. 21 without gradient change is eq. 13 for a value-only function", "[transfer_function_2d]") {
  const TransferFunction oneD = TransferFunction::load(data("tf/tooth.json"));
  const TransferFunction2D tf(oneD, {0.0, 80.0});
  const double vg = tf.axisBandwidths()[0];
  for (const double m1 : {0.5, 6.0, 73.0}) {
    CHECK(tf.eq21Frequency(m1, 0.0) == Approx(vg * m1).epsilon(kSameComputationEpsilon));
    CHECK(tf.eq21Frequency(m1, 0.0, 7) == Approx(vg * m1).epsilon(kSameComputationEpsilon));
  }
  CHECK(tf.eq21Frequency(0.0, 0.0) == 0.0);
  // A gradient change alone sees no frequency in a function that ignores g: the box reading
  // knows it; eq. 21 as written charges the diagonals, v_l |l_g| m2 with v_l <= |l_v| v_v, so
  // up to v_v m2 / 2 at 45 degrees (measured 0.9 of that: the diagonal spreads bins wider).
  CHECK(tf.boxFrequency(0.0, 10.0) == Approx(0.0).margin(kNoBandwidthMargin));
  const double diagonal = 0.5 * vg * 10.0;
  CHECK(tf.eq21Frequency(0.0, 10.0) > 0.5 * diagonal);
  CHECK(tf.eq21Frequency(0.0, 10.0) <= diagonal * (1.0 + kSameComputationEpsilon));
  CHECK(tf.boxFrequency(6.0, 0.0) == Approx(vg * 6.0).epsilon(kSameComputationEpsilon));
}

TEST_CASE("a Gaussian primitive's directional bandwidth matches its closed form", "[transfer_function_2d]") {
  // exp(-dv^2/2sv^2 - dg^2/2sg^2) has power spectrum exp(-4 pi^2 (sv^2 kv^2 + sg^2 kg^2)): a
  // Gaussian density in k with covariance diag(1/sv^2, 1/sg^2) / (8 pi^2), so k . l is normal
  // with sigma_l = sqrt(lv^2/sv^2 + lg^2/sg^2) / (2 sqrt(2) pi) and 99% of the energy lies in
  // |k . l| <= Phi^-1(0.995) sigma_l.
  const glm::dvec2 sigma{5.0, 2.0};
  const TransferFunction2D tf = singleGaussian({128.0, 40.0}, sigma, {0.0, 255.0}, {0.0, 80.0});
  for (int d = 0; d <= 12; ++d) {
    const double theta = kPi * d / 12.0;
    const glm::dvec2 l{std::cos(theta), std::sin(theta)};
    const double sigmaL =
        std::sqrt(l.x * l.x / (sigma.x * sigma.x) + l.y * l.y / (sigma.y * sigma.y)) / (2.0 * std::sqrt(2.0) * kPi);
    INFO("theta " << theta);
    CHECK(tf.directionalBandwidth(l) == Approx(kNormal99 * sigmaL).epsilon(kGaussianClosedFormEpsilon));
  }
}

TEST_CASE("the eq. 21 bound is never smaller than eq. 21", "[transfer_function_2d]") {
  std::mt19937 rng(20060901);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int f = 0; f < 6; ++f) {
    const TransferFunction2D tf = randomFunction(rng, f);
    for (int k = 0; k < 12; ++k) {
      // Log-uniform maxima over six decades, with the axes themselves among them.
      double m1 = std::pow(10.0, -2.0 + 6.0 * u(rng));
      double m2 = std::pow(10.0, -2.0 + 6.0 * u(rng));
      if (k == 0) m2 = 0.0;
      if (k == 1) m1 = 0.0;
      const double bound = tf.eq21FrequencyBound(m1, m2);
      INFO(tf.name() << " m1 " << m1 << " m2 " << m2);
      CHECK(bound >= tf.eq21Frequency(m1, m2));
      CHECK(bound >= tf.eq21Frequency(m1, m2, 13));
      // Also against directions no sampling picks.
      const double theta = 0.5 * kPi * u(rng);
      const glm::dvec2 l{std::cos(theta), std::sin(theta)};
      CHECK(bound >= tf.directionalBandwidth(l) * (l.x * m1 + l.y * m2));
      CHECK(bound >= tf.boxFrequency(m1, m2));
    }
  }
}

TEST_CASE("a constant function has no bandwidth", "[transfer_function_2d]") {
  TfLayers2D layers;
  layers.table = TfTable2D{1, 1, {glm::vec3(0.5f)}, {0.3}};
  const TransferFunction2D tf({0.0, 1.0}, {0.0, 1.0}, layers, "constant");
  CHECK(tf.axisBandwidths() == std::array<double, 2>{0.0, 0.0});
  CHECK(tf.directionalBandwidth({1.0, 1.0}) == 0.0);
  CHECK(tf.eq21Frequency(5.0, 5.0) == 0.0);
  CHECK(tf.eq21FrequencyBound(5.0, 5.0) == 0.0);
}

TEST_CASE("bandwidth queries validate their arguments", "[transfer_function_2d]") {
  const TransferFunction2D tf = singleGaussian({10.0, 1.0}, {2.0, 0.5}, {0.0, 20.0}, {0.0, 4.0});
  CHECK_THROWS_AS(tf.directionalBandwidth({0.0, 0.0}), std::invalid_argument);
  CHECK_THROWS_AS(tf.directionalBandwidth({std::nan(""), 1.0}), std::invalid_argument);
  CHECK_THROWS_AS(tf.directionalBandwidth({1.0, 0.0}, 1.0), std::invalid_argument);
  CHECK_THROWS_AS(tf.axisBandwidths(0.0), std::invalid_argument);
  CHECK_THROWS_AS(tf.eq21Frequency(-1.0, 0.0), std::invalid_argument);
  CHECK_THROWS_AS(tf.eq21Frequency(1.0, std::nan("")), std::invalid_argument);
  CHECK_THROWS_AS(tf.eq21Frequency(1.0, 1.0, 0), std::invalid_argument);
  CHECK_THROWS_AS(tf.eq21FrequencyBound(1.0, -2.0), std::invalid_argument);
  CHECK_THROWS_AS(tf.boxFrequency(-1.0, 1.0), std::invalid_argument);
  CHECK_THROWS_AS(tf.boxFrequency(1.0, 1.0, 0), std::invalid_argument);
}

TEST_CASE("bandwidths queried from several threads at once agree with a serial query", "[transfer_function_2d]") {
  const TransferFunction2D reference = TransferFunction2D::parse(kFullExample, "serial");
  const double expected = reference.eq21Frequency(3.0, 2.0, 30);
  const TransferFunction2D shared = TransferFunction2D::parse(kFullExample, "shared");  // spectrum not built yet
  std::vector<double> got(4, -1.0);
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < got.size(); ++t)
    threads.emplace_back([&, t] { got[t] = shared.eq21Frequency(3.0, 2.0, 30); });
  for (std::thread& t : threads) t.join();
  for (const double g : got) CHECK(g == expected);
  const TransferFunction2D copy = shared;  // copies share the built spectrum and agree
  CHECK(copy.eq21Frequency(3.0, 2.0, 30) == expected);
}

TEST_CASE("maxExtinction and maxColor bound every lookup", "[transfer_function_2d]") {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int f = 0; f < 3; ++f) {
    const TransferFunction2D tf = randomFunction(rng, f);
    const double tauMax = tf.maxExtinction();
    const glm::vec3 colorMax = tf.maxColor();
    for (int i = 0; i < 2000; ++i) {
      const double v = tf.valueDomain()[0] + (tf.valueDomain()[1] - tf.valueDomain()[0]) * (1.2 * u(rng) - 0.1);
      const double g = tf.gradientDomain()[1] * (1.2 * u(rng));
      const TfSample s = tf(float(v), float(g));
      REQUIRE(s.extinction <= tauMax * (1.0 + kFloatEpsilon));
      for (int c = 0; c < 3; ++c)
        REQUIRE(s.color[c] <= colorMax[c] * (1.0f + float(kFloatEpsilon)) + float(kFloatMargin));
    }
  }
}

TEST_CASE("the 2D presets load and light up their material boundaries", "[transfer_function_2d]") {
  const fs::path toothPath = resolveTransferFunction("tooth_2d");
  CHECK(TransferFunction2D::isTwoDimensional(readFile(toothPath)));
  const TransferFunction2D tooth = TransferFunction2D::load(toothPath);
  CHECK(tooth.valueDomain() == std::array<double, 2>{0.0, 255.0});
  // Boundaries (high gradient) are visible, the materials themselves (low gradient) faint.
  CHECK(tooth(118.0f, 40.0f).extinction > 0.05f);  // outer surface
  CHECK(tooth(200.0f, 40.0f).extinction > 0.2f);   // dentin/enamel junction
  CHECK(tooth(80.0f, 1.0f).extinction < 1e-3f);    // background
  CHECK(tooth(162.0f, 1.0f).extinction < 0.01f);   // dentin body
  CHECK(tooth(200.0f, 2.0f).extinction < 0.01f);   // between materials at low gradient: clear

  const fs::path headPath = resolveTransferFunction("headsq_2d");
  CHECK(TransferFunction2D::isTwoDimensional(readFile(headPath)));
  const TransferFunction2D head = TransferFunction2D::load(headPath);
  CHECK(head(550.0f, 500.0f).extinction > 0.03f);  // skin surface
  CHECK(head(1800.0f, 600.0f).extinction > 0.2f);  // bone surface
  CHECK(head(1050.0f, 10.0f).extinction < 1e-3f);  // soft tissue
  CHECK(head(0.0f, 0.0f).extinction < 1e-3f);      // air

  for (const TransferFunction2D* tf : {&tooth, &head}) {
    const std::array<double, 2> axes = tf->axisBandwidths();
    INFO(tf->name());
    CHECK(axes[0] > 0.0);
    CHECK(axes[1] > 0.0);
    CHECK(tf->eq21FrequencyBound(20.0, 10.0) >= tf->eq21Frequency(20.0, 10.0));
    CHECK(tf->boxFrequency(20.0, 10.0) <= tf->eq21FrequencyBound(20.0, 10.0));
  }
}
