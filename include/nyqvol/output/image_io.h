/// @file image_io.h
/// Image files: .exr/.tif linear float RGBA, .png/.jpg 8-bit sRGB. .png (libpng) and .exr (nyqvol's
/// own writer) are written by libnyqvol; .jpg, .tif and every read go through OpenImageIO in the
/// plugin libnyqvol_oiio.so, opened on first use (a missing plugin is an InputError).
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/core/image.h>

#include <filesystem>

namespace nyqvol {

/// Checks, before any work, that an image can be written to path: a supported extension
/// (.exr, .png, .jpg/.jpeg, .tif/.tiff) and an existing, writable folder.
/// @throw InputError naming the path and the problem.
NYQVOL_API void checkImageOutputPath(const std::filesystem::path& path);

/// Bytes writeImage() allocates, beside the image itself, to write a width x height image to
/// `path`: .png and .jpg hold the 8-bit copy and the encoded file in memory (4 + 4 per pixel for
/// PNG, whose deflate stream stays within a fraction of a percent of the raw bytes; 3 + 3 for JPEG
/// at quality 95); 0 for .exr and .tif, which are converted a few scanlines at a time. What a
/// caller adds to a render's memoryEstimate() before rendering.
NYQVOL_API double imageWriteBytes(int width, int height, const std::filesystem::path& path);

/// Writes by extension: .exr and .tif keep linear float RGBA; .png and .jpg are 8-bit sRGB
/// (.png with alpha, .jpg composited over black). Written to a temporary file in the same folder
/// and renamed, so a failure leaves no partial file. @throw InputError naming the path.
NYQVOL_API void writeImage(const Image& image, const std::filesystem::path& path);

/// Reads an image as linear float RGBA (8-bit files are sRGB-decoded; missing alpha = 1).
/// @throw InputError naming the path.
NYQVOL_API Image readImage(const std::filesystem::path& path);

}  // namespace nyqvol
