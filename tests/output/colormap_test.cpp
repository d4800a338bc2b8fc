// output/colormap.h: the colour ramps' ends and their monotone brightness.
#include <nyqvol/output/colormap.h>

#include <catch2/catch.hpp>

using namespace nyqvol;

TEST_CASE("magma and inferno start black, end bright and brighten monotonically", "[colormap]") {
  CHECK(magmaColour(0.0) == glm::vec3(0.0f));
  for (const auto ramp : {&magmaColour, &infernoColour}) {
    const auto luminance = [&](double t) {
      const glm::vec3 c = ramp(t);
      return 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b;
    };
    CHECK(luminance(1.0) > 0.8);
    for (int i = 1; i <= 100; ++i) CHECK(luminance(i / 100.0) >= luminance((i - 1) / 100.0) - 1e-6);
    for (const double t : {-1.0, 0.37, 2.0}) {  // clamped, and inside [0, 1]
      const glm::vec3 c = ramp(t);
      CHECK(glm::all(glm::greaterThanEqual(c, glm::vec3(0.0f))));
      CHECK(glm::all(glm::lessThanEqual(c, glm::vec3(1.0f))));
    }
  }
}
