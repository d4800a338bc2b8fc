// MetaImage volumes (ITK's MetaIO format): a .mhd text header naming its data file, or a .mha whose
// data follow the header (ElementDataFile = LOCAL). Debian has no small, kept library for it
// (ITK is far too heavy), so this is nyqvol's own reader, with the NRRD reader's guarantees:
//
// - The header is read in bounded chunks (at most kMaxHeaderBytes), as "Key = Value" lines; a
//   line of any other form is refused, so a binary file is not taken for a header. Each key may
//   appear once. ElementDataFile ends the header (as in MetaIO): a .mha's data start on the next
//   byte, and a .mhd must hold nothing but blank lines after it.
// - Known keys are checked; keys that describe no voxel or placement (Comment, Name, ID, Modality,
//   ElementMin/Max, CenterOfRotation, ...) are ignored, as are unknown keys, which the load note
//   names so that nothing is dropped silently.
// - 3D scalar images only: NDims 3, ElementNumberOfChannels 1, BinaryData True; element types
//   MET_UCHAR, MET_CHAR, MET_USHORT, MET_SHORT, MET_UINT, MET_INT, MET_FLOAT, MET_DOUBLE.
// - Placement: world = Offset + sum over the file's axes a of index[a] * ElementSpacing[a] *
//   TransformMatrix column a (TransformMatrix lists the columns one after the other, as ITK's
//   MetaImageIO reads them; Rotation and Orientation are its synonyms, Position and Origin
//   Offset's). The numbers are kept as they are, in the file's own world space (ITK's LPS), as
//   the NRRD reader keeps its space's; mirrored, swapped and oblique axes are placed by
//   placedVolume(). AnatomicalOrientation (e.g. RAI) only describes those axes: it is checked for
//   form (a letter of each of the pairs R/L, A/P, S/I, or ???) and otherwise informational, as in
//   ITK, which places images by TransformMatrix alone.
// - The data file resolves beside the header and must stay inside its folder unless
//   LoadOptions::allowDataOutsideHeaderFolder (resolveDataFile(), as NRRD); LIST and %d patterns
//   (multi-file data) are refused as not supported.
// - Sizes are checked before anything is allocated: raw data must be exactly the voxels' bytes
//   (HeaderSize skips bytes of a data file; -1: the data are the file's last bytes), compressed
//   data (CompressedData True: zlib, or gzip, detected) are checked against deflate's largest
//   ratio and the memory budget before inflating, and must inflate to exactly those bytes, their
//   checksum checked (inflateStream()). NaN and infinite voxels are refused by name.
// - Uncompressed voxels in this machine's byte order, on axes that need no reordering, may be
//   mapped rather than read (LoadOptions::map), as NRRD's raw encoding is.
#include "data/readers.h"

#include <nyqvol/core/io.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace nyqvol::readers {

namespace fs = std::filesystem;

