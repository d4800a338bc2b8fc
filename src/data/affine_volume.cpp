// Volumes placed by a file's whole affine index-to-world map (NIfTI's sform or qform, MetaImage's
// TransformMatrix): axis swaps and mirrors are applied by reordering the voxels, anything oblique
// is kept as the grid's affine map, as DICOM's oblique series are.
#include "data/readers.h"

#include <nyqvol/core/io.h>
#include <nyqvol/data/vdb_grid.h>

#include <openvdb/tools/Dense.h>

#include <cmath>
#include <string>

namespace nyqvol::readers {

namespace fs = std::filesystem;

namespace {

std::string vectorText(const glm::dvec3& v) {
  return "(" + numberText(v.x) + "," + numberText(v.y) + "," + numberText(v.z) + ")";
}

// How the file's index axes lie in the world: file axis a runs along world axis axis[a], mirrored
// when negative[a]; aligned when every axis is one world axis (up to the tolerance) and no two share
// one.
struct AxisMap {
  glm::ivec3 axis{0};
  glm::bvec3 negative{false};
  bool aligned = true;
};

// Off-axis direction components at most alignedTolerance of the direction's length count as zero
// (rounding of printed or float32-stored values); anything more is kept in the affine map, so no
// voxel moves from where the file puts it by more than that fraction of the volume's extent.
AxisMap axisMap(const fs::path& path, const glm::dmat4& m, const std::string& what, double alignedTolerance) {
  AxisMap map;
  for (int a = 0; a < 3; ++a) {
    const glm::dvec3 v(m[a]);
    const double len = glm::length(v);
    if (!std::isfinite(len) || !(len > 0.0))
      throw InputError(quoted(path) + ": " + what + " has a zero or non-finite direction for axis " +
                       std::to_string(a) + " " + vectorText(v));
    int b = 0;
    for (int c = 1; c < 3; ++c)
      if (std::abs(v[c]) > std::abs(v[b])) b = c;
    for (int c = 0; c < 3; ++c)
      if (c != b && std::abs(v[c]) > alignedTolerance * len) map.aligned = false;
    map.axis[a] = b;
    map.negative[a] = v[b] < 0.0;
  }
  return map;
}

// The voxels of a dims-sized file grid moved to the world-ordered out-sized grid.
std::vector<float> reorderedToWorld(const std::vector<float>& values, glm::ivec3 dims, glm::ivec3 out,
                                    const AxisMap& map) {
  std::vector<float> reordered(values.size());
  const std::size_t stride[3] = {1, std::size_t(out.x), std::size_t(out.x) * std::size_t(out.y)};
  std::size_t n = 0;
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i, ++n) {
        const int idx[3] = {i, j, k};
        std::size_t at = 0;
        for (int a = 0; a < 3; ++a)
          at += stride[map.axis[a]] * std::size_t(map.negative[a] ? dims[a] - 1 - idx[a] : idx[a]);
        reordered[at] = values[n];
      }
  return reordered;
}

// File axis a runs along world axis axis[a]: the voxels are reordered so that the volume's
// axes are the world's, with positive spacing; every voxel keeps its world position.
Volume alignedVolume(const fs::path& path, glm::ivec3 dims, std::vector<float> values, const glm::dmat4& m,
                     const AxisMap& map, const glm::dvec3& first, const std::optional<glm::dvec3>& originOverride,
                     const std::string& nameIn) {
  glm::ivec3 out(0);
  glm::dvec3 spacing(0.0), origin = first;
  for (int a = 0; a < 3; ++a) {
    out[map.axis[a]] = dims[a];
    spacing[map.axis[a]] = glm::length(glm::dvec3(m[a]));
    if (map.negative[a]) origin[map.axis[a]] += double(dims[a] - 1) * m[a][map.axis[a]];
  }
  if (map.axis != glm::ivec3(0, 1, 2) || glm::any(map.negative)) values = reorderedToWorld(values, dims, out, map);
  if (nameIn.empty()) return denseFromFile(path, out, std::move(values), spacing, originOverride.value_or(origin));
  try {
    return withSource(makeDenseVolume(out, values, nameIn, spacing, originOverride.value_or(origin)), path);
  } catch (const std::invalid_argument& e) {
    throw InputError(quoted(path) + ": " + e.what());
  }
}

// Gives the grid the affine map as its OpenVDB linear transform.
void setAffineTransform(openvdb::FloatGrid& grid, const fs::path& path, const glm::dmat4& map,
                        const std::string& what) {
  openvdb::Mat4d vm = openvdb::Mat4d::identity();
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 3; ++r) vm(c, r) = map[c][r];  // OpenVDB: row vectors, translation in row 3
  try {
    grid.setTransform(openvdb::math::Transform::createLinearTransform(vm));
  } catch (const openvdb::Exception& e) {
    throw InputError(quoted(path) + ": " + what + " cannot be held by an OpenVDB transform (" + e.what() + ")");
  }
}

// Oblique: the grid keeps the file's index order and carries the affine map.
Volume obliqueVolume(const fs::path& path, glm::ivec3 dims, std::vector<float> values, const glm::dmat4& m,
                     const std::string& what, const std::optional<glm::dvec3>& originOverride,
                     const std::string& name) {
  glm::dmat4 map = m;
  if (originOverride) map[3] = glm::dvec4(*originOverride, 1.0);
  const double det = std::abs(glm::determinant(glm::dmat3(map)));
  if (!std::isfinite(det) || !(det >= kMinVdbVoxelVolume))
    throw InputError(quoted(path) + ": " + what + ": voxel volume " + numberText(det) +
                     " is too small or not finite (the directions are degenerate)");
  initializeOpenVdb();
  const openvdb::CoordBBox box(openvdb::Coord(0), openvdb::Coord(dims.x - 1, dims.y - 1, dims.z - 1));
  auto grid = openvdb::FloatGrid::create(0.0f);
  {
    openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box, values.data());
    openvdb::tools::copyFromDense(dense, *grid, 0.0f);
  }
  values = std::vector<float>();
  setAffineTransform(*grid, path, map, what);
  grid->setName("density");
  grid->setGridClass(openvdb::GRID_FOG_VOLUME);
  try {
    return volumeFromGrid(grid, name, box, path);
  } catch (const std::invalid_argument& e) {
    throw InputError(quoted(path) + ": " + e.what());
  }
}

}  // namespace

// Aligned maps become a dense volume in world axis order, oblique ones a grid carrying the map.
Volume placedVolume(const fs::path& path, glm::ivec3 dims, std::vector<float> values, const glm::dmat4& m,
                    const std::string& what, const std::optional<glm::dvec3>& originOverride, double alignedTolerance,
                    const std::string& nameIn) {
  const std::string name = nameIn.empty() ? path.stem().string() : nameIn;
  requireFinite(values, dims, path);  // names the file's voxel, before any reordering
  AxisMap map = axisMap(path, m, what, alignedTolerance);
  const glm::dvec3 first(m[3]);
  if (!std::isfinite(first.x) || !std::isfinite(first.y) || !std::isfinite(first.z))
    throw InputError(quoted(path) + ": " + what + " has a non-finite origin");
  map.aligned = map.aligned && map.axis.x != map.axis.y && map.axis.y != map.axis.z && map.axis.x != map.axis.z;
  if (map.aligned) return alignedVolume(path, dims, std::move(values), m, map, first, originOverride, nameIn);
  return obliqueVolume(path, dims, std::move(values), m, what, originOverride, name);
}

}  // namespace nyqvol::readers
