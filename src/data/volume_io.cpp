#include "data/dicom_io.h"

#include <nyqvol/core/io.h>
#include <nyqvol/data/vdb_grid.h>

#include <openvdb/io/File.h>
#include <openvdb/io/GridDescriptor.h>
#include <openvdb/io/io.h>
#include <openvdb/tools/Dense.h>

#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>

namespace nyqvol {

namespace fs = std::filesystem;

namespace {

std::string quoted(const fs::path& p) { return "'" + p.string() + "'"; }

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return s;
}

std::string trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t\r\n");
  return std::string(s.substr(first, last - first + 1));
}

std::vector<std::string> splitWords(std::string_view s) {
  std::vector<std::string> words;
  std::istringstream in{std::string(s)};
  for (std::string w; in >> w;) words.push_back(w);
  return words;
}

std::string dimsText(glm::ivec3 d) {
  return std::to_string(d.x) + "x" + std::to_string(d.y) + "x" + std::to_string(d.z);
}

std::uint64_t voxelCount(glm::ivec3 d) { return std::uint64_t(d.x) * std::uint64_t(d.y) * std::uint64_t(d.z); }

/// Bytes that dims voxels of type occupy. A name or header may claim dims whose product wraps
/// around 64 bits (2097152x2097152x4194304 is 2^64 voxels: "0 bytes"), which would let an empty file
/// pass the size check: such claims are refused here.
std::uint64_t checkedByteCount(const fs::path& path, glm::ivec3 d, ScalarType type) {
  std::uint64_t n = 0;
  if (__builtin_mul_overflow(std::uint64_t(d.x), std::uint64_t(d.y), &n) ||
      __builtin_mul_overflow(n, std::uint64_t(d.z), &n) ||
      __builtin_mul_overflow(n, std::uint64_t(scalarTypeSize(type)), &n))
    throw InputError("'" + path.string() + "': dims " + dimsText(d) + " of " + std::string(toString(type)) +
                     " need more than 2^64 bytes");
  return n;
}

bool hostIsLittleEndian() {
  const std::uint16_t probe = 1;
  unsigned char first;
  std::memcpy(&first, &probe, 1);
  return first == 1;
}

std::string numberText(double v) {
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, res.ptr);
}

template <typename T>
bool parseNumber(std::string_view s, T& out) {
  s = std::string_view(s.data(), s.size());
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto res = std::from_chars(s.data(), s.data() + s.size(), out);
  return res.ec == std::errc() && res.ptr == s.data() + s.size();
}

std::string voxelText(std::size_t n, glm::ivec3 dims) {
  const std::size_t plane = std::size_t(dims.x) * std::size_t(dims.y);
  return "(" + std::to_string(n % dims.x) + "," + std::to_string(n / dims.x % dims.y) + "," +
         std::to_string(n / plane) + ")";
}

/// Converts the voxels of a file type to float; files are little endian unless bigEndian. A
/// finite float64 value beyond the float range would become inf (and pass for a value the file
/// does not hold): refused naming the voxel, as requireFinite() refuses NaN and inf.
std::vector<float> decodeVoxels(const fs::path& path, const char* bytes, glm::ivec3 dims, ScalarType type,
                                bool bigEndian) {
  const std::size_t count = std::size_t(voxelCount(dims));
  const std::size_t size = scalarTypeSize(type);
  const bool swap = size > 1 && (bigEndian == hostIsLittleEndian());
  std::vector<float> out(count);
  auto convert = [&](auto tag) {
    using T = decltype(tag);
    if (std::is_same_v<T, float> && !swap) {
      std::memcpy(out.data(), bytes, count * sizeof(float));
      return;
    }
    for (std::size_t n = 0; n < count; ++n) {
      unsigned char raw[sizeof(T)];
      std::memcpy(raw, bytes + n * sizeof(T), sizeof(T));
      if (swap) std::reverse(raw, raw + sizeof(T));
      T v;
      std::memcpy(&v, raw, sizeof(T));
      out[n] = float(v);
      if constexpr (std::is_same_v<T, double>) {
        if (std::isfinite(v) && !std::isfinite(out[n]))
          throw InputError("'" + path.string() + "': voxel " + voxelText(n, dims) + " is " + numberText(v) +
                           ", beyond the float range (volumes hold 32-bit floats, at most " +
                           numberText(double(std::numeric_limits<float>::max())) + " in magnitude)");
      }
    }
  };
  switch (type) {
    case ScalarType::UInt8: convert(std::uint8_t{}); break;
    case ScalarType::Int8: convert(std::int8_t{}); break;
    case ScalarType::UInt16: convert(std::uint16_t{}); break;
    case ScalarType::Int16: convert(std::int16_t{}); break;
    case ScalarType::UInt32: convert(std::uint32_t{}); break;
    case ScalarType::Int32: convert(std::int32_t{}); break;
    case ScalarType::Float32: convert(float{}); break;
    case ScalarType::Float64: convert(double{}); break;
  }
  return out;
}

/// InputError naming the first voxel that is not finite (makeDenseVolume would name it too, but
/// as a parameter error without the file).
void requireFinite(const std::vector<float>& values, glm::ivec3 dims, const fs::path& path) {
  const auto bad = std::find_if(values.begin(), values.end(), [](float v) { return !std::isfinite(v); });
  if (bad == values.end()) return;
  const std::size_t n = std::size_t(bad - values.begin());
  const std::string what = std::isnan(*bad) ? "nan" : (*bad > 0 ? "inf" : "-inf");
  throw InputError(quoted(path) + ": voxel " + voxelText(n, dims) + " is " + what +
                   " (volumes must hold finite values)");
}

/// A loaded volume remembers its file; makeDenseVolume does not know it.
Volume withSource(const Volume& volume, const fs::path& path) {
  auto data = std::make_shared<VolumeData>(volume.data());
  data->sourcePath = path;
  return Volume(std::move(data));
}

Volume denseFromFile(const fs::path& path, glm::ivec3 dims, std::vector<float> values, glm::dvec3 spacing,
                     glm::dvec3 origin) {
  requireFinite(values, dims, path);
  try {
    return withSource(makeDenseVolume(dims, values, path.stem().string(), spacing, origin), path);
  } catch (const std::invalid_argument& e) {
    throw InputError(quoted(path) + ": " + e.what());
  }
}

