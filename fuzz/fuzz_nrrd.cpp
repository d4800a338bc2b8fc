// libFuzzer target: the NRRD reader (attached headers, raw and gzip encodings; detached headers
// may name a data file beside them: an input with a 0xFF 0xFE marker is a detached header .nhdr
// followed by the bytes of "data.raw", one without is an attached-header .nrrd).
#include "fuzz_common.h"

#include <nyqvol/data/volume.h>

#include <algorithm>
#include <string_view>

using namespace nyqvol;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const auto marker = bytes.find("\xFF\xFE");
  const std::string_view header = bytes.substr(0, marker);
  if (marker != std::string_view::npos) {
    const std::string_view rest = bytes.substr(marker + 2);
    fuzz::writeInput("data.raw", reinterpret_cast<const std::uint8_t*>(rest.data()), rest.size());
  }
  const bool detached = marker != std::string_view::npos;
  const auto path = fuzz::writeInput(detached ? "fuzz.nhdr" : "fuzz.nrrd",
                                     reinterpret_cast<const std::uint8_t*>(header.data()), header.size());
  fuzz::expectOnlyDocumentedErrors([&] {
    const Volume volume = loadVolume(path);
    (void)volume.minValue();
  });
  return 0;
}
