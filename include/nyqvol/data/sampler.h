/// @file sampler.h
/// Reconstruction of f from a Volume: trilinear values and central-difference gradients in index space.
///
/// A sampler holds per-thread query state (OpenVDB accessors cache tree nodes and are not thread
/// safe): build one inside each parallel task. The ray caster is templated on the sampler type,
/// so a faster sampler (NanoVDB, dense bricks) only has to offer the same two member functions.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/core/memory.h>
#include <nyqvol/data/vdb_grid.h>

#include <openvdb/tools/Interpolation.h>

#include <glm/glm.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

namespace nyqvol {

/// Trilinear sampling through an OpenVDB ConstAccessor.
/// @note Not thread safe; cheap to construct. The accessor is made on the first sample, so a
/// sampler that is made and never asked (a render on the fast path) does not build a mapped
/// volume's tree (VolumeData::tree()).
class VdbSampler {
 public:
  explicit VdbSampler(const Volume& volume)
      : mData(&volume.data()), mLo(volume.indexMin()), mHi(volume.indexMin() + volume.dims() - 1) {}

  /// f at index-space position p (voxel centres at integer coordinates); inactive voxels read
  /// as the background.
  float value(const glm::dvec3& p) const {
    if (!mAccessor) mAccessor.emplace(mData->tree().getConstAccessor());
    return openvdb::tools::BoxSampler::sample(*mAccessor, openvdb::Vec3R(p.x, p.y, p.z));
  }

  /// Central-difference gradient of the trilinear f at p, in data units per voxel, one voxel
  /// either side; one-sided where p +- 1 leaves the domain box (zero along an axis of one voxel).
  glm::dvec3 gradient(const glm::dvec3& p) const {
    glm::dvec3 g(0.0);
    for (int a = 0; a < 3; ++a) {
      glm::dvec3 lo = p, hi = p;
      lo[a] = std::max(p[a] - 1.0, double(mLo[a]));
      hi[a] = std::min(p[a] + 1.0, double(mHi[a]));
      const double h = hi[a] - lo[a];
      if (h > 0.0) g[a] = (double(value(hi)) - double(value(lo))) / h;
    }
    return g;
  }

 private:
  const VolumeData* mData;
  mutable std::optional<openvdb::FloatGrid::ConstAccessor> mAccessor;
  glm::ivec3 mLo, mHi;
};

/// Conservative lookup in a max-filtered grid (max_filter.h): the largest value over the 8 voxels
/// of the cell that holds p (p clamped to the domain box). Two such lookups, at both ends of a
/// segment no longer than the filter window W, bound the grid's values over every voxel whose
/// cell the segment crosses (see AdaptiveStep in ray_caster.h for the argument).
/// @note Not thread safe; cheap to construct.
class CellMaxSampler {
 public:
  CellMaxSampler(const openvdb::FloatGrid& grid, glm::ivec3 lo, glm::ivec3 hi)
      : mAccessor(grid.getConstAccessor()), mLo(lo), mHi(hi) {}

  float cellMax(const glm::dvec3& p) const {
    openvdb::Coord c0, c1;
    for (int a = 0; a < 3; ++a) {
      const double x = std::clamp(p[a], double(mLo[a]), double(mHi[a]));
      int i = int(std::floor(x));
      i = std::min(i, std::max(mHi[a] - 1, mLo[a]));
      c0[a] = i;
      c1[a] = std::min(i + 1, mHi[a]);
    }
    float m = mAccessor.getValue(c0);
    for (int corner = 1; corner < 8; ++corner) {
      const openvdb::Coord c((corner & 1) ? c1[0] : c0[0], (corner & 2) ? c1[1] : c0[1], (corner & 4) ? c1[2] : c0[2]);
      m = std::max(m, mAccessor.getValue(c));
    }
    return m;
  }

