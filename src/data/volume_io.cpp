#include "data/dicom_io.h"
#include "data/readers.h"

#include <nyqvol/core/io.h>
#include <nyqvol/data/vdb_grid.h>

#include <openvdb/io/File.h>
#include <openvdb/io/GridDescriptor.h>
#include <openvdb/io/io.h>
#include <openvdb/tools/Dense.h>
#include <openvdb/tools/LevelSetUtil.h>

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

// The helpers readers.h declares, shared with the readers in their own files.
namespace readers {

std::string quoted(const fs::path& p) { return "'" + p.string() + "'"; }

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return s;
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

Volume withLoadNote(const Volume& volume, std::string note) {
  auto data = std::make_shared<VolumeData>(volume.data());
  data->loadNote = std::move(note);
  return Volume(std::move(data));
}

Volume withDataFile(const Volume& volume, fs::path dataFile) {
  auto data = std::make_shared<VolumeData>(volume.data());
  data->dataFilePath = std::move(dataFile);
  return Volume(std::move(data));
}

Volume withOtherInputFiles(const Volume& volume, std::vector<fs::path> files) {
  auto data = std::make_shared<VolumeData>(volume.data());
  data->otherInputFiles = std::move(files);
  return Volume(std::move(data));
}

AxisPlacement axisPlacement(const fs::path& path, const glm::dmat4& m, glm::ivec3 dims, const std::string& what) {
  AxisPlacement p;
  // A Volume built from a file has a diagonal transform: a rotation (or an axis swap) cannot be
  // kept, so it is refused rather than dropped; a negative entry is kept as a mirrored axis.
  constexpr double kAxisAlignedTolerance = 1e-9;  // relative; beyond rounding of printed values
  for (int a = 0; a < 3; ++a) {
    const glm::dvec3 v(m[a]);
    const double len = glm::length(v);
    if (!std::isfinite(len) || !(len > 0.0))
      throw InputError(quoted(path) + ": " + what + " has a zero or non-finite direction for axis " +
                       std::to_string(a));
    for (int b = 0; b < 3; ++b)
      if (b != a && std::abs(v[b]) > kAxisAlignedTolerance * len)
        throw InputError(quoted(path) + ": " + what + " is not axis aligned (axis " + std::to_string(a) +
                         " points along (" + numberText(v.x) + "," + numberText(v.y) + "," + numberText(v.z) +
                         ")); only diagonal directions, positive or negative, are supported");
    p.spacing[a] = len;
    p.mirrored[a] = v[a] < 0.0;
    p.origin[a] = m[3][a];
    if (p.mirrored[a]) p.origin[a] -= double(dims[a] - 1) * len;
    if (!std::isfinite(p.origin[a])) throw InputError(quoted(path) + ": " + what + " has a non-finite origin");
  }
  return p;
}

std::string sizeProblem(const fs::path& path, std::uint64_t actual, std::uint64_t expected, glm::ivec3 dims,
                        ScalarType type, const char* what) {
  const std::string tail = std::to_string(actual) + " bytes, expected " + std::to_string(expected) + " for " +
                           dimsText(dims) + " " + std::string(toString(type));
  if (actual < expected) return quoted(path) + ": truncated: " + std::string(what) + tail;
  return quoted(path) + ": size does not match the dims and type: " + std::string(what) + tail +
         " (too large: check the dims and voxel type)";
}

}  // namespace readers

