// core/numeric.h: round-tripping number text, short labels, fraction checks.
#include <nyqvol/core/numeric.h>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>

using namespace nyqvol;

TEST_CASE("formatNumber reads back to the same value, and formatShort keeps six digits", "[numeric]") {
  for (const double x : {0.1, 1e-30, -2.5, 123456789.123, 5e-324, 1.7976931348623157e308})
    CHECK(std::strtod(formatNumber(x).c_str(), nullptr) == x);  // strtod: stod refuses subnormals
  CHECK(formatNumber(0.8f) == "0.8");
  CHECK(std::stof(formatNumber(0.8f)) == 0.8f);
  CHECK(formatNumber(std::numeric_limits<double>::infinity()) == "inf");
  CHECK(formatShort(1.0 / 3.0) == "0.333333");
  CHECK(formatShort(-std::numeric_limits<double>::infinity()) == "-inf");
  CHECK(std::abs(kPi - std::acos(-1.0)) == 0.0);
}

TEST_CASE("requireFraction accepts only the open interval (0, 1), naming the parameter", "[numeric]") {
  CHECK_NOTHROW(requireFraction("f", 0.5));
  for (const double bad : {0.0, 1.0, -0.1, std::nan("")}) {
    try {
      requireFraction("energyFraction", bad);
      FAIL("accepted " << bad);
    } catch (const std::invalid_argument& e) {
      CHECK(std::string(e.what()).find("energyFraction") != std::string::npos);
    }
  }
}
