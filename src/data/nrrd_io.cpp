// NRRD volumes (.nrrd, .nhdr) through Teem's nrrd library (Debian libteem-dev).
//
// Teem parses the header and decodes every encoding it has (raw, ascii, hex, gzip, bzip2). The
// guarantees Teem does not give are kept here, before it reads any data: the header is found
// in bounded chunks after a magic check; a detached header's 'data file' is resolved and checked
// (inside the header's folder unless allowed, a regular file: Teem would open a FIFO and block)
// before Teem sees it, and Teem then reads that very file through its /proc/self/fd name; the
// sizes are checked against the bytes the file has (a tiny file must not make us allocate what a
// header claims); Teem's biff messages become one-line InputErrors naming the file and field.
#include "data/readers.h"
#include "plugins/plugin_api.h"

#include <nyqvol/core/io.h>

#include <teem/biff.h>
#include <teem/nrrd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

namespace nyqvol::readers {

namespace fs = std::filesystem;

namespace {

/// Bytes read at a time while looking for the end of a NRRD header or the lines a 'line skip' skips.
constexpr std::uint64_t kScanChunkBytes = 64 * 1024;

/// The start of a NRRD file up to and including the blank line that ends an attached header, or
/// the whole file where there is none (a detached header). The magic is checked on the first 8
/// bytes before anything else is read, and the header is read in chunks so that finding it does
/// not read a large attached payload; a header longer than kMaxTextFileBytes is refused.
std::string readNrrdHeaderText(const InputFile& file) {
  const fs::path& path = file.path();
  std::string text = file.read(0, std::min<std::uint64_t>(file.size(), 8));
  if (text.size() < 8 || text.compare(0, 7, "NRRD000") != 0 || !std::isdigit((unsigned char)text[7]))
    throw InputError(quoted(path) + ": not a NRRD file (the first line must be the magic NRRD000x)");
  while (text.size() < file.size()) {
    const std::size_t searchFrom = text.size() < 2 ? 0 : text.size() - 2;
    if (text.size() > kMaxTextFileBytes)
      throw InputError(quoted(path) + ": header longer than " + std::to_string(kMaxTextFileBytes) +
                       " bytes (no blank line ends it)");
    text += file.read(text.size(), std::min<std::uint64_t>(kScanChunkBytes, file.size() - text.size()));
    if (text.find("\n\n", searchFrom) != std::string::npos || text.find("\n\r\n", searchFrom) != std::string::npos)
      break;
  }
  return text;
}

/// Where the payload starts once 'line skip' lines are skipped (at most kMaxTextFileBytes of them).
std::uint64_t skipLines(const InputFile& file, std::uint64_t start, long long lines) {
  const fs::path& path = file.path();
  std::uint64_t pos = start;
  for (long long seen = 0; seen < lines;) {
    if (pos >= file.size())
      throw InputError(quoted(path) + ": 'line skip: " + std::to_string(lines) + "' skips past the end");
    if (pos - start > kMaxTextFileBytes)
      throw InputError(quoted(path) + ": 'line skip: " + std::to_string(lines) + "' skips more than " +
                       std::to_string(kMaxTextFileBytes) + " bytes");
    const std::string chunk = file.read(pos, std::min<std::uint64_t>(kScanChunkBytes, file.size() - pos));
    std::size_t used = chunk.size();
    for (std::size_t i = 0; i < chunk.size(); ++i)
      if (chunk[i] == '\n' && ++seen == lines) {
        used = i + 1;
        break;
      }
    pos += used;
  }
  return pos;
}

/// What the reader needs to know of a header's text before Teem parses it.
struct HeaderScan {
  std::size_t end = 0;                  ///< bytes up to and including the blank line (all of the text when none)
  std::size_t lines = 0;                ///< lines in those bytes (what a 'line skip' skips to reach attached data)
  std::optional<std::string> dataFile;  ///< the 'data file' value
  /// The data files of the multi-file forms (a %d pattern or LIST), in order, and their subdim.
  std::vector<std::string> dataFiles;
  std::string subdim;
  bool list = false;
  /// The header for Teem: without 'data file' (opened only once checked) and, with
  /// withoutLineSkip, without 'line skip' (set anew for the data pass).
  std::string teemHeader;
  std::string teemHeaderWithoutLineSkip;
};

std::string trimmed(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t\r");
  return std::string(s.substr(first, last - first + 1));
}

/// Multi-file data at most; each file is opened to be checked.
constexpr std::size_t kMaxDataFiles = 100000;

/// The names of 'data file: <format> <min> <max> <step>': the format holds one %d (with an
/// optional 0 flag and width) and no other conversion (a %s or %n would make printf read
/// or write what is not there), so it is expanded here, not by printf.
std::vector<std::string> expandPattern(const fs::path& path, const std::string& value,
                                       const std::vector<std::string>& w) {
  const std::string& format = w[0];
  auto bad = [&](const std::string& why) {
    return InputError(quoted(path) + ": bad 'data file: " + value + "' (" + why + ")");
  };
  std::string prefix, suffix;
  bool zero = false, found = false;
  int width = 0;
  for (std::size_t i = 0; i < format.size(); ++i) {
    if (format[i] != '%') {
      (found ? suffix : prefix) += format[i];
      continue;
    }
    if (i + 1 < format.size() && format[i + 1] == '%') {
      (found ? suffix : prefix) += '%';
      ++i;
      continue;
    }
    if (found) throw bad("more than one % conversion");
    std::size_t j = i + 1;
    if (j < format.size() && format[j] == '0') zero = true, ++j;
    while (j < format.size() && std::isdigit((unsigned char)format[j]) && width < 100)
      width = width * 10 + (format[j++] - '0');
    if (j >= format.size() || format[j] != 'd') throw bad("the format's only conversion must be %d, %0Nd or %Nd");
    found = true;
    i = j;
  }
  if (!found) throw bad("expected a file name, <format> <min> <max> <step> [<subdim>], or LIST [<subdim>]");
  long long n[3];
  for (int k = 0; k < 3; ++k) {
    char* end = nullptr;
    errno = 0;
    n[k] = std::strtoll(w[std::size_t(k) + 1].c_str(), &end, 10);
    if (*end || errno) throw bad("<min> <max> <step> must be whole numbers");
  }
  if (n[2] == 0 || (n[2] > 0) != (n[1] >= n[0])) throw bad("the step must lead from <min> to <max>");
  std::vector<std::string> names;
  for (long long i = n[0]; n[2] > 0 ? i <= n[1] : i >= n[1]; i += n[2]) {
    if (names.size() >= kMaxDataFiles) throw bad("more than " + std::to_string(kMaxDataFiles) + " data files");
    std::string digits = std::to_string(i < 0 ? -i : i);
    const std::size_t sign = i < 0 ? 1 : 0;
    if (digits.size() + sign < std::size_t(width)) {
      const std::string pad(std::size_t(width) - digits.size() - sign, zero ? '0' : ' ');
      digits = zero ? (sign ? "-" : "") + pad + digits : pad + (sign ? "-" : "") + digits;
    } else if (sign) {
      digits = "-" + digits;
    }
    names.push_back(prefix + digits + suffix);
  }
  return names;
}

/// The header field a line sets ("data file", "sizes", ...), lower case; empty for comments (#),
/// key/value pairs (:=) and lines without a colon.
std::string fieldOf(const std::string& content) {
  if (content[0] == '#' || content.find(":=") != std::string::npos) return {};
  const auto colon = content.find(':');
  if (colon == std::string::npos) return {};
  return lower(trimmed(std::string_view(content).substr(0, colon)));
}

/// Records a 'data file' field in scan: one file name, a %d pattern's files, or the start of a
/// LIST (its files are the header's following lines).
void scanDataFileField(const fs::path& path, const std::string& content, HeaderScan& scan) {
  const std::string value = trimmed(std::string_view(content).substr(content.find(':') + 1));
  if (value.empty()) throw InputError(quoted(path) + ": bad 'data file' field '' (expected a file name)");
  std::istringstream words(value);
  std::vector<std::string> w;
  for (std::string word; words >> word;) w.push_back(word);
  if (w[0] == "LIST") {
    // LIST [subdim]: every following line of the header names one data file.
    if (w.size() > 2) throw InputError(quoted(path) + ": bad 'data file: " + value + "' (expected LIST [<subdim>])");
    scan.subdim = w.size() == 2 ? w[1] : "";
    scan.list = true;
    return;
  }
  if (w.size() >= 4 && w.size() <= 5) {
    scan.dataFiles = expandPattern(path, value, w);
    scan.subdim = w.size() == 5 ? w[4] : "";
    return;
  }
  if (w.size() != 1)
    throw InputError(quoted(path) + ": bad 'data file: " + value +
                     "' (expected a file name, <format> <min> <max> <step> [<subdim>], or LIST [<subdim>])");
  scan.dataFile = value;
}

/// Splits the header into lines and finds the fields the reader must handle itself. Fields are
/// "name: value"; comments (#) and key/value pairs (:=) are passed on untouched.
HeaderScan scanHeader(const fs::path& path, const std::string& text) {
  HeaderScan scan;
  std::size_t pos = 0;
  bool first = true;
  bool sawSpace = false, sawSpaceField = false;
  std::string rest, restWithoutLineSkip, magic;
  while (pos < text.size()) {
    auto end = text.find('\n', pos);
    const bool lastLine = end == std::string::npos;
    if (lastLine) end = text.size();
    const std::string line = text.substr(pos, end - pos);
    pos = lastLine ? text.size() : end + 1;
    ++scan.lines;
    const std::string content = trimmed(line);
    if (first) {
      first = false;
      magic = line + "\n";
      continue;
    }
    if (line.empty() || line == "\r") break;  // the blank line that ends an attached header
    const std::string field = fieldOf(content);
    if (field == "data file" || field == "datafile") {
      scanDataFileField(path, content, scan);
      continue;
    }
    if (scan.list) {  // a data file of the LIST
      scan.dataFiles.push_back(content);
      continue;
    }
    if (field == "space" || field == "space dimension") sawSpaceField = true;
    if (field == "space directions" || field == "space origin") sawSpace = true;
    rest += line + "\n";
    if (field != "line skip" && field != "lineskip") restWithoutLineSkip += line + "\n";
  }
  scan.end = std::min(pos, text.size());
  // Teem wants 'space' or 'space dimension' before 'space directions' and 'space origin'; nyqvol
  // has always taken them without (a 3D world space is the only one it loads), so it says so.
  const std::string space = sawSpace && !sawSpaceField ? "space dimension: 3\n" : "";
  scan.teemHeader = magic + space + rest;
  scan.teemHeaderWithoutLineSkip = magic + space + restWithoutLineSkip;
  return scan;
}

struct TeemNrrd {
  Nrrd* nrrd = nrrdNew();
  ~TeemNrrd() { nrrdNuke(nrrd); }
};
struct TeemIo {
  NrrdIoState* nio = nrrdIoStateNew();
  ~TeemIo() { nrrdIoStateNix(nio); }
};

/// Teem's accumulated biff message ("[nrrd] fn: text" lines), taken and cleared.
std::string takeBiff() {
  char* e = biffGetDone(NRRD);
  std::string s = e ? e : "";
  std::free(e);
  return s;
}

/// One line from a biff message: the innermost explanation, and the header field it concerns
/// where Teem says so ("trouble parsing sizes info", "_nrrdFieldCheck_kinds", ...).
struct TeemProblem {
  std::string field;
  std::string detail;
  bool parsing = false;  ///< Teem stopped inside the header (else a check after reading it failed)
};

TeemProblem teemProblem(const std::string& biff) {
  TeemProblem p;
  std::istringstream in(biff);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("[nrrd] ", 0) == 0) line.erase(0, 7);
    const auto colon = line.find(": ");
    const std::string fn = colon == std::string::npos ? std::string() : line.substr(0, colon);
    const std::string text = colon == std::string::npos ? line : line.substr(colon + 2);
    if (p.field.empty()) {
      for (const char* prefix : {"_nrrdReadNrrdParse_", "_nrrdFieldCheck_"})
        if (fn.rfind(prefix, 0) == 0) p.field = fn.substr(std::string(prefix).size());
      const auto parsing = text.find("trouble parsing ");
      const auto info = text.find(" info");
      if (parsing != std::string::npos && info != std::string::npos && info > parsing + 16) {
        p.field = text.substr(parsing + 16, info - parsing - 16);
        p.parsing = true;
      }
      if (text.rfind("already set field ", 0) == 0) p.field = text.substr(18);
      std::replace(p.field.begin(), p.field.end(), '_', ' ');
    }
    // Teem stopped inside the header: the fields after this line were never read.
    if (text.find("trouble parsing") != std::string::npos || text.rfind("already set field ", 0) == 0 ||
        text.find("trouble getting line") != std::string::npos)
      p.parsing = true;
    if (!trimmed(text).empty()) p.detail = trimmed(text);
  }
  if (p.detail.find("require endian info") != std::string::npos) p.field = "endian";
  return p;
}

