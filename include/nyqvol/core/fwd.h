/// @file fwd.h
/// Forward declarations and the error type shared by the whole library.
#pragma once

#include <nyqvol/core/export.h>

#include <cstdint>
#include <stdexcept>
#include <string>

namespace nyqvol {

class Volume;
struct VolumeData;
class TransferFunction;
class Camera;
class Image;
class RayCaster;
struct RenderOptions;
struct RenderStats;
enum class VoxelStorage : std::uint8_t;  // data/sampler.h

/// A file or its contents cannot be used: missing, truncated, malformed, wrong header.
/// The message names the file and the problem. (Bad parameters throw std::invalid_argument.)
class NYQVOL_API InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace nyqvol
