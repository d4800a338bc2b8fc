// Volumes read through a memory map of their file (LoadOptions::map) or over memory lent to them
// (borrowVolume): the load-time scan, the Auto test, and the OpenVDB tree built on first use.
#include "data/readers.h"

#include "core/hash64.h"

#include <nyqvol/core/mapped_file.h>
#include <nyqvol/core/memory.h>
#include <nyqvol/data/borrowed_volume.h>
#include <nyqvol/data/vdb_grid.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <tuple>

namespace nyqvol {

namespace {

namespace fs = std::filesystem;
using namespace readers;

std::uint64_t voxelsOf(glm::ivec3 d) { return std::uint64_t(d.x) * std::uint64_t(d.y) * std::uint64_t(d.z); }

std::string gibText(double bytes) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f GiB", bytes / double(1ull << 30));
  return buf;
}

/// What one pass over the mapped voxels finds.
struct Scan {
  float minValue = std::numeric_limits<float>::infinity();
  float maxValue = -std::numeric_limits<float>::infinity();
  std::uint64_t nonzero = 0;
  std::uint64_t firstBad = std::numeric_limits<std::uint64_t>::max();  ///< lowest index of a non-finite voxel
  std::uint64_t hash = 0;  ///< MappedVoxels::contentHash of the slices scanned

  void join(const Scan& o) {
    minValue = std::min(minValue, o.minValue);
    maxValue = std::max(maxValue, o.maxValue);
    nonzero += o.nonzero;
    firstBad = std::min(firstBad, o.firstBad);
    hash += o.hash;
  }
};

/// Scans the z slices [z0, z1) of voxels `v` (slices of `slice` voxels) block by block: each
/// slice cut in pieces of kContentHashBlockBytes, the block's XXH64 seeded with its index in the
/// file and the hashes summed, so that the sum does not depend on how the blocks are shared out
/// (the thread count) and a slab's sum is its part of the file's. The block is hashed while it
/// is still in the cache from the value pass. Without `hash` (a borrowed volume: no file to key a
/// cache on) the blocks are not hashed.
template <class T>
Scan scanVoxels(const T* v, std::uint64_t slice, int z0, int z1, bool hash) {
  const std::uint64_t chunk = kContentHashBlockBytes / sizeof(T);
  const std::uint64_t perSlice = (slice + chunk - 1) / chunk;
  // About a block's worth of voxels a task at least (many blocks where slices are small).
  const std::uint64_t grain = std::max<std::uint64_t>(1, chunk / std::min(slice, chunk));
  return tbb::parallel_reduce(
      tbb::blocked_range<std::uint64_t>(std::uint64_t(z0) * perSlice, std::uint64_t(z1) * perSlice, grain), Scan{},
      [=](const tbb::blocked_range<std::uint64_t>& r, Scan s) {
        T lo = std::numeric_limits<T>::max(), hi = std::numeric_limits<T>::lowest();
        std::uint64_t nonzero = 0, sum = 0;
        for (std::uint64_t b = r.begin(); b != r.end(); ++b) {
          const std::uint64_t z = b / perSlice, c = b % perSlice;
          const std::uint64_t begin = z * slice + c * chunk, end = z * slice + std::min(slice, (c + 1) * chunk);
          if constexpr (std::is_floating_point_v<T>) {
            for (std::uint64_t n = begin; n != end; ++n)
              if (!std::isfinite(v[n])) {
                s.firstBad = std::min(s.firstBad, n);
                return s;  // the load fails: the rest of this range does not matter
              }
          }
          for (std::uint64_t n = begin; n != end; ++n) {
            const T x = v[n];
            lo = std::min(lo, x);
            hi = std::max(hi, x);
            nonzero += x != T(0);
          }
          if (hash) sum += hash64(v + begin, std::size_t(end - begin) * sizeof(T), b);
        }
        s.minValue = std::min(s.minValue, float(lo));
        s.maxValue = std::max(s.maxValue, float(hi));
        s.nonzero += nonzero;
        s.hash += sum;
        return s;
      },
      [](Scan a, const Scan& b) {
        a.join(b);
        return a;
      });
}

Scan scanMapped(const void* voxels, ScalarType type, std::uint64_t slice, int z0, int z1, bool hash = true) {
  switch (type) {
    case ScalarType::UInt8: return scanVoxels(static_cast<const std::uint8_t*>(voxels), slice, z0, z1, hash);
    case ScalarType::Int8: return scanVoxels(static_cast<const std::int8_t*>(voxels), slice, z0, z1, hash);
    case ScalarType::UInt16: return scanVoxels(static_cast<const std::uint16_t*>(voxels), slice, z0, z1, hash);
    case ScalarType::Int16: return scanVoxels(static_cast<const std::int16_t*>(voxels), slice, z0, z1, hash);
    case ScalarType::Float32: return scanVoxels(static_cast<const float*>(voxels), slice, z0, z1, hash);
    default: break;
  }
  throw std::invalid_argument("scanMapped: a type the fast path cannot read as it is");
}

/// The budget a load works under: the options', else the default.
double budgetOf(const LoadOptions& options) {
  return options.memoryBudgetBytes > 0.0 ? options.memoryBudgetBytes : defaultMemoryBudgetBytes();
}

}  // namespace