std::optional<ScalarType> scalarTypeOf(int teemType) {
  switch (teemType) {
    case nrrdTypeChar: return ScalarType::Int8;
    case nrrdTypeUChar: return ScalarType::UInt8;
    case nrrdTypeShort: return ScalarType::Int16;
    case nrrdTypeUShort: return ScalarType::UInt16;
    case nrrdTypeInt: return ScalarType::Int32;
    case nrrdTypeUInt: return ScalarType::UInt32;
    case nrrdTypeFloat: return ScalarType::Float32;
    case nrrdTypeDouble: return ScalarType::Float64;
    default: return std::nullopt;
  }
}

/// The checks whose answer does not depend on how Teem phrases a problem: required fields, the
/// type, the dimension. Applied after a failed parse too (Teem's state then holds what it read).
void checkFields(const fs::path& path, const Nrrd& n, const NrrdIoState& nio) {
  for (const auto& [field, name] : {std::pair{nrrdField_type, "type"},
                                    {nrrdField_dimension, "dimension"},
                                    {nrrdField_sizes, "sizes"},
                                    {nrrdField_encoding, "encoding"}})
    if (!nio.seen[field]) throw InputError(quoted(path) + ": missing required field '" + name + "'");
  if (n.type != nrrdTypeUnknown && !scalarTypeOf(n.type))
    throw InputError(quoted(path) + ": bad 'type' field '" + airEnumStr(nrrdType, n.type) +
                     "' (expected one of uchar, signed char, short, ushort, int, uint, float, double or their "
                     "uint8/int16/... spellings; 64-bit integers and 'block' are not supported)");
  if (n.dim != 0 && n.dim != 3)
    throw InputError(quoted(path) + ": bad 'dimension' field '" + std::to_string(n.dim) +
                     "' (expected 3: nyqvol loads scalar 3D volumes)");
}