namespace {

/// MetaImage headers are a few hundred bytes; this is far beyond any real one.
constexpr std::uint64_t kMaxHeaderBytes = std::uint64_t(1) << 20;
constexpr std::uint64_t kScanChunkBytes = 64 * 1024;
/// Deflate expands at most 1032:1 (zlib's technical limit), so compressed data that would need
/// more are refused before anything is allocated.
constexpr std::uint64_t kMaxDeflateRatio = 1032;

std::string trimmed(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t\r");
  return std::string(s.substr(first, last - first + 1));
}

struct Entry {
  std::string key;  ///< as written
  std::string value;
  int line = 0;
};

struct Header {
  std::map<std::string, Entry> entries;  ///< by lower-case key
  std::vector<std::string> ignoredUnknown;
  std::uint64_t dataStart = 0;  ///< the byte after the ElementDataFile line
};

/// The keys this reader acts on, by lower-case name, with synonyms mapped to one.
std::string canonicalKey(const std::string& lowerKey) {
  if (lowerKey == "position" || lowerKey == "origin") return "offset";
  if (lowerKey == "rotation" || lowerKey == "orientation") return "transformmatrix";
  if (lowerKey == "elementbyteordermsb") return "binarydatabyteordermsb";
  return lowerKey;
}

bool isKnownKey(const std::string& k) {
  static const char* const kKnown[] = {"objecttype",
                                       "ndims",
                                       "dimsize",
                                       "elementtype",
                                       "elementspacing",
                                       "elementsize",
                                       "offset",
                                       "transformmatrix",
                                       "anatomicalorientation",
                                       "binarydata",
                                       "binarydatabyteordermsb",
                                       "compresseddata",
                                       "compresseddatasize",
                                       "elementnumberofchannels",
                                       "headersize",
                                       "elementdatafile",
                                       "elementtointensityfunctionslope",
                                       "elementtointensityfunctionoffset"};
  return std::find(std::begin(kKnown), std::end(kKnown), k) != std::end(kKnown);
}

/// Keys that say nothing about the voxels or their placement: ignored without a note.
bool isDescriptiveKey(const std::string& k) {
  static const char* const kDescriptive[] = {"comment",
                                             "objectsubtype",
                                             "transformtype",
                                             "name",
                                             "id",
                                             "parentid",
                                             "color",
                                             "acquisitiondate",
                                             "modality",
                                             "elementmin",
                                             "elementmax",
                                             "elementnbits",
                                             "centerofrotation",
                                             "sequenceid",
                                             "distancemetric",
                                             "elementdatafilepath"};
  return std::find(std::begin(kDescriptive), std::end(kDescriptive), k) != std::end(kDescriptive);
}

/// Reads and splits the header: "Key = Value" lines up to and including ElementDataFile.
Header readHeader(const InputFile& file) {
  const fs::path& path = file.path();
  Header h;
  std::string text;
  std::uint64_t pos = 0;  // bytes of text consumed into lines
  int lineNo = 0;
  bool sawDataFile = false;
  while (!sawDataFile) {
    auto end = text.find('\n', std::size_t(pos));
    while (end == std::string::npos && text.size() < file.size()) {
      if (text.size() >= kMaxHeaderBytes)
        throw InputError(quoted(path) + ": header longer than " + std::to_string(kMaxHeaderBytes) +
                         " bytes without an ElementDataFile line (not a MetaImage header)");
      text += file.read(text.size(), std::min<std::uint64_t>(kScanChunkBytes, file.size() - text.size()));
      end = text.find('\n', std::size_t(pos));
    }
    const bool last = end == std::string::npos;
    if (last && pos >= text.size()) break;  // the file ended
    if (pos > kMaxHeaderBytes)
      throw InputError(quoted(path) + ": header longer than " + std::to_string(kMaxHeaderBytes) +
                       " bytes without an ElementDataFile line (not a MetaImage header)");
    const std::size_t stop = last ? text.size() : end;
    const std::string_view raw(text.data() + pos, stop - std::size_t(pos));
    pos = last ? text.size() : end + 1;
    ++lineNo;
    if (raw.find('\0') != std::string_view::npos)
      throw InputError(quoted(path) + ": line " + std::to_string(lineNo) +
                       " holds a NUL byte (not a MetaImage header)");
    const std::string line = trimmed(raw);
    if (line.empty()) continue;
    const auto eq = line.find('=');
    const std::string key = eq == std::string::npos ? std::string() : trimmed(std::string_view(line).substr(0, eq));
    const bool wordKey = !key.empty() && std::all_of(key.begin(), key.end(),
                                                     [](unsigned char c) { return std::isalnum(c) || c == '_'; });
    if (!wordKey)
      throw InputError(quoted(path) + ": line " + std::to_string(lineNo) +
                       " is not 'Key = Value' (not a MetaImage header, or a damaged one)");
    const std::string lowerKey = canonicalKey(lower(key));
    Entry entry{key, trimmed(std::string_view(line).substr(eq + 1)), lineNo};
    if (!isKnownKey(lowerKey)) {
      if (!isDescriptiveKey(lowerKey)) h.ignoredUnknown.push_back(key);
      continue;
    }
    const auto [at, fresh] = h.entries.emplace(lowerKey, entry);
    if (!fresh)
      throw InputError(quoted(path) + ": '" + key + "' appears twice (lines " + std::to_string(at->second.line) +
                       " and " + std::to_string(lineNo) + ")");
    sawDataFile = lowerKey == "elementdatafile";
  }
  if (!sawDataFile) {
    if (h.entries.empty()) throw InputError(quoted(path) + ": not a MetaImage header (no 'Key = Value' lines)");
    throw InputError(quoted(path) + ": no ElementDataFile line (it ends a MetaImage header and names the data)");
  }
  h.dataStart = pos;
  return h;
}

class Fields {
 public:
  Fields(const fs::path& path, const Header& h) : mPath(path), mHeader(h) {}

