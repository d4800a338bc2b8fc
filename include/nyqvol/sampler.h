/// @file sampler.h
/// Reconstruction of f from a Volume: trilinear values and central-difference gradients in index space.
///
/// A sampler holds per-thread query state (OpenVDB accessors cache tree nodes and are not thread
/// safe): build one inside each parallel task. The ray caster is templated on the sampler type,
/// so a faster sampler (NanoVDB, dense bricks) only has to offer the same two member functions.
#pragma once

#include <nyqvol/vdb_grid.h>

#include <openvdb/tools/Interpolation.h>

#include <glm/glm.hpp>

#include <algorithm>
#include <cmath>

namespace nyqvol {

/// Trilinear sampling through an OpenVDB ConstAccessor.
/// @note Not thread safe; cheap to construct.
class VdbSampler {
 public:
  explicit VdbSampler(const Volume& volume)
      : mAccessor(volume.data().grid->getConstAccessor()),
        mLo(volume.indexMin()),
        mHi(volume.indexMin() + volume.dims() - 1) {}

  /// f at index-space position p (voxel centres at integer coordinates); inactive voxels read
  /// as the background.
  float value(const glm::dvec3& p) const {
    return openvdb::tools::BoxSampler::sample(mAccessor, openvdb::Vec3R(p.x, p.y, p.z));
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
  mutable openvdb::FloatGrid::ConstAccessor mAccessor;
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
      const openvdb::Coord c((corner & 1) ? c1[0] : c0[0], (corner & 2) ? c1[1] : c0[1],
                             (corner & 4) ? c1[2] : c0[2]);
      m = std::max(m, mAccessor.getValue(c));
    }
    return m;
  }

 private:
  mutable openvdb::FloatGrid::ConstAccessor mAccessor;
  glm::ivec3 mLo, mHi;
};

}  // namespace nyqvol
