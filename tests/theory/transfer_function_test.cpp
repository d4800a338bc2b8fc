#include <nyqvol/core/data_directory.h>
#include <nyqvol/core/io.h>
#include <nyqvol/theory/presets.h>
#include <nyqvol/theory/transfer_function.h>

#include <catch2/catch.hpp>

#include "support/files.h"

#include <algorithm>
#include <random>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace nyqvol;

namespace {

/// Interpolation runs in float: a few ulps of relative error around values of order 1.
constexpr double kFloatLerpEpsilon = 1e-6;
/// Near zero the same float rounding, in absolute terms.
constexpr double kFloatLerpMargin = 1e-7;

/// An empty folder of its own for each test case (ctest runs cases in parallel processes).
fs::path freshFolder(const std::string& name) { return test::freshFolder("tf_test", name); }

/// Sets an environment variable for one test and restores it afterwards, so test cases run in
/// one process do not leak their data folder into each other.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value) : mName(name) {
    if (const char* old = std::getenv(name)) mOld = old;
    ::setenv(name, value.c_str(), 1);
  }
  ~ScopedEnv() {
    if (mOld)
      ::setenv(mName.c_str(), mOld->c_str(), 1);
    else
      ::unsetenv(mName.c_str());
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  std::string mName;
  std::optional<std::string> mOld;
};

TfPoint point(double value, glm::vec3 color, double extinction) {
  TfPoint p;
  p.value = value;
  p.color = color;
  p.extinction = extinction;
  return p;
}

TransferFunction ramp() {
  return TransferFunction({point(0, {0, 0, 0}, 0), point(100, {1, 0.5f, 0.25f}, 2), point(200, {0, 1, 1}, 4)}, {0, 200},
                          "ramp");
}

const char* const kExample = R"({ "domain": [0, 255],
  "points": [ {"value": 0,   "color": [0,0,0], "extinction": 0},
              {"value": 80,  "color": [1,0.8,0.6], "extinction": 0.05},
              {"value": 255, "color": [1,1,1], "extinction": 0.5} ] })";

/// A data folder with presets, for the resolution tests.
fs::path presetFolder(const std::string& name, const std::vector<std::string>& presets) {
  const fs::path dir = freshFolder(name);
  fs::create_directories(dir / "tf");
  for (const std::string& p : presets)
    writeTextFile(dir / "tf" / (p + ".json"), R"({"points": [{"value": 0, "color": [1,1,1], "extinction": 1}]})");
  writeTextFile(dir / "tf" / "README.txt", "not a preset");
  return dir;
}

}  // namespace

TEST_CASE("a piecewise-linear transfer function interpolates between points", "[transfer_function]") {
  const TransferFunction tf = ramp();
  const TfSample quarter = tf(50.0f);
  CHECK(quarter.color.r == Approx(0.5).epsilon(kFloatLerpEpsilon));
  CHECK(quarter.color.g == Approx(0.25).epsilon(kFloatLerpEpsilon));
  CHECK(quarter.color.b == Approx(0.125).epsilon(kFloatLerpEpsilon));
  CHECK(quarter.extinction == Approx(1.0).epsilon(kFloatLerpEpsilon));
  const TfSample upper = tf(175.0f);
  CHECK(upper.color.r == Approx(0.25).epsilon(kFloatLerpEpsilon));
  CHECK(upper.color.g == Approx(0.875).epsilon(kFloatLerpEpsilon));
  CHECK(upper.extinction == Approx(3.5).epsilon(kFloatLerpEpsilon));
  // At a point the function takes the point's values exactly.
  CHECK(tf(100.0f).extinction == 2.0f);
  CHECK(tf(100.0f).color == glm::vec3(1, 0.5f, 0.25f));
}

TEST_CASE("a transfer function is constant beyond its end points", "[transfer_function]") {
  const TransferFunction tf = ramp();
  CHECK(tf(-1e6f).extinction == 0.0f);
  CHECK(tf(-1e6f).color == glm::vec3(0.0f));
  CHECK(tf(0.0f).extinction == 0.0f);
  CHECK(tf(200.0f).extinction == 4.0f);
  CHECK(tf(1e9f).extinction == 4.0f);
  CHECK(tf(1e9f).color == glm::vec3(0, 1, 1));
}

