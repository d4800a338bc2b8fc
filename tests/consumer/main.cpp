// Renders a constant slab through the installed library and checks the closed form; checks that
// nyqvol/version.h agrees with the package's version, and that an InputError thrown in the
// library is caught here by its type.
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/version.h>

#include <cmath>
#include <cstdio>
#include <string>

int main() {
  using namespace nyqvol;
  const Volume slab = makeConstant({8, 8, 8}, 1.0f);
  const TransferFunction tf({{0.0, {1.0f, 0.5f, 0.25f}, 0.2}}, {0.0, 2.0}, "constant");
  const RayCaster caster(slab, tf);
  const Camera camera = Camera::orthographic({3.5, 3.5, -10.0}, {3.5, 3.5, 0.0}, {0, 1, 0}, 4.0);
  RenderOptions options;
  options.step = UniformStep{0.37};
  const auto result = caster.render(camera, 4, 4, options);
  const double expected = 1.0 - std::exp(-0.2 * 7.0);
  const double alpha = result.image.at(2, 2).w;
  std::printf("consumer: alpha %.9f expected %.9f\n", alpha, expected);
  const std::string version = std::to_string(NYQVOL_VERSION_MAJOR) + "." + std::to_string(NYQVOL_VERSION_MINOR) + "." +
                              std::to_string(NYQVOL_VERSION_PATCH);
  std::printf("consumer: nyqvol %s (package %s)\n", NYQVOL_VERSION_STRING, NYQVOL_EXPECTED_VERSION);
  if (version != NYQVOL_VERSION_STRING || version != NYQVOL_EXPECTED_VERSION) return 1;
  try {
    loadVolume("no such volume.raw");
    return 1;
  } catch (const InputError& e) {
    std::printf("consumer: InputError caught: %s\n", e.what());
  }
  return std::abs(alpha - expected) < 1e-6 ? 0 : 1;
}
