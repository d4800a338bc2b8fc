// libFuzzer target: Camera::parse. A parsed camera must give finite unit rays and survive its own
// toJson() round trip.
#include "fuzz_common.h"

#include <nyqvol/render/camera.h>

#include <cmath>
#include <cstdlib>
#include <string_view>

using namespace nyqvol;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  fuzz::expectOnlyDocumentedErrors([&] {
    const Camera camera = Camera::parse(text, "fuzz.json");
    for (const double x : {0.0, 0.5, 3.0})
      for (const double y : {0.0, 2.0}) {
        const Ray r = camera.ray(x, y, 3, 2);
        for (int a = 0; a < 3; ++a)
          if (!std::isfinite(r.origin[a]) || !std::isfinite(r.direction[a])) std::abort();
        if (std::abs(glm::length(r.direction) - 1.0) > 1e-9) std::abort();
      }
    (void)Camera::parse(camera.toJson(), "round trip");
  });
  return 0;
}