  const Entry* find(const std::string& key) const {
    const auto it = mHeader.entries.find(key);
    return it == mHeader.entries.end() ? nullptr : &it->second;
  }
  [[noreturn]] void bad(const Entry& e, const std::string& problem) const {
    throw InputError(quoted(mPath) + ": '" + e.key + " = " + e.value + "': " + problem);
  }
  const Entry& required(const std::string& key, const char* shown) const {
    const Entry* e = find(key);
    if (!e) throw InputError(quoted(mPath) + ": no " + std::string(shown) + " line (a MetaImage header needs one)");
    return *e;
  }
  std::vector<double> numbers(const Entry& e) const {
    std::vector<double> out;
    const char* p = e.value.c_str();
    while (*p) {
      while (*p == ' ' || *p == '\t') ++p;
      if (!*p) break;
      char* endp = nullptr;
      errno = 0;
      const double v = std::strtod(p, &endp);
      if (endp == p || (*endp && *endp != ' ' && *endp != '\t')) bad(e, "expected numbers");
      if (!std::isfinite(v) || errno == ERANGE) bad(e, "numbers must be finite");
      out.push_back(v);
      p = endp;
    }
    return out;
  }
  std::vector<double> numbers(const std::string& key, std::size_t count) const {
    const Entry* e = find(key);
    if (!e) return {};
    std::vector<double> v = numbers(*e);
    if (v.size() != count) bad(*e, "expected " + std::to_string(count) + " numbers, got " + std::to_string(v.size()));
    return v;
  }
  long long integer(const Entry& e) const {
    const std::vector<double> v = numbers(e);
    if (v.size() != 1 || v[0] != std::floor(v[0]) || std::abs(v[0]) > 9.0e18) bad(e, "expected one whole number");
    return (long long)v[0];
  }
  std::optional<bool> flag(const std::string& key) const {
    const Entry* e = find(key);
    if (!e) return std::nullopt;
    const std::string v = lower(e->value);
    if (v == "true" || v == "1") return true;
    if (v == "false" || v == "0") return false;
    bad(*e, "expected True or False");
  }