InputError teemError(const fs::path& path, const Nrrd& n, const NrrdIoState& nio, const std::string& stage,
                     const std::string& biff) {
  const TeemProblem p = teemProblem(biff);
  // A field Teem could not parse is not "seen": name the field rather than call it missing.
  if (!p.parsing) checkFields(path, n, nio);
  if (p.field == "sizes" && p.detail.find("too large") != std::string::npos)
    return InputError(quoted(path) + ": bad 'sizes' field: the voxels need more than 2^64 bytes (" + p.detail + ")");
  if (p.field == "endian") return InputError(quoted(path) + ": missing required field 'endian' (" + p.detail + ")");
  if (!p.field.empty()) return InputError(quoted(path) + ": bad '" + p.field + "' field (" + p.detail + ")");
  return InputError(quoted(path) + ": " + stage + " (" + (p.detail.empty() ? "Teem gave no reason" : p.detail) + ")");
}

/// Encodings nyqvol reads through Teem (a "zrl" or other run-length scheme would let a tiny
/// file claim any size).
bool allowedEncoding(const NrrdEncoding* e) {
  return e == nrrdEncodingRaw || e == nrrdEncodingAscii || e == nrrdEncodingHex || e == nrrdEncodingGzip ||
         e == nrrdEncodingBzip2;
}

