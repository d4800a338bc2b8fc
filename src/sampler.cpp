#include <nyqvol/sampler.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace nyqvol {

DenseGrid denseCopy(const openvdb::FloatGrid& grid, glm::ivec3 lo, glm::ivec3 dims) {
  DenseGrid d;
  d.lo = lo;
  d.dims = dims;
  d.values.resize(std::size_t(dims.x) * std::size_t(dims.y) * std::size_t(dims.z));
  // One accessor per task, slabs of z; inactive voxels read as their stored (background) value.
  tbb::parallel_for(tbb::blocked_range<int>(0, dims.z), [&](const tbb::blocked_range<int>& r) {
    auto acc = grid.getConstAccessor();
    for (int k = r.begin(); k != r.end(); ++k)
      for (int j = 0; j < dims.y; ++j) {
        float* row = d.values.data() + (std::size_t(k) * std::size_t(dims.y) + std::size_t(j)) * std::size_t(dims.x);
        for (int i = 0; i < dims.x; ++i) row[i] = acc.getValue(openvdb::Coord(lo.x + i, lo.y + j, lo.z + k));
      }
  });
  return d;
}

DenseGrid denseCopy(const Volume& volume) { return denseCopy(*volume.data().grid, volume.indexMin(), volume.dims()); }

}  // namespace nyqvol
