// libFuzzer target: opening a .vdb file (OpenVDB's reader, then nyqvol's grid checks).
#include "fuzz_common.h"

#include <nyqvol/data/volume.h>

using namespace nyqvol;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = fuzz::writeInput("fuzz.vdb", data, size);
  fuzz::expectOnlyDocumentedErrors([&] {
    const Volume volume = loadVolume(path);
    (void)volume.minValue();
    (void)volume.activeVoxelCount();
  });
  return 0;
}