std::string sizeProblem(const fs::path& path, std::uint64_t actual, std::uint64_t expected, glm::ivec3 dims,
                        ScalarType type, const char* what) {
  const std::string tail = std::to_string(actual) + " bytes, expected " + std::to_string(expected) + " for " +
                           dimsText(dims) + " " + std::string(toString(type));
  if (actual < expected) return quoted(path) + ": truncated: " + std::string(what) + tail;
  return quoted(path) + ": size does not match the dims and type: " + std::string(what) + tail +
         " (too large: check the dims and voxel type)";
}

struct RawName {
  glm::ivec3 dims{0};
  std::string type;
};

/// Splits NAME_XxYxZ_TYPE.raw without judging TYPE, so a loader given an explicit type can still
/// use the dims of a name whose type it does not know.
std::optional<RawName> splitRawName(const fs::path& path) {
  if (lower(path.extension().string()) != ".raw") return std::nullopt;
  const std::string stem = path.stem().string();
  const auto typeSep = stem.rfind('_');
  if (typeSep == std::string::npos || typeSep == 0) return std::nullopt;
  const auto dimsSep = stem.rfind('_', typeSep - 1);
  if (dimsSep == std::string::npos || dimsSep == 0) return std::nullopt;
  const std::string dimsToken = stem.substr(dimsSep + 1, typeSep - dimsSep - 1);
  RawName name;
  name.type = stem.substr(typeSep + 1);
  if (name.type.empty()) return std::nullopt;
  std::size_t start = 0;
  for (int a = 0; a < 3; ++a) {
    const auto end = a < 2 ? dimsToken.find('x', start) : dimsToken.size();
    if (end == std::string::npos || end == start) return std::nullopt;
    const std::string_view part(dimsToken.data() + start, end - start);
    if (!std::all_of(part.begin(), part.end(), [](unsigned char c) { return std::isdigit(c); })) return std::nullopt;
    if (!parseNumber(part, name.dims[a])) return std::nullopt;
    start = end + 1;
  }
  return name;
}

void checkRawOptions(const LoadOptions& options) {
  if (options.rawDims) {
    const glm::ivec3 d = *options.rawDims;
    if (d.x < 1 || d.y < 1 || d.z < 1)
      throw std::invalid_argument("raw dims must be at least 1 along each axis (got " + dimsText(d) + ")");
  }
}

void checkPlacementOptions(const LoadOptions& options) {
  if (options.spacing)
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite((*options.spacing)[a]) || !((*options.spacing)[a] > 0.0))
        throw std::invalid_argument("spacing must be finite and > 0 (axis " + std::to_string(a) + " has " +
                                    numberText((*options.spacing)[a]) + ")");
  if (options.origin)
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite((*options.origin)[a])) throw std::invalid_argument("origin must be finite");
}

Volume loadRaw(const fs::path& path, const LoadOptions& options) {
  std::optional<RawName> parsed = splitRawName(path);
  std::optional<glm::ivec3> dims = options.rawDims;
  if (parsed && options.rawDims && *options.rawDims != parsed->dims)
    throw std::invalid_argument(quoted(path) + ": raw dims " + dimsText(*options.rawDims) +
                                " contradict the dims " + dimsText(parsed->dims) +
                                " in the file's name (give the name's dims, or none)");
  if (!dims && parsed) dims = parsed->dims;
  std::optional<ScalarType> type = options.rawType;
  std::optional<ScalarType> namedType;
  if (parsed) {
    try {
      namedType = scalarTypeFromString(parsed->type);
    } catch (const std::invalid_argument&) {
      // An explicit type replaces a name's unknown one (e.g. _uint12 data stored as int16).
      if (!type)
        throw InputError(quoted(path) + ": unknown voxel type '" + parsed->type +
                         "' in the name (allowed: uint8, int8, uint16, int16, uint32, int32, float32, float64)");
    }
  }
  if (type && namedType && *type != *namedType)
    throw std::invalid_argument(quoted(path) + ": raw type " + std::string(toString(*type)) +
                                " contradicts the type " + std::string(toString(*namedType)) +
                                " in the file's name (give the name's type, or none)");
  if (!type) type = namedType;
  if (!dims || !type)
    throw InputError(quoted(path) +
                     ": the name does not follow NAME_XxYxZ_TYPE.raw (e.g. tooth_103x94x161_uint8.raw); "
                     "pass the dims and voxel type explicitly");
  if (dims->x < 1 || dims->y < 1 || dims->z < 1)
    throw InputError(quoted(path) + ": dims " + dimsText(*dims) + " in the name must be at least 1 along each axis");

  const InputFile file(path);
  const std::uint64_t expected = checkedByteCount(path, *dims, *type);
  if (file.size() != expected) throw InputError(sizeProblem(path, file.size(), expected, *dims, *type, ""));
  const std::string bytes = file.readAll();
  std::vector<float> values = decodeVoxels(path, bytes.data(), *dims, *type, false);
  return denseFromFile(path, *dims, std::move(values), options.spacing.value_or(glm::dvec3(1.0)),
                       options.origin.value_or(glm::dvec3(0.0)));
}

std::optional<ScalarType> nrrdType(const std::string& spelling) {
  static const std::pair<const char*, ScalarType> kNames[] = {
      {"uchar", ScalarType::UInt8},          {"unsigned char", ScalarType::UInt8},
      {"uint8", ScalarType::UInt8},          {"uint8_t", ScalarType::UInt8},
      {"signed char", ScalarType::Int8},     {"int8", ScalarType::Int8},
      {"int8_t", ScalarType::Int8},          {"short", ScalarType::Int16},
      {"short int", ScalarType::Int16},      {"signed short", ScalarType::Int16},
      {"signed short int", ScalarType::Int16}, {"int16", ScalarType::Int16},
      {"int16_t", ScalarType::Int16},        {"ushort", ScalarType::UInt16},
      {"unsigned short", ScalarType::UInt16}, {"unsigned short int", ScalarType::UInt16},
      {"uint16", ScalarType::UInt16},        {"uint16_t", ScalarType::UInt16},
      {"int", ScalarType::Int32},            {"signed int", ScalarType::Int32},
      {"int32", ScalarType::Int32},          {"int32_t", ScalarType::Int32},
      {"uint", ScalarType::UInt32},          {"unsigned int", ScalarType::UInt32},
      {"uint32", ScalarType::UInt32},        {"uint32_t", ScalarType::UInt32},
      {"float", ScalarType::Float32},        {"double", ScalarType::Float64},
  };
  const std::string key = lower(trim(spelling));
  for (const auto& [name, type] : kNames)
    if (key == name) return type;
  return std::nullopt;
}

