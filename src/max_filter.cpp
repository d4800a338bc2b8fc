#include <nyqvol/max_filter.h>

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
    throw std::invalid_argument(std::string(who) + ": windowVoxels must be >= 1 (got " +
                                std::to_string(windowVoxels) + ")");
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
  // 64-bit: before + after + 1 overflows int for windowVoxels near INT_MAX.
  const std::int64_t w = std::int64_t(extent.before) + extent.after + 1;

  for (int j = 0; j < n; ++j) {
    const float* src = in + j * stride;
    float* gj = g + std::size_t(j) * m;
    if (j % w == 0) {
      std::copy(src, src + m, gj);
    } else {
      const float* prev = gj - m;
      for (std::size_t l = 0; l < m; ++l) gj[l] = std::max(prev[l], src[l]);
    }
  }
  for (int j = n - 1; j >= 0; --j) {
    const float* src = in + j * stride;
    float* hj = h + std::size_t(j) * m;
    if (j == n - 1 || (j + 1) % w == 0) {
      std::copy(src, src + m, hj);
    } else {
      const float* next = hj + m;
      for (std::size_t l = 0; l < m; ++l) hj[l] = std::max(next[l], src[l]);
    }
  }
  for (int i = 0; i < n; ++i) {
    // A window [lo, hi] of W voxels spans at most two blocks: the suffix of lo's block and the
    // prefix of hi's. Clipped at the start it lies in block 0 (g alone); clipped at the end it
    // may end inside lo's block, where g would reach back before lo (h alone).
    const std::int64_t lo = std::int64_t(i) - extent.before;
    const std::int64_t hi = std::min<std::int64_t>(std::int64_t(i) + extent.after, n - 1);
    float* dst = out + i * stride;
    const float* gh = g + std::size_t(hi) * m;
    if (lo <= 0) {
      std::copy(gh, gh + m, dst);
      continue;
    }
    const float* hl = h + std::size_t(lo) * m;
    if (lo / w == hi / w) {
      std::copy(hl, hl + m, dst);
    } else {
      for (std::size_t l = 0; l < m; ++l) dst[l] = std::max(hl[l], gh[l]);
    }
  }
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

  float at(const Coord& c) const { return leaf ? leaf->getValue(c) : value; }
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
    if (b[0] >= bmin[0] && b[1] >= bmin[1] && b[2] >= bmin[2] && b[0] <= bmax[0] && b[1] <= bmax[1] &&
        b[2] <= bmax[2])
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

// |grad f| over the domain voxels of one block; nullptr when the block and its face neighbours
// are one constant (no leaf anywhere, equal tile values) or every magnitude is zero.
std::unique_ptr<FloatLeaf> gradientBlock(const openvdb::FloatGrid::ConstAccessor& acc, const Coord& origin,
                                         const CoordBBox& domain) {
  const BlockSource centre = blockSource(acc, origin);
  BlockSource lower[3], upper[3];
  bool constant = centre.leaf == nullptr;
  for (int a = 0; a < 3; ++a) {
    lower[a] = blockSource(acc, origin - axisOffset(a, kLeafDim));
    upper[a] = blockSource(acc, origin + axisOffset(a, kLeafDim));
    constant = constant && !lower[a].leaf && !upper[a].leaf && lower[a].value == centre.value &&
               upper[a].value == centre.value;
  }
  if (constant) return nullptr;

  // The block's values with a one-voxel face halo, local index (x+1, y+1, z+1); edges and
  // corners of the halo are never read.
  constexpr int kHalo = kLeafDim + 2;
  float f[kHalo][kHalo][kHalo];
  for (int x = -1; x <= kLeafDim; ++x)
    for (int y = -1; y <= kLeafDim; ++y)
      for (int z = -1; z <= kLeafDim; ++z) {
        const int l[3] = {x, y, z};
        int outside = -1, outsideCount = 0;
        for (int a = 0; a < 3; ++a)
          if (l[a] < 0 || l[a] >= kLeafDim) {
            outside = a;
            ++outsideCount;
          }
        if (outsideCount > 1) continue;
        const Coord c = origin + Coord(x, y, z);
        const BlockSource& src = outside < 0 ? centre : (l[outside] < 0 ? lower[outside] : upper[outside]);
        f[x + 1][y + 1][z + 1] = src.at(c);
      }

  const CoordBBox box(Coord::maxComponent(origin, domain.min()),
                      Coord::minComponent(origin.offsetBy(kLeafDim - 1), domain.max()));
  auto leaf = std::make_unique<FloatLeaf>(origin, 0.0f, false);
  bool any = false;
  for (int x = box.min()[0]; x <= box.max()[0]; ++x)
    for (int y = box.min()[1]; y <= box.max()[1]; ++y)
      for (int z = box.min()[2]; z <= box.max()[2]; ++z) {
        const Coord c(x, y, z);
        const int lx = x - origin[0] + 1, ly = y - origin[1] + 1, lz = z - origin[2] + 1;
        double g2 = 0.0;
        for (int a = 0; a < 3; ++a) {
          const int down = c[a] > domain.min()[a] ? 1 : 0;
          const int up = c[a] < domain.max()[a] ? 1 : 0;
          if (down + up == 0) continue;  // an axis of one voxel
          const int dx = a == 0, dy = a == 1, dz = a == 2;
          const double fHi = f[lx + up * dx][ly + up * dy][lz + up * dz];
          const double fLo = f[lx - down * dx][ly - down * dy][lz - down * dz];
          const double d = (fHi - fLo) / double(down + up);
          g2 += d * d;
        }
        const float magnitude = float(std::sqrt(g2));
        if (magnitude != 0.0f) {
          leaf->setValueOn(c, magnitude);
          any = true;
        }
      }
  if (!any) return nullptr;
  return leaf;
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
  const openvdb::FloatGrid& grid = *volume.data().grid;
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

openvdb::FloatGrid::Ptr maxFilterBruteForce(const openvdb::FloatGrid& grid, const CoordBBox& domain,
                                            int windowVoxels) {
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
