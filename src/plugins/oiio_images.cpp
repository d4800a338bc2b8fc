// libnyqvol_oiio.so's images (plugin_api.h): reading every format OpenImageIO reads, and writing
// .jpg and .tif (libnyqvol writes .png and .exr, through libpng and OpenEXR: output/image_io.cpp).
#include "plugins/plugin_api.h"

#include <nyqvol/core/io.h>

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <string>
#include <system_error>
#include <vector>

namespace nyqvol {

namespace fs = std::filesystem;

namespace {

constexpr int kJpegQuality = 95;

std::string quoted(const fs::path& path) { return "'" + path.string() + "'"; }

/// [0,1] -> 0..255 with rounding; NaN and negatives give 0.
std::uint8_t toByte(float x) {
  if (!(x > 0.0f)) return 0;
  if (x >= 1.0f) return 255;
  return static_cast<std::uint8_t>(std::lround(x * 255.0f));
}

/// OIIO reports some errors on the object and some globally; take whichever has text.
std::string oiioError(const std::string& objectError) {
  std::string e = objectError.empty() ? OIIO::geterror() : objectError;
  while (!e.empty() && (e.back() == '\n' || e.back() == ' ')) e.pop_back();
  return e.empty() ? "unknown OpenImageIO error" : e;
}

bool isLinearColorSpace(const std::string& name) {
  std::string n = name;
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return n == "linear" || n == "scene_linear" || n == "lin_srgb" || n == "lin_rec709";
}

/// The spec and pixels OIIO is handed for one format: the float image as it is (EXR, TIFF) or
/// its 8-bit sRGB encoding (PNG, JPEG) held in bytes.
struct EncodedImage {
  OIIO::ImageSpec spec;
  std::vector<std::uint8_t> bytes;
  const void* pixels = nullptr;
  OIIO::TypeDesc pixelType = OIIO::TypeDesc::FLOAT;
};

/// EXR and TIFF: the float pixels as they are.
void encodeFloat(const Image& image, EncodedImage& encoded) {
  encoded.spec = OIIO::ImageSpec(image.width(), image.height(), 4, OIIO::TypeDesc::FLOAT);
  encoded.spec.attribute("oiio:ColorSpace", "Linear");
  encoded.spec.attribute("compression", "zip");  // lossless, so a float round trip is exact
  encoded.pixels = image.data();
  encoded.pixelType = OIIO::TypeDesc::FLOAT;
}

void encodeJpeg(const Image& image, EncodedImage& encoded) {
  const std::size_t n = std::size_t(image.width()) * std::size_t(image.height());
  // No alpha in JPEG: premultiplied colour is the image composited over the black background.
  encoded.spec = OIIO::ImageSpec(image.width(), image.height(), 3, OIIO::TypeDesc::UINT8);
  encoded.spec.attribute("oiio:ColorSpace", "sRGB");
  encoded.spec.attribute("Compression", "jpeg:" + std::to_string(kJpegQuality));
  encoded.bytes.resize(n * 3);
  for (std::size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) encoded.bytes[3 * i + c] = toByte(linearToSrgb(image.pixels()[i][c]));
  encoded.pixels = encoded.bytes.data();
  encoded.pixelType = OIIO::TypeDesc::UINT8;
}

/// Opens, writes and closes out on tmp; each OIIO failure is an InputError naming path.
void writeThrough(OIIO::ImageOutput& out, const fs::path& tmp, const fs::path& path, const EncodedImage& encoded) {
  if (!out.open(tmp.string(), encoded.spec)) throw InputError(quoted(path) + ": " + oiioError(out.geterror()));
  if (!out.write_image(encoded.pixelType, encoded.pixels)) {
    const std::string e = oiioError(out.geterror());
    out.close();
    throw InputError(quoted(path) + ": " + e);
  }
  if (!out.close()) throw InputError(quoted(path) + ": " + oiioError(out.geterror()));
}

/// Writes the in-memory encoding to tmp, reporting a failed write (disk full, a file-size limit).
void writeMemory(const OIIO::Filesystem::IOVecOutput& memory, const fs::path& tmp, const fs::path& path) {
  std::ofstream file(tmp, std::ios::binary);
  file.write(reinterpret_cast<const char*>(memory.buffer().data()),
             static_cast<std::streamsize>(memory.buffer().size()));
  file.close();
  if (!file) throw InputError(quoted(path) + ": write failed (disk full or a file-size limit?)");
}

/// Writes a .jpg (encoded in memory: a libjpeg write error such as a full disk would call
/// exit(), while writeMemory() reports it) or a .tif to tmp.
void writeWithOiio(const Image& image, const fs::path& tmp, const fs::path& path) {
  const std::string ext = readers::lower(path.extension().string());
  const bool jpeg = ext == ".jpg" || ext == ".jpeg";
  // Declared first: the writer may flush into it as it dies.
  OIIO::Filesystem::IOVecOutput memory;
  auto out = OIIO::ImageOutput::create(tmp.string());
  if (!out) throw InputError(quoted(path) + ": " + oiioError(""));
  if (jpeg && !out->set_ioproxy(&memory)) throw InputError(quoted(path) + ": " + oiioError(out->geterror()));
  EncodedImage encoded;
  if (jpeg)
    encodeJpeg(image, encoded);
  else
    encodeFloat(image, encoded);
  writeThrough(*out, tmp, path, encoded);
  if (jpeg) writeMemory(memory, tmp, path);
}

Image readWithOiio(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(quoted(path) + ": no such file");
  if (fs::is_directory(path, ec)) throw InputError(quoted(path) + ": is a folder, not an image");

  // Ask for alpha as stored: PNG's unassociated colour must be sRGB-decoded before it is
  // multiplied by alpha, and OIIO would multiply the encoded values.
  OIIO::ImageSpec config;
  config.attribute("oiio:UnassociatedAlpha", 1);
  auto in = OIIO::ImageInput::open(path.string(), &config);
  if (!in) throw InputError(quoted(path) + ": " + oiioError(""));
  const OIIO::ImageSpec& spec = in->spec();
  const int w = spec.width;
  const int h = spec.height;
  const int nch = spec.nchannels;
  if (w < 1 || h < 1 || nch < 1 || spec.depth > 1)
    throw InputError(quoted(path) + ": unsupported image layout " + std::to_string(w) + "x" + std::to_string(h) + "x" +
                     std::to_string(spec.depth) + " with " + std::to_string(nch) + " channels");
  if (std::uint64_t(w) * std::uint64_t(h) > kMaxImagePixels)
    throw InputError(quoted(path) + ": image " + std::to_string(w) + "x" + std::to_string(h) + " is too large");

  std::vector<float> buf(std::size_t(w) * std::size_t(h) * std::size_t(nch));
  if (!in->read_image(0, 0, 0, nch, OIIO::TypeDesc::FLOAT, buf.data()))
    throw InputError(quoted(path) + ": " + oiioError(in->geterror()));

  int alpha = spec.alpha_channel;
  if (alpha < 0 && (nch == 2 || nch == 4)) alpha = nch - 1;  // unnamed channels: last is alpha
  int colour[3] = {0, 0, 0};
  int found = 0;
  for (int c = 0; c < nch && found < 3; ++c)
    if (c != alpha) colour[found++] = c;
  if (found == 1) colour[1] = colour[2] = colour[0];  // grey
  if (found == 2) colour[2] = colour[1];

  const bool encoded = !spec.format.is_floating_point() &&
                       !isLinearColorSpace(std::string(spec.get_string_attribute("oiio:ColorSpace", "sRGB")));
  const bool unassociated = alpha >= 0 && (spec.get_int_attribute("oiio:UnassociatedAlpha", 0) != 0 ||
                                           std::string(in->format_name()) == "png");
  in->close();

  Image image(w, h);
  float* dst = image.data();
  const std::size_t n = std::size_t(w) * std::size_t(h);
  for (std::size_t i = 0; i < n; ++i) {
    const float* src = &buf[i * std::size_t(nch)];
    const float a = alpha >= 0 ? src[alpha] : 1.0f;
    for (int c = 0; c < 3; ++c) {
      float v = src[colour[c]];
      if (encoded) v = srgbToLinear(v);
      if (unassociated) v *= a;
      dst[4 * i + c] = v;
    }
    dst[4 * i + 3] = a;
  }
  return image;
}

}  // namespace

}  // namespace nyqvol

const nyqvol::plugins::ImageFunctions* nyqvolOiioPlugin() {
  static const nyqvol::plugins::ImageFunctions functions{nyqvol::plugins::kPluginAbi, &nyqvol::readWithOiio,
                                                         &nyqvol::writeWithOiio,
                                                         &nyqvol::readers::loadTiffStackWithOiio};
  return &functions;
}