/// Deflate expands at most 1032:1 (a 258-byte match coded in 2 bits at best).
constexpr std::uint64_t kMaxDeflateRatio = 1032;
/// bzip2's run-length stages let a block of a few dozen bytes stand for up to 46 MB (900 kB of
/// runs of 255, each coded in 5 bytes): far below this ratio, which only stops absurd claims.
constexpr std::uint64_t kMaxBzip2Ratio = std::uint64_t(1) << 21;

/// The payload of `bytes` at hand must be able to hold `expected` bytes in this encoding; checked
/// before Teem allocates what the header claims.
void checkPayloadSize(const fs::path& path, const NrrdEncoding* e, std::uint64_t remaining, std::uint64_t expected,
                      long long byteSkip, glm::ivec3 dims, ScalarType type) {
  const std::uint64_t count = std::uint64_t(dims.x) * std::uint64_t(dims.y) * std::uint64_t(dims.z);
  if (e == nrrdEncodingRaw) {
    if (byteSkip == -1) {
      // -1: the data are the last bytes of the file, whatever precedes them.
      if (remaining < expected) throw InputError(sizeProblem(path, remaining, expected, dims, type, "data holds "));
      return;
    }
    const std::uint64_t skip = std::uint64_t(byteSkip);
    if (remaining < skip)
      throw InputError(quoted(path) + ": 'byte skip: " + std::to_string(byteSkip) + "' skips past the end");
    if (remaining - skip != expected)
      throw InputError(sizeProblem(path, remaining - skip, expected, dims, type, "data holds "));
    return;
  }
  if (byteSkip == -1) throw InputError(quoted(path) + ": 'byte skip: -1' is only allowed with raw encoding");
  const std::uint64_t skip = std::uint64_t(byteSkip);
  if (skip > std::numeric_limits<std::uint64_t>::max() - expected)
    throw InputError(quoted(path) + ": 'byte skip: " + std::to_string(byteSkip) + "' is too large");
  const std::uint64_t wanted = expected + skip;
  if (e == nrrdEncodingGzip || e == nrrdEncodingBzip2) {
    const std::uint64_t ratio = e == nrrdEncodingGzip ? kMaxDeflateRatio : kMaxBzip2Ratio;
    const bool beyondAnyClaim = remaining > (std::numeric_limits<std::uint64_t>::max() - 64) / ratio;
    if (!beyondAnyClaim && wanted > ratio * remaining + 64)
      throw InputError(quoted(path) + ": " + e->name + " data of " + std::to_string(remaining) +
                       " bytes cannot hold the " + std::to_string(wanted) +
                       " bytes the header's sizes and type need (truncated, or wrong sizes)");
    if (e == nrrdEncodingGzip) {
      // Deflate grows incompressible data by a few bytes per 16 KiB block; 1/64 plus 64 KiB is far
      // beyond any encoder's overhead, so a payload larger than that is not this header's data.
      const std::uint64_t cap =
          wanted + std::min(wanted / 64 + 65536, std::numeric_limits<std::uint64_t>::max() - wanted);
      if (remaining > cap)
        throw InputError(quoted(path) + ": gzip data of " + std::to_string(remaining) + " bytes is far more than a " +
                         "stream of the " + std::to_string(wanted) +
                         " bytes the header's sizes and type need (check sizes and type)");
    }
    return;
  }
  // Text encodings: hex spends 2 characters a byte; ascii at least one digit and a separator a value.
  const std::uint64_t least = e == nrrdEncodingHex ? 2 * expected : 2 * count - 1;
  if (remaining < least)
    throw InputError(quoted(path) + ": truncated: " + e->name + " data of " + std::to_string(remaining) +
                     " bytes cannot hold the " + std::to_string(count) + " values of " + dimsText(dims) + " " +
                     std::string(toString(type)));
}

