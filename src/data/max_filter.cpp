#include <nyqvol/data/max_filter.h>

#include <openvdb/tools/Dense.h>

#include <tbb/blocked_range.h>
#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

namespace nyqvol {

namespace {

using openvdb::Coord;
using openvdb::CoordBBox;
using FloatLeaf = openvdb::FloatTree::LeafNodeType;
using DenseGrid = openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ>;

constexpr int kLeafDim = int(FloatLeaf::DIM);
// Lines along y and z are filtered 64 at a time, side by side: the inner loops then run over
// contiguous floats (vectorised, whole cache lines) instead of striding through the volume.
constexpr int kLanes = 64;

std::string boxText(const CoordBBox& box) {
  std::ostringstream s;
  s << box;
  return s.str();
}

WindowExtent checkedExtent(int windowVoxels, const char* who) {
  if (windowVoxels < 1)
    throw std::invalid_argument(std::string(who) + ": windowVoxels must be >= 1 (got " + std::to_string(windowVoxels) +
                                ")");
  const int before = windowVoxels / 2;
  return {before, windowVoxels - 1 - before};
}

void checkDomain(const CoordBBox& domain, const char* who) {
  if (domain.empty())
    throw std::invalid_argument(std::string(who) + ": the domain box " + boxText(domain) +
                                " is empty (it needs min <= max on every axis)");
}

// van Herk / Gil-Werman over `lanes` lines side by side: element j of lane l sits at
// in[j * stride + l]. g and h (prefix and suffix maxima within blocks of W) are complete before
// anything is written, so out may equal in.
void runningMaxLanes(const float* in, float* out, std::ptrdiff_t stride, int n, int lanes, WindowExtent extent,
                     std::vector<float>& scratch) {
  if (n <= 0) return;
  const std::size_t m = std::size_t(lanes);
  scratch.resize(2 * std::size_t(n) * m);
  float* const g = scratch.data();
  float* const h = g + std::size_t(n) * m;
  auto maxInto = [m](float* dst, const float* a, const float* b) {
    for (std::size_t l = 0; l < m; ++l) dst[l] = std::max(a[l], b[l]);
  };
  auto copyInto = [m](float* dst, const float* src) { std::copy(src, src + m, dst); };
  auto row = [m](float* base, std::int64_t j) { return base + std::size_t(j) * m; };
  auto src = [in, stride](std::int64_t j) { return in + j * stride; };

  // 64-bit: before + after + 1 overflows int for windowVoxels near INT_MAX.
  const std::int64_t w = std::int64_t(extent.before) + extent.after + 1;
  std::int64_t lastBlock = 0;
  for (std::int64_t b0 = 0; b0 < n; b0 += w) {
    const std::int64_t b1 = std::min<std::int64_t>(b0 + w, n) - 1;
    lastBlock = b0;
    copyInto(row(g, b0), src(b0));
    for (std::int64_t j = b0 + 1; j <= b1; ++j) maxInto(row(g, j), row(g, j - 1), src(j));
    copyInto(row(h, b1), src(b1));
    for (std::int64_t j = b1 - 1; j >= b0; --j) maxInto(row(h, j), row(h, j + 1), src(j));
  }

  // Window [lo, hi] of i, hi clipped to n - 1. It spans at most two blocks: the suffix of lo's
  // block and the prefix of hi's. Clipped at the start (lo <= 0) it lies in block 0: g alone.
  // With lo in the last block, hi is there too, and g would reach back before lo: h alone.
  // Otherwise max(h[lo], g[hi]), also right when both lie in one block (then lo starts it and
  // h[lo] == g[hi]).
  auto hiOf = [&](std::int64_t i) { return std::min<std::int64_t>(i + extent.after, n - 1); };
  const std::int64_t startEnd = std::min<std::int64_t>(n, std::int64_t(extent.before) + 1);
  const std::int64_t middleEnd = std::max(startEnd, std::min<std::int64_t>(n, lastBlock + extent.before));
  for (std::int64_t i = 0; i < startEnd; ++i) copyInto(out + i * stride, row(g, hiOf(i)));
  for (std::int64_t i = startEnd; i < middleEnd; ++i)
    maxInto(out + i * stride, row(h, i - extent.before), row(g, hiOf(i)));
  for (std::int64_t i = middleEnd; i < n; ++i) copyInto(out + i * stride, row(h, i - extent.before));
}

// Separable max filter in place on a dense x-fastest array.
void maxFilterDense(float* data, int nx, int ny, int nz, WindowExtent extent) {
  const std::ptrdiff_t sy = nx, sz = std::ptrdiff_t(nx) * ny;
  const int chunks = (nx + kLanes - 1) / kLanes;

  tbb::parallel_for(tbb::blocked_range2d<int>(0, nz, 0, ny), [&](const tbb::blocked_range2d<int>& r) {
    std::vector<float> scratch;
    for (int z = r.rows().begin(); z != r.rows().end(); ++z)
      for (int y = r.cols().begin(); y != r.cols().end(); ++y) {
        float* line = data + z * sz + y * sy;
        runningMaxLanes(line, line, 1, nx, 1, extent, scratch);
      }
  });
  tbb::parallel_for(tbb::blocked_range2d<int>(0, nz, 0, chunks), [&](const tbb::blocked_range2d<int>& r) {
    std::vector<float> scratch;
    for (int z = r.rows().begin(); z != r.rows().end(); ++z)
      for (int c = r.cols().begin(); c != r.cols().end(); ++c) {
        const int x0 = c * kLanes;
        float* base = data + z * sz + x0;
        runningMaxLanes(base, base, sy, ny, std::min(kLanes, nx - x0), extent, scratch);
      }
  });
  tbb::parallel_for(tbb::blocked_range2d<int>(0, ny, 0, chunks), [&](const tbb::blocked_range2d<int>& r) {
    std::vector<float> scratch;
    for (int y = r.rows().begin(); y != r.rows().end(); ++y)
      for (int c = r.cols().begin(); c != r.cols().end(); ++c) {
        const int x0 = c * kLanes;
        float* base = data + y * sy + x0;
        runningMaxLanes(base, base, sz, nz, std::min(kLanes, nx - x0), extent, scratch);
      }
  });
}

openvdb::FloatGrid::Ptr emptyLike(const openvdb::FloatGrid& grid) {
  auto out = openvdb::FloatGrid::create(grid.background());
  out->setTransform(grid.transform().copy());
  out->setName(grid.getName());
  out->setGridClass(grid.getGridClass());
  return out;
}

// Where the values of one leaf-aligned block come from: its leaf, or else the single value of
// the tile (or the background) that covers it.
struct BlockSource {
  const FloatLeaf* leaf = nullptr;
  float value = 0.0f;
};

BlockSource blockSource(const openvdb::FloatGrid::ConstAccessor& acc, const Coord& origin) {
  BlockSource s;
  s.leaf = acc.probeConstLeaf(origin);
  if (!s.leaf) s.value = acc.getValue(origin);
  return s;
}

Coord axisOffset(int axis, int d) {
  Coord c(0);
  c[axis] = d;
  return c;
}

// Leaf-aligned blocks of the domain that may hold a non-zero gradient: those of a leaf, the
// faces of a tile whose value differs from the background, and their face neighbours (central
// differences look one voxel along each axis, never diagonally). A superset: gradientBlock()
// rejects the blocks whose neighbourhood turns out to be constant.
std::vector<Coord> candidateBlocks(const openvdb::FloatTree& tree, const CoordBBox& domain) {
  const Coord bmin = domain.min() & ~(kLeafDim - 1);
  const Coord bmax = domain.max() & ~(kLeafDim - 1);
  std::vector<Coord> blocks;
  auto add = [&](const Coord& b) {
    if (b[0] >= bmin[0] && b[1] >= bmin[1] && b[2] >= bmin[2] && b[0] <= bmax[0] && b[1] <= bmax[1] && b[2] <= bmax[2])
      blocks.push_back(b);
  };

  for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) {
    const Coord o = leaf->origin();
    add(o);
    for (int a = 0; a < 3; ++a) {
      add(o - axisOffset(a, kLeafDim));
      add(o + axisOffset(a, kLeafDim));
    }
  }