struct NrrdHeader {
  std::optional<ScalarType> type;
  int dimension = 0;
  std::optional<glm::ivec3> sizes;
  std::optional<bool> bigEndian;
  std::string encoding;
  std::optional<glm::dvec3> spacings;
  std::optional<glm::dvec3> directionLengths;
  glm::bvec3 mirrored{false};  ///< axes whose space direction points down its world axis
  std::optional<glm::dvec3> origin;
  long long byteSkip = 0;
  long long lineSkip = 0;
  std::string dataFile;
  std::size_t dataOffset = 0;  ///< where attached data starts
};

/// Parses "(a,b,c)".
std::optional<glm::dvec3> parseVector(std::string_view s) {
  const std::string t = trim(s);
  if (t.size() < 2 || t.front() != '(' || t.back() != ')') return std::nullopt;
  glm::dvec3 v;
  std::size_t start = 1;
  for (int a = 0; a < 3; ++a) {
    const auto end = a < 2 ? t.find(',', start) : t.size() - 1;
    if (end == std::string::npos) return std::nullopt;
    if (!parseNumber(std::string_view(t).substr(start, end - start), v[a])) return std::nullopt;
    start = end + 1;
  }
  return v;
}

/// Splits "(a,b,c) (d,e,f) ..." into its vectors' texts (spaces may appear inside the brackets).
std::vector<std::string> splitVectors(std::string_view s) {
  std::vector<std::string> parts;
  std::string current;
  int depth = 0;
  for (char c : s) {
    if (c == '(') ++depth;
    if (depth == 0 && (c == ' ' || c == '\t')) {
      if (!current.empty()) parts.push_back(current);
      current.clear();
      continue;
    }
    if (c != ' ' && c != '\t') current += c;
    if (c == ')') --depth;
  }
  if (!current.empty()) parts.push_back(current);
  return parts;
}

/// A header being read: the fields so far and the required ones seen.
struct NrrdParse {
  const fs::path& path;
  NrrdHeader h;
  bool sawEncoding = false;
  bool sawDimension = false;

  InputError bad(const std::string& field, const std::string& value, const std::string& expected) const {
    return InputError(quoted(path) + ": bad '" + field + "' field '" + value + "' (expected " + expected + ")");
  }
};

/// type, dimension, sizes, endian, encoding; false for other fields.
bool readSampleField(NrrdParse& p, const std::string& field, const std::string& value) {
  NrrdHeader& h = p.h;
  if (field == "type") {
    h.type = nrrdType(value);
    if (!h.type)
      throw p.bad(field, value,
                  "one of uchar, signed char, short, ushort, int, uint, float, double or their "
                  "uint8/int16/... spellings; 64-bit integers and 'block' are not supported");
  } else if (field == "dimension") {
    if (!parseNumber(value, h.dimension)) throw p.bad(field, value, "an integer");
    if (h.dimension != 3) throw p.bad(field, value, "3: nyqvol loads scalar 3D volumes");
    p.sawDimension = true;
  } else if (field == "sizes") {
    const auto words = splitWords(value);
    glm::ivec3 s;
    if (words.size() != 3 || !parseNumber(words[0], s.x) || !parseNumber(words[1], s.y) ||
        !parseNumber(words[2], s.z) || s.x < 1 || s.y < 1 || s.z < 1)
      throw p.bad(field, value, "3 positive integers");
    h.sizes = s;
  } else if (field == "endian") {
    const std::string e = lower(value);
    if (e == "little") h.bigEndian = false;
    else if (e == "big") h.bigEndian = true;
    else throw p.bad(field, value, "little or big");
  } else if (field == "encoding") {
    const std::string e = lower(value);
    if (e == "raw") h.encoding = "raw";
    else if (e == "gzip" || e == "gz") h.encoding = "gzip";
    else
      throw InputError(quoted(p.path) + ": unsupported encoding '" + value + "' (allowed: raw, gzip)");
    p.sawEncoding = true;
  } else {
    return false;
  }
  return true;
}

void readSpaceDirections(NrrdParse& p, const std::string& field, const std::string& value) {
  const auto parts = splitVectors(value);
  if (parts.size() != 3) throw p.bad(field, value, "3 vectors such as (1,0,0) (0,1,0) (0,0,1)");
  glm::dvec3 lengths;
  for (int a = 0; a < 3; ++a) {
    const auto v = parseVector(parts[a]);
    if (!v) throw p.bad(field, value, "3 vectors such as (1,0,0) (0,1,0) (0,0,1)");
    const double len = glm::length(*v);
    if (!std::isfinite(len) || !(len > 0.0)) throw p.bad(field, value, "non-zero finite vectors");
    // A Volume built from a file has a diagonal transform: a rotation (or an axis swap)
    // cannot be kept, so it is refused rather than dropped; a negative entry is kept as a
    // mirrored axis.
    constexpr double kAxisAlignedTolerance = 1e-9;  // relative; beyond rounding of printed values
    for (int b = 0; b < 3; ++b)
      if (b != a && std::abs((*v)[b]) > kAxisAlignedTolerance * len)
        throw InputError(quoted(p.path) + ": 'space directions' " + value + " are not axis aligned (axis " +
                         std::to_string(a) + " is " + parts[a] +
                         "); only diagonal directions, positive or negative, are supported");
    lengths[a] = len;
    p.h.mirrored[a] = (*v)[a] < 0.0;
  }
  p.h.directionLengths = lengths;
}

/// spacings, space directions, space origin; false for other fields.
bool readGeometryField(NrrdParse& p, const std::string& field, const std::string& value) {
  if (field == "spacings") {
    const auto words = splitWords(value);
    glm::dvec3 s;
    if (words.size() != 3 || !parseNumber(words[0], s.x) || !parseNumber(words[1], s.y) ||
        !parseNumber(words[2], s.z) || !(s.x > 0 && s.y > 0 && s.z > 0) || !std::isfinite(s.x) ||
        !std::isfinite(s.y) || !std::isfinite(s.z))
      throw p.bad(field, value, "3 finite numbers > 0");
    p.h.spacings = s;
  } else if (field == "space directions") {
    readSpaceDirections(p, field, value);
  } else if (field == "space origin") {
    const auto v = parseVector(value);
    if (!v || !std::isfinite(v->x) || !std::isfinite(v->y) || !std::isfinite(v->z))
      throw p.bad(field, value, "a vector such as (0,0,0)");
    p.h.origin = *v;
  } else {
    return false;
  }
  return true;
}

