// core/geometry.h: clipRayToBox against a brute-force march along the ray.
#include <nyqvol/core/geometry.h>

#include <catch2/catch.hpp>

#include <random>

using namespace nyqvol;

TEST_CASE("clipRayToBox gives the interval a fine march along the ray finds inside the box", "[geometry]") {
  const glm::dvec3 lo(-1.0, 2.0, 0.0), hi(3.0, 5.0, 0.5);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 500; ++trial) {
    const glm::dvec3 o(4.0 * u(rng), 3.5 + 4.0 * u(rng), 2.0 * u(rng));
    glm::dvec3 d(u(rng), u(rng), u(rng));
    if (trial % 5 == 0) d.x = 0.0;  // axis-parallel components
    d = glm::normalize(d);
    const auto inside = [&](double t) {
      const glm::dvec3 p = o + d * t;
      return glm::all(glm::greaterThanEqual(p, lo)) && glm::all(glm::lessThanEqual(p, hi));
    };
    double first = -1.0, last = -1.0;
    for (double t = 0.0; t < 20.0; t += 1e-3)
      if (inside(t)) {
        if (first < 0.0) first = t;
        last = t;
      }
    const auto span = clipRayToBox(o, d, lo, hi);
    if (first < 0.0) {
      // Missed by the march: no interval, or one shorter than its step.
      if (span) CHECK(span->second - span->first < 2e-3);
      continue;
    }
    REQUIRE(span);
    CHECK(span->first >= 0.0);
    CHECK(span->first == Approx(first).margin(2e-3));
    CHECK(span->second == Approx(last).margin(2e-3));
  }
  // A degenerate (flat) box is still hit by a ray through it.
  const auto flat = clipRayToBox({0.5, 0.5, -1.0}, {0.0, 0.0, 1.0}, {0.0, 0.0, 0.0}, {1.0, 1.0, 0.0});
  REQUIRE(flat);
  CHECK(flat->first == Approx(1.0));
  CHECK(flat->second == Approx(1.0));
}
