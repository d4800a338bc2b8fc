// libFuzzer target: the NIfTI-1/2 reader. libnifti reads from a file path, so the input is written
// to a temporary file: fuzz.nii.gz when it starts with the gzip magic, else fuzz.nii. Frame 0 is
// asked for, so 4D inputs are read too.
#include "fuzz_common.h"

#include <nyqvol/data/volume.h>

#include <string_view>

using namespace nyqvol;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const bool gz = size >= 2 && data[0] == 0x1f && data[1] == 0x8b;
  const auto path = fuzz::writeInput(gz ? "fuzz.nii.gz" : "fuzz.nii", data, size);
  LoadOptions options;
  options.frame = 0;
  fuzz::expectOnlyDocumentedErrors([&] {
    const Volume volume = loadVolume(path, options);
    (void)volume.minValue();
  });
  return 0;
}
