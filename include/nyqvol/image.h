/// @file image.h
/// Float RGBA images (linear, premultiplied alpha) and their files, through OpenImageIO.
#pragma once

#include <string>

#include <nyqvol/fwd.h>

#include <glm/glm.hpp>

#include <filesystem>
#include <vector>

namespace nyqvol {

/// A width x height float RGBA image; pixel (col,row) with row 0 at the top.
class Image {
 public:
  Image() = default;
  /// @throw std::invalid_argument for width or height < 1 or a size that overflows.
  Image(int width, int height);

  int width() const { return mWidth; }
  int height() const { return mHeight; }
  glm::vec4& at(int col, int row) { return mPixels[static_cast<std::size_t>(row) * mWidth + col]; }
  const glm::vec4& at(int col, int row) const {
    return mPixels[static_cast<std::size_t>(row) * mWidth + col];
  }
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

/// Throws std::invalid_argument when a width x height float RGBA image would need more memory than
/// the machine has (physical memory, or the address-space limit if lower), naming both sizes;
/// the Image constructor calls it, and the CLI calls it before loading anything.
void checkImageSize(int width, int height);

/// The memory a process may still use here: physical memory, or what the address-space limit
/// (RLIMIT_AS) leaves beside the address space the process has already mapped, when that is
/// lower. 0 if neither is known.
double availableMemoryBytes();

/// Throws std::invalid_argument "<what>: needs X GiB, more than the Y GiB of memory available"
/// when bytes exceed availableMemoryBytes(): fail up front instead of being killed.
void checkMemory(double bytes, const std::string& what);

/// sRGB encoding of a linear value (clamped to [0,1]).
float linearToSrgb(float linear);
/// sRGB decoding to linear.
float srgbToLinear(float encoded);

/// Checks, before any work, that an image can be written to path: a supported extension
/// (.exr, .png, .jpg/.jpeg, .tif/.tiff) and an existing, writable folder.
/// @throw InputError naming the path and the problem.
void checkImageOutputPath(const std::filesystem::path& path);

/// Bytes writeImage() allocates, beside the image itself, to write a width x height image to
/// `path`: .png and .jpg hold the 8-bit copy and the encoded file in memory (4 + 4 per pixel for
/// PNG, whose deflate stream stays within a fraction of a percent of the raw bytes; 3 + 3 for JPEG
/// at quality 95); 0 for .exr and .tif, which OIIO converts a few scanlines at a time. What a
/// caller adds to a render's memoryEstimate() before rendering.
double imageWriteBytes(int width, int height, const std::filesystem::path& path);

/// Writes by extension: .exr and .tif keep linear float RGBA; .png and .jpg are 8-bit sRGB
/// (.png with alpha, .jpg composited over black). Written to a temporary file in the same folder
/// and renamed, so a failure leaves no partial file. @throw InputError naming the path.
void writeImage(const Image& image, const std::filesystem::path& path);

/// Reads an image as linear float RGBA (8-bit files are sRGB-decoded; missing alpha = 1).
/// @throw InputError naming the path.
Image readImage(const std::filesystem::path& path);

}  // namespace nyqvol
