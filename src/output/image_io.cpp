// Image files. PNG (through libpng) and EXR (through OpenEXR's library: ZIP-compressed float
// scanlines) are written by libnyqvol itself, so that a render writing them never loads
// OpenImageIO and its codecs (plugins/plugin_api.h); JPEG and TIFF writing and every read go
// through OpenImageIO in libnyqvol_oiio.so (plugins/oiio_images.cpp).
#include "plugins/plugin_loader.h"

#include <nyqvol/core/io.h>
#include <nyqvol/output/image_io.h>

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStdIO.h>
#include <png.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <csetjmp>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <new>
#include <string>
#include <system_error>
#include <vector>

namespace nyqvol {

namespace fs = std::filesystem;

namespace {

/// libjpeg's JPEG_MAX_DIMENSION. OIIO 2.4's JPEG writer leaves libjpeg's default error handler in
/// place, which calls exit(): larger images must be refused before libjpeg sees them.
constexpr int kJpegMaxDimension = 65500;
constexpr const char* kSupported = ".exr, .png, .jpg, .jpeg, .tif, .tiff";

enum class Format { Exr, Png, Jpeg, Tiff, Unknown };

std::string lowerExtension(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

Format formatOf(const fs::path& path) {
  const std::string ext = lowerExtension(path);
  if (ext == ".exr") return Format::Exr;
  if (ext == ".png") return Format::Png;
  if (ext == ".jpg" || ext == ".jpeg") return Format::Jpeg;
  if (ext == ".tif" || ext == ".tiff") return Format::Tiff;
  return Format::Unknown;
}

/// [0,1] -> 0..255 with rounding; NaN and negatives give 0.
std::uint8_t toByte(float x) {
  if (!(x > 0.0f)) return 0;
  if (x >= 1.0f) return 255;
  return static_cast<std::uint8_t>(std::lround(x * 255.0f));
}

std::string quoted(const fs::path& path) { return "'" + path.string() + "'"; }

/// "PNG image", "TIFF image", ... for messages: the extension in capitals.
std::string formatName(const fs::path& path) {
  std::string ext = lowerExtension(path);
  if (ext.size() < 2) return "image";
  if (ext == ".jpg") ext = ".jpeg";
  if (ext == ".tif") ext = ".tiff";
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  return ext.substr(1) + " image";
}

}  // namespace

double imageWriteBytes(int width, int height, const fs::path& path) {
  const double pixels = double(std::max(width, 0)) * double(std::max(height, 0));
  switch (formatOf(path)) {
    case Format::Png: return 8.0 * pixels;  // the 8-bit pixels and, at most as large, the encoded file
    case Format::Jpeg: return 6.0 * pixels;
    default: return 0.0;
  }
}

void checkImageOutputPath(const fs::path& path) {
  if (formatOf(path) == Format::Unknown) {
    const std::string ext = path.extension().string();
    throw InputError(quoted(path) + ": unsupported image extension " +
                     (ext.empty() ? std::string("(none)") : "'" + ext + "'") + " (supported: " + kSupported + ")");
  }
  checkOutputFolder(path);
}

namespace {

/// The refusals before anything is written: the path, an empty image, JPEG's size limit.
void checkWritable(const Image& image, const fs::path& path, Format format) {
  checkImageOutputPath(path);
  if (image.width() < 1 || image.height() < 1)
    throw std::invalid_argument(quoted(path) + ": cannot write an empty image");
  const int w = image.width();
  const int h = image.height();
  if (format == Format::Jpeg && (w > kJpegMaxDimension || h > kJpegMaxDimension))
    throw InputError(quoted(path) + ": image size " + std::to_string(w) + "x" + std::to_string(h) +
                     " exceeds JPEG's limit of " + std::to_string(kJpegMaxDimension) + " pixels per side");
}

/// Writes bytes to tmp, reporting a failed write (disk full, a file-size limit).
void writeBytes(const std::vector<unsigned char>& bytes, const fs::path& tmp, const fs::path& path) {
  std::ofstream file(tmp, std::ios::binary);
  file.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  file.close();
  if (!file) throw InputError(quoted(path) + ": write failed (disk full or a file-size limit?)");
}

// ---- PNG --------------------------------------------------------------------------------------

/// The 8-bit sRGB rows of a PNG: PNG stores unassociated alpha, so colour is divided by alpha
/// here, in linear light, before it is encoded.
std::vector<std::uint8_t> pngRows(const Image& image) {
  const std::size_t n = std::size_t(image.width()) * std::size_t(image.height());
  std::vector<std::uint8_t> bytes(n * 4);
  for (std::size_t i = 0; i < n; ++i) {
    const glm::vec4& p = image.pixels()[i];
    const bool covered = p.a > 0.0f;
    for (int c = 0; c < 3; ++c) bytes[4 * i + c] = covered ? toByte(linearToSrgb(p[c] / p.a)) : 0;
    bytes[4 * i + 3] = toByte(p.a);
  }
  return bytes;
}

void appendPngBytes(png_structp png, png_bytep data, png_size_t n) {
  auto* out = static_cast<std::vector<unsigned char>*>(png_get_io_ptr(png));
  out->insert(out->end(), data, data + n);
}

void flushPng(png_structp) {}

/// libpng's message on failure, kept where encodePng() can read it after the longjmp.
void pngFailed(png_structp png, png_const_charp message) {
  auto* why = static_cast<char*>(png_get_error_ptr(png));
  std::snprintf(why, 256, "%s", message);
  png_longjmp(png, 1);
}

void pngWarning(png_structp, png_const_charp) {}

/// Encodes RGBA rows into out with libpng (sRGB chunk, default deflate level). Only plain data
/// lives in this frame, since libpng's errors longjmp back into it. @return libpng's error, or
/// an empty string.
std::string encodePng(const std::uint8_t* rows, int w, int h, std::vector<unsigned char>& out) {
  char why[256] = "";
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, why, pngFailed, pngWarning);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) {
    png_destroy_write_struct(&png, nullptr);
    return "libpng cannot start (out of memory)";
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return why[0] ? why : "libpng failed";
  }
  png_set_write_fn(png, &out, appendPngBytes, flushPng);
  png_set_IHDR(png, info, png_uint_32(w), png_uint_32(h), 8, PNG_COLOR_TYPE_RGBA, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_sRGB_gAMA_and_cHRM(png, info, PNG_sRGB_INTENT_ABSOLUTE);
  png_write_info(png, info);
  for (int y = 0; y < h; ++y) png_write_row(png, rows + std::size_t(y) * std::size_t(w) * 4);
  png_write_end(png, info);
  png_destroy_write_struct(&png, &info);
  return std::string();
}

/// The whole PNG is encoded into memory and written by writeBytes(), which reports a failed write.
void writePng(const Image& image, const fs::path& tmp, const fs::path& path) {
  std::vector<unsigned char> encoded;
  {
    const std::vector<std::uint8_t> rows = pngRows(image);
    encoded.reserve(rows.size() / 2);
    const std::string e = encodePng(rows.data(), image.width(), image.height(), encoded);
    if (!e.empty()) throw InputError(quoted(path) + ": cannot encode the PNG (" + e + ")");
  }
  writeBytes(encoded, tmp, path);
}

// ---- EXR --------------------------------------------------------------------------------------

/// Linear float RGBA, ZIP-compressed scanlines, through OpenEXR's library. The frame buffer's
/// slices read the image's own pixels (glm::vec4: four floats, R G B A); OpenEXR writes into the
/// stream given it, and any failure it meets while writing is reported as a failed write.
void writeExr(const Image& image, const fs::path& tmp, const fs::path& path) {
  const int w = image.width();
  const int h = image.height();
  std::ofstream file(tmp, std::ios::binary);
  bool failed = !file;
  if (!failed) {
    try {
      Imf::StdOFStream stream(file, path.string().c_str());
      Imf::Header header(w, h);
      header.compression() = Imf::ZIP_COMPRESSION;
      Imf::FrameBuffer frame;
      char* base = reinterpret_cast<char*>(const_cast<glm::vec4*>(image.pixels().data()));
      const std::size_t xStride = sizeof(glm::vec4);
      const std::size_t yStride = xStride * std::size_t(w);
      const char* names[] = {"R", "G", "B", "A"};
      for (int c = 0; c < 4; ++c) {
        header.channels().insert(names[c], Imf::Channel(Imf::FLOAT));
        frame.insert(names[c], Imf::Slice(Imf::FLOAT, base + std::size_t(c) * sizeof(float), xStride, yStride));
      }
      Imf::OutputFile out(stream, header);
      out.setFrameBuffer(frame);
      out.writePixels(h);
    } catch (const std::bad_alloc&) {
      throw;
    } catch (const std::exception&) {
      failed = true;  // Iex's exceptions: the stream failed (OpenEXR checks each write)
    }
  }
  file.close();
  if (failed || !file) throw InputError(quoted(path) + ": write failed (disk full or a file-size limit?)");
}

}  // namespace

void writeImage(const Image& image, const fs::path& path) {
  const Format format = formatOf(path);
  checkWritable(image, path, format);
  if (format == Format::Png || format == Format::Exr) {
    writeAtomically(path, [&](const fs::path& tmp) {
      if (format == Format::Png)
        writePng(image, tmp, path);
      else
        writeExr(image, tmp, path);
    });
    return;
  }
  // JPEG and TIFF through OpenImageIO; the plugin is opened before any file is made.
  const plugins::ImageFunctions& oiio = plugins::oiioPlugin("writing " + quoted(path), formatName(path));
  writeAtomically(path, [&](const fs::path& tmp) { oiio.writeImage(image, tmp, path); });
}

Image readImage(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(quoted(path) + ": no such file");
  if (fs::is_directory(path, ec)) throw InputError(quoted(path) + ": is a folder, not an image");
  return plugins::oiioPlugin("reading " + quoted(path), formatName(path)).readImage(path);
}

}  // namespace nyqvol
