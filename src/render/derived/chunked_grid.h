/// @file chunked_grid.h
/// Sparse native-precision storage for a domain whose dense copy would exceed kMaxDenseBytes
/// (a sparse .vdb over a huge box, a dense float volume past 2^28 voxels): dense chunks over the
/// macro-cells that hold anything but the background, found by a k-d split of those cells, plus
/// a per-cell table naming each cell's chunk. Every derived per-cell structure (value ranges,
/// gradient maxima) and every sample is the dense copy's, bit for bit, without allocating the
/// box; internal to the render part (chunkedVolume() of a VolumeAnalysis, analysis_internals.h, builds it).
#pragma once

#include <nyqvol/data/sampler.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/render/empty_space.h>

#include "render/derived/fast_tables.h"

#include <glm/glm.hpp>

#include <algorithm>
#include <cstdint>
#include <functional>
#include <vector>

namespace nyqvol {

/// The domain box [lo, lo + dims - 1] as dense chunks. Cell c (MacroCells' cells of the domain)
/// is *touched* when a voxel of [c kB - 2, (c + 1) kB + 2] (its gradient footprint: the value
/// footprint of MacroCells widened by the central difference's reach) may differ from the
/// background; only touched cells have an owner. A chunk covers a box of touched cells (its
/// core, whose cells it owns) plus one cell on every side inside the domain, so every footprint
/// of a core cell, and every central difference in it, reads the chunk's own voxels; the
/// chunk's own MacroCells and gradientCellRanges() therefore give each core cell the value the
/// whole-domain copy would. A cell without an owner reads the background everywhere a sample or
/// a difference inside it looks.
struct ChunkedGrid {
  /// Where a chunk's voxels are, for ChunkedVolume: its first voxel, its box's corner relative to
  /// the domain's, its strides and neighbour offsets (0 along an axis of one voxel).
  struct Part {
    const void* values = nullptr;
    int lo[3] = {0, 0, 0};
    std::size_t stride[3] = {0, 0, 0}, next[3] = {0, 0, 0};
    std::size_t poolOffset = 0;  ///< the chunk's first voxel in the pool (elements)
  };

  ChunkedGrid() = default;
  ChunkedGrid(ChunkedGrid&&) = default;  // the parts point into the chunks' buffers, which move along
  ChunkedGrid& operator=(ChunkedGrid&&) = default;
  ChunkedGrid(const ChunkedGrid&) = delete;
  ChunkedGrid& operator=(const ChunkedGrid&) = delete;

  glm::ivec3 lo{0}, dims{1};  ///< the domain box
  glm::ivec3 cells{1};        ///< MacroCells::cellsFor(dims)
  VoxelStorage storage = VoxelStorage::Float32;
  float background = 0.0f;
  /// Every chunk's voxels in one buffer (dims (n, 1, 1)), so the ray packets can address all of
  /// them from one base with 32-bit indices: first kBackgroundVoxels of the background (part 0,
  /// what a cell without a chunk reads), then each chunk's box, x fastest, at `poolOffset`.
  DenseGrid pool;
  std::size_t poolVoxels = 0;  ///< elements the pool spans (a view's: the mapped file's voxels)
  /// True for chunkedView(): the chunks are slabs of someone else's voxels, nothing is copied.
  bool view = false;
  static constexpr std::size_t kBackgroundVoxels = 16;
  std::vector<DenseGrid> chunks;           ///< views (DenseGrid::borrowed) into the pool
  std::vector<glm::ivec3> coreLo, coreHi;  ///< per chunk, its core cells [coreLo, coreHi)
  std::vector<std::uint32_t> owner;        ///< per cell (x fastest): 1 + its chunk, 0 = none
  std::vector<Part> parts;                 ///< [0] the background's (strides 0), [1 + c] chunk c's
  std::uint64_t touchedCells = 0;

