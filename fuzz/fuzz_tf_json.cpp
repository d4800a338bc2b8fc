// libFuzzer target: TransferFunction::parse. A parsed function must evaluate to finite values in
// range and survive its own toJson() round trip.
#include "fuzz_common.h"

#include <nyqvol/theory/transfer_function.h>

#include <cmath>
#include <cstdlib>
#include <string_view>

using namespace nyqvol;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  fuzz::expectOnlyDocumentedErrors([&] {
    const TransferFunction tf = TransferFunction::parse(text, "fuzz.json");
    for (const float v : {-1e30f, float(tf.domain()[0]), 0.0f, float(tf.domain()[1]), 1e30f}) {
      const TfSample s = tf(v);
      if (!(s.extinction >= 0.0f) || !std::isfinite(s.extinction)) std::abort();
      for (int c = 0; c < 3; ++c)
        if (!(s.color[c] >= 0.0f && s.color[c] <= 1.0f)) std::abort();
    }
    const TransferFunction again = TransferFunction::parse(tf.toJson(), "round trip");
    if (again.points().size() != tf.points().size()) std::abort();
  });
  return 0;
}
