// libFuzzer target: the TIFF stack reader (OpenImageIO and libtiff underneath) on one file's bytes:
// pages, bit depths from 1 to 32, min-is-white, Orientation, ImageJ descriptions. The input is
// written to fuzz.tif; an input whose last byte is odd is loaded asking for channel 1 (an ImageJ
// hyperstack's second channel), so the channel selection is fuzzed too.
#include "fuzz_common.h"

#include <nyqvol/data/volume.h>

using namespace nyqvol;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = fuzz::writeInput("fuzz.tif", data, size);
  LoadOptions options;
  if (size > 0 && (data[size - 1] & 1) != 0) options.channel = 1;
  fuzz::expectOnlyDocumentedErrors([&] {
    const Volume volume = loadVolume(path, options);
    (void)volume.minValue();
  });
  return 0;
}
