// libFuzzer target: the DICOM reader on one file's bytes (header scan, geometry, pixel decoding).
// GDCM runs in a child process (src/data/dicom_io.cpp), so its own aborts on malformed data are
// input errors here; what this finds is our code's handling of what GDCM reports.
#include "fuzz_common.h"

#include <nyqvol/data/dicom.h>
#include <nyqvol/data/volume.h>

using namespace nyqvol;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // The sniff for files without the preamble (no extension, so that it decides); the load below
  // reads the same bytes as a .dcm file, with or without the preamble (seed mr_uint16_no_preamble).
  (void)isDicomInput(fuzz::writeInput("fuzz_bare", data, size));
  const auto path = fuzz::writeInput("fuzz.dcm", data, size);
  fuzz::expectOnlyDocumentedErrors([&] {
    const Volume volume = loadVolume(path);
    (void)volume.minValue();
  });
  return 0;
}