 private:
  const fs::path& mPath;
  const Header& mHeader;
};

std::optional<ScalarType> metaType(const std::string& name) {
  if (name == "MET_UCHAR") return ScalarType::UInt8;
  if (name == "MET_CHAR") return ScalarType::Int8;
  if (name == "MET_USHORT") return ScalarType::UInt16;
  if (name == "MET_SHORT") return ScalarType::Int16;
  if (name == "MET_UINT") return ScalarType::UInt32;
  if (name == "MET_INT") return ScalarType::Int32;
  if (name == "MET_FLOAT") return ScalarType::Float32;
  if (name == "MET_DOUBLE") return ScalarType::Float64;
  return std::nullopt;
}

/// AnatomicalOrientation: three letters, one of each pair R/L, A/P, S/I (or ? for unknown).
bool validOrientation(const std::string& v) {
  if (v.size() != 3) return false;
  bool seen[3] = {false, false, false};
  for (char c : v) {
    const char u = char(std::toupper((unsigned char)c));
    const int pair = (u == 'R' || u == 'L') ? 0 : (u == 'A' || u == 'P') ? 1 : (u == 'S' || u == 'I') ? 2 : -1;
    if (u == '?') continue;
    if (pair < 0 || seen[pair]) return false;
    seen[pair] = true;
  }
  return true;
}

/// ObjectType, NDims, ElementNumberOfChannels and BinaryData: a binary scalar 3D image.
void checkImageKind(const Fields& f) {
  if (const Entry* e = f.find("objecttype"); e && lower(e->value) != "image")
    f.bad(*e, "only ObjectType Image is supported");
  const Entry& ndims = f.required("ndims", "NDims");
  const long long n = f.integer(ndims);
  if (n != 3) f.bad(ndims, "nyqvol loads 3D volumes only (NDims 3; a 2D image or a 4D series is not supported)");
  if (const Entry* e = f.find("elementnumberofchannels"); e && f.integer(*e) != 1)
    f.bad(*e, "only scalar images (1 channel) are supported");
  if (const std::optional<bool> binary = f.flag("binarydata"); binary && !*binary)
    f.bad(*f.find("binarydata"), "ASCII MetaImage data are not supported (BinaryData must be True)");
}

glm::ivec3 checkedDims(const Fields& f) {
  const Entry& dimEntry = f.required("dimsize", "DimSize");
  const std::vector<double> dimValues = f.numbers("dimsize", 3);
  glm::ivec3 dims;
  for (int a = 0; a < 3; ++a) {
    if (dimValues[a] != std::floor(dimValues[a]) || dimValues[a] < 1 || dimValues[a] > double(INT_MAX))
      f.bad(dimEntry, "sizes must be whole numbers from 1 to " + std::to_string(INT_MAX));
    dims[a] = int(dimValues[a]);
  }
  return dims;
}

ScalarType checkedType(const Fields& f) {
  const Entry& typeEntry = f.required("elementtype", "ElementType");
  const std::optional<ScalarType> maybeType = metaType(typeEntry.value);
  if (!maybeType)
    f.bad(
        typeEntry,
        "unsupported element type (allowed: MET_UCHAR, MET_CHAR, MET_USHORT, MET_SHORT, MET_UINT, MET_INT, MET_FLOAT, "
        "MET_DOUBLE; scalar only)");
  return *maybeType;
}

/// Intensity functions other than the identity would change the values: refused, not dropped.
void checkIntensityFunctions(const Fields& f) {
  for (const char* key : {"elementtointensityfunctionslope", "elementtointensityfunctionoffset"})
    if (const Entry* e = f.find(key)) {
      const std::vector<double> v = f.numbers(*e);
      const double identity = std::string(key).find("slope") != std::string::npos ? 1.0 : 0.0;
      if (v.size() != 1 || v[0] != identity) f.bad(*e, "intensity functions are not supported");
    }
}

/// Where the voxels go: the index-to-world map (columns: the file's axes scaled by their spacing,
/// then Offset), and whether it needs no reordering.
struct Placement {
  glm::dmat4 m{1.0};
  glm::dvec3 offset{0.0};
  bool diagonal = true;  ///< no reordering needed: the voxels may be mapped as they lie
};

Placement placement(const Fields& f, const LoadOptions& options) {
  glm::dvec3 spacing(1.0);
  std::vector<double> s = f.numbers("elementspacing", 3);
  if (s.empty()) s = f.numbers("elementsize", 3);  // the voxels' extent, where no spacing is given
  if (!s.empty()) {
    for (int a = 0; a < 3; ++a) {
      if (!(s[a] > 0.0))
        f.bad(f.find("elementspacing") ? *f.find("elementspacing") : *f.find("elementsize"), "spacings must be > 0");
      spacing[a] = s[a];
    }
  }
  if (f.find("elementsize")) f.numbers("elementsize", 3);  // checked for form even when spacing is given
  if (options.spacing) spacing = *options.spacing;
  Placement p;
  if (const std::vector<double> o = f.numbers("offset", 3); !o.empty()) p.offset = glm::dvec3(o[0], o[1], o[2]);
  glm::dmat3 directions(1.0);
  if (const std::vector<double> t = f.numbers("transformmatrix", 9); !t.empty())
    for (int a = 0; a < 3; ++a) directions[a] = glm::dvec3(t[3 * a], t[3 * a + 1], t[3 * a + 2]);
  if (const Entry* e = f.find("anatomicalorientation"); e && !validOrientation(e->value))
    f.bad(*e, "expected three letters, one of each pair R/L, A/P, S/I (e.g. RAI), or ???");
  for (int a = 0; a < 3; ++a) {
    const double len = glm::length(directions[a]);
    if (!(len > 0.0)) f.bad(*f.find("transformmatrix"), "axis " + std::to_string(a) + " has a zero direction");
    // options.spacing gives the world length of a step; a header's spacing scales its direction.
    p.m[a] = glm::dvec4(directions[a] * (options.spacing ? spacing[a] / len : spacing[a]), 0.0);
  }
  p.m[3] = glm::dvec4(p.offset, 1.0);
  for (int a = 0; a < 3; ++a)
    for (int c = 0; c < 3; ++c) p.diagonal = p.diagonal && (a == c ? p.m[a][c] > 0.0 : p.m[a][c] == 0.0);
  return p;
}

/// Byte order and compression: how the data's bytes are stored.
struct Storage {
  bool bigEndian = false;
  bool compressed = false;
  std::optional<std::uint64_t> compressedSize;
  long long headerSize = 0;
  const Entry* headerSizeEntry = nullptr;
};

Storage storageOf(const Fields& f) {
  Storage st;
  const std::optional<bool> msb = f.flag("binarydatabyteordermsb");
  st.bigEndian = msb.value_or(false);
  st.compressed = f.flag("compresseddata").value_or(false);
  if (const Entry* e = f.find("compresseddatasize")) {
    const long long v = f.integer(*e);
    if (v < 1) f.bad(*e, "expected a byte count of at least 1");
    st.compressedSize = std::uint64_t(v);
  }
  st.headerSizeEntry = f.find("headersize");
  if (st.headerSizeEntry) {
    st.headerSize = f.integer(*st.headerSizeEntry);
    if (st.headerSize < -1)
      f.bad(*st.headerSizeEntry, "expected a byte count, or -1 (the data are the file's last bytes)");
    if (st.headerSize == -1 && st.compressed)
      f.bad(*st.headerSizeEntry, "-1 (the data are the file's last bytes) applies to uncompressed data only");
  }
  return st;
}

/// Where the data are: a data file of their own (opened, checked), or none (the header's file),
/// and the byte they start at.
struct DataSource {
  fs::path path;
  std::optional<InputFile> file;
  std::uint64_t start = 0;
};

/// The data: after the header (LOCAL) or in the named file beside it.
void openData(const InputFile& file, const Header& header, const Fields& f, const Storage& st,
              const LoadOptions& options, DataSource& source) {
  const fs::path& path = file.path();
  const Entry& dataEntry = *f.find("elementdatafile");
  const std::string& dataName = dataEntry.value;
  const bool local = lower(dataName) == "local";
  if (local) {
    if (st.headerSize > 0)
      f.bad(*st.headerSizeEntry, "a HeaderSize applies to a separate data file (ElementDataFile is LOCAL)");
    source.start = header.dataStart;
    return;
  }
  if (dataName.empty()) f.bad(dataEntry, "expected LOCAL or a file name");
  if (lower(dataName).rfind("list", 0) == 0 || dataName.find('%') != std::string::npos)
    f.bad(dataEntry, "data in several files (LIST or a %d pattern) are not supported; one data file or LOCAL only");
  // Nothing but blank lines may follow ElementDataFile in a header of its own.
  const std::uint64_t after = file.size() - header.dataStart;
  if (after > 4096 || file.read(header.dataStart, after).find_first_not_of(" \t\r\n") != std::string::npos)
    throw InputError(quoted(path) + ": text after the ElementDataFile line (it must be the header's last line)");
  source.path = resolveDataFile(path, dataName, options.allowDataOutsideHeaderFolder, "ElementDataFile = ");
  try {
    source.file.emplace(source.path);
  } catch (const InputError& e) {
    throw InputError(quoted(path) + ": data file: " + e.what());
  }
  if (st.headerSize > 0) {
    if (std::uint64_t(st.headerSize) > source.file->size())
      f.bad(*st.headerSizeEntry,
            "skips past the end of the data file (" + std::to_string(source.file->size()) + " bytes)");
    source.start = std::uint64_t(st.headerSize);
  }
}

/// The voxels' bytes of compressed data from start on (shown names their file), checked against
/// CompressedDataSize and deflate's largest ratio, and the memory budget, before inflating.
std::string inflatedBytes(const fs::path& path, const fs::path& shown, const InputFile& data, std::uint64_t start,
                          const Storage& st, std::uint64_t expected, glm::ivec3 dims, ScalarType type,
                          const LoadOptions& options) {
  std::uint64_t available = data.size() - start;
  if (st.compressedSize) {
    if (*st.compressedSize > available)
      throw InputError(quoted(shown) + ": truncated: CompressedDataSize is " + std::to_string(*st.compressedSize) +
                       " bytes, the file holds " + std::to_string(available) + " after the header");
    if (*st.compressedSize < available)
      throw InputError(quoted(shown) + ": size does not match: " + std::to_string(available - *st.compressedSize) +
                       " bytes after the CompressedDataSize " + std::to_string(*st.compressedSize) +
                       " (trailing junk)");
    available = *st.compressedSize;
  }
  if (available == 0) throw InputError(sizeProblem(shown, 0, expected, dims, type, "compressed data hold "));
  if (available < (std::uint64_t(-1) - 64) / kMaxDeflateRatio && expected > kMaxDeflateRatio * available + 64)
    throw InputError(quoted(shown) + ": zlib data of " + std::to_string(available) + " bytes cannot hold the " +
                     std::to_string(expected) + " bytes DimSize and ElementType need (truncated, or wrong sizes)");
  shouldMap(path, options, dims, type, false);  // the memory check, before inflating
  std::string bytes(std::size_t(expected), '\0');
  const std::uint64_t total =
      inflateStream(shown, data, start, start + available, StreamFormat::ZlibOrGzip, 0, bytes.data(), bytes.size());
  if (total != expected)
    throw InputError(sizeProblem(shown, total, expected, dims, type, "compressed data inflate to "));
  return bytes;
}

/// Where uncompressed data of expected bytes start: at start, holding exactly those bytes, or
/// (HeaderSize -1) the file's last bytes.
std::uint64_t rawDataOffset(const fs::path& shown, const InputFile& data, std::uint64_t start, const Storage& st,
                            std::uint64_t expected, glm::ivec3 dims, ScalarType type) {
  const std::uint64_t available = data.size() - start;
  if (st.headerSize == -1) {
    if (available < expected) throw InputError(sizeProblem(shown, available, expected, dims, type, "data hold "));
    return data.size() - expected;
  }
  if (available != expected) throw InputError(sizeProblem(shown, available, expected, dims, type, "data hold "));
  return start;
}

/// volume with a load note naming the unknown keys the header had, where it had any.
Volume withIgnoredKeysNote(Volume volume, const Header& header) {
  if (!header.ignoredUnknown.empty()) {
    std::string note = "MetaImage keys ignored:";
    for (const std::string& k : header.ignoredUnknown) note += " " + k;
    volume = withLoadNote(volume, note);
  }
  return volume;
}

}  // namespace

