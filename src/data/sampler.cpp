#include <nyqvol/data/sampler.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>

namespace nyqvol {

DenseGrid denseCopy(const openvdb::FloatGrid& grid, glm::ivec3 lo, glm::ivec3 dims) {
  DenseGrid d;
  d.lo = lo;
  d.dims = dims;
  const std::size_t nx = std::size_t(dims.x), ny = std::size_t(dims.y);
  // Zeroed first (cheap on huge pages), then every element written by the task owning its slice.
  d.values = FloatBuffer(nx * ny * std::size_t(dims.z));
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
        float* row = d.values.data() + (std::size_t(k) * ny + std::size_t(j)) * nx;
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
              row[i] = data[openvdb::Index((lo.x + i) & (kLeafDim - 1)) << (2 * Leaf::LOG2DIM) | yz];
          } else {
            const float v = accessor.getValue(c);
            for (; i < runEnd; ++i) row[i] = v;
          }
        }
      }
  });
  return d;
}

DenseGrid denseCopy(const Volume& volume) { return denseCopy(*volume.data().grid, volume.indexMin(), volume.dims()); }

}  // namespace nyqvol