  auto tile = tree.cbeginValueAll();
  tile.setMaxDepth(tile.getLeafDepth() - 1);  // tiles only; leaf voxels are covered above
  for (; tile; ++tile) {
    if (*tile == tree.background()) continue;
    const CoordBBox tb = tile.getBoundingBox();
    // Block range of the tile, clipped to one block beyond the domain: a tile can be far larger.
    const Coord lo = Coord::maxComponent(tb.min(), bmin - Coord(kLeafDim));
    const Coord hi = Coord::minComponent(tb.max() & ~(kLeafDim - 1), bmax + Coord(kLeafDim));
    if (lo[0] > hi[0] || lo[1] > hi[1] || lo[2] > hi[2]) continue;
    // A shell two blocks thick around each face: the tile's outermost blocks and the blocks
    // just outside; the interior is constant.
    auto onShell = [&](int v, int axis) {
      return v == lo[axis] - kLeafDim || v == lo[axis] || v == hi[axis] || v == hi[axis] + kLeafDim;
    };
    for (int x = lo[0] - kLeafDim; x <= hi[0] + kLeafDim; x += kLeafDim)
      for (int y = lo[1] - kLeafDim; y <= hi[1] + kLeafDim; y += kLeafDim) {
        if (onShell(x, 0) || onShell(y, 1)) {
          for (int z = lo[2] - kLeafDim; z <= hi[2] + kLeafDim; z += kLeafDim) add(Coord(x, y, z));
        } else {
          for (int z : {lo[2] - kLeafDim, lo[2], hi[2], hi[2] + kLeafDim}) add(Coord(x, y, z));
        }
      }
  }

