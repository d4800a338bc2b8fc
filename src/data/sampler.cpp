#include <nyqvol/data/sampler.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <openvdb/tree/LeafManager.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace nyqvol {

namespace {

/// Copies the box into `out` (x fastest), converting each value to T.
template <class T>
void copyBox(const openvdb::FloatGrid& grid, glm::ivec3 lo, glm::ivec3 dims, T* out) {
  const std::size_t nx = std::size_t(dims.x), ny = std::size_t(dims.y);
  // Rows of x in parallel slices of z, each task with its own accessor. A row is read leaf by
  // leaf: within a leaf the 8 x positions of a row sit 64 values apart (LeafNode's offset is
  // x << 6 | y << 3 | z), read straight from its buffer; where no leaf exists the tile or
  // background value fills the run. 3-4x faster than tools::copyToDense into an x-fastest Dense,
  // which visits voxel by voxel, and the same values (inactive voxels read as the value they hold).
  using Leaf = openvdb::FloatGrid::TreeType::LeafNodeType;
  constexpr int kLeafDim = int(Leaf::DIM);
  tbb::parallel_for(tbb::blocked_range<int>(0, dims.z, 1), [&](const tbb::blocked_range<int>& range) {
    auto accessor = grid.getConstAccessor();
    for (int k = range.begin(); k != range.end(); ++k)
      for (int j = 0; j < dims.y; ++j) {
        T* row = out + (std::size_t(k) * ny + std::size_t(j)) * nx;
        const int y = lo.y + j, z = lo.z + k;
        int i = 0;
        while (i < dims.x) {
          const int x = lo.x + i;
          const int runEnd = std::min(dims.x, i + (kLeafDim - (x & (kLeafDim - 1))));  // to the leaf's end
          const openvdb::Coord c(x, y, z);
          if (const Leaf* leaf = accessor.probeConstLeaf(c)) {
            const float* data = leaf->buffer().data();
            const openvdb::Index yz = openvdb::Index((y & (kLeafDim - 1)) << Leaf::LOG2DIM | (z & (kLeafDim - 1)));
            for (; i < runEnd; ++i)
              row[i] = T(data[openvdb::Index((lo.x + i) & (kLeafDim - 1)) << (2 * Leaf::LOG2DIM) | yz]);
          } else {
            const T v = T(accessor.getValue(c));
            for (; i < runEnd; ++i) row[i] = v;
          }
        }
      }
  });
}

/// Range and integrality of a run of values.
struct ValueScan {
  float lo = std::numeric_limits<float>::infinity();
  float hi = -std::numeric_limits<float>::infinity();
  bool integral = true;
  void add(float v) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
    // NaN fails the comparison; -0 would come back as +0 from an integer.
    integral = integral && v == std::nearbyint(v) && !(v == 0.0f && std::signbit(v));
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
        for (std::size_t n = r.begin(); n != r.end() && s.integral; ++n) {
          const float* data = leaves.leaf(n).buffer().data();
          for (openvdb::Index i = 0; i < Tree::LeafNodeType::SIZE; ++i) s.add(data[i]);
        }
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
  // Zeroed first (cheap on huge pages), then every element written by the task owning its slice.
  const std::size_t n = std::size_t(dims.x) * std::size_t(dims.y) * std::size_t(dims.z);
  switch (storage) {
    case VoxelStorage::UInt8: d.u8 = LargeBuffer<std::uint8_t>(n); copyBox(grid, lo, dims, d.u8.data()); break;
    case VoxelStorage::Int8: d.i8 = LargeBuffer<std::int8_t>(n); copyBox(grid, lo, dims, d.i8.data()); break;
    case VoxelStorage::UInt16: d.u16 = LargeBuffer<std::uint16_t>(n); copyBox(grid, lo, dims, d.u16.data()); break;
    case VoxelStorage::Int16: d.i16 = LargeBuffer<std::int16_t>(n); copyBox(grid, lo, dims, d.i16.data()); break;
    case VoxelStorage::Float32: d.values = FloatBuffer(n); copyBox(grid, lo, dims, d.values.data()); break;
  }
  return d;
}

DenseGrid denseCopy(const Volume& volume) {
  const openvdb::FloatGrid& grid = *volume.data().grid;
  return denseCopy(grid, volume.indexMin(), volume.dims(), nativeStorage(grid));
}

}  // namespace nyqvol
