#include "render/derived/chunked_grid.h"

#include <openvdb/tree/LeafManager.h>

#include <tbb/parallel_for.h>

#include <atomic>
#include <cstring>
#include <stdexcept>
#include <string>

namespace nyqvol {

namespace {

constexpr int kB = MacroCells::kCellVoxels;
/// A chunk stops splitting at this many cells along its longest axis.
constexpr int kMinSplitCells = 2;

/// Inclusive voxel ranges [a, b] (domain-relative) -> the cells whose gradient footprint
/// [c kB - 2, (c + 1) kB + 2] meets it, clamped to [0, cells).
void footprintCells(int a, int b, int cells, int& c0, int& c1) {
  const auto floorDiv = [](int x, int d) { return x >= 0 ? x / d : -((-x + d - 1) / d); };
  c0 = std::max(0, -floorDiv(-(a - kB - 2), kB));  // ceil((a - 10) / 8)
  c1 = std::min(cells - 1, floorDiv(b + 2, kB));
}

/// Touched cells (chunked_grid.h) of the domain box, one byte per cell.
std::vector<std::uint8_t> touchedCells(const openvdb::FloatGrid& grid, glm::ivec3 lo, glm::ivec3 dims,
                                       glm::ivec3 cells) {
  using Tree = openvdb::FloatGrid::TreeType;
  const float bg = grid.background();
  std::vector<std::uint8_t> touched(std::size_t(cells.x) * std::size_t(cells.y) * std::size_t(cells.z), 0);
  const auto mark = [&](const openvdb::CoordBBox& box) {
    int c0[3], c1[3];
    for (int a = 0; a < 3; ++a) {
      const int va = std::max(box.min()[a] - lo[a], 0), vb = std::min(box.max()[a] - lo[a], dims[a] - 1);
      if (va > vb) return;
      footprintCells(va, vb, cells[a], c0[a], c1[a]);
    }
    for (int z = c0[2]; z <= c1[2]; ++z)
      for (int y = c0[1]; y <= c1[1]; ++y) {
        std::uint8_t* row =
            touched.data() + (std::size_t(z) * std::size_t(cells.y) + std::size_t(y)) * std::size_t(cells.x);
        std::fill(row + c0[0], row + c1[0] + 1, std::uint8_t(1));
      }
  };
  // Tiles above the leaves that differ from the background.
  auto it = grid.tree().cbeginValueAll();
  it.setMaxDepth(Tree::ValueAllCIter::LEAF_DEPTH - 1);
  for (; it; ++it) {
    if (*it == bg) continue;
    openvdb::CoordBBox box;
    it.getBoundingBox(box);
    mark(box);
  }
  // Leaves holding any voxel (active or not) other than the background.
  openvdb::tree::LeafManager<const Tree> leaves(grid.tree());
  std::vector<std::uint8_t> differs(leaves.leafCount(), 0);
  tbb::parallel_for(std::size_t(0), leaves.leafCount(), [&](std::size_t n) {
    const float* v = leaves.leaf(n).buffer().data();
    bool any = false;
    for (int i = 0; i < int(Tree::LeafNodeType::SIZE); ++i) any |= v[i] != bg;
    differs[n] = any;
  });
  for (std::size_t n = 0; n < leaves.leafCount(); ++n)
    if (differs[n]) mark(leaves.leaf(n).getNodeBoundingBox());
  return touched;
}

/// Counts of touched cells over boxes in O(1): a summed-volume table.
class CellCounts {
 public:
  CellCounts(const std::vector<std::uint8_t>& touched, glm::ivec3 cells)
      : mX(std::size_t(cells.x) + 1), mY(std::size_t(cells.y) + 1), mSum(mX * mY * (std::size_t(cells.z) + 1), 0) {
    for (int z = 0; z < cells.z; ++z)
      for (int y = 0; y < cells.y; ++y) {
        std::uint32_t row = 0;
        for (int x = 0; x < cells.x; ++x) {
          row +=
              touched[(std::size_t(z) * std::size_t(cells.y) + std::size_t(y)) * std::size_t(cells.x) + std::size_t(x)];
          at(x + 1, y + 1, z + 1) = row + at(x + 1, y, z + 1) + at(x + 1, y + 1, z) - at(x + 1, y, z);
        }
      }
  }
  /// Touched cells in [lo, hi).
  std::uint64_t count(glm::ivec3 lo, glm::ivec3 hi) const {
    if (lo.x >= hi.x || lo.y >= hi.y || lo.z >= hi.z) return 0;
    const auto s = [&](int x, int y, int z) { return std::int64_t(get(x, y, z)); };
    return std::uint64_t(s(hi.x, hi.y, hi.z) - s(lo.x, hi.y, hi.z) - s(hi.x, lo.y, hi.z) - s(hi.x, hi.y, lo.z) +
                         s(lo.x, lo.y, hi.z) + s(lo.x, hi.y, lo.z) + s(hi.x, lo.y, lo.z) - s(lo.x, lo.y, lo.z));
  }

