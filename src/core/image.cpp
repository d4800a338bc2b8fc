#include <nyqvol/core/image.h>
#include <nyqvol/core/memory.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>

namespace nyqvol {

void checkImageSize(int width, int height) {
  const std::string size = std::to_string(width) + "x" + std::to_string(height);
  if (width < 1 || height < 1)
    throw std::invalid_argument("image size " + size + ": width and height must be at least 1");
  if (width > kMaxImageSide || height > kMaxImageSide)
    throw std::invalid_argument("image size " + size + ": width and height must be at most " +
                                std::to_string(kMaxImageSide));
  if (std::uint64_t(width) * std::uint64_t(height) > kMaxImagePixels)
    throw std::invalid_argument("image size " + size + ": more than " + std::to_string(kMaxImagePixels) + " pixels");
  // Fail up front instead of being killed: the image alone must fit in memory.
  checkMemory(double(width) * double(height) * sizeof(glm::vec4), "image size " + size);
}

Image::Image(int width, int height) : mWidth(width), mHeight(height) {
  checkImageSize(width, height);
  mPixels.assign(std::size_t(width) * std::size_t(height), glm::vec4(0.0f));
}

bool Image::operator==(const Image& other) const {
  // Bitwise, so that "equal" means "the same file": identical NaNs match, +0 and -0 do not.
  if (mWidth != other.mWidth || mHeight != other.mHeight || mPixels.size() != other.mPixels.size()) return false;
  return mPixels.empty() || std::memcmp(mPixels.data(), other.mPixels.data(), mPixels.size() * sizeof(glm::vec4)) == 0;
}

float linearToSrgb(float linear) {
  if (!(linear > 0.0f)) return 0.0f;
  if (linear >= 1.0f) return 1.0f;
  if (linear <= 0.0031308f) return 12.92f * linear;
  return 1.055f * std::pow(linear, 1.0f / 2.4f) - 0.055f;
}

float srgbToLinear(float encoded) {
  if (encoded <= 0.04045f) return encoded / 12.92f;
  return std::pow((encoded + 0.055f) / 1.055f, 2.4f);
}

}  // namespace nyqvol