/// The 'data file' fields as the header gives them: a LIST names at least one file, and a
/// detached header names its data.
void checkDataFileFields(const fs::path& path, const HeaderScan& scan) {
  const bool detachedHeader = lower(path.extension().string()) == ".nhdr";
  if (scan.list && scan.dataFiles.empty())
    throw InputError(quoted(path) + ": 'data file: LIST' names no files (they follow it, one a line)");
  if (detachedHeader && !scan.dataFile && scan.dataFiles.empty())
    throw InputError(quoted(path) + ": detached header without a 'data file' field");
}

/// What pass 1 read and checked, for the data passes: the header as Teem read it, the encoding,
/// sizes, type and byte count of the voxels, and their placement.
struct CheckedHeader {
  CheckedHeader(const Nrrd& n, const NrrdIoState& nio) : nrrd(n), io(nio) {}
  const Nrrd& nrrd;
  const NrrdIoState& io;
  const NrrdEncoding* encoding = nullptr;
  glm::ivec3 dims{0};
  ScalarType type = ScalarType::UInt8;
  std::uint64_t expected = 0;  ///< the voxels' bytes
  AxisPlacement placement;
};

glm::ivec3 checkedDims(const fs::path& path, const Nrrd& h) {
  glm::ivec3 dims;
  for (int a = 0; a < 3; ++a) {
    if (h.axis[a].size < 1 || h.axis[a].size > std::size_t(std::numeric_limits<int>::max()))
      throw InputError(quoted(path) + ": bad 'sizes' field (axis " + std::to_string(a) + " has " +
                       std::to_string(h.axis[a].size) + " voxels; allowed 1 to 2147483647)");
    dims[a] = int(h.axis[a].size);
  }
  return dims;
}

/// Teem's spatial kinds, and none/??? (no kind given); any other kind (RGB-color, vector, list,
/// time, ...) says an axis holds components or samples that are not a spatial axis. Spacings, where
/// given, are finite and positive.
void checkAxes(const fs::path& path, const Nrrd& h, const NrrdIoState& hio) {
  for (int a = 0; a < 3; ++a) {
    const int k = h.axis[a].kind;
    if (k != nrrdKindUnknown && k != nrrdKindDomain && k != nrrdKindSpace)
      throw InputError(quoted(path) + ": 'kinds' field: axis " + std::to_string(a) + " is '" + airEnumStr(nrrdKind, k) +
                       "', not a spatial axis (allowed: domain, space, none; nyqvol loads scalar 3D volumes)");
  }
  if (hio.seen[nrrdField_spacings])
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite(h.axis[a].spacing) || !(h.axis[a].spacing > 0.0))
        throw InputError(quoted(path) + ": bad 'spacings' field (axis " + std::to_string(a) + " has " +
                         numberText(h.axis[a].spacing) + "; expected 3 finite numbers > 0)");
}