/// Teem's spatial kinds, and none/??? (no kind given); any other kind (RGB-color, vector, list,
/// time, ...) says an axis holds components or samples that are not a spatial axis.
void checkKinds(const NrrdParse& p, const std::string& field, const std::string& value) {
  const auto words = splitWords(value);
  if (words.size() != 3) throw p.bad(field, value, "3 kinds, one per axis, such as 'domain domain domain'");
  for (int a = 0; a < 3; ++a) {
    const std::string k = lower(words[std::size_t(a)]);
    if (k != "domain" && k != "space" && k != "none" && k != "???")
      throw InputError(quoted(p.path) + ": 'kinds' field '" + value + "': axis " + std::to_string(a) + " is '" +
                       words[std::size_t(a)] +
                       "', not a spatial axis (allowed: domain, space, none; nyqvol loads scalar 3D volumes)");
  }
}

/// kinds, byte skip, line skip, data file. Other fields (centers, labels, units, space,
/// measurement frame...) do not affect the samples of a scalar volume.
void readLayoutField(NrrdParse& p, const std::string& field, const std::string& value) {
  NrrdHeader& h = p.h;
  if (field == "kinds") {
    checkKinds(p, field, value);
  } else if (field == "byte skip") {
    if (!parseNumber(value, h.byteSkip) || h.byteSkip < -1) throw p.bad(field, value, "an integer >= -1");
  } else if (field == "line skip") {
    if (!parseNumber(value, h.lineSkip) || h.lineSkip < 0) throw p.bad(field, value, "an integer >= 0");
  } else if (field == "data file" || field == "datafile") {
    if (value.empty()) throw p.bad(field, value, "a file name");
    if (value.rfind("LIST", 0) == 0 || splitWords(value).size() != 1)
      throw InputError(quoted(p.path) + ": 'data file: " + value +
                       "' names several files (LIST or a pattern); only a single data file is supported");
    h.dataFile = value;
  }
}

/// One header line (not the magic): a comment, a key/value pair or a field.
void readHeaderLine(NrrdParse& p, const std::string& line) {
  if (line[0] == '#') return;
  if (line.find(":=") != std::string::npos) return;  // key/value pairs carry no geometry
  const auto colon = line.find(':');
  if (colon == std::string::npos)
    throw InputError(quoted(p.path) + ": bad header line '" + line + "' (expected 'field: value')");
  const std::string field = lower(trim(std::string_view(line).substr(0, colon)));
  const std::string value = trim(std::string_view(line).substr(colon + 1));
  if (!readSampleField(p, field, value) && !readGeometryField(p, field, value)) readLayoutField(p, field, value);
}

/// The required fields, and the combinations a reader cannot use.
void checkRequiredFields(NrrdParse& p) {
  NrrdHeader& h = p.h;
  const std::string name = quoted(p.path);
  if (!h.type) throw InputError(name + ": missing required field 'type'");
  if (!p.sawDimension) throw InputError(name + ": missing required field 'dimension'");
  if (!h.sizes) throw InputError(name + ": missing required field 'sizes'");
  if (!p.sawEncoding) throw InputError(name + ": missing required field 'encoding'");
  if (!h.bigEndian) {
    if (scalarTypeSize(*h.type) > 1)
      throw InputError(name + ": missing required field 'endian' (needed for " + std::string(toString(*h.type)) +
                       " data)");
    h.bigEndian = false;
  }
  if (h.encoding == "gzip" && h.byteSkip == -1)
    throw InputError(name + ": 'byte skip: -1' is only allowed with raw encoding");
}

NrrdHeader parseNrrdHeader(const fs::path& path, const std::string& text) {
  NrrdParse p{path, {}};
  std::size_t pos = 0;
  bool first = true;
  while (pos < text.size()) {
    auto end = text.find('\n', pos);
    const bool lastLine = end == std::string::npos;
    if (lastLine) end = text.size();
    std::string line = text.substr(pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos = lastLine ? text.size() : end + 1;

    if (first) {
      first = false;
      if (line.size() != 8 || line.compare(0, 7, "NRRD000") != 0 || !std::isdigit((unsigned char)line[7]))
        throw InputError(quoted(path) + ": not a NRRD file (the first line must be the magic NRRD000x)");
      continue;
    }
    if (line.empty()) break;  // the blank line that ends an attached header
    readHeaderLine(p, line);
  }
  p.h.dataOffset = pos;
  checkRequiredFields(p);
  return p.h;
}

struct InflateStream {
  z_stream zs{};
  bool ready = false;
  ~InflateStream() {
    if (ready) inflateEnd(&zs);
  }
};

/// Deflate expands at most 1032:1 (a 258-byte match coded in 2 bits at best), so a header that
/// asks more of the compressed bytes at hand is wrong; checking first keeps a tiny file from
/// making us allocate whatever its header claims.
constexpr std::uint64_t kMaxDeflateRatio = 1032;

/// Inflates a gzip stream into exactly expected bytes.
std::string gunzip(const fs::path& path, std::string_view in, std::uint64_t expected) {
  if (expected > kMaxDeflateRatio * std::uint64_t(in.size()) + 64)
    throw InputError(quoted(path) + ": gzip data of " + std::to_string(in.size()) + " bytes cannot hold the " +
                     std::to_string(expected) + " bytes the header's sizes and type need (truncated, or wrong sizes)");
  InflateStream s;
  if (inflateInit2(&s.zs, 16 + MAX_WBITS) != Z_OK) throw InputError(quoted(path) + ": cannot start zlib");
  s.ready = true;
  std::string out(expected, '\0');
  std::size_t produced = 0;
  std::size_t consumed = 0;
  char scratch[4096];
  while (true) {
    if (s.zs.avail_in == 0 && consumed < in.size()) {
      const std::size_t chunk = std::min<std::size_t>(in.size() - consumed, UINT_MAX);
      s.zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data() + consumed));
      s.zs.avail_in = uInt(chunk);
      consumed += chunk;
    }
    const bool full = produced == expected;
    s.zs.next_out = reinterpret_cast<Bytef*>(full ? scratch : out.data() + produced);
    s.zs.avail_out = full ? uInt(sizeof scratch) : uInt(std::min<std::size_t>(expected - produced, UINT_MAX));
    const uInt before = s.zs.avail_out;
    const int ret = inflate(&s.zs, Z_NO_FLUSH);
    const std::size_t got = before - s.zs.avail_out;
    if (full && got > 0)
      throw InputError(quoted(path) + ": gzip data holds more than the expected " + std::to_string(expected) +
                       " bytes (check sizes and type)");
    produced += full ? 0 : got;
    if (ret == Z_STREAM_END) break;
    if (ret == Z_OK) continue;
    if (ret == Z_BUF_ERROR && s.zs.avail_in == 0 && consumed == in.size())
      throw InputError(quoted(path) + ": gzip stream cut short (" + std::to_string(produced) + " of " +
                       std::to_string(expected) + " bytes decompressed)");
    if (ret == Z_BUF_ERROR) continue;
    throw InputError(quoted(path) + ": gzip data is corrupt (" + (s.zs.msg ? s.zs.msg : "zlib error " + std::to_string(ret)) + ")");
  }
  if (produced != expected)
    throw InputError(quoted(path) + ": gzip data holds " + std::to_string(produced) + " bytes, expected " +
                     std::to_string(expected));
  return out;
}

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