bool isMetaImageName(const fs::path& path) {
  const std::string ext = lower(path.extension().string());
  return ext == ".mhd" || ext == ".mha";
}

Volume loadMetaImage(const fs::path& path, const LoadOptions& options) {
  const InputFile file(path);
  const Header header = readHeader(file);
  const Fields f(path, header);
  checkImageKind(f);
  const glm::ivec3 dims = checkedDims(f);
  const ScalarType type = checkedType(f);
  const std::uint64_t expected = checkedByteCount(path, dims, type);
  checkIntensityFunctions(f);
  const Placement placed = placement(f, options);
  const Storage storage = storageOf(f);
  DataSource source;
  openData(file, header, f, storage, options, source);
  const InputFile& data = source.file ? *source.file : file;
  const fs::path& shown = source.file ? source.path : path;
  const std::uint64_t start = std::min(source.start, data.size());

  std::string bytes;
  if (storage.compressed) {
    bytes = inflatedBytes(path, shown, data, start, storage, expected, dims, type, options);
  } else {
    const std::uint64_t dataOffset = rawDataOffset(shown, data, start, storage, expected, dims, type);
    const bool hostOrder = scalarTypeSize(type) == 1 || storage.bigEndian != hostIsLittleEndian();
    const bool aligned = dataOffset % scalarTypeSize(type) == 0;
    const glm::dvec3 origin = options.origin.value_or(placed.offset);
    if (shouldMap(path, options, dims, type, hostOrder && placed.diagonal && aligned)) {
      const glm::dmat4& m = placed.m;
      const Volume mapped = mappedVolume(path, source.file ? source.path : path, dataOffset, dims, type,
                                         glm::dvec3(m[0][0], m[1][1], m[2][2]), origin, options);
      return source.file ? withDataFile(mapped, source.path) : mapped;
    }
    bytes = data.read(dataOffset, expected);
  }

  std::vector<float> values = decodeVoxels(path, bytes.data(), dims, type, storage.bigEndian);
  bytes = std::string();
  Volume volume = placedVolume(path, dims, std::move(values), placed.m, "TransformMatrix, ElementSpacing and Offset",
                               options.origin);
  if (source.file) volume = withDataFile(volume, source.path);
  return withIgnoredKeysNote(volume, header);
}

}  // namespace nyqvol::readers
