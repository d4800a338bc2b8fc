#include <nyqvol/core/io.h>
#include <nyqvol/output/image_io.h>

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <string>
#include <system_error>

namespace nyqvol {

namespace fs = std::filesystem;

namespace {

constexpr int kJpegQuality = 95;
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

/// The spec and pixels OIIO is handed for one format: the float image as it is (EXR, TIFF) or
/// its 8-bit sRGB encoding (PNG, JPEG) held in bytes.
struct EncodedImage {
  OIIO::ImageSpec spec;
  std::vector<std::uint8_t> bytes;
  const void* pixels = nullptr;
  OIIO::TypeDesc pixelType = OIIO::TypeDesc::FLOAT;
};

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

/// EXR and TIFF: the float pixels as they are.
void encodeFloat(const Image& image, EncodedImage& encoded) {
  encoded.spec = OIIO::ImageSpec(image.width(), image.height(), 4, OIIO::TypeDesc::FLOAT);
  encoded.spec.attribute("oiio:ColorSpace", "Linear");
  encoded.spec.attribute("compression", "zip");  // lossless, so a float round trip is exact
  encoded.pixels = image.data();
  encoded.pixelType = OIIO::TypeDesc::FLOAT;
}

void encodePng(const Image& image, EncodedImage& encoded) {
  const std::size_t n = std::size_t(image.width()) * std::size_t(image.height());
  // PNG stores unassociated alpha. Divide here, in linear light, and tell OIIO the data is
  // already unassociated, so that it does not divide a second time (in sRGB).
  encoded.spec = OIIO::ImageSpec(image.width(), image.height(), 4, OIIO::TypeDesc::UINT8);
  encoded.spec.attribute("oiio:ColorSpace", "sRGB");
  encoded.spec.attribute("oiio:UnassociatedAlpha", 1);
  encoded.bytes.resize(n * 4);
  for (std::size_t i = 0; i < n; ++i) {
    const glm::vec4& p = image.pixels()[i];
    const bool covered = p.a > 0.0f;
    for (int c = 0; c < 3; ++c) encoded.bytes[4 * i + c] = covered ? toByte(linearToSrgb(p[c] / p.a)) : 0;
    encoded.bytes[4 * i + 3] = toByte(p.a);
  }
  encoded.pixels = encoded.bytes.data();
  encoded.pixelType = OIIO::TypeDesc::UINT8;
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

void encode(const Image& image, Format format, EncodedImage& encoded) {
  if (format == Format::Exr || format == Format::Tiff)
    encodeFloat(image, encoded);
  else if (format == Format::Png)
    encodePng(image, encoded);
  else
    encodeJpeg(image, encoded);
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

}  // namespace

void writeImage(const Image& image, const fs::path& path) {
  const Format format = formatOf(path);
  checkWritable(image, path, format);

  writeAtomically(path, [&](const fs::path& tmp) {
    // JPEG and PNG are encoded into memory: a libjpeg write error (disk full) would also call exit(),
    // and OIIO's PNG writer ignores failed writes (a file-size limit left a truncated PNG and exit
    // 0), while our own write below reports both. Declared first: the writer may flush into it as it dies.
    const bool inMemory = format == Format::Jpeg || format == Format::Png;
    OIIO::Filesystem::IOVecOutput memory;
    auto out = OIIO::ImageOutput::create(tmp.string());
    if (!out) throw InputError(quoted(path) + ": " + oiioError(""));
    if (inMemory && !out->set_ioproxy(&memory)) throw InputError(quoted(path) + ": " + oiioError(out->geterror()));

    EncodedImage encoded;
    encode(image, format, encoded);
    writeThrough(*out, tmp, path, encoded);
    if (inMemory) writeMemory(memory, tmp, path);
  });
}

Image readImage(const fs::path& path) {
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

}  // namespace nyqvol