/// A detached header's data file. Relative names resolve against the header's folder and, once
/// symlinks and ../ are resolved, must stay inside it; absolute names are refused too, unless the
/// caller allows data outside the folder (a header is often downloaded with its data, and should
/// not make us read whatever file it names).
fs::path resolveDataFile(const fs::path& header, const std::string& name, bool allowOutside) {
  const fs::path named(name);
  const fs::path folder = header.has_parent_path() ? header.parent_path() : fs::path(".");
  const fs::path resolved = named.is_absolute() ? named : folder / named;
  if (allowOutside) return resolved;
  const std::string advice = " (refused unless data outside the header's folder is allowed: --allow-outside-data)";
  if (named.is_absolute())
    throw InputError(quoted(header) + ": 'data file: " + name + "' is an absolute path, outside the header's folder" +
                     advice);
  std::error_code ec;
  const fs::path base = fs::weakly_canonical(fs::absolute(folder, ec), ec);
  if (ec) throw InputError(quoted(header) + ": cannot resolve the header's folder (" + ec.message() + ")");
  const fs::path target = fs::weakly_canonical(fs::absolute(resolved, ec), ec);
  if (ec) throw InputError(quoted(header) + ": 'data file: " + name + "': cannot resolve (" + ec.message() + ")");
  const fs::path inside = target.lexically_relative(base);
  if (inside.empty() || inside == "." || *inside.begin() == "..")
    throw InputError(quoted(header) + ": 'data file: " + name + "' resolves to " + quoted(target) +
                     ", outside the header's folder " + quoted(base) + advice);
  return resolved;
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

/// The voxel bytes of a NRRD payload starting at offset in file: skips applied, gzip inflated,
/// exactly the bytes the sizes and type need. Sizes are checked before reading and only the
/// bytes needed are read (a raw payload with 'byte skip: -1' reads just its tail).
std::string readNrrdPayload(const InputFile& file, std::uint64_t offset, const NrrdHeader& h) {
  const fs::path& path = file.path();
  const glm::ivec3 dims = *h.sizes;
  const ScalarType type = *h.type;
  const std::uint64_t expected = checkedByteCount(path, dims, type);
  const std::uint64_t start = skipLines(file, std::min(offset, file.size()), h.lineSkip);
  const std::uint64_t remaining = file.size() - start;
  if (h.encoding == "gzip") {
    const std::uint64_t skip = std::uint64_t(h.byteSkip);
    if (skip > std::numeric_limits<std::uint64_t>::max() - expected)
      throw InputError(quoted(path) + ": 'byte skip: " + std::to_string(h.byteSkip) + "' is too large");
    const std::uint64_t wanted = expected + skip;
    // Deflate grows incompressible data by a few bytes per 16 KiB block; 1/64 plus 64 KiB is far
    // beyond any encoder's overhead, so a payload larger than that is not this header's data.
    const std::uint64_t cap = wanted + std::min(wanted / 64 + 65536, std::numeric_limits<std::uint64_t>::max() - wanted);
    if (remaining > cap)
      throw InputError(quoted(path) + ": gzip data of " + std::to_string(remaining) + " bytes is far more than a " +
                       "stream of the " + std::to_string(wanted) + " bytes the header's sizes and type need (check sizes and type)");
    std::string inflated = gunzip(path, file.read(start, remaining), wanted);
    inflated.erase(0, std::size_t(skip));
    return inflated;
  }
  if (h.byteSkip == -1) {
    // -1: the data are the last bytes of the file, whatever precedes them.
    if (remaining < expected) throw InputError(sizeProblem(path, remaining, expected, dims, type, "data holds "));
    return file.read(file.size() - expected, expected);
  }
  const std::uint64_t skip = std::uint64_t(h.byteSkip);
  if (remaining < skip)
    throw InputError(quoted(path) + ": 'byte skip: " + std::to_string(h.byteSkip) + "' skips past the end");
  if (remaining - skip != expected)
    throw InputError(sizeProblem(path, remaining - skip, expected, dims, type, "data holds "));
  return file.read(start + skip, expected);
}

/// Reverses the x-fastest array along axis: the file's last voxel along it becomes voxel 0.
void mirrorAxis(std::vector<float>& values, glm::ivec3 dims, int axis) {
  const std::size_t nx = std::size_t(dims.x), ny = std::size_t(dims.y);
  auto at = [&](int i, int j, int k) { return (std::size_t(k) * ny + std::size_t(j)) * nx + std::size_t(i); };
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i) {
        glm::ivec3 m(i, j, k);
        m[axis] = dims[axis] - 1 - m[axis];
        const std::size_t a = at(i, j, k), b = at(m.x, m.y, m.z);
        if (a < b) std::swap(values[a], values[b]);
      }
}