TEST_CASE("at a step the right-hand side holds from the step value on", "[transfer_function]") {
  const TransferFunction tf(
      {point(0, {0, 0, 0}, 0), point(10, {0, 0, 0}, 0), point(10, {1, 1, 1}, 3), point(20, {1, 1, 1}, 3)}, {0, 20},
      "step");
  CHECK(tf(std::nextafter(10.0f, 0.0f)).extinction == Approx(0.0).margin(kFloatLerpMargin));
  CHECK(tf(10.0f).extinction == 3.0f);
  CHECK(tf(10.0f).color == glm::vec3(1.0f));
  CHECK(tf(15.0f).extinction == 3.0f);
  CHECK(tf.extinction(10.0f) == 3.0f);
}

TEST_CASE("a single-point transfer function is constant everywhere", "[transfer_function]") {
  const TransferFunction tf = TransferFunction::parse(
      R"({"points": [{"value": 7, "color": [0.5, 0.5, 0.5], "extinction": 0.25}]})", "one.json");
  CHECK(tf(-100.0f).extinction == 0.25f);
  CHECK(tf(7.0f).extinction == 0.25f);
  CHECK(tf(100.0f).color == glm::vec3(0.5f));
  // One point spans no range, so the default domain is the unit interval around it.
  CHECK(tf.domain() == std::array<double, 2>{6.5, 7.5});
}

TEST_CASE("extinction alone agrees with the full lookup", "[transfer_function]") {
  const TransferFunction tf = TransferFunction::parse(kExample, "example.json");
  for (int i = -20; i <= 300; ++i) {
    const float v = 0.9f * float(i);
    INFO("v = " << v);
    CHECK(tf.extinction(v) == tf(v).extinction);
  }
}

TEST_CASE("the lookup matches a brute-force search over the segments", "[transfer_function]") {
  const TransferFunction tf = TransferFunction::parse(kExample, "example.json");
  const auto& pts = tf.points();
  for (int i = 0; i <= 2550; ++i) {
    const float v = 0.1f * float(i);
    // Linear scan for the last point at or below v: the obvious reading of "piecewise linear".
    std::size_t k = 0;
    while (k + 1 < pts.size() && float(pts[k + 1].value) <= v) ++k;
    double expected = pts[k].extinction;
    if (k + 1 < pts.size()) {
      const double t = (v - pts[k].value) / (pts[k + 1].value - pts[k].value);
      expected = pts[k].extinction + t * (pts[k + 1].extinction - pts[k].extinction);
    }
    INFO("v = " << v);
    CHECK(tf.extinction(v) == Approx(expected).epsilon(kFloatLerpEpsilon).margin(kFloatLerpMargin));
  }
}

TEST_CASE("maxExtinction and maxColor take the largest over the points", "[transfer_function]") {
  const TransferFunction tf({point(0, {0.1f, 0.9f, 0}, 1.5), point(1, {0.7f, 0.2f, 0.3f}, 0.5)}, {0, 1}, "m");
  CHECK(tf.maxExtinction() == 1.5);
  CHECK(tf.maxColor() == glm::vec3(0.7f, 0.9f, 0.3f));
}

TEST_CASE("a transfer function parses the documented JSON format", "[transfer_function]") {
  const TransferFunction tf = TransferFunction::parse(kExample, "example.json");
  CHECK(tf.name() == "example.json");
  CHECK(tf.domain() == std::array<double, 2>{0, 255});
  REQUIRE(tf.points().size() == 3);
  CHECK(tf.points()[1].value == 80);
  CHECK(tf.points()[1].color == glm::vec3(1, 0.8f, 0.6f));
  CHECK(tf.points()[1].extinction == 0.05);
  CHECK(tf(40.0f).extinction == Approx(0.025).epsilon(kFloatLerpEpsilon));
}

TEST_CASE("the domain defaults to the range of the points", "[transfer_function]") {
  const TransferFunction tf = TransferFunction::parse(
      R"({"points": [{"value": -3, "color": [0,0,0], "extinction": 0},
                     {"value": 12.5, "color": [1,1,1], "extinction": 1}]})",
      "nodomain.json");
  CHECK(tf.domain() == std::array<double, 2>{-3, 12.5});
}

