/// @file images.h
/// Image comparisons the tests share.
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

}  // namespace nyqvol::test