Volume loadNrrd(const fs::path& path, const LoadOptions& options) {
  const InputFile file(path);
  const std::string text = readNrrdHeaderText(file);
  const NrrdHeader h = parseNrrdHeader(path, text);
  const bool detachedHeader = lower(path.extension().string()) == ".nhdr";

  std::string data;
  fs::path dataPath;
  if (!h.dataFile.empty()) {
    dataPath = resolveDataFile(path, h.dataFile, options.allowDataOutsideHeaderFolder);
    std::optional<InputFile> dataFile;
    try {
      dataFile.emplace(dataPath);
    } catch (const InputError& e) {
      throw InputError(quoted(path) + ": data file: " + e.what());
    }
    data = readNrrdPayload(*dataFile, 0, h);
  } else if (detachedHeader) {
    throw InputError(quoted(path) + ": detached header without a 'data file' field");
  } else {
    data = readNrrdPayload(file, h.dataOffset, h);
  }

  const glm::ivec3 dims = *h.sizes;
  std::vector<float> values = decodeVoxels(path, data.data(), dims, *h.type, *h.bigEndian);
  data = std::string();
  requireFinite(values, dims, path);  // before mirroring, so the voxel named is the file's
  glm::dvec3 spacing(1.0);
  if (h.spacings) spacing = *h.spacings;
  if (h.directionLengths) spacing = *h.directionLengths;
  if (options.spacing) spacing = *options.spacing;
  glm::dvec3 origin = options.origin ? *options.origin : h.origin.value_or(glm::dvec3(0.0));
  for (int a = 0; a < 3; ++a)
    if (h.mirrored[a]) {
      mirrorAxis(values, dims, a);
      origin[a] -= double(dims[a] - 1) * spacing[a];
    }
  const Volume volume = denseFromFile(path, dims, std::move(values), spacing, origin);
  if (dataPath.empty()) return volume;
  auto withData = std::make_shared<VolumeData>(volume.data());
  withData->dataFilePath = dataPath;
  return Volume(std::move(withData));
}

template <typename GridT>
openvdb::FloatGrid::Ptr convertToFloat(const GridT& src) {
  auto dst = openvdb::FloatGrid::create(float(src.background()));
  // Same topology and activity as the source; then every stored value is converted in place.
  dst->setTree(std::make_shared<openvdb::FloatTree>(src.tree(), float(src.background()), openvdb::TopologyCopy()));
  dst->setTransform(src.transform().copy());
  dst->setName(src.getName());
  dst->setGridClass(src.getGridClass());

  for (auto leaf = dst->tree().beginLeaf(); leaf; ++leaf) {
    const auto* srcLeaf = src.tree().probeConstLeaf(leaf->origin());
    if (!srcLeaf) continue;
    for (openvdb::Index n = 0; n < openvdb::FloatTree::LeafNodeType::NUM_VALUES; ++n)
      leaf->setValueOnly(n, float(srcLeaf->getValue(n)));
  }
  typename GridT::ConstAccessor acc = src.getConstAccessor();
  auto tiles = dst->tree().beginValueAll();
  tiles.setMaxDepth(tiles.getLeafDepth() - 1);
  for (; tiles; ++tiles) tiles.setValue(float(acc.getValue(tiles.getCoord())));
  return dst;
}

/// Text read from a file (an OpenVDB message, a grid name or type) cut to a length a one-line
/// error can show: a damaged file can make OpenVDB read a 150 MB type name (found by fuzz_vdb),
/// which would otherwise be printed, and copied until memory runs out.
std::string clipped(std::string_view text, std::size_t limit = 200) {
  if (text.size() <= limit) return std::string(text);
  return std::string(text.substr(0, limit)) + "... (" + std::to_string(text.size()) + " characters)";
}

std::string gridList(const std::vector<GridInfo>& grids) {
  std::string s;
  for (const GridInfo& g : grids) {
    if (s.size() > 1000) return s + ", ...";
    s += (s.empty() ? "" : ", ") + ("'" + clipped(g.name) + "' (" + clipped(g.valueType) + ")");
  }
  return s;
}

bool isScalarGridType(const std::string& valueType) {
  return valueType == "float" || valueType == "double" || valueType == "int32" || valueType == "int64" ||
         valueType == "bool";
}

/// Reads the layout a .vdb file's header promises, to tell a truncated file from a whole one:
/// OpenVDB reads grid data without noticing the end of the file, so a .vdb cut short loads as a
/// partial grid. Every grid descriptor records where its grid ends; all must lie within the file.
/// Archive's header readers are protected, hence the subclass.
class VdbLayout : public openvdb::io::Archive {
 public:
  /// Throws InputError "truncated" when the file ends before a grid does. Files written without
  /// grid offsets (streams) carry no ends to check, and pass.
  void checkComplete(const fs::path& shown, const fs::path& readable, std::uint64_t fileSize) {
    std::ifstream in(readable, std::ios::binary);
    if (!in) throw InputError(quoted(shown) + ": cannot open");
    readHeader(in);
    auto meta = std::make_shared<openvdb::io::StreamMetadata>();
    meta->setSeekable(true);
    openvdb::io::setStreamMetadataPtr(in, meta, /*transfer=*/false);
    setFormatVersion(in);
    setLibraryVersion(in);
    setDataCompression(in);
    openvdb::MetaMap().readMeta(in);
    if (!in) throw InputError(quoted(shown) + ": truncated: the file ends inside its header");
    if (!inputHasGridOffsets()) return;
    const std::int32_t count = readGridCount(in);
    for (std::int32_t g = 0; g < count; ++g) {
      const std::streamoff at = in.tellg();
      if (!in || at < 0 || std::uint64_t(at) >= fileSize)
        throw InputError(quoted(shown) + ": truncated: the file is " + std::to_string(fileSize) + " bytes and ends before grid " +
                         std::to_string(g + 1) + " of " + std::to_string(count));
      openvdb::io::GridDescriptor gd;
      gd.read(in);
      if (!in)
        throw InputError(quoted(shown) + ": truncated: the file ends inside the description of grid " +
                         std::to_string(g + 1) + " of " + std::to_string(count));
      const std::int64_t end = gd.getEndPos();
      if (end < 0 || std::uint64_t(end) > fileSize)
        throw InputError(quoted(shown) + ": truncated: grid '" + gd.gridName() + "' ends at byte " + std::to_string(end) +
                         " but the file has " + std::to_string(fileSize) + " bytes");
      gd.seekToEnd(in);
    }
  }
};