TEST_CASE("toJson round-trips through parse exactly", "[transfer_function]") {
  const TransferFunction tf({point(-0.1, {1.0f / 3.0f, 0.1f, 0.7f}, 1e-7), point(1.0 / 3.0, {0, 1, 0.5f}, 0.3),
                             point(1.0 / 3.0, {0.2f, 0.2f, 0.2f}, 12345.678), point(1e6, {1, 1, 1}, 0)},
                            {-0.25, 2e6}, "awkward");
  const TransferFunction back = TransferFunction::parse(tf.toJson(), "back");
  CHECK(back.domain() == tf.domain());
  REQUIRE(back.points().size() == tf.points().size());
  for (std::size_t i = 0; i < tf.points().size(); ++i) {
    INFO("point " << i);
    CHECK(back.points()[i].value == tf.points()[i].value);
    CHECK(back.points()[i].color == tf.points()[i].color);
    CHECK(back.points()[i].extinction == tf.points()[i].extinction);
  }
}

TEST_CASE("construction rejects invalid points and domains", "[transfer_function]") {
  const glm::vec3 grey(0.5f);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  SECTION("no points") { REQUIRE_THROWS_AS(TransferFunction({}, {0, 1}, "t"), std::invalid_argument); }
  SECTION("unsorted points") {
    REQUIRE_THROWS_AS(
        TransferFunction({point(0, grey, 0), point(80, grey, 0), point(40, grey, 0)}, {0, 1}, "bone.json"),
        std::invalid_argument);
    REQUIRE_THROWS_WITH(
        TransferFunction({point(0, grey, 0), point(80, grey, 0), point(40, grey, 0)}, {0, 1}, "bone.json"),
        "transfer function 'bone.json': points must be sorted by value (point 2 has 40 after 80)");
  }
  SECTION("a non-finite value") {
    REQUIRE_THROWS_AS(TransferFunction({point(nan, grey, 0)}, {0, 1}, "t"), std::invalid_argument);
    REQUIRE_THROWS_AS(TransferFunction({point(inf, grey, 0)}, {0, 1}, "t"), std::invalid_argument);
  }
  SECTION("a value outside the float range") {
    REQUIRE_THROWS_AS(TransferFunction({point(1e300, grey, 0)}, {0, 1}, "t"), std::invalid_argument);
  }
  SECTION("a colour above 1") {
    REQUIRE_THROWS_AS(TransferFunction({point(0, {0, 1.5f, 0}, 0)}, {0, 1}, "t"), std::invalid_argument);
    REQUIRE_THROWS_WITH(TransferFunction({point(0, {0, 1.5f, 0}, 0)}, {0, 1}, "t"),
                        Catch::Contains("point 0") && Catch::Contains("green 1.5"));
  }
  SECTION("a negative colour") {
    REQUIRE_THROWS_AS(TransferFunction({point(0, {-0.1f, 0, 0}, 0)}, {0, 1}, "t"), std::invalid_argument);
  }
  SECTION("a negative extinction") {
    REQUIRE_THROWS_AS(TransferFunction({point(0, grey, 0), point(1, grey, -0.5)}, {0, 1}, "t"), std::invalid_argument);
    REQUIRE_THROWS_WITH(TransferFunction({point(0, grey, 0), point(1, grey, -0.5)}, {0, 1}, "t"),
                        Catch::Contains("point 1 has extinction -0.5"));
  }
  SECTION("a non-finite extinction") {
    REQUIRE_THROWS_AS(TransferFunction({point(0, grey, inf)}, {0, 1}, "t"), std::invalid_argument);
    REQUIRE_THROWS_AS(TransferFunction({point(0, grey, nan)}, {0, 1}, "t"), std::invalid_argument);
  }
  SECTION("an empty or reversed domain") {
    REQUIRE_THROWS_AS(TransferFunction({point(0, grey, 0)}, {1, 1}, "t"), std::invalid_argument);
    REQUIRE_THROWS_AS(TransferFunction({point(0, grey, 0)}, {2, 1}, "t"), std::invalid_argument);
    REQUIRE_THROWS_AS(TransferFunction({point(0, grey, 0)}, {0, inf}, "t"), std::invalid_argument);
  }
}

