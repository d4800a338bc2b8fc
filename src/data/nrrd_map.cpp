// Plain NRRD files read without Teem, so that loading or mapping the common NRRD does not open
// libnyqvol_nrrd.so (plugins/plugin_api.h). Only the plain form is read here: a NRRD0004/5 header
// of the fields below, raw encoding, a single data file or attached data, uint8, int8, uint16,
// int16 or float32 voxels in this machine's byte order on axes that are not mirrored. Anything
// else, and any header this reader would have to refuse, is left to Teem's reader in the plugin
// (nrrd_io.cpp), which reads and refuses it as always. The volume read here is the one that
// reader makes: the same placement, data offset, checks and map decision (placement() and
// loadDataFile()).
#include "data/format_names.h"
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
#include <set>
#include <string>
#include <vector>

namespace nyqvol::readers {

namespace fs = std::filesystem;

namespace {

/// Headers longer than this are left to Teem.
constexpr std::uint64_t kMaxPlainHeaderBytes = 64 * 1024;

/// Thrown inside this file when the header is not the plain form.
struct NotPlain {};

void require(bool ok) {
  if (!ok) throw NotPlain{};
}

std::string trimmedText(const std::string& s) {
  const auto first = s.find_first_not_of(" \t");
  if (first == std::string::npos) return {};
  return s.substr(first, s.find_last_not_of(" \t") - first + 1);
}

std::vector<std::string> words(const std::string& s) {
  std::vector<std::string> out;
  std::size_t at = 0;
  while ((at = s.find_first_not_of(" \t", at)) != std::string::npos) {
    const std::size_t end = std::min(s.find_first_of(" \t", at), s.size());
    out.push_back(s.substr(at, end - at));
    at = end;
  }
  return out;
}

/// The whole text as a finite number (strtod: the value sscanf's %lf, Teem's parser, gives).
double finiteNumber(const std::string& text) {
  require(!text.empty());
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(text.c_str(), &end);
  require(errno == 0 && end == text.c_str() + text.size() && std::isfinite(v));
  return v;
}

long long wholeNumber(const std::string& text, long long lowest) {
  require(!text.empty() && (std::isdigit(static_cast<unsigned char>(text[0])) || text[0] == '-'));
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(text.c_str(), &end, 10);
  require(errno == 0 && end == text.c_str() + text.size() && v >= lowest);
  return v;
}

glm::dvec3 threeNumbers(const std::string& value) {
  const std::vector<std::string> w = words(value);
  require(w.size() == 3);
  return {finiteNumber(w[0]), finiteNumber(w[1]), finiteNumber(w[2])};
}

/// "(a,b,c)" vectors, as many as count.
std::vector<glm::dvec3> vectors(const std::string& value, std::size_t count) {
  std::vector<glm::dvec3> out;
  std::size_t at = 0;
  while ((at = value.find_first_not_of(" \t", at)) != std::string::npos) {
    require(value[at] == '(');
    const std::size_t close = value.find(')', at);
    require(close != std::string::npos);
    std::string inside = value.substr(at + 1, close - at - 1);
    std::replace(inside.begin(), inside.end(), ',', ' ');
    out.push_back(threeNumbers(inside));
    require(std::count(value.begin() + long(at), value.begin() + long(close), ',') == 2);
    at = close + 1;
  }
  require(out.size() == count);
  return out;
}

/// Teem's names of the mappable types (the others are read by Teem).
ScalarType plainType(const std::string& name) {
  static const std::map<std::string, ScalarType> kTypes = {{"uchar", ScalarType::UInt8},
                                                           {"unsigned char", ScalarType::UInt8},
                                                           {"uint8", ScalarType::UInt8},
                                                           {"uint8_t", ScalarType::UInt8},
                                                           {"signed char", ScalarType::Int8},
                                                           {"int8", ScalarType::Int8},
                                                           {"int8_t", ScalarType::Int8},
                                                           {"short", ScalarType::Int16},
                                                           {"short int", ScalarType::Int16},
                                                           {"signed short", ScalarType::Int16},
                                                           {"signed short int", ScalarType::Int16},
                                                           {"int16", ScalarType::Int16},
                                                           {"int16_t", ScalarType::Int16},
                                                           {"ushort", ScalarType::UInt16},
                                                           {"unsigned short", ScalarType::UInt16},
                                                           {"unsigned short int", ScalarType::UInt16},
                                                           {"uint16", ScalarType::UInt16},
                                                           {"uint16_t", ScalarType::UInt16},
                                                           {"float", ScalarType::Float32}};
  const auto it = kTypes.find(name);
  require(it != kTypes.end());
  return it->second;
}

/// The fields of a plain header, by their lower-case names ("byteskip" as "byte skip", ...).
std::map<std::string, std::string> plainFields(const std::string& text) {
  static const std::set<std::string> kKnown = {
      "type",     "dimension", "sizes",           "encoding",         "endian",
      "spacings", "space",     "space dimension", "space directions", "space origin",
      "kinds",    "byte skip", "line skip",       "data file",        "content"};
  std::map<std::string, std::string> fields;
  std::size_t pos = text.find('\n') + 1;  // after the magic
  while (pos < text.size()) {
    const std::size_t end = std::min(text.find('\n', pos), text.size());
    const std::string line = text.substr(pos, end - pos);
    pos = end + 1;
    if (line.empty()) break;  // the blank line before attached data
    if (line[0] == '#' || line.find(":=") != std::string::npos) continue;
    const std::size_t colon = line.find(": ");
    require(colon != std::string::npos && colon > 0);
    std::string field = line.substr(0, colon);
    std::transform(field.begin(), field.end(), field.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (field == "byteskip") field = "byte skip";
    if (field == "lineskip") field = "line skip";
    if (field == "datafile") field = "data file";
    require(kKnown.count(field) == 1);
    require(fields.emplace(field, trimmedText(line.substr(colon + 2))).second);  // no field twice
  }
  return fields;
}

/// The header's text, through the blank line that ends an attached header (attached true), or
/// the whole file when there is none.
std::string plainHeaderText(const InputFile& file, bool& attached) {
  const std::string text = file.read(0, std::min<std::uint64_t>(file.size(), kMaxPlainHeaderBytes));
  require(text.compare(0, 9, "NRRD0004\n") == 0 || text.compare(0, 9, "NRRD0005\n") == 0);
  const std::size_t blank = text.find("\n\n");
  attached = blank != std::string::npos;
  require(attached || text.size() == file.size());
  const std::string header = attached ? text.substr(0, blank + 2) : text;
  require(header.find('\r') == std::string::npos && header.find('\0') == std::string::npos);
  return header;
}

/// placement()'s result for the plain fields: space directions or spacings, the first voxel's
/// position, options.spacing and options.origin; a mirrored axis is not plain.
AxisPlacement plainPlacement(const fs::path& path, const std::map<std::string, std::string>& f, glm::ivec3 dims,
                             const LoadOptions& options) {
  const auto has = [&](const char* name) { return f.count(name) == 1; };
  int flipped = -1;
  if (has("space")) {
    require(!has("space dimension"));
    std::string s = f.at("space");
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    const std::set<std::string> rightHanded = {
        "right-anterior-superior", "ras", "left-posterior-superior", "lps", "scanner-xyz", "3d-right-handed"};
    if (s == "3d-left-handed") flipped = 2;
    if (s == "left-anterior-superior" || s == "las") flipped = 0;
    require(flipped >= 0 || rightHanded.count(s) == 1);
  }
  if (has("space dimension")) require(f.at("space dimension") == "3");
  const bool space = has("space") || has("space dimension") || has("space directions") || has("space origin");
  require(!(space && has("spacings")));  // NRRD keeps per-axis spacings for spaceless files
  AxisPlacement placed;
  glm::dvec3 firstVoxel(0.0);
  if (has("space directions")) {
    const std::vector<glm::dvec3> v = vectors(f.at("space directions"), 3);
    glm::dmat4 m(1.0);
    for (int a = 0; a < 3; ++a)
      for (int c = 0; c < 3; ++c) m[a][c] = v[std::size_t(a)][c] * (c == flipped ? -1.0 : 1.0);
    try {
      placed = axisPlacement(path, m, dims, "'space directions'");
    } catch (const InputError&) {
      throw NotPlain{};
    }
    require(!glm::any(placed.mirrored));
  }
  if (has("space origin")) {
    const glm::dvec3 o = vectors(f.at("space origin"), 1)[0];
    for (int c = 0; c < 3; ++c) firstVoxel[c] = o[c] * (c == flipped ? -1.0 : 1.0);
  }
  if (has("spacings")) {
    placed.spacing = threeNumbers(f.at("spacings"));
    require(placed.spacing.x > 0.0 && placed.spacing.y > 0.0 && placed.spacing.z > 0.0);
  }
  if (options.spacing) placed.spacing = *options.spacing;
  placed.origin = options.origin ? *options.origin : firstVoxel;
  return placed;
}

/// The checked sizes, type, byte order and kinds.
glm::ivec3 plainDims(const std::map<std::string, std::string>& f, ScalarType& type) {
  for (const char* required : {"type", "dimension", "sizes", "encoding"}) require(f.count(required) == 1);
  require(f.at("dimension") == "3" && (f.at("encoding") == "raw" || f.at("encoding") == "RAW"));
  type = plainType(f.at("type"));
  const std::vector<std::string> sizes = words(f.at("sizes"));
  require(sizes.size() == 3);
  glm::ivec3 dims;
  for (int a = 0; a < 3; ++a) dims[a] = int(std::min<long long>(wholeNumber(sizes[std::size_t(a)], 1), INT_MAX + 1LL));
  require(glm::all(glm::lessThanEqual(dims, glm::ivec3(INT_MAX))));
  if (scalarTypeSize(type) > 1) {
    require(f.count("endian") == 1);
    require(f.at("endian") == (hostIsLittleEndian() ? "little" : "big"));
  }
  if (f.count("kinds")) {
    const std::vector<std::string> kinds = words(f.at("kinds"));
    require(kinds.size() == 3);
    for (const std::string& k : kinds) require(k == "domain" || k == "space" || k == "none" || k == "???");
  }
  require(f.count("line skip") == 0 || f.at("line skip") == "0");
  return dims;
}

/// Where the voxels lie: (data path, offset), checked as loadDataFile() checks a raw payload.
std::pair<fs::path, std::uint64_t> plainData(const fs::path& path, const InputFile& file, bool attached,
                                             const std::map<std::string, std::string>& f, std::uint64_t expected,
                                             const LoadOptions& options, std::optional<InputFile>& dataFile) {
  fs::path dataPath;
  std::uint64_t start = 0;
  if (f.count("data file")) {
    const std::string& name = f.at("data file");
    require(!name.empty() && name.find_first_of(" \t%") == std::string::npos && name.rfind("LIST", 0) != 0);
    try {
      dataPath = resolveDataFile(path, name, options.allowDataOutsideHeaderFolder, "data file: ");
      dataFile.emplace(dataPath);
    } catch (const InputError&) {
      throw NotPlain{};
    }
  } else {
    require(attached);
    start = file.read(0, std::min<std::uint64_t>(file.size(), kMaxPlainHeaderBytes)).find("\n\n") + 2;
  }
  const InputFile& data = dataFile ? *dataFile : file;
  require(data.size() >= start);
  const std::uint64_t remaining = data.size() - start;
  const long long byteSkip = f.count("byte skip") ? wholeNumber(f.at("byte skip"), -1) : 0;
  std::uint64_t offset = 0;
  if (byteSkip == -1) {
    require(remaining >= expected);
    offset = data.size() - expected;
  } else {
    require(remaining >= std::uint64_t(byteSkip) && remaining - std::uint64_t(byteSkip) == expected);
    offset = start + std::uint64_t(byteSkip);
  }
  return {dataFile ? dataPath : path, offset};
}

}  // namespace

std::optional<Volume> loadPlainNrrd(const fs::path& path, const LoadOptions& options) {
  glm::ivec3 dims;
  ScalarType type = ScalarType::UInt8;
  AxisPlacement placed;
  std::pair<fs::path, std::uint64_t> data;
  std::uint64_t expected = 0;
  std::optional<InputFile> file, dataFile;
  try {
    file.emplace(path);
    bool attached = false;
    const std::map<std::string, std::string> fields = plainFields(plainHeaderText(*file, attached));
    dims = plainDims(fields, type);
    expected = checkedByteCount(path, dims, type);
    placed = plainPlacement(path, fields, dims, options);
    data = plainData(path, *file, attached, fields, expected, options, dataFile);
  } catch (const NotPlain&) {
    return std::nullopt;
  } catch (const InputError&) {
    return std::nullopt;  // Teem's reader says what is wrong, as it always has
  }
  const bool aligned = data.second % scalarTypeSize(type) == 0;
  if (shouldMap(path, options, dims, type, mappableType(type) && aligned))
    return mappedVolume(path, data.first, data.second, dims, type, placed.spacing, placed.origin, options);
  // In memory, as Teem's reader has it: the voxels decoded, checked to be finite, the volume
  // remembering a detached header's data file.
  const std::string bytes = (dataFile ? *dataFile : *file).read(data.second, expected);
  std::vector<float> values = decodeVoxels(path, bytes.data(), dims, type, !hostIsLittleEndian());
  requireFinite(values, dims, path);
  const Volume volume = denseFromFile(path, dims, std::move(values), placed.spacing, placed.origin);
  return dataFile ? withDataFile(volume, data.first) : volume;
}

}  // namespace nyqvol::readers
