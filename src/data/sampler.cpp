#include <nyqvol/data/sampler.h>

#include <openvdb/tools/Dense.h>

namespace nyqvol {

DenseGrid denseCopy(const openvdb::FloatGrid& grid, glm::ivec3 lo, glm::ivec3 dims) {
  DenseGrid d;
  d.lo = lo;
  d.dims = dims;
  d.values.resize(std::size_t(dims.x) * std::size_t(dims.y) * std::size_t(dims.z));
  // OpenVDB's leaf-wise parallel copy (inactive voxels read as the value they hold); our layout
  // is x fastest, which is OpenVDB's LayoutXYZ.
  const openvdb::CoordBBox box(openvdb::Coord(lo.x, lo.y, lo.z),
                               openvdb::Coord(lo.x + dims.x - 1, lo.y + dims.y - 1, lo.z + dims.z - 1));
  openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box, d.values.data());
  openvdb::tools::copyToDense(grid, dense);
  return d;
}

DenseGrid denseCopy(const Volume& volume) { return denseCopy(*volume.data().grid, volume.indexMin(), volume.dims()); }

}  // namespace nyqvol