TEST_CASE("parse rejects malformed JSON", "[transfer_function]") {
  REQUIRE_THROWS_AS(TransferFunction::parse("{\"points\": [", "bad.json"), InputError);
  REQUIRE_THROWS_WITH(TransferFunction::parse("{\"points\": [", "bad.json"),
                      Catch::StartsWith("transfer function 'bad.json': malformed JSON: "));
  REQUIRE_THROWS_AS(TransferFunction::parse("", "empty.json"), InputError);
  REQUIRE_THROWS_AS(TransferFunction::parse("[1, 2]", "array.json"), InputError);
}

TEST_CASE("parse rejects missing or ill-typed fields, naming the field and the point", "[transfer_function]") {
  const auto parseFails = [](const std::string& json, const std::string& expected) {
    INFO(json);
    REQUIRE_THROWS_AS(TransferFunction::parse(json, "f.json"), InputError);
    REQUIRE_THROWS_WITH(TransferFunction::parse(json, "f.json"),
                        Catch::StartsWith("transfer function 'f.json': ") && Catch::Contains(expected));
  };
  const std::string ok = R"({"value": 0, "color": [0,0,0], "extinction": 0})";
  SECTION("no points") { parseFails(R"({"domain": [0, 1]})", "missing field 'points'"); }
  SECTION("points not an array") { parseFails(R"({"points": 3})", "'points' must be an array"); }
  SECTION("a point not an object") { parseFails(R"({"points": [)" + ok + R"(, 5]})", "point 1: must be an object"); }
  SECTION("missing value") {
    parseFails(R"({"points": [)" + ok + R"(, {"color": [0,0,0], "extinction": 0}]})", "point 1: missing field 'value'");
  }
  SECTION("value not a number") {
    parseFails(R"({"points": [{"value": "0", "color": [0,0,0], "extinction": 0}]})",
               "point 0: 'value' must be a number");
  }
  SECTION("missing color") {
    parseFails(R"({"points": [{"value": 0, "extinction": 0}]})", "point 0: missing field 'color'");
  }
  SECTION("color of the wrong length") {
    parseFails(R"({"points": [{"value": 0, "color": [0,0], "extinction": 0}]})", "point 0: 'color' must be");
  }
  SECTION("color with a string") {
    parseFails(R"({"points": [{"value": 0, "color": [0,"1",0], "extinction": 0}]})", "point 0: 'color' must be");
  }
  SECTION("missing extinction") {
    parseFails(R"({"points": [{"value": 0, "color": [0,0,0]}]})", "point 0: missing field 'extinction'");
  }
  SECTION("extinction not a number") {
    parseFails(R"({"points": [{"value": 0, "color": [0,0,0], "extinction": null}]})",
               "point 0: 'extinction' must be a number");
  }
  SECTION("domain of the wrong shape") {
    parseFails(R"({"domain": [0], "points": [)" + ok + "]}", "'domain' must be");
    parseFails(R"({"domain": "all", "points": [)" + ok + "]}", "'domain' must be");
  }
}

TEST_CASE("parse reports invalid values as invalid_argument naming the source", "[transfer_function]") {
  const std::string unsorted = R"({"points": [
      {"value": 0, "color": [0,0,0], "extinction": 0},
      {"value": 80, "color": [0,0,0], "extinction": 0},
      {"value": 40, "color": [0,0,0], "extinction": 0}]})";
  REQUIRE_THROWS_AS(TransferFunction::parse(unsorted, "bone.json"), std::invalid_argument);
  REQUIRE_THROWS_WITH(TransferFunction::parse(unsorted, "bone.json"),
                      "transfer function 'bone.json': points must be sorted by value (point 2 has 40 after 80)");
  REQUIRE_THROWS_AS(TransferFunction::parse(R"({"points": []})", "none.json"), std::invalid_argument);
  REQUIRE_THROWS_AS(
      TransferFunction::parse(R"({"points": [{"value": 0, "color": [0,2,0], "extinction": 0}]})", "c.json"),
      std::invalid_argument);
  REQUIRE_THROWS_AS(
      TransferFunction::parse(R"({"points": [{"value": 0, "color": [0,1e300,0], "extinction": 0}]})", "c.json"),
      std::invalid_argument);
  REQUIRE_THROWS_AS(
      TransferFunction::parse(R"({"points": [{"value": 0, "color": [0,0,0], "extinction": -1}]})", "e.json"),
      std::invalid_argument);
}