/// Placement: space directions (mirrored where negative) or spacings; the origin is the file's
/// first voxel.
AxisPlacement placement(const fs::path& path, const Nrrd& h, const NrrdIoState& hio, glm::ivec3 dims,
                        const LoadOptions& options) {
  glm::dvec3 spacing(1.0);
  glm::bvec3 mirrored(false);
  glm::dvec3 firstVoxel(0.0);
  // nyqvol's world is right-handed. A left-handed space's coordinates are made right-handed by
  // negating one of them: 3D-left-handed negates the third (z), left-anterior-superior (LAS) the
  // first (L becomes R: the numbers become RAS). The directions and the origin are negated alike,
  // so the volume is the mirror image of the same numbers read in a right-handed space: an axis
  // whose direction turns negative is mirrored, as any negative direction is.
  int flipped = -1;
  if (h.space == nrrdSpace3DLeftHanded) flipped = 2;
  if (h.space == nrrdSpaceLeftAnteriorSuperior) flipped = 0;
  if (h.spaceDim > 0) {
    if (h.spaceDim != 3)
      throw InputError(quoted(path) + ": a " + std::to_string(h.spaceDim) +
                       "-dimensional world space ('space' / 'space dimension'); nyqvol places volumes in 3D");
    if (hio.seen[nrrdField_space_directions]) {
      glm::dmat4 m(1.0);
      for (int a = 0; a < 3; ++a)
        for (int c = 0; c < 3; ++c) m[a][c] = h.axis[a].spaceDirection[c] * (c == flipped ? -1.0 : 1.0);
      const AxisPlacement p = axisPlacement(path, m, dims, "'space directions'");
      spacing = p.spacing;
      mirrored = p.mirrored;
    }
    for (int c = 0; c < 3; ++c)
      if (std::isfinite(h.spaceOrigin[c])) firstVoxel[c] = h.spaceOrigin[c] * (c == flipped ? -1.0 : 1.0);
  }
  if (!hio.seen[nrrdField_space_directions] && hio.seen[nrrdField_spacings])
    for (int a = 0; a < 3; ++a) spacing[a] = h.axis[a].spacing;
  if (options.spacing) spacing = *options.spacing;
  glm::dvec3 origin = options.origin ? *options.origin : firstVoxel;
  for (int a = 0; a < 3; ++a)
    if (mirrored[a]) origin[a] -= double(dims[a] - 1) * spacing[a];
  AxisPlacement placed;
  placed.spacing = spacing;
  placed.origin = origin;
  placed.mirrored = mirrored;
  return placed;
}

/// Checks what pass 1 read, in this order: the encoding, the sizes, the byte count, the kinds and
/// spacings, the placement.
CheckedHeader checkedHeader(const fs::path& path, const Nrrd& h, const NrrdIoState& hio, const LoadOptions& options) {
  CheckedHeader checked(h, hio);
  checked.encoding = hio.encoding;
  if (!allowedEncoding(checked.encoding) || !checked.encoding->available())
    throw InputError(quoted(path) + ": unsupported encoding '" + checked.encoding->name +
                     "' (allowed: raw, ascii, hex, gzip, bzip2)");
  checked.dims = checkedDims(path, h);
  checked.type = *scalarTypeOf(h.type);
  checked.expected = checkedByteCount(path, checked.dims, checked.type);
  checkAxes(path, h, hio);
  checked.placement = placement(path, h, hio, checked.dims, options);
  return checked;
}

/// The voxels Teem read, checked to be what the header describes and finite, the mirrored axes
/// reversed.
std::vector<float> teemVoxels(const fs::path& path, const Nrrd& loaded, const CheckedHeader& header) {
  const glm::ivec3 dims = header.dims;
  if (!loaded.data || nrrdElementNumber(&loaded) != std::size_t(header.expected / scalarTypeSize(header.type)) ||
      loaded.type != header.nrrd.type)
    throw InputError(quoted(path) + ": Teem read something else than the header describes");
  // Teem has put the bytes in this machine's order.
  std::vector<float> values =
      decodeVoxels(path, static_cast<const char*>(loaded.data), dims, header.type, !hostIsLittleEndian());
  requireFinite(values, dims, path);  // before mirroring, so the voxel named is the file's
  for (int a = 0; a < 3; ++a)
    if (header.placement.mirrored[a]) mirrorAxis(values, dims, a);
  return values;
}

/// The data files of a multi-file header, resolved and checked as a single data file is (inside
/// the header's folder, a regular file, raw data of its share of the bytes): every file there,
/// before any size is judged. Absolute paths.
std::vector<fs::path> checkedDataFiles(const fs::path& path, const HeaderScan& scan, const CheckedHeader& header,
                                       const LoadOptions& options) {
  const NrrdEncoding* encoding = header.encoding;
  const std::size_t n = scan.dataFiles.size();
  if (encoding == nrrdEncodingRaw && header.expected % n != 0)
    throw InputError(quoted(path) + ": " + std::to_string(n) + " data files cannot share the " +
                     std::to_string(header.expected) + " bytes of " + dimsText(header.dims) + " " +
                     std::string(toString(header.type)) + " evenly");
  std::vector<fs::path> parts;
  for (const std::string& name : scan.dataFiles) {  // every file there, before any size is judged
    const fs::path part = resolveDataFile(path, name, options.allowDataOutsideHeaderFolder, "data file: ");
    try {
      const InputFile in(part);
    } catch (const InputError& e) {
      throw InputError(quoted(path) + ": data file: " + e.what());
    }
    parts.push_back(fs::absolute(part));
  }
  for (const fs::path& part : parts) {
    try {
      const InputFile in(part);
      if (encoding == nrrdEncodingRaw) {
        const std::uint64_t at = skipLines(in, 0, (long long)header.io.lineSkip);
        checkPayloadSize(part, encoding, in.size() - at, header.expected / n, header.io.byteSkip, header.dims,
                         header.type);
      }
    } catch (const InputError& e) {
      throw InputError(quoted(path) + ": data file: " + e.what());
    }
  }
  return parts;
}

