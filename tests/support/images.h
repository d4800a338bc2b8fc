/// @file images.h
/// Image comparisons and test patterns the tests share.
#pragma once

#include <nyqvol/core/image.h>

namespace nyqvol::test {

/// The same size and every channel of every pixel equal (bit for bit, as floats compare).
inline bool sameImage(const Image& a, const Image& b) {
  if (a.width() != b.width() || a.height() != b.height()) return false;
  for (std::size_t i = 0; i < a.pixels().size(); ++i)
    for (int c = 0; c < 4; ++c)
      if (a.pixels()[i][c] != b.pixels()[i][c]) return false;
  return true;
}

/// A premultiplied test pattern: alpha ramps across, colour <= alpha in every channel, with a
/// transparent column at the left.
inline Image pattern(int w, int h) {
  Image img(w, h);
  for (int row = 0; row < h; ++row)
    for (int col = 0; col < w; ++col) {
      const float a = float(col) / float(w - 1);
      const float s = float(row) / float(h - 1);
      img.at(col, row) = glm::vec4(a * s, a * (1.0f - s), a * 0.5f, a);
    }
  return img;
}

}  // namespace nyqvol::test
