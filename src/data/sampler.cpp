#include <nyqvol/data/sampler.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <openvdb/tree/LeafManager.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>

namespace nyqvol {

namespace {

/// Copies the box into `out` (x fastest), converting each value to T. Leaf block by leaf block:
/// each task owns the rows of one 8 x 8 (y, z) column of blocks and walks it along x, copying a
/// leaf's values straight from its buffer (offset x << 6 | y << 3 | z) into 64 row runs, or
/// filling the runs with the tile or background value where no leaf exists. Every element is
/// written once, by one task. The same values as tools::copyToDense (inactive voxels read as the
/// value they hold), several times faster: it visits voxel by voxel through an accessor.
template <class T>
void copyBox(const openvdb::FloatGrid& grid, glm::ivec3 lo, glm::ivec3 dims, T* out) {
  using Leaf = openvdb::FloatGrid::TreeType::LeafNodeType;
  static_assert(Leaf::LOG2DIM == 3, "8^3 leaves");
  const std::size_t nx = std::size_t(dims.x), ny = std::size_t(dims.y);
  const glm::ivec3 hi = lo + dims - 1;
  const auto floor8 = [](int v) { return v & ~7; };  // two's complement: -3 -> -8
  const glm::ivec3 b0(floor8(lo.x), floor8(lo.y), floor8(lo.z));
  const int blocksY = (floor8(hi.y) - b0.y) / 8 + 1, blocksZ = (floor8(hi.z) - b0.z) / 8 + 1;
  tbb::parallel_for(tbb::blocked_range<int>(0, blocksY * blocksZ, 4), [&](const tbb::blocked_range<int>& range) {
    auto accessor = grid.getConstAccessor();
    for (int b = range.begin(); b != range.end(); ++b) {
      const int by = b0.y + 8 * (b % blocksY), bz = b0.z + 8 * (b / blocksY);
      const int y0 = std::max(by, lo.y), y1 = std::min(by + 7, hi.y);
      const int z0 = std::max(bz, lo.z), z1 = std::min(bz + 7, hi.z);
      for (int bx = b0.x; bx <= hi.x; bx += 8) {
        const int x0 = std::max(bx, lo.x), x1 = std::min(bx + 7, hi.x);
        const openvdb::Coord c(bx, by, bz);
        const Leaf* leaf = accessor.probeConstLeaf(c);
        const float* data = leaf ? leaf->buffer().data() : nullptr;
        const T fill = leaf ? T() : T(accessor.getValue(c));
        for (int z = z0; z <= z1; ++z)
          for (int y = y0; y <= y1; ++y) {
            T* row = out + (std::size_t(z - lo.z) * ny + std::size_t(y - lo.y)) * nx + std::size_t(x0 - lo.x);
            if (data) {
              const float* src = data + (((y & 7) << 3) | (z & 7));
              for (int x = x0; x <= x1; ++x) *row++ = T(src[(x & 7) << 6]);
            } else {
              std::fill(row, row + (x1 - x0 + 1), fill);
            }
          }
      }
    }
  });
}

/// Whether v is an integer that a 16-bit (or narrower) integer type holds and gives back as the
/// same float: it equals its truncation after clamping to +-65536 (beyond that it is no 16-bit
/// integer, integral or not, and the storage is float either way), and it is not -0 (told by its
/// bits: an integer would come back as +0). NaN equals nothing. No calls or branches, so the
/// leaf loop below vectorises.
inline bool holdsAsInteger(float v) {
  const float c = std::min(std::max(v, -65536.0f), 65536.0f);
  std::uint32_t bits;
  std::memcpy(&bits, &v, sizeof bits);
  return (float(int(c)) == v) & (bits != 0x80000000u);
}

/// Range and integrality of a run of values.
struct ValueScan {
  float lo = std::numeric_limits<float>::infinity();
  float hi = -std::numeric_limits<float>::infinity();
  bool integral = true;
  void add(float v) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
    integral = integral && holdsAsInteger(v);
  }
  /// add() over a leaf's 512 values, in one loop without branches (vectorised).
  void addLeaf(const float* values) {
    constexpr int kSize = int(openvdb::FloatTree::LeafNodeType::SIZE);
    float a = lo, b = hi;
    int whole = 1;
    for (int i = 0; i < kSize; ++i) {
      const float v = values[i];
      a = std::min(a, v);
      b = std::max(b, v);
      whole &= int(holdsAsInteger(v));
    }
    lo = a;
    hi = b;
    integral = integral && whole != 0;
  }
  void join(const ValueScan& o) {
    lo = std::min(lo, o.lo);
    hi = std::max(hi, o.hi);
    integral = integral && o.integral;
  }
};

}  // namespace

