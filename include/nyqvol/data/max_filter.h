/// @file max_filter.h
/// The derived volumes of the paper's §4.1: gradient magnitude |grad f| and its rank-order
/// (maximum) filter over a cube window of W voxels.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/data/vdb_grid.h>

namespace nyqvol {

/// |grad f| at every voxel of the volume's domain box, in data units per voxel: central
/// differences of the voxel values (f(i+1)-f(i-1))/2 per axis, one-sided (f(i+1)-f(i) or
/// f(i)-f(i-1)) at the domain border, zero along an axis of one voxel — the same rule as
/// VdbSampler::gradient() at voxel centres. Work is done only where the value can be non-zero:
/// active voxels plus a one-voxel halo; elsewhere the result is inactive background 0.
/// Deterministic; TBB-parallel.
/// @return a float grid with the volume's transform; only the domain box is populated.
NYQVOL_API openvdb::FloatGrid::Ptr gradientMagnitudeGrid(const Volume& volume);

/// Half-widths of a cube window of W voxels along one axis: the window around voxel i covers
/// [i - before, i + after] with before = W / 2 (integer division) and after = W - 1 - before.
/// Odd W is centred; even W reaches one voxel further towards lower indices.
struct WindowExtent {
  int before;
  int after;
};
/// @throw std::invalid_argument for W < 1.
NYQVOL_API WindowExtent windowExtent(int windowVoxels);

/// Rank-order maximum filter: out(c) = max of grid over the cube window of W voxels around c
/// (windowExtent()), restricted to the domain box (voxels outside it do not take part; W larger
/// than the box simply covers all of it). Inactive voxels take part with the value they hold
/// (the background). Separable, van Herk / Gil–Werman: O(1) comparisons per voxel per axis
/// whatever W is. TBB-parallel over lines; the result does not depend on the thread count.
/// @param domain the index box to filter (usually the volume's domain box).
/// @throw std::invalid_argument for W < 1 or an empty domain.
NYQVOL_API openvdb::FloatGrid::Ptr maxFilter(const openvdb::FloatGrid& grid, const openvdb::CoordBBox& domain,
                                             int windowVoxels);

/// The same maximum by brute force over each window (O(W^3) per voxel): the reference for tests.
NYQVOL_API openvdb::FloatGrid::Ptr maxFilterBruteForce(const openvdb::FloatGrid& grid, const openvdb::CoordBBox& domain,
                                                       int windowVoxels);

/// The one-dimensional van Herk / Gil–Werman running maximum over windows [i - before, i + after]
/// of a line, clipped to the line: out[i] = max(in[max(0,i-before)] .. in[min(n-1,i+after)]).
/// Exposed for tests. @param scratch is resized as needed (reuse it across lines). out may equal
/// in (filtering in place). @throw std::invalid_argument for n < 0 or a negative extent.
NYQVOL_API void runningMax(const float* in, float* out, int n, WindowExtent extent, std::vector<float>& scratch);

}  // namespace nyqvol
