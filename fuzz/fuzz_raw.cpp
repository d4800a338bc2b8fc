// libFuzzer target: the raw loader. The first byte picks the voxel type and the next three the
// dims (1..16 each) that the file name carries; the rest is the file. Loaded volumes are rendered
// on a 2x2 image to exercise the sampler on whatever values came in.
#include "fuzz_common.h"

#include <nyqvol/data/volume.h>
#include <nyqvol/render/ray_caster.h>

#include <cmath>
#include <cstdlib>

using namespace nyqvol;

namespace {

void renderTiny(const Volume& volume) {
  const double lo = volume.minValue(), hi = volume.maxValue();
  const TransferFunction tf({{lo, {0.0f, 0.0f, 1.0f}, 0.0}, {hi, {1.0f, 1.0f, 1.0f}, 0.5}},
                            {lo, hi > lo ? hi : lo + 1.0}, "fuzz");
  const glm::dvec3 boxMax = glm::dvec3(volume.dims() - 1) + 1.0;
  const Camera camera = Camera::orbit({-0.5, -0.5, -0.5}, boxMax - 0.5, 30.0, 20.0, 1.0);
  RenderOptions options;
  options.step = UniformStep{0.5};
  options.execution.threads = 1;
  const RayCaster::Result r = RayCaster(volume, tf).render(camera, 2, 2, options);
  for (const glm::vec4& px : r.image.pixels())
    for (int c = 0; c < 4; ++c)
      if (!std::isfinite(px[c])) std::abort();  // a non-finite pixel from finite input is a finding
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 4) return 0;
  static const char* const kTypes[] = {"uint8", "int8", "uint16", "int16", "uint32", "int32", "float32", "float64"};
  const std::string name = std::string("fuzz_") + std::to_string(1 + data[1] % 16) + "x" +
                           std::to_string(1 + data[2] % 16) + "x" + std::to_string(1 + data[3] % 16) + "_" +
                           kTypes[data[0] % 8] + ".raw";
  const auto path = fuzz::writeInput(name, data + 4, size - 4);
  fuzz::expectOnlyDocumentedErrors([&] {
    const Volume volume = loadVolume(path);
    renderTiny(volume);
  });
  return 0;
}