/// Multi-file data (a %d pattern or LIST): each file is resolved and checked as a single data
/// file is (inside the header's folder, a regular file, raw data of its share of the bytes),
/// then Teem reads them by their resolved names; they are never mapped (a mapped volume reads
/// one file) and every one is reported as an input of the load.
Volume loadDataFiles(const fs::path& path, const HeaderScan& scan, const CheckedHeader& header,
                     const LoadOptions& options) {
  const std::vector<fs::path> parts = checkedDataFiles(path, scan, header, options);
  std::string list = "data file: LIST" + (scan.subdim.empty() ? std::string() : " " + scan.subdim) + "\n";
  for (const fs::path& part : parts) list += part.string() + "\n";
  shouldMap(path, options, header.dims, header.type, false);  // the memory check
  const std::string dataHeader =
      scan.teemHeaderWithoutLineSkip + "line skip: " + std::to_string(header.io.lineSkip) + "\n" + list;
  TeemNrrd loaded;
  TeemIo loadIo;
  if (nrrdStringRead(loaded.nrrd, dataHeader.c_str(), loadIo.nio))
    throw teemError(path, *loaded.nrrd, *loadIo.nio, "cannot read the data files", takeBiff());
  std::vector<float> values = teemVoxels(path, *loaded.nrrd, header);
  const AxisPlacement& placed = header.placement;
  return withOtherInputFiles(denseFromFile(path, header.dims, std::move(values), placed.spacing, placed.origin), parts);
}

/// A compressed payload from start on must be a whole stream of exactly the bytes the header
/// needs; checked before Teem reads it.
void checkCompressedStream(const fs::path& path, const InputFile& data, std::uint64_t start,
                           const CheckedHeader& header) {
  const NrrdEncoding* encoding = header.encoding;
  // zlib reads data that is not gzip as they are, so Teem would take garbage for a short stream.
  if (encoding == nrrdEncodingGzip || encoding == nrrdEncodingBzip2) {
    const bool gzip = encoding == nrrdEncodingGzip;
    const std::string magic = data.read(start, std::min<std::uint64_t>(data.size() - start, gzip ? 2 : 3));
    if (magic != (gzip ? std::string("\x1f\x8b") : std::string("BZh")))
      throw InputError(quoted(path) + ": " + encoding->name + " data is corrupt (it does not start with the " +
                       encoding->name + " magic bytes)");
  }
  // Teem's gzip reader takes a stream without its ISIZE (or with it, but cut before) for a whole
  // one: the stream is inflated once here to its end, trailer and checksum checked, and must hold
  // exactly the bytes the header's sizes, type and byte skip need.
  if (encoding == nrrdEncodingGzip) {
    std::uint64_t total = 0;
    try {
      total = inflateStream(path, data, start, data.size(), StreamFormat::Gzip, 0, nullptr, 0);
    } catch (const InputError& e) {
      // Said as the reader always has ("gzip stream cut short"), with inflateStream()'s reason.
      const std::string what = e.what(), prefix = quoted(path) + ": ";
      if (what.rfind(prefix + "truncated", 0) != 0) throw;
      throw InputError(prefix + "gzip stream cut short: " + what.substr(prefix.size()));
    }
    const std::uint64_t wanted = header.expected + std::uint64_t(header.io.byteSkip);
    if (total != wanted)
      throw InputError(sizeProblem(path, total, wanted, header.dims, header.type, "the gzip stream inflates to "));
  }
}

/// Why Teem's data pass failed (called right after it did): a compressed stream cut short is said
/// so with its byte counts, else Teem's own reason.
InputError dataReadError(const fs::path& path, const TeemNrrd& loaded, const TeemIo& loadIo,
                         const NrrdEncoding* encoding) {
  const std::string biff = takeBiff();
  const auto cut = biff.find("expected ");
  const auto received = biff.find(" bytes but received ");
  if (encoding->isCompression && cut != std::string::npos && received != std::string::npos && received > cut) {
    const std::string wantedBytes = biff.substr(cut + 9, received - cut - 9);
    const std::string gotBytes =
        biff.substr(received + 20, biff.find_first_not_of("0123456789", received + 20) - received - 20);
    return InputError(quoted(path) + ": " + encoding->name + " stream cut short: it holds " + gotBytes +
                      " bytes, expected " + wantedBytes + " (truncated, or wrong sizes)");
  }
  return teemError(path, *loaded.nrrd, *loadIo.nio, std::string("cannot read the ") + encoding->name + " data", biff);
}

