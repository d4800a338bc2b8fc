// libFuzzer target: TransferFunction2D::parse (points, table and primitive layers). A parsed
// function must give finite colours in [0, maxColor()] and extinctions in [0, maxExtinction()] everywhere,
// inside its domain and beyond it.
#include "fuzz_common.h"

#include <nyqvol/theory/transfer_function_2d.h>

#include <cmath>
#include <cstdlib>
#include <string_view>

using namespace nyqvol;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  fuzz::expectOnlyDocumentedErrors([&] {
    const TransferFunction2D tf = TransferFunction2D::parse(text, "fuzz.json");
    const auto [v0, v1] = tf.valueDomain();
    const auto [g0, g1] = tf.gradientDomain();
    const double tauBound = tf.maxExtinction() * (1.0 + 1e-5) + 1e-30;
    const glm::vec3 colorBound = tf.maxColor() * (1.0f + 1e-5f) + 1e-30f;
    for (const double v : {-1e30, v0, v0 + 0.3 * (v1 - v0), v1, 1e30})
      for (const double g : {0.0, g0, g0 + 0.7 * (g1 - g0), g1, 1e30}) {
        const TfSample s = tf(float(v), float(g));
        if (!(s.extinction >= 0.0f) || !std::isfinite(s.extinction) || double(s.extinction) > tauBound) std::abort();
        for (int c = 0; c < 3; ++c)
          if (!(s.color[c] >= 0.0f && s.color[c] <= colorBound[c])) std::abort();
      }
  });
  return 0;
}