double defaultMemoryBudgetBytes() {
  const double available = availableMemoryBytes();
  return available > 0.0 ? 0.5 * available : 8.0 * double(1ull << 30);
}

namespace readers {

bool mappableType(ScalarType type) {
  switch (type) {
    case ScalarType::UInt8:
    case ScalarType::Int8:
    case ScalarType::UInt16:
    case ScalarType::Int16:
    case ScalarType::Float32: return hostIsLittleEndian() || scalarTypeSize(type) == 1;
    default: return false;
  }
}

double inMemoryLoadBytes(glm::ivec3 dims, ScalarType type) {
  const double voxels = double(voxelsOf(dims));
  return voxels * (double(scalarTypeSize(type)) + 4.0 + 4.0);
}

bool shouldMap(const fs::path& path, const LoadOptions& options, glm::ivec3 dims, ScalarType type,
               bool layoutMappable) {
  const bool mappable = layoutMappable && mappableType(type);
  if (mappable && options.map == MapMode::Always) return true;
  if (mappable && options.map == MapMode::Auto && inMemoryLoadBytes(dims, type) > budgetOf(options)) return true;
  // Loaded into memory: fail up front, naming the file, rather than in the middle of the read.
  checkMemory(inMemoryLoadBytes(dims, type),
              "loading " + quoted(path) + " into memory" +
                  (mappable ? " (--map always reads its voxels through a memory map instead)" : ""));
  return false;
}

Volume mappedVolume(const fs::path& path, const fs::path& dataPath, std::uint64_t offset, glm::ivec3 dims,
                    ScalarType type, glm::dvec3 spacing, glm::dvec3 origin, const LoadOptions& options) {
  // The placement first, by the rules a loaded volume's transform follows (one voxel is enough).
  Volume probe = [&] {
    try {
      return makeDenseVolume(glm::ivec3(1), {0.0f}, path.stem().string(), spacing, origin);
    } catch (const std::invalid_argument& e) {
      throw InputError(quoted(path) + ": " + e.what());
    }
  }();
  if (offset % scalarTypeSize(type) != 0)  // the loaders map only aligned voxels
    throw std::invalid_argument("mappedVolume: voxels at offset " + std::to_string(offset) + " are not aligned for " +
                                std::string(toString(type)));
  const std::uint64_t count = voxelsOf(dims);
  std::shared_ptr<const MappedFile> file;
  try {
    file = std::make_shared<const MappedFile>(dataPath, offset, count * scalarTypeSize(type));
  } catch (const InputError& e) {
    if (dataPath == path) throw;
    throw InputError(quoted(path) + ": data file: " + e.what());
  }
  int z0 = 0, z1 = dims.z;
  if (options.scanSlices) {
    std::tie(z0, z1) = options.scanSlices(dims);
    if (!(0 <= z0 && z0 < z1 && z1 <= dims.z))
      throw std::invalid_argument("LoadOptions::scanSlices: slices " + std::to_string(z0) + " to " +
                                  std::to_string(z1) + " of " + std::to_string(dims.z));
  }
  Scan scan = scanMapped(file->data(), type, std::uint64_t(dims.x) * std::uint64_t(dims.y), z0, z1);
  const bool nonFinite = scan.firstBad != std::numeric_limits<std::uint64_t>::max();
  if (!nonFinite && options.combineScan) options.combineScan(scan.minValue, scan.maxValue, scan.nonzero);
  if (nonFinite) {
    float bad;
    std::memcpy(&bad, file->data() + scan.firstBad * sizeof(float), sizeof bad);
    const std::string what = std::isnan(bad) ? "nan" : (bad > 0 ? "inf" : "-inf");
    throw InputError(quoted(path) + ": voxel " + voxelText(std::size_t(scan.firstBad), dims) + " is " + what +
                     " (volumes must hold finite values)");
  }
  auto mapped = std::make_shared<MappedVoxels>();
  mapped->file = file;
  mapped->voxels = file->data();
  mapped->type = type;
  mapped->spacing = spacing;
  mapped->origin = origin;
  mapped->nonzero = scan.nonzero;
  mapped->contentHash = scan.hash;  // of the slices scanned only: the cell cache checks hashedSlices
  mapped->hashedSlices = glm::ivec2(z0, z1);
  mapped->budgetBytes = budgetOf(options);

  auto data = std::make_shared<VolumeData>(probe.data());
  data->grid = nullptr;
  data->mapped = std::move(mapped);
  data->sourcePath = path;
  data->dims = dims;
  data->indexMin = glm::ivec3(0);
  data->minValue = scan.minValue;
  data->maxValue = scan.maxValue;
  if (dataPath != path) data->dataFilePath = dataPath;
  return Volume(std::move(data));
}

}  // namespace readers