  std::sort(blocks.begin(), blocks.end());
  blocks.erase(std::unique(blocks.begin(), blocks.end()), blocks.end());
  return blocks;
}

// Where a block's values and those of its six face neighbours come from.
struct BlockNeighbourhood {
  BlockSource centre;
  BlockSource lower[3], upper[3];
};

// The block at origin with its face neighbours.
BlockNeighbourhood blockNeighbourhood(const openvdb::FloatGrid::ConstAccessor& acc, const Coord& origin) {
  constexpr int n = kLeafDim;
  BlockNeighbourhood b;
  b.centre = blockSource(acc, origin);
  for (int a = 0; a < 3; ++a) {
    b.lower[a] = blockSource(acc, origin - axisOffset(a, n));
    b.upper[a] = blockSource(acc, origin + axisOffset(a, n));
  }
  return b;
}

// Whether the block and its face neighbours are one constant: none has a leaf and all their tile
// values are equal.
bool isConstant(const BlockNeighbourhood& b) {
  bool constant = b.centre.leaf == nullptr;
  for (int a = 0; a < 3; ++a)
    constant = constant && !b.lower[a].leaf && !b.upper[a].leaf && b.lower[a].value == b.centre.value &&
               b.upper[a].value == b.centre.value;
  return constant;
}

// The block's values with a one-voxel face halo at local index (x+1, y+1, z+1), z fastest like
// a leaf's own buffer; edges and corners of the halo are never read.
constexpr int kHalo = kLeafDim + 2;
using HaloValues = float[kHalo][kHalo][kHalo];

void fillHalo(const BlockNeighbourhood& b, HaloValues& f) {
  constexpr int n = kLeafDim;
  auto voxel = [](const BlockSource& s, int x, int y, int z) {
    return s.leaf ? s.leaf->getValue(openvdb::Index((x << 6) | (y << 3) | z)) : s.value;
  };
  static_assert(FloatLeaf::LOG2DIM == 3, "the offsets above assume 8^3 leaves");
  for (int x = 0; x < n; ++x)
    for (int y = 0; y < n; ++y)
      for (int z = 0; z < n; ++z) f[x + 1][y + 1][z + 1] = voxel(b.centre, x, y, z);
  for (int u = 0; u < n; ++u)
    for (int v = 0; v < n; ++v) {
      f[0][u + 1][v + 1] = voxel(b.lower[0], n - 1, u, v);
      f[n + 1][u + 1][v + 1] = voxel(b.upper[0], 0, u, v);
      f[u + 1][0][v + 1] = voxel(b.lower[1], u, n - 1, v);
      f[u + 1][n + 1][v + 1] = voxel(b.upper[1], u, 0, v);
      f[u + 1][v + 1][0] = voxel(b.lower[2], u, v, n - 1);
      f[u + 1][v + 1][n + 1] = voxel(b.upper[2], u, v, 0);
    }
}

// Per axis and local coordinate: how far the difference reaches down and up (0 at the domain
// border, where it turns one-sided; both 0 on an axis of one voxel); lo and hi bound the block's
// local coordinates inside the domain.
struct DifferenceReach {
  int down[3][kLeafDim], up[3][kLeafDim];
  int lo[3], hi[3];
};

DifferenceReach differenceReach(const Coord& origin, const CoordBBox& domain) {
  constexpr int n = kLeafDim;
  DifferenceReach r;
  for (int a = 0; a < 3; ++a) {
    r.lo[a] = std::max(0, domain.min()[a] - origin[a]);
    r.hi[a] = std::min(n - 1, domain.max()[a] - origin[a]);
    for (int l = 0; l < n; ++l) {
      r.down[a][l] = origin[a] + l > domain.min()[a] ? 1 : 0;
      r.up[a][l] = origin[a] + l < domain.max()[a] ? 1 : 0;
    }
  }
  return r;
}

// The central-difference magnitudes of the halo block as a leaf at origin; nullptr when every
// magnitude is zero.
std::unique_ptr<FloatLeaf> magnitudeLeaf(const HaloValues& f, const DifferenceReach& r, const Coord& origin) {
  auto difference = [](float fHi, float fLo, int span) {
    return span == 0 ? 0.0 : (double(fHi) - double(fLo)) / double(span);
  };
  const auto& down = r.down;
  const auto& up = r.up;
  auto leaf = std::make_unique<FloatLeaf>(origin, 0.0f, false);
  bool any = false;
  for (int x = r.lo[0]; x <= r.hi[0]; ++x)
    for (int y = r.lo[1]; y <= r.hi[1]; ++y)
      for (int z = r.lo[2]; z <= r.hi[2]; ++z) {
        const int X = x + 1, Y = y + 1, Z = z + 1;
        const double gx = difference(f[X + up[0][x]][Y][Z], f[X - down[0][x]][Y][Z], down[0][x] + up[0][x]);
        const double gy = difference(f[X][Y + up[1][y]][Z], f[X][Y - down[1][y]][Z], down[1][y] + up[1][y]);
        const double gz = difference(f[X][Y][Z + up[2][z]], f[X][Y][Z - down[2][z]], down[2][z] + up[2][z]);
        const float magnitude = float(std::sqrt(gx * gx + gy * gy + gz * gz));
        if (magnitude != 0.0f) {
          leaf->setValueOn(openvdb::Index((x << 6) | (y << 3) | z), magnitude);
          any = true;
        }
      }
  if (!any) return nullptr;
  return leaf;
}

// |grad f| over the domain voxels of one block; nullptr when the block and its face neighbours
// are one constant (no leaf anywhere, equal tile values) or every magnitude is zero.
std::unique_ptr<FloatLeaf> gradientBlock(const openvdb::FloatGrid::ConstAccessor& acc, const Coord& origin,
                                         const CoordBBox& domain) {
  const BlockNeighbourhood neighbourhood = blockNeighbourhood(acc, origin);
  if (isConstant(neighbourhood)) return nullptr;
  HaloValues f;
  fillHalo(neighbourhood, f);
  return magnitudeLeaf(f, differenceReach(origin, domain), origin);
}

}  // namespace