std::string_view toString(VoxelStorage storage) {
  switch (storage) {
    case VoxelStorage::UInt8: return "uint8";
    case VoxelStorage::Int8: return "int8";
    case VoxelStorage::UInt16: return "uint16";
    case VoxelStorage::Int16: return "int16";
    case VoxelStorage::Float32: break;
  }
  return "float32";
}

std::size_t voxelBytes(VoxelStorage storage) {
  switch (storage) {
    case VoxelStorage::UInt8:
    case VoxelStorage::Int8: return 1;
    case VoxelStorage::UInt16:
    case VoxelStorage::Int16: return 2;
    case VoxelStorage::Float32: break;
  }
  return 4;
}

VoxelStorage nativeStorage(const openvdb::FloatGrid& grid) {
  using Tree = openvdb::FloatGrid::TreeType;
  ValueScan scan;
  scan.add(grid.background());
  // Tiles: every level above the leaves.
  auto it = grid.tree().cbeginValueAll();
  it.setMaxDepth(Tree::ValueAllCIter::LEAF_DEPTH - 1);
  for (; it; ++it) {
    scan.add(*it);
    if (!scan.integral) return VoxelStorage::Float32;
  }
  openvdb::tree::LeafManager<const Tree> leaves(grid.tree());
  const ValueScan leafScan = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, leaves.leafCount(), 64), ValueScan{},
      [&](const tbb::blocked_range<std::size_t>& r, ValueScan s) {
        for (std::size_t n = r.begin(); n != r.end() && s.integral; ++n) s.addLeaf(leaves.leaf(n).buffer().data());
        return s;
      },
      [](ValueScan a, const ValueScan& b) {
        a.join(b);
        return a;
      });
  scan.join(leafScan);
  if (!scan.integral) return VoxelStorage::Float32;
  if (scan.lo >= 0.0f && scan.hi <= 255.0f) return VoxelStorage::UInt8;
  if (scan.lo >= -128.0f && scan.hi <= 127.0f) return VoxelStorage::Int8;
  if (scan.lo >= 0.0f && scan.hi <= 65535.0f) return VoxelStorage::UInt16;
  if (scan.lo >= -32768.0f && scan.hi <= 32767.0f) return VoxelStorage::Int16;
  return VoxelStorage::Float32;
}

DenseGrid denseCopy(const openvdb::FloatGrid& grid, glm::ivec3 lo, glm::ivec3 dims, VoxelStorage storage) {
  DenseGrid d;
  d.lo = lo;
  d.dims = dims;
  d.storage = storage;
  // Left uninitialised (LargeAllocator), then every element written once by the task owning it.
  const std::size_t n = std::size_t(dims.x) * std::size_t(dims.y) * std::size_t(dims.z);
  const auto fill = [&](auto& buffer) {
    buffer.resize(n);
    copyBox(grid, lo, dims, buffer.data());
  };
  switch (storage) {
    case VoxelStorage::UInt8: fill(d.u8); break;
    case VoxelStorage::Int8: fill(d.i8); break;
    case VoxelStorage::UInt16: fill(d.u16); break;
    case VoxelStorage::Int16: fill(d.i16); break;
    case VoxelStorage::Float32: fill(d.values); break;
  }
  return d;
}

void copyBoxAs(const openvdb::FloatGrid& grid, glm::ivec3 lo, glm::ivec3 dims, VoxelStorage storage, void* out) {
  switch (storage) {
    case VoxelStorage::UInt8: return copyBox(grid, lo, dims, static_cast<std::uint8_t*>(out));
    case VoxelStorage::Int8: return copyBox(grid, lo, dims, static_cast<std::int8_t*>(out));
    case VoxelStorage::UInt16: return copyBox(grid, lo, dims, static_cast<std::uint16_t*>(out));
    case VoxelStorage::Int16: return copyBox(grid, lo, dims, static_cast<std::int16_t*>(out));
    case VoxelStorage::Float32: break;
  }
  copyBox(grid, lo, dims, static_cast<float*>(out));
}

DenseGrid denseCopy(const Volume& volume) {
  const openvdb::FloatGrid& grid = volume.data().tree();
  return denseCopy(grid, volume.indexMin(), volume.dims(), nativeStorage(grid));
}

}  // namespace nyqvol
