// libFuzzer target: the DICOM reader on one file's bytes (header scan, geometry, pixel decoding).
// GDCM runs in a child process (src/data/dicom_io.cpp), so its own aborts on malformed data are
// input errors here; what this finds is our code's handling of what GDCM reports.
#include "fuzz_common.h"

#include <nyqvol/data/volume.h>

using namespace nyqvol;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = fuzz::writeInput("fuzz.dcm", data, size);
  fuzz::expectOnlyDocumentedErrors([&] {
    const Volume volume = loadVolume(path);
    (void)volume.minValue();
  });
  return 0;
}