WindowExtent windowExtent(int windowVoxels) { return checkedExtent(windowVoxels, "windowExtent"); }

void runningMax(const float* in, float* out, int n, WindowExtent extent, std::vector<float>& scratch) {
  if (n < 0) throw std::invalid_argument("runningMax: n must be >= 0 (got " + std::to_string(n) + ")");
  if (extent.before < 0 || extent.after < 0)
    throw std::invalid_argument("runningMax: window extent must be >= 0 on both sides (got before " +
                                std::to_string(extent.before) + ", after " + std::to_string(extent.after) + ")");
  runningMaxLanes(in, out, 1, n, 1, extent, scratch);
}

openvdb::FloatGrid::Ptr gradientMagnitudeGrid(const Volume& volume) {
  const openvdb::FloatGrid& grid = volume.data().tree();
  const glm::ivec3 lo = volume.indexMin(), hi = volume.indexMin() + volume.dims() - 1;
  const CoordBBox domain(Coord(lo.x, lo.y, lo.z), Coord(hi.x, hi.y, hi.z));

  const std::vector<Coord> blocks = candidateBlocks(grid.tree(), domain);
  std::vector<std::unique_ptr<FloatLeaf>> leaves(blocks.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks.size(), 16),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      const auto acc = grid.getConstAccessor();
                      for (std::size_t i = r.begin(); i != r.end(); ++i)
                        leaves[i] = gradientBlock(acc, blocks[i], domain);
                    });

  // Background 0 and inactive zeros, as copyFromDense with tolerance 0 would leave them.
  auto out = openvdb::FloatGrid::create(0.0f);
  for (auto& leaf : leaves)
    if (leaf) out->tree().addLeaf(leaf.release());
  out->setTransform(grid.transform().copy());
  out->setName("gradient_magnitude");
  return out;
}