 private:
  mutable openvdb::FloatGrid::ConstAccessor mAccessor;
  glm::ivec3 mLo, mHi;
};

/// How a DenseGrid holds its voxels. The integer kinds hold volumes whose every value is an
/// integer in the type's range (8- and 16-bit CT and MRI as they came): float(voxel) is then the
/// float the grid holds exactly, so every reconstruction from them is bit for bit the float
/// copy's, at a quarter or half of its memory.
enum class VoxelStorage : std::uint8_t { Float32, UInt8, Int8, UInt16, Int16 };

/// "float32", "uint8", "int8", "uint16", "int16".
NYQVOL_API std::string_view toString(VoxelStorage storage);
/// Bytes per voxel: 4, 1, 1, 2, 2.
NYQVOL_API std::size_t voxelBytes(VoxelStorage storage);

/// A buffer of a dense grid's voxels (huge-page backed, core/memory.h).
template <class T>
using LargeBuffer = std::vector<T, LargeAllocator<T>>;

/// A dense copy of a box of a grid (x fastest), inactive voxels holding the background: what the
/// fast samplers read. Float32 storage keeps the voxels in `values`; the integer storages in the
/// buffer of their type, the others staying empty.
struct DenseGrid {
  FloatBuffer values;  ///< VoxelStorage::Float32
  LargeBuffer<std::uint8_t> u8;
  LargeBuffer<std::int8_t> i8;
  LargeBuffer<std::uint16_t> u16;
  LargeBuffer<std::int16_t> i16;
  VoxelStorage storage = VoxelStorage::Float32;
  glm::ivec3 lo{0};    ///< index of the first voxel
  glm::ivec3 dims{1};  ///< voxels per axis
  /// Where set, the voxels (of the storage's type) live in someone else's buffer, which must
  /// outlive this grid, and the buffers above stay empty (a chunk of a pooled copy).
  const void* borrowed = nullptr;

  std::size_t index(int i, int j, int k) const {  ///< local indices (0 .. dims-1)
    return (std::size_t(k) * std::size_t(dims.y) + std::size_t(j)) * std::size_t(dims.x) + std::size_t(i);
  }
  /// Calls f with the voxels as `const T*` of the storage's type; returns what f returns.
  template <class F>
  decltype(auto) visit(F&& f) const {
    if (borrowed) {
      switch (storage) {
        case VoxelStorage::UInt8: return f(static_cast<const std::uint8_t*>(borrowed));
        case VoxelStorage::Int8: return f(static_cast<const std::int8_t*>(borrowed));
        case VoxelStorage::UInt16: return f(static_cast<const std::uint16_t*>(borrowed));
        case VoxelStorage::Int16: return f(static_cast<const std::int16_t*>(borrowed));
        case VoxelStorage::Float32: break;
      }
      return f(static_cast<const float*>(borrowed));
    }
    switch (storage) {
      case VoxelStorage::UInt8: return f(u8.data());
      case VoxelStorage::Int8: return f(i8.data());
      case VoxelStorage::UInt16: return f(u16.data());
      case VoxelStorage::Int16: return f(i16.data());
      case VoxelStorage::Float32: break;
    }
    return f(values.data());
  }
  float at(int i, int j, int k) const {
    const std::size_t n = index(i, j, k);
    return visit([n](const auto* v) { return float(v[n]); });
  }
  std::size_t memoryBytes() const {
    return values.size() * sizeof(float) + u8.size() + i8.size() + u16.size() * sizeof(std::uint16_t) +
           i16.size() * sizeof(std::int16_t);
  }
};

/// The narrowest storage that holds every value the grid can return exactly: its background,
/// tiles and every value of its leaves (active or not), when all are integers (not -0) in an
/// integer type's range; Float32 otherwise. TBB-parallel over the leaves; one pass over them.
NYQVOL_API VoxelStorage nativeStorage(const openvdb::FloatGrid& grid);

/// Copies the box [lo, lo + dims - 1] of a grid, x fastest, into `out`, an array of dims' product
/// voxels of the storage's type (what denseCopy() fills; TBB-parallel).
NYQVOL_API void copyBoxAs(const openvdb::FloatGrid& grid, glm::ivec3 lo, glm::ivec3 dims, VoxelStorage storage,
                          void* out);

/// The volume's domain box as a DenseGrid in its nativeStorage() (TBB-parallel copy).
NYQVOL_API DenseGrid denseCopy(const Volume& volume);
/// A box [lo, lo + dims - 1] of any float grid as a DenseGrid of the given storage (the caller
/// vouches that it holds the values exactly: nativeStorage()).
NYQVOL_API DenseGrid denseCopy(const openvdb::FloatGrid& grid, glm::ivec3 lo, glm::ivec3 dims,
                               VoxelStorage storage = VoxelStorage::Float32);

/// Trilinear interpolation in float over a dense x-fastest array of any voxel type at base
/// pointer v (the cell's lowest corner) with neighbour offsets d and weights w: the one formula
/// DenseSampler and the fast path's FastVolume share.
template <class T>
inline float trilinear(const T* v, std::size_t dx, std::size_t dy, std::size_t dz, const float w[3]) {
  const auto f = [v](std::size_t o) { return float(v[o]); };
  const float c00 = f(0) + w[0] * (f(dx) - f(0));
  const float c01 = f(dy) + w[0] * (f(dy + dx) - f(dy));
  const float c10 = f(dz) + w[0] * (f(dz + dx) - f(dz));
  const float c11 = f(dz + dy) + w[0] * (f(dz + dy + dx) - f(dz + dy));
  const float c0 = c00 + w[1] * (c01 - c00);
  const float c1 = c10 + w[1] * (c11 - c10);
  return c0 + w[2] * (c1 - c0);
}

/// Trilinear sampling of a DenseGrid: the same values as VdbSampler inside the domain box (to
/// float rounding), without tree traversal. Positions are clamped to the box.
/// @note Read-only and cheap; safe to share between threads.
class DenseSampler {
 public:
  explicit DenseSampler(const DenseGrid& grid) : mGrid(&grid), mHi(glm::dvec3(grid.dims - 1)) {}

