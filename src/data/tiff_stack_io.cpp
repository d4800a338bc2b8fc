// TIFF stacks through OpenImageIO: the pages of a multi-page TIFF, or a folder of numbered
// single-page files (<prefix><N>.tif / .tiff, one prefix, numbers without gaps), are the z slices of
// a volume. Voxel (i,j,k) is column i and row j (row 0 at the top) of slice k as the page is meant
// to be seen: the Orientation tag is applied (flips, rotations and transposes). Values are the
// stored numbers at any bit depth (1 to 16 and 32-bit unsigned), not normalised; min-is-white
// pages hold max - stored (max = 2^bits - 1), so that larger is brighter as in min-is-black pages.
// An ImageJ hyperstack (channels interleaved with the slices) loads one channel, chosen by
// LoadOptions::channel; ImageJ time series (frames > 1) are refused.
#include "data/readers.h"
#include "plugins/plugin_api.h"

#include <nyqvol/core/image.h>
#include <nyqvol/core/io.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstring>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace nyqvol::readers {

namespace fs = std::filesystem;

namespace {

/// A compressed page cannot expand beyond deflate's 1032:1 (LZW and PackBits expand less), so a
/// page claiming more than that of the file's bytes is refused before OpenImageIO allocates it.
constexpr std::uint64_t kMaxPageExpansion = 1032;
constexpr std::uint64_t kPageSlackBytes = std::uint64_t(1) << 20;  // headers, tables, tiny files
/// TIFF PhotometricInterpretation values that are grey.
constexpr int kMinIsWhite = 0;
constexpr int kMinIsBlack = 1;

std::string oneLine(std::string e) {
  for (char& c : e)
    if (c == '\n' || c == '\r') c = ';';
  while (!e.empty() && (e.back() == ';' || e.back() == ' ')) e.pop_back();
  return e.empty() ? "unknown OpenImageIO error" : e;
}

std::optional<ScalarType> scalarTypeOf(OIIO::TypeDesc t) {
  switch (t.basetype) {
    case OIIO::TypeDesc::UINT8: return ScalarType::UInt8;
    case OIIO::TypeDesc::INT8: return ScalarType::Int8;
    case OIIO::TypeDesc::UINT16: return ScalarType::UInt16;
    case OIIO::TypeDesc::INT16: return ScalarType::Int16;
    case OIIO::TypeDesc::UINT32: return ScalarType::UInt32;
    case OIIO::TypeDesc::INT32: return ScalarType::Int32;
    case OIIO::TypeDesc::HALF:  // read as float: exact
    case OIIO::TypeDesc::FLOAT: return ScalarType::Float32;
    case OIIO::TypeDesc::DOUBLE: return ScalarType::Float64;
    default: return std::nullopt;
  }
}

bool isUnsigned(OIIO::TypeDesc t) {
  return t.basetype == OIIO::TypeDesc::UINT8 || t.basetype == OIIO::TypeDesc::UINT16 ||
         t.basetype == OIIO::TypeDesc::UINT32;
}

/// OpenImageIO widens 1- to 15-bit samples to the 8 or 16 bits of its format (wide): v =
/// floor(s (2^wide - 1) / (2^bits - 1)) in OpenImageIO 2.4, bit replication in others. Either is
/// within 1 of s (2^wide - 1) / (2^bits - 1), so s = round(v (2^bits - 1) / (2^wide - 1)) is the
/// stored sample exactly (the error is below (2^bits - 1) / (2^wide - 1) < 1/2). The forward
/// scaling is checked, so that an OpenImageIO that widens otherwise is noticed rather than read
/// as other numbers. Nothing when v is no widened sample.
std::optional<std::uint32_t> storedFromWidened(std::uint32_t v, int bits, int wide) {
  const std::uint64_t m = (std::uint64_t(1) << bits) - 1, n = (std::uint64_t(1) << wide) - 1;
  const std::uint64_t s = (2 * std::uint64_t(v) * m + n) / (2 * n);
  std::uint64_t replicated = 0;
  int shift = wide - bits;
  for (; shift > 0; shift -= bits) replicated |= s << shift;
  replicated |= s >> -shift;
  if (v != s * n / m && v != (replicated & n)) return std::nullopt;
  return std::uint32_t(s);
}

/// The page as it is meant to be seen under TIFF Orientation o (1 to 8): voxel (x, y) of the
/// result is column x, row y counted from the top left of the displayed page. stored is size.x
/// by size.y, row 0 first; shown becomes the displayed size (width and height swap for 5 to 8).
std::vector<float> oriented(const std::vector<float>& stored, glm::ivec2 size, int o, glm::ivec2& shown) {
  const int w = size.x, h = size.y;
  shown = o >= 5 ? glm::ivec2(h, w) : size;
  if (o == 1) return stored;
  std::vector<float> out(stored.size());
  for (int y = 0; y < shown.y; ++y)
    for (int x = 0; x < shown.x; ++x) {
      // The stored column c and row r that the displayed (x, y) shows (TIFF 6.0, Orientation).
      int c = x, r = y;
      switch (o) {
        case 2:
          c = w - 1 - x;
          r = y;
          break;  // row 0 top, column 0 right
        case 3:
          c = w - 1 - x;
          r = h - 1 - y;
          break;  // row 0 bottom, column 0 right
        case 4:
          c = x;
          r = h - 1 - y;
          break;  // row 0 bottom, column 0 left
        case 5:
          c = y;
          r = x;
          break;  // row 0 left, column 0 top
        case 6:
          c = y;
          r = h - 1 - x;
          break;  // row 0 right, column 0 top
        case 7:
          c = w - 1 - y;
          r = h - 1 - x;
          break;  // row 0 right, column 0 bottom
        case 8:
          c = w - 1 - y;
          r = x;
          break;  // row 0 left, column 0 bottom
        default: break;
      }
      out[std::size_t(y) * std::size_t(shown.x) + std::size_t(x)] =
          stored[std::size_t(r) * std::size_t(w) + std::size_t(c)];
    }
  return out;
}

/// What an ImageJ ImageDescription ("ImageJ=1.x\nimages=N\nchannels=C\nslices=Z\nframes=T\n...")
/// says about the pages; counts that are not given are 0.
struct ImageJLayout {
  bool present = false;
  long long images = 0, channels = 0, slices = 0, frames = 0;
};

ImageJLayout imageJLayout(const fs::path& shown, const std::string& description) {
  ImageJLayout layout;
  if (description.rfind("ImageJ=", 0) != 0) return layout;
  layout.present = true;
  std::size_t at = 0;
  while (at < description.size()) {
    std::size_t end = description.find('\n', at);
    if (end == std::string::npos) end = description.size();
    const std::string line = description.substr(at, end - at);
    at = end + 1;
    const std::size_t eq = line.find('=');
    if (eq == std::string::npos) continue;
    const std::string key = line.substr(0, eq);
    long long* count = key == "images"     ? &layout.images
                       : key == "channels" ? &layout.channels
                       : key == "slices"   ? &layout.slices
                       : key == "frames"   ? &layout.frames
                                           : nullptr;
    if (!count) continue;
    const std::string value = line.substr(eq + 1);
    long long n = 0;
    const auto res = std::from_chars(value.data(), value.data() + value.size(), n);
    if (res.ec != std::errc() || res.ptr != value.data() + value.size() || n < 1 || n > (1LL << 31))
      throw InputError(quoted(shown) + ": its ImageJ description has " + key + "=" + value.substr(0, 40) +
                       " (a count from 1 expected)");
    *count = n;
  }
  return layout;
}

std::string channelsText(long long channels) {
  return channels == 1 ? "1 channel: 0" : std::to_string(channels) + " channels: 0 to " + std::to_string(channels - 1);
}

/// Slices read so far: their common (displayed) size, the values slice after slice, and what the
/// load note reports.
struct Stack {
  glm::ivec2 size{0};
  int slices = 0;
  std::vector<float> values;
  std::set<int> packedBits;    ///< bit depths below their format's (1, 4, 12, ...)
  bool minIsWhite = false;     ///< some page was min-is-white (values are max - stored)
  std::set<int> orientations;  ///< Orientation tags other than 1 that were applied
  std::string channelNote;     ///< "channel c of C" of a hyperstack
};

/// The pages of an open TIFF: seeks to each; leaves no error behind.
int countPages(OIIO::ImageInput& in) {
  int pages = 1;
  while (in.seek_subimage(pages, 0)) ++pages;
  (void)in.geterror();
  return pages;
}

/// What a page's spec says of its samples, checked to be a grey page nyqvol can read.
struct PageFormat {
  glm::ivec2 size{0};
  std::optional<ScalarType> type;
  OIIO::TypeDesc readAs;  ///< the format read into memory (half as float)
  int wide = 0;           ///< bits of the format OpenImageIO hands over
  int bits = 0;           ///< bits per sample as stored
  bool unsignedInt = false;
  bool minIsWhite = false;
  int orientation = 1;
};

/// The current page's format; throws InputError for pages that are not one grey channel of a
/// supported sample type and orientation.
PageFormat pageFormat(const OIIO::ImageSpec& spec, const std::string& where) {
  if (spec.nchannels != 1)
    throw InputError(where + " has " + std::to_string(spec.nchannels) +
                     " channels; a slice must be one grey channel (nyqvol loads scalar volumes)");
  if (spec.width < 1 || spec.height < 1 || spec.depth != 1)
    throw InputError(where + ": unsupported layout " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                     "x" + std::to_string(spec.depth));
  const int photometric = spec.get_int_attribute("tiff:PhotometricInterpretation", kMinIsBlack);
  if (photometric != kMinIsBlack && photometric != kMinIsWhite)
    throw InputError(where + ": PhotometricInterpretation " + std::to_string(photometric) +
                     " is not grey (allowed: 0 min-is-white, 1 min-is-black)");
  PageFormat f;
  f.minIsWhite = photometric == kMinIsWhite;
  f.type = scalarTypeOf(spec.format);
  f.wide = int(spec.format.size()) * 8;
  f.bits = spec.get_int_attribute("oiio:BitsPerSample", f.wide);
  f.unsignedInt = isUnsigned(spec.format);
  // OpenImageIO widens unsigned samples of 1 to 15 bits exactly (taken back below); others (24-bit
  // integers, 12-bit signed ones) it would hand over altered, so they are refused.
  if (!f.type || !(f.bits == f.wide || (f.unsignedInt && f.bits >= 1 && f.bits < 16 && f.wide <= 16)))
    throw InputError(where + ": " + std::to_string(f.bits) + "-bit " + spec.format.c_str() +
                     " samples are not supported (allowed: 1 to 16 and 32-bit unsigned, 8, 16 and 32-bit signed "
                     "integers, 16, 32 and 64-bit floats)");
  if (f.minIsWhite && !f.unsignedInt)
    throw InputError(where + ": min-is-white (PhotometricInterpretation 0) " + spec.format.c_str() +
                     " samples are not supported (only unsigned integers have a white to count from)");
  f.orientation = spec.get_int_attribute("Orientation", 1);
  if (f.orientation < 1 || f.orientation > 8)
    throw InputError(where + ": Orientation " + std::to_string(f.orientation) + " is not a TIFF orientation (1 to 8)");
  f.size = glm::ivec2(spec.width, spec.height);
  f.readAs = spec.format.basetype == OIIO::TypeDesc::HALF ? OIIO::TypeDesc::FLOAT : spec.format;
  return f;
}

/// The page's samples in the format f.readAs, after checking the file can hold as many pixels.
std::string readPixels(OIIO::ImageInput& in, const InputFile& file, const std::string& where, int page,
                       const PageFormat& f) {
  const std::uint64_t pixels = std::uint64_t(f.size.x) * std::uint64_t(f.size.y);
  const std::uint64_t bytes = pixels * f.readAs.size();
  const std::uint64_t storedBytes = (std::uint64_t(f.size.x) * std::uint64_t(f.bits) + 7) / 8 * std::uint64_t(f.size.y);
  if (pixels > kMaxImagePixels || storedBytes > kMaxPageExpansion * file.size() + kPageSlackBytes)
    throw InputError(where + " claims " + std::to_string(f.size.x) + "x" + std::to_string(f.size.y) +
                     " pixels, more than " + std::to_string(file.size()) + " bytes of file can hold");
  std::string buffer(bytes, '\0');
  if (!in.read_image(page, 0, 0, 1, f.readAs, buffer.data())) throw InputError(where + ": " + oneLine(in.geterror()));
  return buffer;
}

/// Unsigned samples OpenImageIO widened or inverted, as the stored numbers (min-is-white ones as
/// max - stored).
std::vector<float> storedSamples(const std::string& buffer, const std::string& where, const PageFormat& f) {
  const std::uint64_t max = (std::uint64_t(1) << f.bits) - 1;
  std::vector<float> slice(std::size_t(std::uint64_t(f.size.x) * std::uint64_t(f.size.y)));
  for (std::size_t n = 0; n < slice.size(); ++n) {
    std::uint32_t v = 0;
    if (f.wide == 8)
      v = std::uint8_t(buffer[n]);
    else if (f.wide == 16) {
      std::uint16_t s16;
      std::memcpy(&s16, buffer.data() + 2 * n, 2);
      v = s16;
    } else
      std::memcpy(&v, buffer.data() + 4 * n, 4);
    // OpenImageIO 2.4 inverts min-is-white samples itself, after widening, in 8-bit formats only
    // (TIFFInput::invert_photometric): undone here, so that every depth is inverted alike below.
    if (f.minIsWhite && f.wide == 8) v = 255 - v;
    std::optional<std::uint32_t> stored = v;
    if (f.bits < f.wide) stored = storedFromWidened(v, f.bits, f.wide);
    if (!stored)
      throw InputError(where + ": OpenImageIO gave " + std::to_string(v) + " for a " + std::to_string(f.bits) +
                       "-bit sample at " + voxelText(n, glm::ivec3(f.size, 1)) +
                       ", which is no widened stored value (an OpenImageIO whose scaling this reader does not know)");
    slice[n] = float(f.minIsWhite ? max - *stored : *stored);
  }
  return slice;
}

/// Appends a displayed slice to the stack, which it must match in size, and records its format
/// for the load note.
void appendSlice(Stack& stack, const std::vector<float>& slice, glm::ivec2 shown, const std::string& where,
                 const PageFormat& f) {
  if (stack.slices == 0) stack.size = shown;
  if (shown != stack.size)
    throw InputError(where + " is " + std::to_string(shown.x) + "x" + std::to_string(shown.y) + ", the first slice " +
                     std::to_string(stack.size.x) + "x" + std::to_string(stack.size.y) + " (all slices must agree)");
  stack.values.insert(stack.values.end(), slice.begin(), slice.end());
  ++stack.slices;
  if (f.bits < f.wide) stack.packedBits.insert(f.bits);
  stack.minIsWhite = stack.minIsWhite || f.minIsWhite;
  if (f.orientation != 1) stack.orientations.insert(f.orientation);
}

/// Appends page `page` of the open TIFF to the stack.
void readPage(OIIO::ImageInput& in, const InputFile& file, const std::string& where, int page, Stack& stack) {
  if (!in.seek_subimage(page, 0)) throw InputError(where + ": cannot read the page (" + oneLine(in.geterror()) + ")");
  const PageFormat f = pageFormat(in.spec(), where);
  const std::string buffer = readPixels(in, file, where, page, f);
  const std::vector<float> slice =
      f.unsignedInt && (f.bits < f.wide || f.minIsWhite)
          ? storedSamples(buffer, where, f)
          : decodeVoxels(file.path(), buffer.data(), glm::ivec3(f.size.x, f.size.y, 1), *f.type, !hostIsLittleEndian());
  glm::ivec2 shown;
  const std::vector<float> displayed = oriented(slice, f.size, f.orientation, shown);
  appendSlice(stack, displayed, shown, where, f);
}

/// Appends the slices of one TIFF file to the stack: a folder's slice file must hold one page; a
/// multi-page file gives all its pages, or one channel's when it is an ImageJ hyperstack.
void readTiffPages(const fs::path& shown, bool sliceOfFolder, std::optional<int> channel, Stack& stack) {
  const InputFile file(shown);  // special files refused by name; OIIO reads this very file
  std::unique_ptr<OIIO::ImageInput> in = OIIO::ImageInput::create("tiff");
  if (!in) throw InputError(quoted(shown) + ": OpenImageIO has no TIFF reader");
  OIIO::ImageSpec first;
  if (!in->open(file.pinnedPath().string(), first))
    throw InputError(quoted(shown) + ": not a readable TIFF file (" + oneLine(in->geterror()) + ")");
  const ImageJLayout imagej = imageJLayout(shown, first.get_string_attribute("ImageDescription"));
  const int pages = countPages(*in);
  long long channels = 1;
  std::vector<int> chosen;
  if (sliceOfFolder) {
    if (pages != 1)
      throw InputError(quoted(shown) + " has " + std::to_string(pages) +
                       " pages; a slice file of a folder must hold one page");
    chosen.push_back(0);
  } else if (imagej.present) {
    // ImageJ orders a hyperstack's pages channel fastest, then slice, then frame.
    channels = std::max(imagej.channels, 1LL);
    const long long frames = std::max(imagej.frames, 1LL);
    if (frames > 1)
      throw InputError(quoted(shown) + ": an ImageJ time series of " + std::to_string(frames) +
                       " frames (frames=" + std::to_string(frames) +
                       "); nyqvol loads one 3D volume: save the frame to load in a file of its own");
    if (imagej.images > 0 && imagej.images != pages)
      throw InputError(quoted(shown) + ": its ImageJ description says images=" + std::to_string(imagej.images) +
                       " but the file holds " + std::to_string(pages) +
                       " pages (ImageJ's files beyond 4 GiB keep their images after one page; they are not supported)");
    const long long slices = imagej.slices > 0 ? imagej.slices : pages / channels;
    if (channels * slices != pages)
      throw InputError(quoted(shown) + ": its ImageJ description says channels=" + std::to_string(channels) +
                       " x slices=" + std::to_string(slices) + " but the file holds " + std::to_string(pages) +
                       " pages");
    if (channels > 1 && !channel)
      throw InputError(quoted(shown) + ": an ImageJ hyperstack of " + std::to_string(channels) + " channels x " +
                       std::to_string(slices) + " slices (its pages interleave the channels); choose one channel " +
                       "with the channel option (0 to " + std::to_string(channels - 1) + ")");
    const long long c = channel.value_or(0);
    if (c >= 0 && c < channels)
      for (long long z = 0; z < slices; ++z) chosen.push_back(int(c + channels * z));
    if (channels > 1) stack.channelNote = "channel " + std::to_string(c) + " of " + std::to_string(channels);
  } else {
    for (int p = 0; p < pages; ++p) chosen.push_back(p);
  }
  if (channel && (*channel < 0 || *channel >= channels))
    throw InputError(quoted(shown) + ": channel " + std::to_string(*channel) + " does not exist (the file holds " +
                     channelsText(channels) + ")");
  for (int page : chosen)
    readPage(*in, file, quoted(shown) + (sliceOfFolder ? std::string() : ": page " + std::to_string(page)), page,
             stack);
  in->close();
}

/// readTiffPages(), where what OpenImageIO throws (std::bad_alloc for the buffers of a page
/// whose claimed size passes the checks above but not the allocator) is an InputError too.
void readTiff(const fs::path& shown, bool sliceOfFolder, std::optional<int> channel, Stack& stack) {
  try {
    readTiffPages(shown, sliceOfFolder, channel, stack);
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(quoted(shown) + ": cannot read the TIFF file (" + oneLine(e.what()) + ")");
  }
}

bool hasTiffExtension(const fs::path& name) {
  const std::string ext = lower(name.extension().string());
  return ext == ".tif" || ext == ".tiff";
}

/// Names left out of a folder: hidden files, among them the "._name" files macOS leaves beside
/// every file it copies.
bool isHidden(const fs::path& name) { return name.filename().string().rfind('.', 0) == 0; }

/// <prefix><digits>.tif / .tiff: the prefix and the number, else nothing.
struct SliceName {
  std::string prefix;
  unsigned long long number = 0;
};
std::optional<SliceName> sliceName(const fs::path& name) {
  if (!hasTiffExtension(name)) return std::nullopt;
  const std::string stem = name.stem().string();
  std::size_t start = stem.size();
  while (start > 0 && std::isdigit(static_cast<unsigned char>(stem[start - 1]))) --start;
  if (start == stem.size() || stem.size() - start > 18) return std::nullopt;
  return SliceName{stem.substr(0, start), std::stoull(stem.substr(start))};
}

/// The folder's own TIFF files (not hidden), sorted by name.
std::vector<fs::path> tiffFilesOf(const fs::path& folder) {
  std::vector<fs::path> files;
  std::error_code ec;
  fs::directory_iterator it(folder, ec), end;
  for (; !ec && it != end; it.increment(ec)) {
    std::error_code fec;
    if (it->is_regular_file(fec) && hasTiffExtension(it->path()) && !isHidden(it->path().filename()))
      files.push_back(it->path());
  }
  if (ec) throw InputError(quoted(folder) + ": cannot list the folder (" + ec.message() + ")");
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace

Volume loadTiffStackWithOiio(const fs::path& path, const LoadOptions& options) {
  Stack stack;
  std::vector<fs::path> sliceFiles;
  std::error_code ec;
  const bool folder = fs::is_directory(path, ec);
  if (folder) {
    const std::vector<fs::path> files = tiffFilesOf(path);
    if (files.empty())
      throw InputError(quoted(path) +
                       ": a folder without TIFF files (a folder loads as a stack of numbered TIFF "
                       "slices: img_000.tif, img_001.tif, ...)");
    std::map<unsigned long long, fs::path> slices;
    std::optional<SliceName> firstName;
    fs::path firstFile;
    for (const fs::path& file : files) {
      const std::optional<SliceName> name = sliceName(file.filename());
      if (!name)
        throw InputError(quoted(path) + ": " + quoted(file.filename()) +
                         " has no number; a folder loads as a stack of "
                         "numbered TIFF slices (one prefix, numbers without gaps: img_000.tif, img_001.tif, ...)");
      if (!firstName) {
        firstName = name;
        firstFile = file;
      } else if (name->prefix != firstName->prefix) {
        throw InputError(quoted(path) + ": TIFF files of different prefixes ('" + firstName->prefix + "' in " +
                         quoted(firstFile.filename()) + ", '" + name->prefix + "' in " + quoted(file.filename()) +
                         "); the slices of a stack share one prefix");
      }
      const auto [at, added] = slices.emplace(name->number, file);
      if (!added)
        throw InputError(quoted(path) + ": slices " + quoted(at->second.filename()) + " and " +
                         quoted(file.filename()) + " have the same number");
    }
    // A missing number would silently close up the stack: refused, naming the gap.
    unsigned long long expected = slices.begin()->first;
    for (const auto& [n, file] : slices) {
      if (n != expected)
        throw InputError(quoted(path) + ": slice number " + std::to_string(expected) + " is missing (found " +
                         quoted(file.filename()) + " next)");
      ++expected;
    }
    for (const auto& [n, file] : slices) {
      readTiff(file, true, options.channel, stack);
      sliceFiles.push_back(file);
    }
  } else {
    readTiff(path, false, options.channel, stack);
  }
  const glm::ivec3 dims(stack.size.x, stack.size.y, stack.slices);
  Volume volume = denseFromFile(path, dims, std::move(stack.values), options.spacing.value_or(glm::dvec3(1.0)),
                                options.origin.value_or(glm::dvec3(0.0)));
  if (!sliceFiles.empty()) volume = withOtherInputFiles(volume, std::move(sliceFiles));
  std::string note =
      "TIFF stack of " + std::to_string(dims.z) + " slices (" + (folder ? "numbered files" : "pages") + ")";
  if (!stack.channelNote.empty()) note += ", " + stack.channelNote + " of an ImageJ hyperstack";
  for (int bits : stack.packedBits) note += ", " + std::to_string(bits) + "-bit samples as stored";
  if (stack.minIsWhite) note += ", min-is-white samples as max - stored";
  for (int o : stack.orientations) note += ", Orientation " + std::to_string(o) + " applied";
  return withLoadNote(volume, note);
}

}  // namespace nyqvol::readers