namespace {

using namespace readers;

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
    throw std::invalid_argument(quoted(path) + ": raw dims " + dimsText(*options.rawDims) + " contradict the dims " +
                                dimsText(parsed->dims) + " in the file's name (give the name's dims, or none)");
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
    throw std::invalid_argument(quoted(path) + ": raw type " + std::string(toString(*type)) + " contradicts the type " +
                                std::string(toString(*namedType)) +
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
  if (shouldMap(path, options, *dims, *type))
    return mappedVolume(path, path, 0, *dims, *type, options.spacing.value_or(glm::dvec3(1.0)),
                        options.origin.value_or(glm::dvec3(0.0)), options);
  const std::string bytes = file.readAll();
  std::vector<float> values = decodeVoxels(path, bytes.data(), *dims, *type, false);
  return denseFromFile(path, *dims, std::move(values), options.spacing.value_or(glm::dvec3(1.0)),
                       options.origin.value_or(glm::dvec3(0.0)));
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
        throw InputError(quoted(shown) + ": truncated: the file is " + std::to_string(fileSize) +
                         " bytes and ends before grid " + std::to_string(g + 1) + " of " + std::to_string(count));
      openvdb::io::GridDescriptor gd;
      gd.read(in);
      if (!in)
        throw InputError(quoted(shown) + ": truncated: the file ends inside the description of grid " +
                         std::to_string(g + 1) + " of " + std::to_string(count));
      const std::int64_t end = gd.getEndPos();
      if (end < 0 || std::uint64_t(end) > fileSize)
        throw InputError(quoted(shown) + ": truncated: grid '" + gd.gridName() + "' ends at byte " +
                         std::to_string(end) + " but the file has " + std::to_string(fileSize) + " bytes");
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

/// The name of the grid to load: the one options.gridName names (which must hold scalars), or else
/// the first float grid, or else the first scalar grid of any type.
std::string chosenGridName(const fs::path& path, const std::vector<GridInfo>& infos, const LoadOptions& options) {
  if (!options.gridName.empty()) {
    const auto it =
        std::find_if(infos.begin(), infos.end(), [&](const GridInfo& g) { return g.name == options.gridName; });
    if (it == infos.end())
      throw InputError(quoted(path) + ": no grid named '" + options.gridName + "' (the file has: " + gridList(infos) +
                       ")");
    if (!isScalarGridType(it->valueType))
      throw InputError(quoted(path) + ": grid '" + it->name + "' holds " + it->valueType +
                       " values, not scalars (the file has: " + gridList(infos) +
                       "; allowed value types: float, double, int32, int64, bool)");
    return it->name;
  }
  auto it = std::find_if(infos.begin(), infos.end(), [](const GridInfo& g) { return g.valueType == "float"; });
  if (it == infos.end())
    it = std::find_if(infos.begin(), infos.end(), [](const GridInfo& g) { return isScalarGridType(g.valueType); });
  if (it == infos.end())
    throw InputError(quoted(path) + ": no scalar grid to load (the file has: " + gridList(infos) +
                     "; allowed value types: float, double, int32, int64, bool)");
  return it->name;
}

/// Reads the chosen grid of the file opened as input, after checking the file is whole; infos
/// receives every grid's name and value type. OpenVDB's own errors become InputError.
openvdb::GridBase::Ptr readChosenGrid(const fs::path& path, const InputFile& input, const LoadOptions& options,
                                      std::vector<GridInfo>& infos) {
  const fs::path readable = input.pinnedPath();
  try {
    VdbLayout().checkComplete(path, readable, input.size());
    openvdb::io::File file(readable.string());
    // No delayed loading: the grid must not depend on the file staying unchanged after loading.
    file.open(false);
    const openvdb::GridPtrVecPtr metas = file.readAllGridMetadata();
    for (const auto& g : *metas) infos.push_back({g->getName(), g->valueType()});
    if (infos.empty()) throw InputError(quoted(path) + ": holds no grids");
    const std::string chosen = chosenGridName(path, infos, options);
    openvdb::GridBase::Ptr base = file.readGrid(chosen);
    file.close();
    return base;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(quoted(path) + ": cannot read the OpenVDB file (" +
                     withShownName(clipped(e.what(), 400), readable, path) + ")");
  }
}

/// The grid as float values: float grids as they are, double, int32, int64 and bool grids converted.
openvdb::FloatGrid::Ptr asFloatGrid(const fs::path& path, const openvdb::GridBase::Ptr& base,
                                    const std::vector<GridInfo>& infos) {
  openvdb::FloatGrid::Ptr grid;
  if (auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(base))
    grid = g;
  else if (auto d = openvdb::gridPtrCast<openvdb::DoubleGrid>(base))
    grid = convertToFloat(*d);
  else if (auto i = openvdb::gridPtrCast<openvdb::Int32Grid>(base))
    grid = convertToFloat(*i);
  else if (auto l = openvdb::gridPtrCast<openvdb::Int64Grid>(base))
    grid = convertToFloat(*l);
  else if (auto b = openvdb::gridPtrCast<openvdb::BoolGrid>(base))
    grid = convertToFloat(*b);
  if (!grid)
    throw InputError(quoted(path) + ": grid '" + (base ? clipped(base->getName()) : std::string()) + "' of type '" +
                     (base ? clipped(base->type()) : std::string("?")) +
                     "' cannot be converted to float (the file has: " + gridList(infos) + ")");
  return grid;
}

/// A level set holds signed distances of a narrow band, not densities: rendered as they are, the
/// outside (positive distances) would be the dense part. It becomes the fog volume of its inside.
/// Returns the load note that says so, or "" for a grid that is not a level set.
std::string levelSetToFog(const fs::path& path, openvdb::FloatGrid& grid) {
  if (grid.getGridClass() != openvdb::GRID_LEVEL_SET) return {};
  const float band = grid.background();
  if (!std::isfinite(band) || !(band > 0.0f))
    throw InputError(quoted(path) + ": grid '" + clipped(grid.getName()) + "' is a level set with background " +
                     numberText(band) + " (its narrow band's half width must be finite and > 0)");
  openvdb::tools::sdfToFogVolume(grid);
  return "level set (signed distances) converted to a fog volume: 0 outside, rising to 1 at " + numberText(band) +
         " world units inside the surface";
}

Volume loadVdb(const fs::path& path, const LoadOptions& options) {
  initializeOpenVdb();
  // Opened (and checked to be a regular file) here; OpenVDB then opens the same file through
  // its /proc/self/fd name, so nothing swapped in at path meanwhile is read.
  const InputFile input(path);
  std::vector<GridInfo> infos;
  const openvdb::GridBase::Ptr base = readChosenGrid(path, input, options, infos);
  const openvdb::FloatGrid::Ptr grid = asFloatGrid(path, base, infos);
  const std::string note = levelSetToFog(path, *grid);
  const Volume volume = volumeFromGrid(grid, path.stem().string(), std::nullopt, path, std::move(infos));
  return note.empty() ? volume : withLoadNote(volume, note);
}

/// The domain box as a dense x-fastest float array.
std::vector<float> denseDomain(const Volume& volume) {
  const glm::ivec3 lo = volume.indexMin();
  const glm::ivec3 hi = lo + volume.dims() - 1;
  const openvdb::CoordBBox box(openvdb::Coord(lo.x, lo.y, lo.z), openvdb::Coord(hi.x, hi.y, hi.z));
  std::vector<float> values(std::size_t(voxelCount(volume.dims())));
  openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box, values.data());
  openvdb::tools::copyToDense(volume.data().tree(), dense);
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
  if (ret != Z_STREAM_END)
    throw InputError(quoted(path) + ": gzip compression failed (zlib " + std::to_string(ret) + ")");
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
  const bool nifti = isNiftiName(path);
  const bool meta = isMetaImageName(path);
  const bool tiff = !vdb && !nrrd && !nifti && !meta && isTiffStackName(path);
  checkRawOptions(options);
  checkPlacementOptions(options);
  if (options.frame && !nifti)
    throw std::invalid_argument(quoted(path) + ": a frame applies to 4D NIfTI files (.nii, .nii.gz) only");
  if (options.channel && !tiff)
    throw std::invalid_argument(quoted(path) + ": a channel applies to TIFF files (ImageJ hyperstacks) only");
  // A missing path gets its own message rather than the raw naming rules' (after the options'
  // contradictions, which do not depend on the file).
  const auto requireExists = [&] {
    std::error_code ec;
    if (!fs::exists(fs::symlink_status(path, ec))) throw InputError(quoted(path) + ": no such file or folder");
  };
  if (!vdb && !nrrd && !nifti && !meta && !tiff && isDicomInput(path)) {
    if (options.rawDims || options.rawType || options.spacing || options.origin || !options.gridName.empty())
      throw std::invalid_argument(quoted(path) +
                                  ": raw dims, type, spacing, origin and grid names do not apply to "
                                  "DICOM (its files carry their own geometry)");
    requireExists();
    return loadDicom(path, options);
  }
  if (!options.seriesUid.empty())
    throw std::invalid_argument(quoted(path) + ": a series UID applies to DICOM inputs only");
  if (options.skipBadDicomFiles)
    throw std::invalid_argument(quoted(path) + ": skipping unreadable DICOM files applies to DICOM inputs only");
  if ((vdb || nrrd || nifti || meta || tiff) && (options.rawDims || options.rawType))
    throw std::invalid_argument(quoted(path) + ": raw dims and type apply to raw files only (this is a " + ext +
                                " file, which carries its own)");
  if (!vdb && !options.gridName.empty())
    throw std::invalid_argument(quoted(path) + ": a grid name applies to .vdb files only");
  if (vdb && (options.spacing || options.origin))
    throw std::invalid_argument(quoted(path) +
                                ": spacing and origin cannot be set for a .vdb file "
                                "(its grid carries its own transform)");

  // Each reader opens its file as an InputFile, which refuses what is missing, a folder or not a
  // regular file before reading it.
  requireExists();
  if (vdb) return loadVdb(path, options);
  if (nrrd) return loadNrrd(path, options);
  if (nifti) return loadNifti(path, options);
  if (meta) return loadMetaImage(path, options);
  if (tiff) return loadTiffStack(path, options);
  // Raw: the raw-like extensions (and an .img without a header beside it), a name without an
  // extension, or any name whose dims and type are given; any other extension is a format nyqvol
  // does not read, and says so rather than asking for a raw file's name.
  const bool rawName = ext == ".raw" || ext == ".bin" || ext == ".dat" || ext == ".img" || ext.empty();
  if (!rawName && !(options.rawDims && options.rawType))
    throw InputError(
        quoted(path) + ": format not supported (" + ext +
        "); nyqvol reads .raw (NAME_XxYxZ_TYPE.raw, or .raw/.bin/.dat with --dims and --type), "
        ".nrrd/.nhdr, .nii/.nii.gz/.hdr/.img, .mhd/.mha, .tif/.tiff, DICOM (.dcm, DICOMDIR, folders), .vdb");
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
    throw InputError(quoted(path) + ": spacing " + vectorText(s) +
                     " is finer than an OpenVDB transform can hold "
                     "(voxel volume below " +
                     limit.str() + "); write .nrrd instead");
  }
  initializeOpenVdb();
  // A shallow copy shares the (read-only) tree, so renaming it does not touch the volume's grid.
  openvdb::FloatGrid::Ptr grid = openvdb::ConstPtrCast<openvdb::FloatGrid>(volume.data().treePtr())->copy();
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
