#include <nyqvol/core/image.h>
#include <nyqvol/output/colormap.h>

#include <algorithm>
#include <array>
#include <cstddef>

namespace nyqvol {

namespace {

/// matplotlib's "magma" (BIDS colormap, CC0) sampled at t = 0, 1/8, ..., 1 (table rows 0, 32, 64,
/// 96, 128, 159, 191, 223, 255), except that t = 0 is pure black. The values are sRGB-encoded, as
/// in matplotlib: interpolating them and decoding afterwards makes an 8-bit PNG of the error image
/// look like the familiar ramp.
constexpr std::array<std::array<double, 3>, 9> kMagmaSrgb = {{
    {0.000000, 0.000000, 0.000000},
    {0.113094, 0.065492, 0.276784},
    {0.316654, 0.071690, 0.485380},
    {0.512831, 0.148179, 0.507648},
    {0.716387, 0.214982, 0.475290},
    {0.899552, 0.314616, 0.391037},
    {0.985693, 0.528148, 0.379371},
    {0.997019, 0.762398, 0.528821},
    {0.987053, 0.991438, 0.749504},
}};

/// A perceptually ordered dark-to-bright map: a few stops of matplotlib's "inferno", sRGB.
const std::array<glm::vec3, 6> kInfernoSrgb = {glm::vec3(0.0f, 0.0f, 0.016f),     glm::vec3(0.258f, 0.039f, 0.408f),
                                               glm::vec3(0.576f, 0.149f, 0.404f), glm::vec3(0.867f, 0.318f, 0.227f),
                                               glm::vec3(0.988f, 0.647f, 0.039f), glm::vec3(0.988f, 1.0f, 0.643f)};

}  // namespace

glm::vec3 magmaColour(double t) {
  t = std::clamp(t, 0.0, 1.0);
  const double position = t * double(kMagmaSrgb.size() - 1);
  const std::size_t i = std::min(static_cast<std::size_t>(position), kMagmaSrgb.size() - 2);
  const double f = position - double(i);
  glm::vec3 colour(0.0f);
  for (int c = 0; c < 3; ++c) {
    const double encoded = kMagmaSrgb[i][c] + f * (kMagmaSrgb[i + 1][c] - kMagmaSrgb[i][c]);
    colour[c] = srgbToLinear(static_cast<float>(encoded));
  }
  return colour;
}

glm::vec3 infernoColour(double t) {
  t = std::clamp(t, 0.0, 1.0) * double(kInfernoSrgb.size() - 1);
  const int i = std::min(int(t), int(kInfernoSrgb.size()) - 2);
  const float u = float(t - i);
  const glm::vec3 c = kInfernoSrgb[i] * (1.0f - u) + kInfernoSrgb[i + 1] * u;
  return {srgbToLinear(c.r), srgbToLinear(c.g), srgbToLinear(c.b)};
}

}  // namespace nyqvol