TEST_CASE("load reads a file and names it in errors", "[transfer_function]") {
  const fs::path dir = freshFolder("load");
  const fs::path file = dir / "example.json";
  writeTextFile(file, kExample);
  const TransferFunction tf = TransferFunction::load(file);
  CHECK(tf.points().size() == 3);
  CHECK(tf.name() == file.string());
  REQUIRE_THROWS_AS(TransferFunction::load(dir / "missing.json"), InputError);
  REQUIRE_THROWS_WITH(TransferFunction::load(dir / "missing.json"), Catch::Contains("missing.json"));
  writeTextFile(dir / "broken.json", "{");
  REQUIRE_THROWS_AS(TransferFunction::load(dir / "broken.json"), InputError);
}

TEST_CASE("resolveTransferFunction prefers an existing file, then a preset", "[transfer_function]") {
  const fs::path data = presetFolder("resolve", {"tooth", "bonsai", "too"});
  const ScopedEnv env("NYQVOL_DATA_DIR", data.string());
  CHECK(fs::equivalent(dataDirectory(), data));
  CHECK(transferFunctionPresets() == std::vector<std::string>{"bonsai", "too", "tooth"});
  CHECK(resolveTransferFunction("tooth") == data / "tf" / "tooth.json");
  CHECK(resolveTransferFunction("tooth.json") == data / "tf" / "tooth.json");
  const fs::path own = data / "mine.json";
  writeTextFile(own, kExample);
  CHECK(resolveTransferFunction(own.string()) == own);
  CHECK(TransferFunction::load(resolveTransferFunction("bonsai")).points().size() == 1);
}

TEST_CASE("resolveTransferFunction lists the presets when nothing matches", "[transfer_function]") {
  const fs::path data = presetFolder("resolve_fail", {"b", "a", "c"});
  const ScopedEnv env("NYQVOL_DATA_DIR", data.string());
  REQUIRE_THROWS_AS(resolveTransferFunction("xyz"), InputError);
  REQUIRE_THROWS_WITH(resolveTransferFunction("xyz"),
                      "transfer function 'xyz': no such file or preset (presets: a, b, c)");
  REQUIRE_THROWS_AS(resolveTransferFunction((data / "nope.json").string()), InputError);
}

TEST_CASE("presetForVolumeName picks the longest preset that prefixes the name up to an underscore",
          "[transfer_function]") {
  const fs::path data = presetFolder("volume_name", {"too", "tooth", "skull", "skull_ct", "a"});
  const ScopedEnv env("NYQVOL_DATA_DIR", data.string());
  CHECK(presetForVolumeName("tooth_103x94x161_uint8") == "tooth");
  CHECK(presetForVolumeName("tooth") == "tooth");
  CHECK(presetForVolumeName("skull_ct_256x256x256_uint8") == "skull_ct");
  CHECK(presetForVolumeName("skull_256x256x256_uint8") == "skull");
  CHECK(presetForVolumeName("toothpaste_8x8x8_uint8") == "");  // "tooth" must end at '_'
  CHECK(presetForVolumeName("Tooth_103x94x161_uint8") == "");  // case-sensitive
  CHECK(presetForVolumeName("a_b") == "a");
  CHECK(presetForVolumeName("") == "");
}

TEST_CASE("dataDirectory ignores NYQVOL_DATA_DIR when it names a missing folder", "[transfer_function]") {
  const ScopedEnv env("NYQVOL_DATA_DIR", (fs::path(NYQVOL_TEST_TMP_DIR) / "no_such_data_dir").string());
  // The source tree's data/ folder exists in a build tree, so it is the fallback.
  CHECK(fs::equivalent(dataDirectory(), fs::path(NYQVOL_TEST_DATA_DIR)));
}

