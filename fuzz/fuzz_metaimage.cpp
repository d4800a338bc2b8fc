// libFuzzer target: the MetaImage reader. An input with a 0xFF 0xFE marker is a .mhd header
// followed by the bytes of its data file "data.raw"; one without is a .mha (its data, raw or
// zlib-compressed, after the header's ElementDataFile = LOCAL line).
#include "fuzz_common.h"

#include <nyqvol/data/volume.h>

#include <string_view>

using namespace nyqvol;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const auto marker = bytes.find("\xFF\xFE");
  const std::string_view header = bytes.substr(0, marker);
  const bool detached = marker != std::string_view::npos;
  if (detached) {
    const std::string_view rest = bytes.substr(marker + 2);
    fuzz::writeInput("data.raw", reinterpret_cast<const std::uint8_t*>(rest.data()), rest.size());
  }
  const auto path = fuzz::writeInput(detached ? "fuzz.mhd" : "fuzz.mha",
                                     reinterpret_cast<const std::uint8_t*>(header.data()), header.size());
  fuzz::expectOnlyDocumentedErrors([&] {
    const Volume volume = loadVolume(path);
    (void)volume.minValue();
  });
  return 0;
}