/// OpenVDB's messages name the file it opened, here /proc/self/fd/N: put the user's name back.
std::string withShownName(std::string message, const fs::path& opened, const fs::path& shown) {
  const std::string from = opened.string();
  if (from == shown.string()) return message;
  for (auto at = message.find(from); at != std::string::npos; at = message.find(from, at + shown.string().size()))
    message.replace(at, from.size(), shown.string());
  return message;
}

Volume loadVdb(const fs::path& path, const LoadOptions& options) {
  initializeOpenVdb();
  // Opened (and checked to be a regular file) here; OpenVDB then opens the same file through
  // its /proc/self/fd name, so nothing swapped in at path meanwhile is read.
  const InputFile input(path);
  const fs::path readable = input.pinnedPath();
  std::vector<GridInfo> infos;
  openvdb::GridBase::Ptr base;
  try {
    VdbLayout().checkComplete(path, readable, input.size());
    openvdb::io::File file(readable.string());
    // No delayed loading: the grid must not depend on the file staying unchanged after loading.
    file.open(false);
    const openvdb::GridPtrVecPtr metas = file.readAllGridMetadata();
    for (const auto& g : *metas) infos.push_back({g->getName(), g->valueType()});
    if (infos.empty()) throw InputError(quoted(path) + ": holds no grids");

    std::string chosen;
    if (!options.gridName.empty()) {
      const auto it = std::find_if(infos.begin(), infos.end(), [&](const GridInfo& g) { return g.name == options.gridName; });
      if (it == infos.end())
        throw InputError(quoted(path) + ": no grid named '" + options.gridName + "' (the file has: " +
                         gridList(infos) + ")");
      if (!isScalarGridType(it->valueType))
        throw InputError(quoted(path) + ": grid '" + it->name + "' holds " + it->valueType +
                         " values, not scalars (the file has: " + gridList(infos) +
                         "; allowed value types: float, double, int32, int64, bool)");
      chosen = it->name;
    } else {
      auto it = std::find_if(infos.begin(), infos.end(), [](const GridInfo& g) { return g.valueType == "float"; });
      if (it == infos.end())
        it = std::find_if(infos.begin(), infos.end(), [](const GridInfo& g) { return isScalarGridType(g.valueType); });
      if (it == infos.end())
        throw InputError(quoted(path) + ": no scalar grid to load (the file has: " + gridList(infos) +
                         "; allowed value types: float, double, int32, int64, bool)");
      chosen = it->name;
    }
    base = file.readGrid(chosen);
    file.close();
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(quoted(path) + ": cannot read the OpenVDB file (" +
                     withShownName(clipped(e.what(), 400), readable, path) + ")");
  }

  openvdb::FloatGrid::Ptr grid;
  if (auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(base)) grid = g;
  else if (auto d = openvdb::gridPtrCast<openvdb::DoubleGrid>(base)) grid = convertToFloat(*d);
  else if (auto i = openvdb::gridPtrCast<openvdb::Int32Grid>(base)) grid = convertToFloat(*i);
  else if (auto l = openvdb::gridPtrCast<openvdb::Int64Grid>(base)) grid = convertToFloat(*l);
  else if (auto b = openvdb::gridPtrCast<openvdb::BoolGrid>(base)) grid = convertToFloat(*b);
  if (!grid)
    throw InputError(quoted(path) + ": grid '" + (base ? clipped(base->getName()) : std::string()) + "' of type '" +
                     (base ? clipped(base->type()) : std::string("?")) + "' cannot be converted to float (the file has: " +
                     gridList(infos) + ")");
  return volumeFromGrid(grid, path.stem().string(), std::nullopt, path, std::move(infos));
}

/// The domain box as a dense x-fastest float array.
std::vector<float> denseDomain(const Volume& volume) {
  const glm::ivec3 lo = volume.indexMin();
  const glm::ivec3 hi = lo + volume.dims() - 1;
  const openvdb::CoordBBox box(openvdb::Coord(lo.x, lo.y, lo.z), openvdb::Coord(hi.x, hi.y, hi.z));
  std::vector<float> values(std::size_t(voxelCount(volume.dims())));
  openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box, values.data());
  openvdb::tools::copyToDense(*volume.data().grid, dense);
  return values;
}

template <typename T>
void appendConverted(std::string& out, const float* values, std::size_t count) {
  const std::size_t start = out.size();
  out.resize(start + count * sizeof(T));
  const bool swap = !hostIsLittleEndian();
  for (std::size_t n = 0; n < count; ++n) {
    T v;
    if constexpr (std::is_integral_v<T>) {
      constexpr double kLo = double(std::numeric_limits<T>::lowest());
      constexpr double kHi = double(std::numeric_limits<T>::max());
      v = T(std::nearbyint(std::clamp(double(values[n]), kLo, kHi)));
    } else {
      v = T(values[n]);
    }
    unsigned char raw[sizeof(T)];
    std::memcpy(raw, &v, sizeof(T));
    if (swap) std::reverse(raw, raw + sizeof(T));
    std::memcpy(out.data() + start + n * sizeof(T), raw, sizeof(T));
  }
}

std::string encodeVoxels(const std::vector<float>& values, ScalarType type) {
  std::string out;
  switch (type) {
    case ScalarType::UInt8: appendConverted<std::uint8_t>(out, values.data(), values.size()); break;
    case ScalarType::Int8: appendConverted<std::int8_t>(out, values.data(), values.size()); break;
    case ScalarType::UInt16: appendConverted<std::uint16_t>(out, values.data(), values.size()); break;
    case ScalarType::Int16: appendConverted<std::int16_t>(out, values.data(), values.size()); break;
    case ScalarType::UInt32: appendConverted<std::uint32_t>(out, values.data(), values.size()); break;
    case ScalarType::Int32: appendConverted<std::int32_t>(out, values.data(), values.size()); break;
    case ScalarType::Float32: appendConverted<float>(out, values.data(), values.size()); break;
    case ScalarType::Float64: appendConverted<double>(out, values.data(), values.size()); break;
  }
  return out;
}

void writeBytes(const fs::path& shownPath, const fs::path& tmp, std::string_view a, std::string_view b = {}) {
  std::ofstream out(tmp, std::ios::binary);
  if (!out) throw InputError(quoted(shownPath) + ": cannot create (" + std::strerror(errno) + ")");
  out.write(a.data(), std::streamsize(a.size()));
  out.write(b.data(), std::streamsize(b.size()));
  out.flush();
  if (!out) throw InputError(quoted(shownPath) + ": write failed (disk full?)");
}