bool borrowableType(ScalarType type) { return readers::mappableType(type); }

namespace {

/// borrowVolume()'s checks of its memory, in order: the type, the pointers, the alignment, the
/// dims and the size. Returns the voxel count.
std::uint64_t requireBorrowable(ScalarType type, const void* voxels, glm::ivec3 dims, const void* owner,
                                const std::string& name) {
  const std::string where = "borrowVolume '" + name + "': ";
  if (!borrowableType(type))
    throw std::invalid_argument(where + std::string(toString(type)) +
                                " voxels cannot be read as they are (uint8, int8, uint16, int16 or float32 can)");
  if (!voxels || !owner) throw std::invalid_argument(where + "the voxels and their owner must not be null");
  if (reinterpret_cast<std::uintptr_t>(voxels) % scalarTypeSize(type) != 0)
    throw std::invalid_argument(where + "the voxels are not aligned for " + std::string(toString(type)));
  if (dims.x < 1 || dims.y < 1 || dims.z < 1)
    throw std::invalid_argument(where + "dims must be at least 1 along each axis (got " + std::to_string(dims.x) + "x" +
                                std::to_string(dims.y) + "x" + std::to_string(dims.z) + ")");
  const double bytes = double(dims.x) * double(dims.y) * double(dims.z) * double(scalarTypeSize(type));
  if (bytes > double(kMaxBorrowedBytes))
    throw std::invalid_argument(where + gibText(bytes) + " of voxels, more than the " +
                                gibText(double(kMaxBorrowedBytes)) + " a volume may borrow");
  return voxelsOf(dims);
}

}  // namespace

Volume borrowVolume(ScalarType type, const void* voxels, glm::ivec3 dims, glm::dvec3 spacing, glm::dvec3 origin,
                    std::shared_ptr<const void> owner, std::string name) {
  requireBorrowable(type, voxels, dims, owner.get(), name);
  // The placement, by the rules a loaded volume's transform follows (one voxel is enough).
  const Volume probe = makeDenseVolume(glm::ivec3(1), {0.0f}, name, spacing, origin);
  const Scan scan = scanMapped(voxels, type, std::uint64_t(dims.x) * std::uint64_t(dims.y), 0, dims.z, false);
  if (scan.firstBad != std::numeric_limits<std::uint64_t>::max()) {
    const float bad = static_cast<const float*>(voxels)[scan.firstBad];
    throw std::invalid_argument(
        "borrowVolume '" + name + "': voxel " + readers::voxelText(std::size_t(scan.firstBad), dims) + " is " +
        (std::isnan(bad) ? "nan" : (bad > 0 ? "inf" : "-inf")) + " (volumes must hold finite values)");
  }
  auto mapped = std::make_shared<MappedVoxels>();
  // No file: the owner rides in the file's slot, its control block shared with a null pointer
  // (isBorrowed() tests that null), so that the memory lives exactly as long as the voxels do.
  mapped->file = std::shared_ptr<const MappedFile>(std::move(owner), nullptr);
  mapped->voxels = voxels;
  mapped->type = type;
  mapped->spacing = spacing;
  mapped->origin = origin;
  mapped->nonzero = scan.nonzero;
  mapped->hashedSlices = glm::ivec2(0);  // no content hash: nothing to key a cache file on
  mapped->budgetBytes = defaultMemoryBudgetBytes();

  auto data = std::make_shared<VolumeData>(probe.data());
  data->grid = nullptr;
  data->mapped = std::move(mapped);
  data->dims = dims;
  data->indexMin = glm::ivec3(0);
  data->minValue = scan.minValue;
  data->maxValue = scan.maxValue;
  return Volume(std::move(data));
}

bool isBorrowed(const Volume& volume) {
  const auto& mapped = volume.data().mapped;
  return mapped && !mapped->file;
}

openvdb::FloatGrid::ConstPtr VolumeData::treePtr() const {
  if (grid) return grid;
  const MappedVoxels& m = *mapped;
  std::lock_guard<std::mutex> lock(m.mutex);
  if (m.tree) return m.tree;
  const double need = double(voxelsOf(dims)) * 8.5;  // the decoded floats, then the tree (~4.5 a voxel)
  if (need > m.budgetBytes)
    throw std::invalid_argument(readers::quoted(sourcePath.empty() ? name : sourcePath.string()) +
                                ": this needs the volume as an OpenVDB tree in memory (about " + gibText(need) +
                                " to build), more than the memory budget of " + gibText(m.budgetBytes) +
                                "; the fast integrator renders it from the mapped file (uniform, global and the "
                                "paper's adaptive sampling), or raise --memory-budget");
  const std::vector<float> values = readers::decodeVoxels(sourcePath.empty() ? fs::path(name) : sourcePath,
                                                          static_cast<const char*>(m.voxels), dims, m.type, false);
  m.tree = makeDenseVolume(dims, values, name, m.spacing, m.origin).data().grid;
  return m.tree;
}

}  // namespace nyqvol
