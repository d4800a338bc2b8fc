// Renders a constant slab through the installed library and checks the closed form.
#include <nyqvol/render/ray_caster.h>

#include <cmath>
#include <cstdio>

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
  return std::abs(alpha - expected) < 1e-6 ? 0 : 1;
}