TEST_CASE("the bucketed lookup stays exact for spans from subnormal to twice the float range", "[transfer_function]") {
  // Found by fuzz_raw: a float32 volume of 0 and 7.3e-40 gave a function over a subnormal span,
  // whose float bucket scale was infinite (0 * inf = NaN, converted to an index: undefined).
  const float maxF = std::numeric_limits<float>::max();
  const float sub = std::numeric_limits<float>::denorm_min();
  const std::vector<std::vector<double>> cases = {
      {0.0, 7.3e-40},      // the fuzzer's
      {0.0, double(sub)},  // the smallest span there is
      {-double(sub), 0.0, double(sub)},
      {-double(maxF), 0.0, 1.0, double(maxF)},  // the whole span overflows float
      {1e-30, 2e-30, 1e30}};
  for (const auto& values : cases) {
    std::vector<nyqvol::TfPoint> points;
    for (double v : values) points.push_back({v, {0.5f, 0.5f, 0.5f}, 0.2});
    const nyqvol::TransferFunction tf(points, {values.front() - 1.0, values.back() + 1.0}, "extreme");
    std::vector<float> fv;
    for (double v : values) fv.push_back(float(v));
    std::vector<float> probes = {-maxF,
                                 -1.0f,
                                 -sub,
                                 0.0f,
                                 sub,
                                 2 * sub,
                                 1e-39f,
                                 1e-30f,
                                 1.0f,
                                 1e30f,
                                 maxF,
                                 -std::numeric_limits<float>::infinity(),
                                 std::numeric_limits<float>::infinity()};
    for (float v : fv) {
      probes.push_back(v);
      probes.push_back(std::nextafter(v, -maxF));
      probes.push_back(std::nextafter(v, maxF));
    }
    for (const float v : probes) {
      INFO("points from " << values.front() << " to " << values.back() << ", v = " << v);
      CHECK(tf.upperIndex(v) == std::size_t(std::upper_bound(fv.begin(), fv.end(), v) - fv.begin()));
      CHECK(std::isfinite(tf.extinction(v)));
    }
  }
  // Adjacent points further apart than the float range would make t = inf / inf: refused.
  CHECK_THROWS_WITH(nyqvol::TransferFunction({{-double(maxF), {0, 0, 0}, 0.0}, {double(maxF), {1, 1, 1}, 1.0}},
                                             {-double(maxF), double(maxF)}, "wide"),
                    Catch::Contains("point 1") && Catch::Contains("float range"));
}

TEST_CASE("the bucketed lookup finds the same point as std::upper_bound", "[transfer_function]") {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-100.0, 300.0);
  for (int trial = 0; trial < 50; ++trial) {
    std::vector<double> values(1 + trial % 9);
    for (double& v : values) v = u(rng);
    std::sort(values.begin(), values.end());
    if (trial % 5 == 0 && values.size() > 2) values[1] = values[2];  // a step
    std::vector<nyqvol::TfPoint> points;
    for (double v : values) points.push_back({v, {0.5f, 0.5f, 0.5f}, std::fmod(std::abs(v), 3.0) < 1.0 ? 0.0 : 0.2});
    const nyqvol::TransferFunction tf(points, {-100.0, 300.0}, "random");
    std::vector<float> fv;
    for (double v : values) fv.push_back(float(v));
    for (int k = 0; k < 2000; ++k) {
      const float v = float(u(rng) * 1.1);
      const std::size_t expected = std::size_t(std::upper_bound(fv.begin(), fv.end(), v) - fv.begin());
      REQUIRE(tf.upperIndex(v) == expected);
    }
    for (float v : fv) REQUIRE(tf.upperIndex(v) == std::size_t(std::upper_bound(fv.begin(), fv.end(), v) - fv.begin()));
    // zeroExtinctionOver agrees with dense sampling of the range (and is never wrongly true)
    for (int k = 0; k < 200; ++k) {
      float a = float(u(rng)), b = float(u(rng));
      if (a > b) std::swap(a, b);
      bool zero = tf.extinction(a) == 0.0f && tf.extinction(b) == 0.0f;
      for (float v : fv)
        if (v >= a && v <= b && tf.extinction(v) > 0.0f) zero = false;
      for (int s = 0; s <= 200; ++s)
        if (tf.extinction(a + (b - a) * float(s) / 200.0f) > 0.0f) zero = false;
      INFO("[" << a << ", " << b << "]");
      if (tf.zeroExtinctionOver(a, b)) REQUIRE(zero);
    }
  }
}