 private:
  std::uint32_t& at(int x, int y, int z) { return mSum[(std::size_t(z) * mY + std::size_t(y)) * mX + std::size_t(x)]; }
  std::uint32_t get(int x, int y, int z) const {
    return mSum[(std::size_t(z) * mY + std::size_t(y)) * mX + std::size_t(x)];
  }
  std::size_t mX, mY;
  std::vector<std::uint32_t> mSum;
};

/// The voxel box (domain-relative, inclusive) of a chunk whose core is cells [lo, hi): one cell
/// more on every side, inside the domain.
void chunkVoxels(glm::ivec3 lo, glm::ivec3 hi, glm::ivec3 dims, glm::ivec3& v0, glm::ivec3& v1) {
  for (int a = 0; a < 3; ++a) {
    v0[a] = std::max(0, kB * (lo[a] - 1));
    v1[a] = int(std::min<std::int64_t>(dims[a] - 1, std::int64_t(kB) * (hi[a] + 1)));
  }
}

/// The chunk's first cell in the domain's cells: its own cell 0.
glm::ivec3 chunkCellOffset(glm::ivec3 coreLo) { return glm::max(coreLo - 1, glm::ivec3(0)); }

/// Copies the core cells' entries of a chunk's own per-cell vector into the domain's.
void copyCore(const ChunkedGrid& g, std::size_t c, const std::vector<glm::vec2>& local, glm::vec2* global) {
  const glm::ivec3 off = chunkCellOffset(g.coreLo[c]);
  const glm::ivec3 n = MacroCells::cellsFor(g.chunks[c].dims);
  for (int z = g.coreLo[c].z; z < g.coreHi[c].z; ++z)
    for (int y = g.coreLo[c].y; y < g.coreHi[c].y; ++y)
      for (int x = g.coreLo[c].x; x < g.coreHi[c].x; ++x)
        global[g.cellIndex(x, y, z)] =
            local[(std::size_t(z - off.z) * std::size_t(n.y) + std::size_t(y - off.y)) * std::size_t(n.x) +
                  std::size_t(x - off.x)];
}

/// A ChunkedGrid of the domain with its owner table (all 0) and no chunks yet.
/// @throw std::invalid_argument when the domain has more than kMaxChunkedCells cells.
ChunkedGrid emptyChunked(glm::ivec3 lo, glm::ivec3 dims, VoxelStorage storage, float background, const char* what) {
  ChunkedGrid out;
  out.lo = lo;
  out.dims = dims;
  out.cells = MacroCells::cellsFor(dims);
  out.storage = storage;
  out.background = background;
  const std::uint64_t cellCount = std::uint64_t(out.cells.x) * std::uint64_t(out.cells.y) * std::uint64_t(out.cells.z);
  if (cellCount > kMaxChunkedCells)
    throw std::invalid_argument("a domain of " + std::to_string(cellCount) + " macro-cells is too large for the " +
                                what + " (limit " + std::to_string(kMaxChunkedCells) + ")");
  out.owner.assign(std::size_t(cellCount), 0);
  return out;
}

/// A box of cells [lo, hi) of the k-d split.
struct CellBox {
  glm::ivec3 lo, hi;
};

/// Shrinks a box with touched cells to the touched cells' bounding box.
void shrinkToTouched(const CellCounts& counts, CellBox& b) {
  for (int a = 0; a < 3; ++a) {
    const auto slab = [&](int i) {
      glm::ivec3 l = b.lo, h = b.hi;
      l[a] = i;
      h[a] = i + 1;
      return counts.count(l, h);
    };
    while (slab(b.lo[a]) == 0) ++b.lo[a];
    while (slab(b.hi[a] - 1) == 0) --b.hi[a];
  }
}

/// The k-d split, depth first, left before right: a deterministic list of cores, appended to
/// out.coreLo and out.coreHi.
void splitCores(const CellCounts& counts, glm::ivec3 cells, glm::ivec3 dims, std::uint64_t bytesPerVoxel,
                std::uint64_t maxChunkBytes, ChunkedGrid& out) {
  std::vector<CellBox> stack{{glm::ivec3(0), cells}};
  while (!stack.empty()) {
    CellBox b = stack.back();
    stack.pop_back();
    if (counts.count(b.lo, b.hi) == 0) continue;
    shrinkToTouched(counts, b);
    const glm::ivec3 ext = b.hi - b.lo;
    const std::uint64_t volume = std::uint64_t(ext.x) * std::uint64_t(ext.y) * std::uint64_t(ext.z);
    glm::ivec3 v0, v1;
    chunkVoxels(b.lo, b.hi, dims, v0, v1);
    const glm::ivec3 vd = v1 - v0 + 1;
    const std::uint64_t bytes = std::uint64_t(vd.x) * std::uint64_t(vd.y) * std::uint64_t(vd.z) * bytesPerVoxel;
    const int axis = ext.x >= ext.y && ext.x >= ext.z ? 0 : (ext.y >= ext.z ? 1 : 2);
    const bool dense = 2 * counts.count(b.lo, b.hi) >= volume || ext[axis] <= kMinSplitCells;
    if ((dense && bytes <= maxChunkBytes) || ext[axis] == 1) {
      out.coreLo.push_back(b.lo);
      out.coreHi.push_back(b.hi);
      continue;
    }
    CellBox left = b, right = b;
    left.hi[axis] = right.lo[axis] = b.lo[axis] + ext[axis] / 2;
    stack.push_back(right);
    stack.push_back(left);  // popped first
  }
}

/// Where each chunk lies in the pool and in the grid's index space.
struct PoolLayout {
  std::vector<std::size_t> offset;  ///< per chunk, its first element in the pool
  std::vector<glm::ivec3> boxLo, boxDims;
  std::size_t total = 0;  ///< elements of the pool
};

/// The pool: the background block, then each chunk at a multiple of 16 voxels.
PoolLayout poolLayout(const ChunkedGrid& out, glm::ivec3 lo, glm::ivec3 dims) {
  const std::size_t count = out.coreLo.size();
  PoolLayout layout;
  layout.offset.resize(count);
  layout.boxLo.resize(count);
  layout.boxDims.resize(count);
  layout.total = ChunkedGrid::kBackgroundVoxels;
  for (std::size_t c = 0; c < count; ++c) {
    glm::ivec3 v0, v1;
    chunkVoxels(out.coreLo[c], out.coreHi[c], dims, v0, v1);
    layout.boxLo[c] = lo + v0;
    const glm::ivec3 d = layout.boxDims[c] = v1 - v0 + 1;
    layout.offset[c] = layout.total;
    layout.total += (std::size_t(d.x) * std::size_t(d.y) * std::size_t(d.z) + 15) / 16 * 16;
  }
  return layout;
}

/// Sizes the pool's buffer of out.storage to total elements; its first byte.
unsigned char* allocatePool(ChunkedGrid& out, std::size_t total) {
  out.poolVoxels = total;
  DenseGrid& pool = out.pool;
  pool.storage = out.storage;
  pool.dims = glm::ivec3(1);
  unsigned char* base = nullptr;
  const auto allocate = [&](auto& buffer) {
    buffer.resize(total);
    base = reinterpret_cast<unsigned char*>(buffer.data());
  };
  switch (out.storage) {
    case VoxelStorage::UInt8: allocate(pool.u8); break;
    case VoxelStorage::Int8: allocate(pool.i8); break;
    case VoxelStorage::UInt16: allocate(pool.u16); break;
    case VoxelStorage::Int16: allocate(pool.i16); break;
    case VoxelStorage::Float32: allocate(pool.values); break;
  }
  return base;
}

/// Fills the pool from the grid and makes each chunk a DenseGrid borrowing its part of it,
/// owner of its core cells.
void copyChunks(const openvdb::FloatGrid& grid, const PoolLayout& layout, unsigned char* base, ChunkedGrid& out) {
  const VoxelStorage storage = out.storage;
  const std::size_t count = out.coreLo.size();
  const std::size_t bytes = voxelBytes(storage);
  // The background block, and the padding after each chunk (zeros: read only as the unused half
  // of a packet's voxel word).
  const openvdb::FloatGrid::Ptr background = openvdb::FloatGrid::create(grid.background());
  copyBoxAs(*background, glm::ivec3(0), glm::ivec3(int(ChunkedGrid::kBackgroundVoxels), 1, 1), storage, base);
  out.chunks.resize(count);
  tbb::parallel_for(std::size_t(0), count, [&](std::size_t c) {
    const glm::ivec3 d = layout.boxDims[c];
    const std::size_t voxels = std::size_t(d.x) * std::size_t(d.y) * std::size_t(d.z);
    const std::size_t end = c + 1 < count ? layout.offset[c + 1] : layout.total;
    unsigned char* at = base + layout.offset[c] * bytes;
    copyBoxAs(grid, layout.boxLo[c], d, storage, at);
    std::memset(at + voxels * bytes, 0, (end - layout.offset[c] - voxels) * bytes);
    DenseGrid& g = out.chunks[c];
    g.storage = storage;
    g.lo = layout.boxLo[c];
    g.dims = d;
    g.borrowed = at;
    for (int z = out.coreLo[c].z; z < out.coreHi[c].z; ++z)
      for (int y = out.coreLo[c].y; y < out.coreHi[c].y; ++y)
        for (int x = out.coreLo[c].x; x < out.coreHi[c].x; ++x)
          out.owner[out.cellIndex(x, y, z)] = std::uint32_t(c + 1);
  });
}

/// The parts the packets read: the background's, then each chunk's.
void chunkParts(const PoolLayout& layout, unsigned char* base, glm::ivec3 lo, ChunkedGrid& out) {
  const std::size_t count = out.chunks.size();
  out.parts.resize(count + 1);
  out.parts[0].values = base;  // strides 0: every read gives the background
  for (std::size_t c = 0; c < count; ++c) {
    const DenseGrid& g = out.chunks[c];
    ChunkedGrid::Part& p = out.parts[c + 1];
    p.values = g.borrowed;
    p.poolOffset = layout.offset[c];
    const std::size_t stride[3] = {1, std::size_t(g.dims.x), std::size_t(g.dims.x) * std::size_t(g.dims.y)};
    for (int a = 0; a < 3; ++a) {
      p.lo[a] = g.lo[a] - lo[a];
      p.stride[a] = stride[a];
      p.next[a] = g.dims[a] > 1 ? stride[a] : 0;
    }
  }
}

}  // namespace

std::size_t ChunkedGrid::memoryBytes() const { return owner.size() * sizeof(std::uint32_t) + pool.memoryBytes(); }

bool chunkable(const Volume& volume) {
  const glm::ivec3 c = MacroCells::cellsFor(volume.dims());
  return std::uint64_t(c.x) * std::uint64_t(c.y) * std::uint64_t(c.z) <= kMaxChunkedCells;
}

double chunkedBytesEstimate(const openvdb::FloatGrid& grid, glm::ivec3 dims, VoxelStorage storage) {
  const glm::ivec3 cells = MacroCells::cellsFor(dims);
  const double cellCount = double(cells.x) * double(cells.y) * double(cells.z);
  const double leafBytes = double(grid.tree().leafCount()) * 512.0 * double(voxelBytes(storage));
  // The touched flags, the summed-volume table and the owner table while building.
  return 2.0 * leafBytes + cellCount * 9.0;
}

ChunkedGrid chunkedCopy(const openvdb::FloatGrid& grid, glm::ivec3 lo, glm::ivec3 dims, VoxelStorage storage,
                        std::uint64_t maxChunkBytes) {
  ChunkedGrid out = emptyChunked(lo, dims, storage, grid.background(), "chunked copy");
  const glm::ivec3 cells = out.cells;
  const std::vector<std::uint8_t> touched = touchedCells(grid, lo, dims, cells);
  const CellCounts counts(touched, cells);
  splitCores(counts, cells, dims, voxelBytes(storage), maxChunkBytes, out);
  const PoolLayout layout = poolLayout(out, lo, dims);
  unsigned char* base = allocatePool(out, layout.total);
  copyChunks(grid, layout, base, out);
  chunkParts(layout, base, lo, out);
  for (std::size_t i = 0; i < touched.size(); ++i) out.touchedCells += touched[i];
  return out;
}

ChunkedGrid chunkedView(const void* voxels, VoxelStorage storage, glm::ivec3 lo, glm::ivec3 dims,
                        std::uint64_t maxChunkBytes) {
  ChunkedGrid out = emptyChunked(lo, dims, storage, 0.0f, "chunked view");
  out.view = true;
  const glm::ivec3 cells = out.cells;
  const std::uint64_t cellCount = std::uint64_t(out.owner.size());
  const std::size_t bytes = voxelBytes(storage);
  const std::size_t plane = std::size_t(dims.x) * std::size_t(dims.y);
  // Core cells per slab: what fits the limit beside the apron's two cells, at least one.
  const std::uint64_t layerBytes = std::uint64_t(plane) * bytes * std::uint64_t(kB);
  const int per = int(
      std::clamp<std::uint64_t>(maxChunkBytes / std::max<std::uint64_t>(layerBytes, 1), 3, std::uint64_t(cells.z) + 2) -
      2);
  for (int z = 0; z < cells.z; z += per) {
    out.coreLo.push_back(glm::ivec3(0, 0, z));
    out.coreHi.push_back(glm::ivec3(cells.x, cells.y, std::min(z + per, cells.z)));
  }
  const std::size_t count = out.coreLo.size();
  const auto* base = static_cast<const unsigned char*>(voxels);
  out.pool.storage = storage;
  out.pool.lo = lo;
  out.pool.dims = dims;
  out.pool.borrowed = voxels;
  out.poolVoxels = plane * std::size_t(dims.z);
  out.chunks.resize(count);
  out.parts.resize(count + 1);
  out.parts[0].values = voxels;  // the packets' base; no cell reads part 0 (every cell is owned)
  for (std::size_t c = 0; c < count; ++c) {
    glm::ivec3 v0, v1;
    chunkVoxels(out.coreLo[c], out.coreHi[c], dims, v0, v1);
    DenseGrid& g = out.chunks[c];
    g.storage = storage;
    g.lo = lo + v0;
    g.dims = v1 - v0 + 1;
    g.borrowed = base + std::size_t(v0.z) * plane * bytes;
    std::fill(out.owner.begin() + std::ptrdiff_t(out.cellIndex(0, 0, out.coreLo[c].z)),
              out.owner.begin() + std::ptrdiff_t(out.cellIndex(0, 0, out.coreHi[c].z)), std::uint32_t(c + 1));
    ChunkedGrid::Part& p = out.parts[c + 1];
    p.values = g.borrowed;
    p.poolOffset = std::size_t(v0.z) * plane;
    const std::size_t stride[3] = {1, std::size_t(dims.x), plane};
    for (int a = 0; a < 3; ++a) {
      p.lo[a] = v0[a];
      p.stride[a] = stride[a];
      p.next[a] = g.dims[a] > 1 ? stride[a] : 0;
    }
  }
  out.touchedCells = cellCount;
  return out;
}

void chunkedCellTables(const ChunkedGrid& g, std::vector<glm::vec2>& values, std::vector<glm::vec2>& gradients,
                       const std::function<void(std::size_t, std::size_t)>& progress) {
  values.assign(g.owner.size(), glm::vec2(g.background, g.background));
  gradients.assign(g.owner.size(), glm::vec2(0.0f));
  std::atomic<std::size_t> done{0};
  tbb::parallel_for(std::size_t(0), g.chunks.size(), [&](std::size_t c) {
    copyCore(g, c, MacroCells(g.chunks[c]).ranges(), values.data());
    copyCore(g, c, gradientCellRanges(g.chunks[c]), gradients.data());  // the same voxels, still cached
    const std::size_t n = done.fetch_add(1) + 1;
    if (progress) progress(n, g.chunks.size());
  });
}

MacroCells chunkedMacroCells(const ChunkedGrid& g) {
  // The background as the storage holds it (exactly: nativeStorage() vouched for it).
  const float b = g.background;
  std::vector<glm::vec2> ranges(g.owner.size(), glm::vec2(b, b));
  tbb::parallel_for(std::size_t(0), g.chunks.size(), [&](std::size_t c) {
    const MacroCells own(g.chunks[c]);
    copyCore(g, c, own.ranges(), ranges.data());
  });
  return MacroCells(g.lo, g.dims, std::move(ranges));
}

std::vector<glm::vec2> chunkedGradientRanges(const ChunkedGrid& g) {
  std::vector<glm::vec2> ranges(g.owner.size(), glm::vec2(0.0f));
  tbb::parallel_for(std::size_t(0), g.chunks.size(),
                    [&](std::size_t c) { copyCore(g, c, gradientCellRanges(g.chunks[c]), ranges.data()); });
  return ranges;
}

}  // namespace nyqvol