  std::size_t cellIndex(int x, int y, int z) const {
    return (std::size_t(z) * std::size_t(cells.y) + std::size_t(y)) * std::size_t(cells.x) + std::size_t(x);
  }
  std::size_t memoryBytes() const;
  /// Whether 32-bit element indices reach the whole pool (what the ray packets need).
  bool packetAddressable() const { return poolVoxels < (std::size_t(1) << 31); }
};

/// The chunked copy of the domain box of `grid` in `storage` (nativeStorage(): the caller vouches
/// that it holds every value exactly). A chunk stops splitting once at least half its box is
/// touched, or it is 2 cells or fewer along its longest axis, and it never exceeds
/// maxChunkBytes. TBB-parallel; deterministic (the split is a function of the touched cells).
/// @throw std::invalid_argument when the domain has more than kMaxChunkedCells cells.
ChunkedGrid chunkedCopy(const openvdb::FloatGrid& grid, glm::ivec3 lo, glm::ivec3 dims, VoxelStorage storage,
                        std::uint64_t maxChunkBytes);

/// The domain box [lo, lo + dims - 1] of dense voxels someone else holds (x fastest, `voxels` its
/// first, in `storage`; a mapped file's, MappedVoxels), as a ChunkedGrid of views without a copy:
/// slabs along z of whole x-y planes, each at most maxChunkBytes with its one-cell apron (at
/// least one core cell), every cell owned, so the per-cell tables come from one streaming pass
/// over the slabs. `voxels` must outlive the result; the background is 0 (a mapped volume's).
/// @throw std::invalid_argument when the domain has more than kMaxChunkedCells cells.
ChunkedGrid chunkedView(const void* voxels, VoxelStorage storage, glm::ivec3 lo, glm::ivec3 dims,
                        std::uint64_t maxChunkBytes);

/// The slab size of a mapped volume's chunkedView(): small enough that the per-cell tables'
/// pass keeps both cores busy and reads each slab's pages while they are cached.
inline constexpr std::uint64_t kMappedSlabBytes = std::uint64_t(512) << 20;

/// Cells a chunked domain may have (a box of 6.9e10 voxels, e.g. 4096^3): its per-cell tables
/// take up to 30 bytes a cell (owner, value and gradient ranges, flags; more while building).
inline constexpr std::uint64_t kMaxChunkedCells = std::uint64_t(1) << 27;

/// Whether the volume's domain is within kMaxChunkedCells.
bool chunkable(const Volume& volume);

/// Bytes the chunked copy would take, before building it: the grid's leaves and tiles that differ
/// from the background, each as its 8^3 (tile: its box) in `storage`, doubled for the chunks'
/// aprons and unfilled corners, plus the per-cell tables. An estimate for the memory check.
double chunkedBytesEstimate(const openvdb::FloatGrid& grid, glm::ivec3 dims, VoxelStorage storage);

/// MacroCells of the whole domain from the chunks: each core cell's range from its chunk, the
/// background's [b, b] elsewhere; equal to MacroCells(denseCopy of the domain), bit for bit.
MacroCells chunkedMacroCells(const ChunkedGrid& grid);
/// gradientCellRanges() of the whole domain from the chunks ((0, 0) in untouched cells), bit for
/// bit the dense copy's.
std::vector<glm::vec2> chunkedGradientRanges(const ChunkedGrid& grid);

/// Both tables at once (chunkedMacroCells()'s ranges and chunkedGradientRanges()), chunk by
/// chunk, so each chunk's voxels are read once while they are cached: for a mapped file larger
/// than memory, one streaming pass. progress(done, total) is called from the worker threads
/// after each chunk.
void chunkedCellTables(const ChunkedGrid& grid, std::vector<glm::vec2>& values, std::vector<glm::vec2>& gradients,
                       const std::function<void(std::size_t, std::size_t)>& progress = {});

/// FastVolume's reconstruction (fast_tables.h) over a ChunkedGrid: the cell of the sample's
/// origin voxel names the chunk, whose voxels give the same trilinear value as the dense copy's
/// bit for bit (positions and weights are computed in the domain's frame, only the integer
/// origin is moved into the chunk); a cell without a chunk gives the background.
template <class T>
class ChunkedVolume {
 public:
  using Voxel = T;