  float value(const glm::dvec3& p) const {
    const glm::ivec3& n = mGrid->dims;
    int i0[3], i1[3];
    float w[3];
    for (int a = 0; a < 3; ++a) {
      const double x = std::clamp(p[a] - double(mGrid->lo[a]), 0.0, mHi[a]);
      int i = int(x);
      if (i > n[a] - 2) i = std::max(n[a] - 2, 0);
      i0[a] = i;
      i1[a] = std::min(i + 1, n[a] - 1);
      w[a] = float(x - double(i));
    }
    const std::size_t sy = std::size_t(n.x), sz = std::size_t(n.x) * std::size_t(n.y);
    const std::size_t base = std::size_t(i0[2]) * sz + std::size_t(i0[1]) * sy + std::size_t(i0[0]);
    const std::size_t dx = std::size_t(i1[0] - i0[0]), dy = std::size_t(i1[1] - i0[1]) * sy,
                      dz = std::size_t(i1[2] - i0[2]) * sz;
    return mGrid->visit([&](const auto* v) { return trilinear(v + base, dx, dy, dz, w); });
  }

  /// As VdbSampler::gradient().
  glm::dvec3 gradient(const glm::dvec3& p) const {
    glm::dvec3 g(0.0);
    for (int a = 0; a < 3; ++a) {
      glm::dvec3 lo = p, hi = p;
      lo[a] = std::max(p[a] - 1.0, double(mGrid->lo[a]));
      hi[a] = std::min(p[a] + 1.0, double(mGrid->lo[a]) + mHi[a]);
      const double h = hi[a] - lo[a];
      if (h > 0.0) g[a] = (double(value(hi)) - double(value(lo))) / h;
    }
    return g;
  }

 private:
  const DenseGrid* mGrid;
  glm::dvec3 mHi;
};

/// CellMaxSampler over a DenseGrid of the max-filtered gradient.
class DenseCellMaxSampler {
 public:
  explicit DenseCellMaxSampler(const DenseGrid& grid) : mGrid(&grid) {}

  float cellMax(const glm::dvec3& p) const {
    const glm::ivec3& n = mGrid->dims;
    int i0[3], i1[3];
    for (int a = 0; a < 3; ++a) {
      const double x = std::clamp(p[a] - double(mGrid->lo[a]), 0.0, double(n[a] - 1));
      int i = int(std::floor(x));
      i = std::min(i, std::max(n[a] - 2, 0));
      i0[a] = i;
      i1[a] = std::min(i + 1, n[a] - 1);
    }
    float m = mGrid->at(i0[0], i0[1], i0[2]);
    for (int corner = 1; corner < 8; ++corner)
      m = std::max(m,
                   mGrid->at((corner & 1) ? i1[0] : i0[0], (corner & 2) ? i1[1] : i0[1], (corner & 4) ? i1[2] : i0[2]));
    return m;
  }

 private:
  const DenseGrid* mGrid;
};

}  // namespace nyqvol