openvdb::FloatGrid::Ptr maxFilter(const openvdb::FloatGrid& grid, const CoordBBox& domain, int windowVoxels) {
  const WindowExtent extent = checkedExtent(windowVoxels, "maxFilter");
  checkDomain(domain, "maxFilter");
  DenseGrid dense(domain);
  openvdb::tools::copyToDense(grid, dense);
  const Coord dim = domain.dim();
  maxFilterDense(dense.data(), dim[0], dim[1], dim[2], extent);
  auto out = emptyLike(grid);
  // Tolerance 0: exactly the voxels equal to the background become inactive, values unchanged.
  openvdb::tools::copyFromDense(dense, *out, 0.0f);
  return out;
}

openvdb::FloatGrid::Ptr maxFilterBruteForce(const openvdb::FloatGrid& grid, const CoordBBox& domain, int windowVoxels) {
  const WindowExtent extent = checkedExtent(windowVoxels, "maxFilterBruteForce");
  checkDomain(domain, "maxFilterBruteForce");
  const Coord dmin = domain.min(), dmax = domain.max(), dim = domain.dim();
  std::vector<float> result(std::size_t(domain.volume()));
  // Deliberately shares nothing with maxFilter() (no Dense copies, no separable passes): it is
  // the reference that maxFilter() is tested against.
  tbb::parallel_for(tbb::blocked_range<int>(0, dim[2]), [&](const tbb::blocked_range<int>& r) {
    const auto acc = grid.getConstAccessor();
    for (int k = r.begin(); k != r.end(); ++k)
      for (int j = 0; j < dim[1]; ++j)
        for (int i = 0; i < dim[0]; ++i) {
          const Coord c = dmin + Coord(i, j, k);
          Coord wlo, whi;
          for (int a = 0; a < 3; ++a) {
            wlo[a] = int(std::max<std::int64_t>(dmin[a], std::int64_t(c[a]) - extent.before));
            whi[a] = int(std::min<std::int64_t>(dmax[a], std::int64_t(c[a]) + extent.after));
          }
          float m = -std::numeric_limits<float>::infinity();
          for (int z = wlo[2]; z <= whi[2]; ++z)
            for (int y = wlo[1]; y <= whi[1]; ++y)
              for (int x = wlo[0]; x <= whi[0]; ++x) m = std::max(m, acc.getValue(Coord(x, y, z)));
          result[(std::size_t(k) * dim[1] + j) * dim[0] + i] = m;
        }
  });
  auto out = emptyLike(grid);
  auto acc = out->getAccessor();
  const float background = grid.background();
  for (int k = 0; k < dim[2]; ++k)
    for (int j = 0; j < dim[1]; ++j)
      for (int i = 0; i < dim[0]; ++i) {
        const float v = result[(std::size_t(k) * dim[1] + j) * dim[0] + i];
        if (v != background) acc.setValue(dmin + Coord(i, j, k), v);
      }
  return out;
}

}  // namespace nyqvol