  explicit ChunkedVolume(const ChunkedGrid& grid) : mOwner(grid.owner.data()), mParts(grid.parts.data()), mLo(grid.lo) {
    mBackground = grid.background + 0.0f;  // what trilinear() gives from eight background voxels
    for (int a = 0; a < 3; ++a) {
      mHi[a] = double(grid.dims[a] - 1);
      mMaxBase[a] = std::max(grid.dims[a] - 2, 0);
      mHiF[a] = float(grid.dims[a] - 1);
      mMaxBaseF[a] = float(mMaxBase[a]);
    }
    mCells[0] = std::size_t(grid.cells.x);
    mCells[1] = std::size_t(grid.cells.x) * std::size_t(grid.cells.y);
  }

  NYQVOL_HOT float value(const glm::dvec3& p) const {
    int i[3];
    float w[3];
    for (int a = 0; a < 3; ++a) {
      const double x = std::clamp(p[a] - mLo[a], 0.0, mHi[a]);
      i[a] = std::min(int(x), mMaxBase[a]);
      w[a] = float(x - double(i[a]));
    }
    return at(i, w);
  }

  NYQVOL_HOT float valueAt(const glm::vec3& q) const {
    int i[3];
    float w[3];
    for (int a = 0; a < 3; ++a) {
      const float x = std::clamp(q[a], 0.0f, mHiF[a]);
      const float f = std::min(float(int(x)), mMaxBaseF[a]);
      w[a] = x - f;
      i[a] = int(f);
    }
    return at(i, w);
  }

  glm::ivec3 lo() const { return glm::ivec3(mLo); }
  float hiF(int a) const { return mHiF[a]; }
  float maxBaseF(int a) const { return mMaxBaseF[a]; }

 private:
  NYQVOL_HOT float at(const int i[3], const float w[3]) const {
    constexpr int kShift = 3;  // log2(MacroCells::kCellVoxels)
    static_assert((1 << kShift) == MacroCells::kCellVoxels);
    const std::uint32_t o = mOwner[std::size_t(i[2] >> kShift) * mCells[1] + std::size_t(i[1] >> kShift) * mCells[0] +
                                   std::size_t(i[0] >> kShift)];
    if (o == 0) return mBackground;
    const ChunkedGrid::Part& p = mParts[o];
    const std::size_t base = std::size_t(i[0] - p.lo[0]) * p.stride[0] + std::size_t(i[1] - p.lo[1]) * p.stride[1] +
                             std::size_t(i[2] - p.lo[2]) * p.stride[2];
    return trilinear(static_cast<const T*>(p.values) + base, p.next[0], p.next[1], p.next[2], w);
  }

  const std::uint32_t* mOwner;
  const ChunkedGrid::Part* mParts;  ///< [0] unused: owner 0 is no chunk
  glm::dvec3 mLo, mHi;
  int mMaxBase[3];
  float mHiF[3], mMaxBaseF[3];
  std::size_t mCells[2];
  float mBackground = 0.0f;
};

/// Calls f with the ChunkedVolume of the grid's storage type.
template <class F>
decltype(auto) withChunkedVolume(const ChunkedGrid& grid, F&& f) {
  switch (grid.storage) {
    case VoxelStorage::UInt8: return f(ChunkedVolume<std::uint8_t>(grid));
    case VoxelStorage::Int8: return f(ChunkedVolume<std::int8_t>(grid));
    case VoxelStorage::UInt16: return f(ChunkedVolume<std::uint16_t>(grid));
    case VoxelStorage::Int16: return f(ChunkedVolume<std::int16_t>(grid));
    case VoxelStorage::Float32: break;
  }
  return f(ChunkedVolume<float>(grid));
}

}  // namespace nyqvol