std::string gzip(const fs::path& path, const std::string& in) {
  z_stream zs{};
  if (deflateInit2(&zs, Z_DEFAULT_COMPRESSION, Z_DEFLATED, 16 + MAX_WBITS, 8, Z_DEFAULT_STRATEGY) != Z_OK)
    throw InputError(quoted(path) + ": cannot start zlib");
  std::string out(deflateBound(&zs, uLong(in.size())), '\0');
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data()));
  zs.avail_in = uInt(in.size());
  zs.next_out = reinterpret_cast<Bytef*>(out.data());
  zs.avail_out = uInt(out.size());
  const int ret = deflate(&zs, Z_FINISH);
  const std::size_t written = zs.total_out;
  deflateEnd(&zs);
  if (ret != Z_STREAM_END) throw InputError(quoted(path) + ": gzip compression failed (zlib " + std::to_string(ret) + ")");
  out.resize(written);
  return out;
}

std::string vectorText(const glm::dvec3& v) {
  return "(" + numberText(v.x) + "," + numberText(v.y) + "," + numberText(v.z) + ")";
}

}  // namespace

std::optional<RawLayout> parseRawName(const fs::path& path) {
  const std::optional<RawName> name = splitRawName(path);
  if (!name) return std::nullopt;
  if (name->dims.x < 1 || name->dims.y < 1 || name->dims.z < 1)
    throw std::invalid_argument("'" + path.filename().string() + "': dims " + dimsText(name->dims) +
                                " must be at least 1 along each axis");
  RawLayout layout;
  layout.dims = name->dims;
  try {
    layout.type = scalarTypeFromString(name->type);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument("'" + path.filename().string() + "': " + e.what());
  }
  return layout;
}

Volume loadVolume(const fs::path& path, const LoadOptions& options) {
  const std::string ext = lower(path.extension().string());
  const bool vdb = ext == ".vdb";
  const bool nrrd = ext == ".nrrd" || ext == ".nhdr";
  checkRawOptions(options);
  checkPlacementOptions(options);
  if (isDicomInput(path)) {
    if (options.rawDims || options.rawType || options.spacing || options.origin || !options.gridName.empty())
      throw std::invalid_argument(quoted(path) + ": raw dims, type, spacing, origin and grid names do not apply to "
                                  "DICOM (its files carry their own geometry)");
    return loadDicom(path, options);
  }
  if (!options.seriesUid.empty())
    throw std::invalid_argument(quoted(path) + ": a series UID applies to DICOM inputs only");
  if ((vdb || nrrd) && (options.rawDims || options.rawType))
    throw std::invalid_argument(quoted(path) + ": raw dims and type apply to raw files only (this is a " + ext +
                                " file, which carries its own)");
  if (!vdb && !options.gridName.empty())
    throw std::invalid_argument(quoted(path) + ": a grid name applies to .vdb files only");
  if (vdb && (options.spacing || options.origin))
    throw std::invalid_argument(quoted(path) + ": spacing and origin cannot be set for a .vdb file "
                                "(its grid carries its own transform)");

  // Each reader opens its file as an InputFile, which refuses what is missing, a folder or not a
  // regular file before reading it.
  if (vdb) return loadVdb(path, options);
  if (nrrd) return loadNrrd(path, options);
  return loadRaw(path, options);
}

void writeRaw(const Volume& volume, const fs::path& path, ScalarType type) {
  const std::string bytes = encodeVoxels(denseDomain(volume), type);
  writeAtomically(path, [&](const fs::path& tmp) { writeBytes(path, tmp, bytes); });
}

void writeNrrd(const Volume& volume, const fs::path& path, bool gzipEncoding) {
  const glm::ivec3 d = volume.dims();
  const glm::dmat4& m = volume.indexToWorld();
  // The file's voxel 0 is the domain's first voxel, so its origin is that voxel's world position.
  const glm::dvec3 origin = glm::dvec3(m * glm::dvec4(glm::dvec3(volume.indexMin()), 1.0));
  // NRRD forbids per-axis 'spacings' together with a world space, so the spacing goes into the
  // space directions (the columns of the index-to-world matrix).
  std::ostringstream header;
  header << "NRRD0004\n"
         << "# written by nyqvol: volume '" << volume.name() << "'\n"
         << "type: float\n"
         << "dimension: 3\n"
         << "space dimension: 3\n"
         << "sizes: " << d.x << " " << d.y << " " << d.z << "\n"
         << "space directions: " << vectorText(glm::dvec3(m[0])) << " " << vectorText(glm::dvec3(m[1])) << " "
         << vectorText(glm::dvec3(m[2])) << "\n"
         << "space origin: " << vectorText(origin) << "\n"
         << "kinds: domain domain domain\n"
         << "endian: little\n"
         << "encoding: " << (gzipEncoding ? "gzip" : "raw") << "\n\n";
  std::string bytes = encodeVoxels(denseDomain(volume), ScalarType::Float32);
  if (gzipEncoding) bytes = gzip(path, bytes);
  const std::string head = header.str();
  writeAtomically(path, [&](const fs::path& tmp) { writeBytes(path, tmp, head, bytes); });
}

void writeVdb(const Volume& volume, const fs::path& path) {
  if (!volume.data().gridHoldsTransform) {
    const glm::dvec3 s = volume.spacing();
    std::ostringstream limit;
    limit << kMinVdbVoxelVolume;
    throw InputError(quoted(path) + ": spacing " + vectorText(s) + " is finer than an OpenVDB transform can hold "
                     "(voxel volume below " + limit.str() + "); write .nrrd instead");
  }
  initializeOpenVdb();
  // A shallow copy shares the (read-only) tree, so renaming it does not touch the volume's grid.
  openvdb::FloatGrid::Ptr grid = openvdb::ConstPtrCast<openvdb::FloatGrid>(volume.data().grid)->copy();
  grid->setName(volume.gridName());
  writeAtomically(path, [&](const fs::path& tmp) {
    try {
      openvdb::io::File file(tmp.string());
      file.write(openvdb::GridCPtrVec{grid});
      file.close();
    } catch (const openvdb::Exception& e) {
      throw InputError(quoted(path) + ": cannot write the OpenVDB file (" + e.what() + ")");
    }
  });
}

}  // namespace nyqvol
