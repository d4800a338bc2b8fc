/// @file image.h
/// Float RGBA images in memory (linear, premultiplied alpha): the buffer every part shares.
/// Their files are output/image_io.h.
#pragma once

#include <nyqvol/core/export.h>

#include <string>

#include <nyqvol/core/fwd.h>

#include <glm/glm.hpp>

#include <cstdint>
#include <filesystem>
#include <vector>

namespace nyqvol {

/// Upper bound on pixels: beyond this an RGBA float image (32 GiB) is surely a mistaken size.
inline constexpr std::uint64_t kMaxImagePixels = std::uint64_t(1) << 31;
/// Upper bound on either side (the CLI's --size and Python's size alike): image formats and
/// viewers stop at 65535 or 65536.
inline constexpr int kMaxImageSide = 65536;

/// A width x height float RGBA image; pixel (col,row) with row 0 at the top.
class NYQVOL_API Image {
 public:
  Image() = default;
  /// @throw std::invalid_argument for width or height < 1 or a size that overflows.
  Image(int width, int height);

  int width() const { return mWidth; }
  int height() const { return mHeight; }
  glm::vec4& at(int col, int row) { return mPixels[static_cast<std::size_t>(row) * mWidth + col]; }
  const glm::vec4& at(int col, int row) const { return mPixels[static_cast<std::size_t>(row) * mWidth + col]; }
  /// Row-major pixels, RGBA interleaved.
  const float* data() const { return &mPixels.data()->x; }
  float* data() { return &mPixels.data()->x; }
  const std::vector<glm::vec4>& pixels() const { return mPixels; }

  bool operator==(const Image& other) const;
  bool operator!=(const Image& other) const { return !(*this == other); }

 private:
  int mWidth = 0;
  int mHeight = 0;
  std::vector<glm::vec4> mPixels;
};

/// Throws std::invalid_argument when a side is below 1 or above kMaxImageSide, when there are
/// more than kMaxImagePixels, or when a width x height float RGBA image would need more memory than
/// the machine has (physical memory, or the address-space limit if lower), naming both sizes;
/// the Image constructor calls it, and the CLI calls it before loading anything.
NYQVOL_API void checkImageSize(int width, int height);

/// sRGB encoding of a linear value (clamped to [0,1]).
NYQVOL_API float linearToSrgb(float linear);
/// sRGB decoding to linear.
NYQVOL_API float srgbToLinear(float encoded);

}  // namespace nyqvol