/// The data: a detached header's file, checked before anyone opens it; else this file after its
/// header. Sizes are checked before Teem allocates.
Volume loadDataFile(const fs::path& path, const InputFile& file, const HeaderScan& scan, const CheckedHeader& header,
                    const LoadOptions& options) {
  const NrrdIoState& hio = header.io;
  const NrrdEncoding* encoding = header.encoding;
  const glm::ivec3 dims = header.dims;
  const ScalarType type = header.type;
  const AxisPlacement& placed = header.placement;
  fs::path dataPath;
  std::optional<InputFile> dataFile;
  std::uint64_t lineSkip = hio.lineSkip;
  std::uint64_t offset = 0;
  if (scan.dataFile) {
    dataPath = resolveDataFile(path, *scan.dataFile, options.allowDataOutsideHeaderFolder, "data file: ");
    try {
      dataFile.emplace(dataPath);
    } catch (const InputError& e) {
      throw InputError(quoted(path) + ": data file: " + e.what());
    }
  } else {
    offset = scan.end;
    lineSkip += scan.lines;
  }
  const InputFile& data = dataFile ? *dataFile : file;
  const std::uint64_t start = skipLines(data, std::min(offset, data.size()), (long long)hio.lineSkip);
  checkPayloadSize(path, encoding, data.size() - start, header.expected, hio.byteSkip, dims, type);
  checkCompressedStream(path, data, start, header);

  // Uncompressed voxels in this machine's order on unmirrored axes can be read where they lie.
  const bool hostOrder = scalarTypeSize(type) == 1 || hio.endian == airMyEndian();
  // ... and where they lie aligned for their type (an attached header's length is arbitrary).
  const std::uint64_t dataOffset =
      hio.byteSkip >= 0 ? start + std::uint64_t(hio.byteSkip) : data.size() - header.expected;
  const bool aligned = dataOffset % scalarTypeSize(type) == 0;
  const bool mappable = encoding == nrrdEncodingRaw && hostOrder && !glm::any(placed.mirrored) && aligned;
  if (shouldMap(path, options, dims, type, mappable))
    return mappedVolume(path, dataFile ? dataPath : path, dataOffset, dims, type, placed.spacing, placed.origin,
                        options);

  // Pass 2: Teem reads the data from the checked file (its /proc/self/fd name), skipping the
  // header's lines when the data are attached.
  const std::string dataHeader = scan.teemHeaderWithoutLineSkip + "line skip: " + std::to_string(lineSkip) +
                                 "\ndata file: " + data.pinnedPath().string() + "\n";
  TeemNrrd loaded;
  TeemIo loadIo;
  if (nrrdStringRead(loaded.nrrd, dataHeader.c_str(), loadIo.nio)) throw dataReadError(path, loaded, loadIo, encoding);
  std::vector<float> values = teemVoxels(path, *loaded.nrrd, header);
  const Volume volume = denseFromFile(path, dims, std::move(values), placed.spacing, placed.origin);
  return dataPath.empty() ? volume : withDataFile(volume, dataPath);
}

Volume readNrrd(const fs::path& path, const LoadOptions& options) {
  const InputFile file(path);
  const std::string text = readNrrdHeaderText(file);
  const HeaderScan scan = scanHeader(path, text);
  checkDataFileFields(path, scan);

  // Pass 1: the header alone (no data file, skipData), so that nothing is opened or allocated yet.
  TeemNrrd header;
  TeemIo headerIo;
  headerIo.nio->skipData = AIR_TRUE;
  if (nrrdStringRead(header.nrrd, scan.teemHeader.c_str(), headerIo.nio))
    throw teemError(path, *header.nrrd, *headerIo.nio, "bad header", takeBiff());
  checkFields(path, *header.nrrd, *headerIo.nio);
  const CheckedHeader checked = checkedHeader(path, *header.nrrd, *headerIo.nio, options);
  if (!scan.dataFiles.empty()) return loadDataFiles(path, scan, checked, options);
  return loadDataFile(path, file, scan, checked, options);
}

}  // namespace

}  // namespace nyqvol::readers

const nyqvol::plugins::VolumeReaderFunctions* nyqvolNrrdPlugin() {
  static const nyqvol::plugins::VolumeReaderFunctions functions{nyqvol::plugins::kPluginAbi,
                                                                &nyqvol::readers::readNrrd};
  return &functions;
}
