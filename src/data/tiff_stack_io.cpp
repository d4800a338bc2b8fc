// TIFF stacks through OpenImageIO: the pages of a multi-page TIFF, or a folder of numbered
// single-slice files slice_<N>.tif, are the z slices of a volume. Voxel (i,j,k) is column i and
// row j (row 0 at the top of the page) of slice k; values are the stored numbers, not normalised.
#include "data/readers.h"

#include <nyqvol/core/image.h>
#include <nyqvol/core/io.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cctype>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace nyqvol::readers {

namespace fs = std::filesystem;

namespace {

/// A compressed page cannot expand beyond deflate's 1032:1 (LZW and PackBits expand less), so a
/// page claiming more than that of the file's bytes is refused before OpenImageIO allocates it.
constexpr std::uint64_t kMaxPageExpansion = 1032;
constexpr std::uint64_t kPageSlackBytes = std::uint64_t(1) << 20;  // headers, tables, tiny files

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

/// Slices read so far: their common size and the values, slice after slice.
struct Stack {
  glm::ivec2 size{0};
  int slices = 0;
  std::vector<float> values;
};

/// Appends the pages of one TIFF file (all of them, or only the first) to the stack.
void readPages(const fs::path& shown, bool allPages, Stack& stack) {
  const InputFile file(shown);  // special files refused by name; OIIO reads this very file
  std::unique_ptr<OIIO::ImageInput> in = OIIO::ImageInput::create("tiff");
  if (!in) throw InputError(quoted(shown) + ": OpenImageIO has no TIFF reader");
  OIIO::ImageSpec first;
  if (!in->open(file.pinnedPath().string(), first))
    throw InputError(quoted(shown) + ": not a readable TIFF file (" + oneLine(in->geterror()) + ")");
  for (int page = 0;; ++page) {
    if (page > 0 && (!allPages || !in->seek_subimage(page, 0))) break;
    const OIIO::ImageSpec& spec = in->spec();
    const std::string where = quoted(shown) + (allPages ? ": page " + std::to_string(page) : std::string());
    if (spec.nchannels != 1)
      throw InputError(where + " has " + std::to_string(spec.nchannels) +
                       " channels; a slice must be one grey channel (nyqvol loads scalar volumes)");
    if (spec.width < 1 || spec.height < 1 || spec.depth != 1)
      throw InputError(where + ": unsupported layout " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                       "x" + std::to_string(spec.depth));
    const std::optional<ScalarType> type = scalarTypeOf(spec.format);
    if (!type)
      throw InputError(where + ": pixel type " + spec.format.c_str() +
                       " is not supported (allowed: 8, 16 and 32-bit integers, half, float, double)");
    const glm::ivec2 size(spec.width, spec.height);
    if (stack.slices == 0) stack.size = size;
    if (size != stack.size)
      throw InputError(where + " is " + std::to_string(size.x) + "x" + std::to_string(size.y) + ", the first slice " +
                       std::to_string(stack.size.x) + "x" + std::to_string(stack.size.y) + " (all slices must agree)");
    const std::uint64_t pixels = std::uint64_t(size.x) * std::uint64_t(size.y);
    const OIIO::TypeDesc readAs = spec.format.basetype == OIIO::TypeDesc::HALF ? OIIO::TypeDesc::FLOAT : spec.format;
    const std::uint64_t bytes = pixels * readAs.size();
    if (pixels > kMaxImagePixels || bytes > kMaxPageExpansion * file.size() + kPageSlackBytes)
      throw InputError(where + " claims " + std::to_string(size.x) + "x" + std::to_string(size.y) + " pixels, more than " +
                       std::to_string(file.size()) + " bytes of file can hold");
    std::string buffer(bytes, '\0');
    if (!in->read_image(page, 0, 0, 1, readAs, buffer.data()))
      throw InputError(where + ": " + oneLine(in->geterror()));
    const std::vector<float> slice =
        decodeVoxels(shown, buffer.data(), glm::ivec3(size.x, size.y, 1), *type, !hostIsLittleEndian());
    stack.values.insert(stack.values.end(), slice.begin(), slice.end());
    ++stack.slices;
  }
  in->close();
}

/// slice_<digits>.tif / .tiff (any case of the extension): the number, else nothing.
std::optional<unsigned long long> sliceNumber(const fs::path& name) {
  const std::string ext = lower(name.extension().string());
  const std::string stem = name.stem().string();
  if ((ext != ".tif" && ext != ".tiff") || stem.rfind("slice_", 0) != 0 || stem.size() == 6 || stem.size() > 6 + 18)
    return std::nullopt;
  const std::string digits = stem.substr(6);
  if (!std::all_of(digits.begin(), digits.end(), [](unsigned char c) { return std::isdigit(c); })) return std::nullopt;
  return std::stoull(digits);
}

}  // namespace

bool isTiffStackName(const fs::path& path) {
  const std::string ext = lower(path.extension().string());
  if (ext == ".tif" || ext == ".tiff") return true;
  // A folder is a TIFF stack when it holds numbered slices (other folders are left to other readers).
  std::error_code ec;
  if (!fs::is_directory(path, ec)) return false;
  for (const fs::directory_entry& e : fs::directory_iterator(path, ec))
    if (sliceNumber(e.path().filename())) return true;
  return false;
}

Volume loadTiffStack(const fs::path& path, const LoadOptions& options) {
  Stack stack;
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    std::map<unsigned long long, fs::path> slices;
    for (const fs::directory_entry& e : fs::directory_iterator(path, ec)) {
      const auto n = sliceNumber(e.path().filename());
      if (!n) continue;
      const auto [at, added] = slices.emplace(*n, e.path());
      if (!added)
        throw InputError(quoted(path) + ": slices " + quoted(at->second.filename()) + " and " +
                         quoted(e.path().filename()) + " have the same number");
    }
    if (ec) throw InputError(quoted(path) + ": cannot list the folder (" + ec.message() + ")");
    if (slices.empty())
      throw InputError(quoted(path) + ": a folder without slice_*.tif files (a folder loads as a stack of numbered "
                       "TIFF slices: slice_000.tif, slice_001.tif, ...)");
    // A missing number would silently close up the stack: refused, naming the gap.
    unsigned long long expected = slices.begin()->first;
    for (const auto& [n, file] : slices) {
      if (n != expected)
        throw InputError(quoted(path) + ": slice number " + std::to_string(expected) + " is missing (found " +
                         quoted(file.filename()) + " next)");
      ++expected;
    }
    for (const auto& [n, file] : slices) readPages(file, false, stack);
  } else {
    readPages(path, true, stack);
  }
  const glm::ivec3 dims(stack.size.x, stack.size.y, stack.slices);
  Volume volume = denseFromFile(path, dims, std::move(stack.values), options.spacing.value_or(glm::dvec3(1.0)),
                                options.origin.value_or(glm::dvec3(0.0)));
  return withLoadNote(volume, "TIFF stack of " + std::to_string(dims.z) + " slices (" +
                                  (fs::is_directory(path, ec) ? "numbered files" : "pages") + ")");
}

}  // namespace nyqvol::readers
