// VolumeAnalysis: the derived data of a volume and transfer function; each getter fetches what its
// value is computed from, then builds the value once through cached() and keeps it.
#include <nyqvol/render/volume_analysis.h>

#include "render/derived/analysis_internals.h"
#include "render/derived/derived_cache.h"
#include "render/shading/shading_cells.h"

#include <nyqvol/data/max_filter.h>
#include <nyqvol/theory/nyquist.h>
#include <nyqvol/theory/transfer_function_2d.h>

#include <openvdb/tools/Count.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

namespace nyqvol {

namespace {

/// The domain's index box as an OpenVDB box.
openvdb::CoordBBox domainBox(const Volume& volume) {
  const glm::ivec3 lo = volume.indexMin(), hi = volume.indexMin() + volume.dims() - 1;
  return openvdb::CoordBBox(openvdb::Coord(lo.x, lo.y, lo.z), openvdb::Coord(hi.x, hi.y, hi.z));
}

/// A dense copy of a derived grid over the volume's domain.
std::shared_ptr<const DenseGrid> denseOver(const Volume& volume, const DerivedGrid& grid) {
  return std::make_shared<const DenseGrid>(denseCopy(vdbGrid(grid), volume.indexMin(), volume.dims()));
}

/// Which macro-cells' footprints (MacroCells': the cell's voxels and one more either side, the
/// last cell per axis to the box's end) hold a local coordinate, per axis.
struct CellFootprints {
  static constexpr int kB = MacroCells::kCellVoxels;
  glm::ivec3 cells;

  /// Floor division, for negative coordinates too.
  static int floorDiv(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }
  /// The cells [c0, c1] along axis whose footprint holds local coordinate x.
  void range(int x, int axis, int& c0, int& c1) const {
    c1 = std::min(floorDiv(x + 1, kB), cells[axis] - 1);
    c0 = std::min(std::max(floorDiv(x - 9 + kB - 1, kB), 0), cells[axis] - 1);
  }
};

/// The cells one leaf's voxels reach: base, the first cell of the leaf's clamped origin, and per
/// axis the cells (relative to base) each of the leaf's 8 coordinates reaches; -1: the
/// coordinate lies outside the box.
struct LeafReach {
  glm::ivec3 base;
  int lo3[3][8], hi3[3][8];

  LeafReach(const CellFootprints& footprints, glm::ivec3 local0, glm::ivec3 dims) {
    for (int a = 0; a < 3; ++a) {
      int c0, c1;
      footprints.range(std::clamp(local0[a], 0, dims[a] - 1), a, c0, c1);
      base[a] = c0;
    }
    for (int a = 0; a < 3; ++a)
      for (int i = 0; i < 8; ++i) {
        const int x = local0[a] + i;
        if (x < 0 || x >= dims[a]) {
          lo3[a][i] = hi3[a][i] = -1;
          continue;
        }
        footprints.range(x, a, lo3[a][i], hi3[a][i]);
        lo3[a][i] -= base[a];
        hi3[a][i] -= base[a];
      }
  }
};

/// Reduces a leaf's values to the largest per cell it reaches (local[dz][dy][dx], cell base +
/// (dx, dy, dz)); false where no value is > 0.
bool reduceLeaf(const openvdb::FloatTree::LeafNodeType& leaf, const LeafReach& reach, float (&local)[3][3][3]) {
  const auto& lo3 = reach.lo3;
  const auto& hi3 = reach.hi3;
  bool any = false;
  const float* values = leaf.buffer().data();  // offset (x & 7) << 6 | (y & 7) << 3 | (z & 7)
  for (int i = 0; i < 8; ++i) {
    if (lo3[0][i] < 0) continue;
    for (int j = 0; j < 8; ++j) {
      if (lo3[1][j] < 0) continue;
      for (int k = 0; k < 8; ++k) {
        if (lo3[2][k] < 0) continue;
        const float v = values[(i << 6) | (j << 3) | k];
        if (!(v > 0.0f)) continue;
        any = true;
        for (int cz = lo3[2][k]; cz <= hi3[2][k]; ++cz)
          for (int cy = lo3[1][j]; cy <= hi3[1][j]; ++cy)
            for (int cx = lo3[0][i]; cx <= hi3[0][i]; ++cx) local[cz][cy][cx] = std::max(local[cz][cy][cx], v);
      }
    }
  }
  return any;
}

/// Merges a leaf's per-cell maxima into bits by an atomic max on the float's bits.
void mergeLeaf(const float (&local)[3][3][3], glm::ivec3 base, glm::ivec3 cells,
               std::vector<std::atomic<std::uint32_t>>& bits) {
  for (int dz = 0; dz < 3; ++dz)
    for (int dy = 0; dy < 3; ++dy)
      for (int dx = 0; dx < 3; ++dx) {
        const float m = local[dz][dy][dx];
        if (!(m > 0.0f)) continue;
        const glm::ivec3 c = base + glm::ivec3(dx, dy, dz);
        std::atomic<std::uint32_t>& slot =
            bits[(std::size_t(c.z) * std::size_t(cells.y) + std::size_t(c.y)) * std::size_t(cells.x) +
                 std::size_t(c.x)];
        std::uint32_t want;
        std::memcpy(&want, &m, sizeof want);
        std::uint32_t have = slot.load(std::memory_order_relaxed);
        while (have < want && !slot.compare_exchange_weak(have, want, std::memory_order_relaxed)) {
        }
      }
}

/// Per macro-cell over the box lo + [0, dims - 1] (MacroCells' footprints: the cell's voxels and
/// one more either side, the last cell per axis to the box's end), (0, the largest value) of a
/// grid whose values are >= 0 and whose background is 0, read from its leaves only (voxels outside
/// them are the background): each leaf's voxels are reduced to the at most 3 x 3 x 3 cells their
/// footprints reach, then merged by an atomic max on the float's bits (order-preserving for
/// values >= 0), so the result does not depend on scheduling.
std::vector<glm::vec2> cellMaxima(const openvdb::FloatGrid& grid, glm::ivec3 lo, glm::ivec3 dims) {
  const CellFootprints footprints{MacroCells::cellsFor(dims)};
  const glm::ivec3 cells = footprints.cells;
  const std::size_t count = std::size_t(cells.x) * std::size_t(cells.y) * std::size_t(cells.z);
  std::vector<std::atomic<std::uint32_t>> bits(count);
  for (auto& b : bits) b.store(0, std::memory_order_relaxed);
  std::vector<const openvdb::FloatTree::LeafNodeType*> leaves;
  leaves.reserve(grid.tree().leafCount());
  for (auto it = grid.tree().cbeginLeaf(); it; ++it) leaves.push_back(it.getLeaf());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size(), 64),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t l = r.begin(); l != r.end(); ++l) {
                        const auto& leaf = *leaves[l];
                        const openvdb::Coord origin = leaf.origin();
                        const LeafReach reach(footprints, glm::ivec3(origin.x(), origin.y(), origin.z()) - lo, dims);
                        float local[3][3][3] = {};
                        if (reduceLeaf(leaf, reach, local)) mergeLeaf(local, reach.base, cells, bits);
                      }
                    });
  std::vector<glm::vec2> ranges(count);
  for (std::size_t i = 0; i < count; ++i) {
    const std::uint32_t b = bits[i].load(std::memory_order_relaxed);
    float m;
    std::memcpy(&m, &b, sizeof m);
    ranges[i] = glm::vec2(0.0f, m);
  }
  return ranges;
}

/// How the fast path holds a mapped file's voxels: as they are.
VoxelStorage mappedStorage(ScalarType type) {
  switch (type) {
    case ScalarType::UInt8: return VoxelStorage::UInt8;
    case ScalarType::Int8: return VoxelStorage::Int8;
    case ScalarType::UInt16: return VoxelStorage::UInt16;
    case ScalarType::Int16: return VoxelStorage::Int16;
    default: break;
  }
  return VoxelStorage::Float32;  // loaders map only these five (readers::mappableType)
}

/// The largest value of a derived grid, at least 0.
double maxOf(const DerivedGrid& grid) {
  return std::max(0.0, double(openvdb::tools::minMax(vdbGrid(grid).tree()).max()));
}

/// At most this many voxels take part in the noise estimate (noiseSigma()).
constexpr std::size_t kNoiseVoxels = std::size_t(1) << 20;

/// The regular lattice of voxels the noise estimate reads: along each axis of 3 or more voxels
/// the interior ones (local 1 .. dims - 2), along a thinner axis all of them; every stride-th,
/// the stride the smallest that keeps the lattice within kNoiseVoxels.
struct NoiseLattice {
  glm::ivec3 dims, first{0}, count{1};
  int stride = 1;
  int axes = 0;  ///< axes of 3 or more voxels: the stencil's k

  explicit NoiseLattice(glm::ivec3 d) : dims(d) {
    glm::ivec3 n;
    for (int a = 0; a < 3; ++a) {
      const bool wide = dims[a] >= 3;
      axes += wide ? 1 : 0;
      first[a] = wide ? 1 : 0;
      n[a] = wide ? dims[a] - 2 : dims[a];
    }
    const auto total = [&](int s) {
      std::size_t t = 1;
      for (int a = 0; a < 3; ++a) t *= std::size_t((n[a] + s - 1) / s);
      return t;
    };
    while (total(stride) > kNoiseVoxels) ++stride;
    for (int a = 0; a < 3; ++a) count[a] = (n[a] + stride - 1) / stride;
  }
  std::size_t size() const { return std::size_t(count.x) * std::size_t(count.y) * std::size_t(count.z); }
};

/// |r| = |f - the mean of the 2k neighbours| of the lattice's voxels in row (cy, cz), -1 where the
/// stencil is constant (it tells nothing of the noise). read(i, j, k): the voxel at local indices.
template <class Read>
void noiseRow(const Read& read, const NoiseLattice& lattice, int cy, int cz, float* out) {
  const int y = lattice.first.y + cy * lattice.stride, z = lattice.first.z + cz * lattice.stride;
  for (int cx = 0; cx < lattice.count.x; ++cx) {
    const glm::ivec3 p(lattice.first.x + cx * lattice.stride, y, z);
    const double centre = read(p.x, p.y, p.z);
    double sum = 0.0;
    bool constant = true;
    for (int a = 0; a < 3; ++a) {
      if (lattice.dims[a] < 3) continue;
      for (int d : {-1, 1}) {
        glm::ivec3 q = p;
        q[a] += d;
        const double v = read(q.x, q.y, q.z);
        sum += v;
        constant = constant && v == centre;
      }
    }
    out[cx] = constant ? -1.0f : float(std::abs(centre - sum / double(2 * lattice.axes)));
  }
}

/// noiseRow() over the whole lattice, in parallel over its z rows; makeRead() gives each task its
/// reader.
template <class MakeRead>
std::vector<float> latticeResiduals(const NoiseLattice& lattice, const MakeRead& makeRead) {
  std::vector<float> out(lattice.size());
  tbb::parallel_for(tbb::blocked_range<int>(0, lattice.count.z), [&](const tbb::blocked_range<int>& r) {
    const auto read = makeRead();
    for (int cz = r.begin(); cz != r.end(); ++cz)
      for (int cy = 0; cy < lattice.count.y; ++cy)
        noiseRow(read, lattice, cy, cz,
                 out.data() +
                     (std::size_t(cz) * std::size_t(lattice.count.y) + std::size_t(cy)) * std::size_t(lattice.count.x));
  });
  return out;
}

/// The residuals of a volume's lattice: a mapped file's voxels where they lie, else the tree
/// through an accessor per task (no dense copy is made for it).
std::vector<float> volumeResiduals(const Volume& volume, VoxelStorage storage, const NoiseLattice& lattice) {
  const glm::ivec3 dims = volume.dims();
  if (const auto& mapped = volume.data().mapped) {
    DenseGrid view;
    view.storage = storage;
    view.dims = dims;
    view.borrowed = mapped->voxels;
    return view.visit([&](const auto* values) {
      return latticeResiduals(lattice, [&] {
        return [values, &view](int i, int j, int k) { return double(values[view.index(i, j, k)]); };
      });
    });
  }
  const openvdb::FloatGrid& grid = volume.data().tree();
  const glm::ivec3 lo = volume.indexMin();
  return latticeResiduals(lattice, [&] {
    return [accessor = grid.getConstAccessor(), lo](int i, int j, int k) {
      return double(accessor.getValue(openvdb::Coord(lo.x + i, lo.y + j, lo.z + k)));
    };
  });
}

/// sigma from the residuals (noiseSigma()): 1.4826 median|r| (a Gaussian's sigma from its median
/// absolute value) / sqrt(1 + 1/(2k)), at least the rounding of integer storage, 1 / sqrt(12).
double noiseSigmaOf(const Volume& volume, VoxelStorage storage) {
  const NoiseLattice lattice(volume.dims());
  const double rounding = storage == VoxelStorage::Float32 ? 0.0 : 1.0 / std::sqrt(12.0);
  if (lattice.axes == 0) return rounding;
  std::vector<float> r = volumeResiduals(volume, storage, lattice);
  r.erase(std::remove_if(r.begin(), r.end(), [](float v) { return v < 0.0f; }), r.end());
  if (r.empty()) return rounding;
  const auto middle = r.begin() + std::ptrdiff_t(r.size() / 2);
  std::nth_element(r.begin(), middle, r.end());
  const double sigma = 1.482602218505602 * double(*middle) / std::sqrt(1.0 + 1.0 / (2.0 * lattice.axes));
  return std::max(sigma, rounding);
}

}  // namespace

bool VolumeAnalysis::Cache::holds(const Need& need) const {
  switch (need.kind) {
    case Need::Dense: return bool(dense);
    case Need::DenseGradient: return bool(denseGradient);
    case Need::Gradient: return bool(gradient);
    case Need::GradientGradient: return bool(gradientGradient);
    case Need::MacroCells: return bool(macroCells);
    case Need::DataBandwidth: return bool(dataBandwidth);
    case Need::Filtered: return filtered.count(need.filterWindow) > 0;
    case Need::DenseFiltered: return denseFiltered.count(need.filterWindow) > 0;
    case Need::DenseFilteredGradientGradient: return denseFilteredGradientGradient.count(need.filterWindow) > 0;
    case Need::Table: return tables.count(need.table) > 0;
    case Need::GradientCells: return bool(gradientCells);
    case Need::ShadingRates: return shadingRates.count({need.threshold, need.fraction}) > 0;
    case Need::Chunked: return bool(chunked);
    case Need::ShadingGradient: return bool(shadingGradient);
  }
  return false;
}

std::size_t DerivedGrid::memUsage() const { return std::size_t(mImpl->grid->memUsage()); }

VolumeAnalysis::VolumeAnalysis(Volume volume, TransferFunction transferFunction)
    : mVolume(std::move(volume)), mTransferFunction(std::move(transferFunction)), mCache(std::make_shared<Cache>()) {}

VolumeAnalysis::VolumeAnalysis(Volume volume, TransferFunction2D transferFunction)
    : mVolume(std::move(volume)),
      // The 1D slot holds a transparent stand-in; every path checks transferFunction2D() first.
      mTransferFunction({{0.0, {0.0f, 0.0f, 0.0f}, 0.0}}, {0.0, 1.0}, transferFunction.name()),
      mTransferFunction2D(std::make_shared<const TransferFunction2D>(std::move(transferFunction))),
      mCache(std::make_shared<Cache>()) {}

std::shared_ptr<const DenseGrid> VolumeAnalysis::denseGradient() const {
  const auto gradient = gradientMagnitude();
  return cached(mCache->mutex, mCache->denseGradient, [&] { return denseOver(mVolume, *gradient); });
}

std::shared_ptr<const ShadingGradient> VolumeAnalysis::shadingGradient() const {
  const auto dense = denseVolume();
  return cached(mCache->mutex, mCache->shadingGradient,
                [&] { return std::make_shared<const ShadingGradient>(buildShadingGradient(*dense)); });
}

std::shared_ptr<const DerivedGrid> VolumeAnalysis::gradientOfGradient() const {
  const auto gradient = gradientMagnitude();
  return cached(mCache->mutex, mCache->gradientGradient, [&] {
    const Volume g = volumeFromGrid(vdbGrid(*gradient).deepCopy(), mVolume.name() + "_gradient", domainBox(mVolume));
    return wrapGrid(gradientMagnitudeGrid(g));
  });
}

double VolumeAnalysis::maxGradientGradient() const {
  const auto gg = gradientOfGradient();
  return cached(mCache->mutex, mCache->maxGradientGradient, [&] { return maxOf(*gg); });
}

std::shared_ptr<const DenseGrid> VolumeAnalysis::denseFilteredGradientGradient(int filterWindowVoxels) const {
  const auto gg = gradientOfGradient();
  return cached(mCache->mutex, mCache->denseFilteredGradientGradient, filterWindowVoxels, [&] {
    const auto filtered = maxFilter(vdbGrid(*gg), domainBox(mVolume), filterWindowVoxels);
    return std::make_shared<const DenseGrid>(denseCopy(*filtered, mVolume.indexMin(), mVolume.dims()));
  });
}

std::shared_ptr<const DerivedGrid> VolumeAnalysis::gradientMagnitude() const {
  return cached(mCache->mutex, mCache->gradient, [&] { return wrapGrid(gradientMagnitudeGrid(mVolume)); });
}

std::shared_ptr<const DerivedGrid> VolumeAnalysis::filteredGradient(int windowVoxels) const {
  const auto gradient = gradientMagnitude();
  return cached(mCache->mutex, mCache->filtered, windowVoxels,
                [&] { return wrapGrid(maxFilter(vdbGrid(*gradient), domainBox(mVolume), windowVoxels)); });
}

VoxelStorage VolumeAnalysis::denseStorage() const {
  std::lock_guard<std::mutex> lock(mCache->mutex);
  if (!mCache->storage) {
    const auto& mapped = mVolume.data().mapped;
    mCache->storage = mapped ? mappedStorage(mapped->type) : nativeStorage(mVolume.data().tree());
  }
  return *mCache->storage;
}

std::uint64_t VolumeAnalysis::denseBytes() const {
  const glm::ivec3 d = mVolume.dims();
  return std::uint64_t(d.x) * std::uint64_t(d.y) * std::uint64_t(d.z) * voxelBytes(denseStorage());
}

std::shared_ptr<const DenseGrid> VolumeAnalysis::denseVolume() const {
  const VoxelStorage storage = denseStorage();
  return cached(mCache->mutex, mCache->dense, [&] {
    if (const auto& mapped = mVolume.data().mapped) {  // the file's voxels where they lie
      auto view = std::make_shared<DenseGrid>();
      view->storage = storage;
      view->lo = mVolume.indexMin();
      view->dims = mVolume.dims();
      view->borrowed = mapped->voxels;
      return std::shared_ptr<const DenseGrid>(std::move(view));
    }
    return std::make_shared<const DenseGrid>(
        denseCopy(mVolume.data().tree(), mVolume.indexMin(), mVolume.dims(), storage));
  });
}

std::shared_ptr<const ChunkedGrid> chunkedVolume(const VolumeAnalysis& analysis) {
  const VoxelStorage storage = analysis.denseStorage();
  const Volume& volume = analysis.volume();
  auto& cache = AnalysisAccess::cache(analysis);
  return cached(cache.mutex, cache.chunked, [&] {
    if (const auto& mapped = volume.data().mapped)
      return std::make_shared<const ChunkedGrid>(
          chunkedView(mapped->voxels, storage, volume.indexMin(), volume.dims(), kMappedSlabBytes));
    return std::make_shared<const ChunkedGrid>(
        chunkedCopy(volume.data().tree(), volume.indexMin(), volume.dims(), storage, kMaxDenseBytes));
  });
}

bool holds(const VolumeAnalysis& analysis, const Need& need) {
  auto& cache = AnalysisAccess::cache(analysis);
  std::lock_guard<std::mutex> lock(cache.mutex);
  return cache.holds(need);
}

void VolumeAnalysis::setCacheFolder(std::filesystem::path folder) {
  std::lock_guard<std::mutex> lock(mCache->mutex);
  mCache->cacheFolder = std::move(folder);
}

void VolumeAnalysis::setSetupProgress(std::function<void(std::size_t, std::size_t)> progress) {
  std::lock_guard<std::mutex> lock(mCache->mutex);
  mCache->setupProgress = std::move(progress);
}

std::string VolumeAnalysis::cellCacheState() const {
  std::lock_guard<std::mutex> lock(mCache->mutex);
  return mCache->cellCacheState;
}

namespace {

/// Both per-cell tables of a mapped volume's chunked view, from the cache file in `folder` when
/// it matches, else from one pass over the slabs (then written there); `state` says which.
std::shared_ptr<const CellTables> mappedCellTables(const Volume& volume, const ChunkedGrid& chunked,
                                                   const std::filesystem::path& folder, std::string& state,
                                                   const std::function<void(std::size_t, std::size_t)>& progress) {
  const CellCacheKey key = cellCacheKey(volume);
  const std::filesystem::path file = folder.empty() ? std::filesystem::path() : cellCachePath(folder, key);
  if (!file.empty())
    if (auto read = readCellCache(file, key, chunked.owner.size())) {
      state = "read";
      return std::make_shared<const CellTables>(std::move(*read));
    }
  auto tables = std::make_shared<CellTables>();
  chunkedCellTables(chunked, tables->values, tables->gradients, progress);
  if (!file.empty()) {
    try {
      writeCellCache(file, key, *tables);
      state = "written";
    } catch (const std::exception& e) {
      state = std::string("write failed: ") + e.what();  // the render goes on without it
    }
  }
  return tables;
}

}  // namespace

std::shared_ptr<const MacroCells> VolumeAnalysis::macroCells() const {
  if (denseBytes() > kMaxDenseBytes && mVolume.mapped()) {
    const auto chunked = chunkedVolume(*this);
    std::lock_guard<std::mutex> lock(mCache->mutex);
    const auto tables = fillSlot(mCache->mappedCells, [&] {
      return mappedCellTables(mVolume, *chunked, mCache->cacheFolder, mCache->cellCacheState, mCache->setupProgress);
    });
    return fillSlot(mCache->macroCells, [&] {
      return std::make_shared<const MacroCells>(mVolume.indexMin(), mVolume.dims(), tables->values);
    });
  }
  if (denseBytes() > kMaxDenseBytes) {
    const auto chunked = chunkedVolume(*this);
    return cached(mCache->mutex, mCache->macroCells,
                  [&] { return std::make_shared<const MacroCells>(chunkedMacroCells(*chunked)); });
  }
  const auto dense = denseVolume();
  return cached(mCache->mutex, mCache->macroCells, [&] { return std::make_shared<const MacroCells>(*dense); });
}

std::shared_ptr<const MacroCells> VolumeAnalysis::macroCellsOfSlab(int zLo, int zHi) const {
  const glm::ivec3 cells = MacroCells::cellsFor(mVolume.dims());
  if (!mVolume.mapped() || denseBytes() > kMaxDenseBytes || (zLo <= 0 && zHi >= cells.z)) return macroCells();
  if (!(0 <= zLo && zLo < zHi && zHi <= cells.z))
    throw std::invalid_argument("macroCellsOfSlab: cells " + std::to_string(zLo) + " to " + std::to_string(zHi) +
                                " of " + std::to_string(cells.z));
  {
    std::lock_guard<std::mutex> lock(mCache->mutex);
    const auto it = mCache->slabCells.find({zLo, zHi});
    if (it != mCache->slabCells.end()) return it->second;
  }
  const auto dense = denseVolume();
  // The slab's cells and one either side, as voxels: a cell's range reads one voxel past its
  // box (empty_space.h), so the cells inside keep their footprints whole; the outer ones are
  // cut and dropped.
  const glm::ivec3 dims = mVolume.dims();
  const int base = std::max(zLo - 1, 0);
  const int z0 = base * MacroCells::kCellVoxels;
  const int z1 = std::min((zHi + 1) * MacroCells::kCellVoxels + 1, dims.z);
  DenseGrid slab;
  slab.storage = dense->storage;
  slab.lo = dense->lo + glm::ivec3(0, 0, z0);
  slab.dims = glm::ivec3(dims.x, dims.y, z1 - z0);
  slab.borrowed = static_cast<const unsigned char*>(dense->borrowed) +
                  dense->index(0, 0, z0) * std::size_t(voxelBytes(dense->storage));
  const MacroCells part(slab);
  std::vector<glm::vec2> ranges(std::size_t(cells.x) * std::size_t(cells.y) * std::size_t(cells.z), glm::vec2(0.0f));
  const std::size_t sheet = std::size_t(cells.x) * std::size_t(cells.y);
  for (int z = zLo; z < zHi; ++z)
    std::copy_n(part.ranges().data() + std::size_t(z - base) * sheet, sheet, ranges.data() + std::size_t(z) * sheet);
  auto out = std::make_shared<const MacroCells>(mVolume.indexMin(), dims, std::move(ranges));
  std::lock_guard<std::mutex> lock(mCache->mutex);
  return mCache->slabCells.emplace(std::make_pair(zLo, zHi), std::move(out)).first->second;
}

std::shared_ptr<const MacroCells> VolumeAnalysis::gradientCells() const {
  if (denseBytes() <= kMaxDenseBytes) {
    // From the dense copy, without the gradient grid (the same maxima, bit for bit).
    const auto dense = denseVolume();
    return cached(mCache->mutex, mCache->gradientCells, [&] {
      return std::make_shared<const MacroCells>(mVolume.indexMin(), mVolume.dims(), gradientCellRanges(*dense));
    });
  }
  if (chunkable(mVolume) && mVolume.mapped()) {
    macroCells();  // fills mappedCells too
    std::lock_guard<std::mutex> lock(mCache->mutex);
    return fillSlot(mCache->gradientCells, [&] {
      return std::make_shared<const MacroCells>(mVolume.indexMin(), mVolume.dims(), mCache->mappedCells->gradients);
    });
  }
  if (chunkable(mVolume)) {
    // From the chunked copy: the same maxima again, without allocating the box.
    const auto chunked = chunkedVolume(*this);
    return cached(mCache->mutex, mCache->gradientCells, [&] {
      return std::make_shared<const MacroCells>(mVolume.indexMin(), mVolume.dims(), chunkedGradientRanges(*chunked));
    });
  }
  const auto gradient = gradientMagnitude();
  return cached(mCache->mutex, mCache->gradientCells, [&] {
    return std::make_shared<const MacroCells>(mVolume.indexMin(), mVolume.dims(),
                                              cellMaxima(vdbGrid(*gradient), mVolume.indexMin(), mVolume.dims()));
  });
}

std::shared_ptr<const DenseGrid> VolumeAnalysis::denseFilteredGradient(int windowVoxels) const {
  const auto filtered = filteredGradient(windowVoxels);
  return cached(mCache->mutex, mCache->denseFiltered, windowVoxels, [&] { return denseOver(mVolume, *filtered); });
}

std::shared_ptr<const PreintegrationTable> VolumeAnalysis::preintegrationTable(const PreintegratedStep& step) const {
  const double vg = tfBandwidth();
  return cached(mCache->mutex, mCache->tables, tableKey(step), [&] {
    PreintegrationOptions o;
    o.resolution = step.tableResolution;
    o.oversampling = step.tableOversampling;
    o.tfBandwidth = vg;
    return std::make_shared<const PreintegrationTable>(mTransferFunction, step.stepVoxels, o);
  });
}

std::shared_ptr<const std::vector<glm::vec2>> VolumeAnalysis::shadingCellRates(double threshold,
                                                                               double fraction) const {
  const auto dense = denseVolume();
  return cached(mCache->mutex, mCache->shadingRates, std::make_pair(threshold, fraction), [&] {
    const glm::dmat3 normalMatrix = glm::inverse(glm::transpose(glm::dmat3(mVolume.indexToWorld())));
    return std::make_shared<const std::vector<glm::vec2>>(nyqvol::shadingCellRates(
        *dense, normalMatrix, threshold, mTransferFunction2D ? nullptr : &mTransferFunction, fraction));
  });
}

double VolumeAnalysis::tfBandwidth() const {
  return cached(mCache->mutex, mCache->tfBandwidth, [&] { return transferFunctionBandwidth(mTransferFunction); });
}

std::shared_ptr<const RangeBandwidth> VolumeAnalysis::rangeBandwidth() const {
  return cached(mCache->mutex, mCache->rangeBandwidth,
                [&] { return std::make_shared<const RangeBandwidth>(mTransferFunction); });
}

double VolumeAnalysis::dataBandwidth() const {
  // From the dense copy the fast path reads anyway (no second copy), where it may exist; fetched
  // before cached() takes the cache's lock, which denseVolume() takes too.
  const auto dense = denseBytes() <= kMaxDenseBytes ? denseVolume() : nullptr;
  return cached(mCache->mutex, mCache->dataBandwidth, [&] {
    if (!dense) return nyqvol::dataBandwidth(mVolume);
    return dense->visit([&](const auto* values) { return nyqvol::dataBandwidth(values, dense->dims); });
  });
}

double VolumeAnalysis::noiseSigma() const {
  const VoxelStorage storage = denseStorage();
  return cached(mCache->mutex, mCache->noiseSigma, [&] { return noiseSigmaOf(mVolume, storage); });
}

double VolumeAnalysis::maxGradient() const {
  if (denseBytes() <= kMaxDenseBytes || chunkable(mVolume)) {
    // Every voxel lies in some cell's footprint: the largest cell maximum is the grid's maximum.
    const auto cells = gradientCells();
    return cached(mCache->mutex, mCache->maxGradient, [&] {
      double m = 0.0;
      for (const glm::vec2& r : cells->ranges()) m = std::max(m, double(r.y));
      return m;
    });
  }
  const auto gradient = gradientMagnitude();
  return cached(mCache->mutex, mCache->maxGradient, [&] { return maxOf(*gradient); });
}

}  // namespace nyqvol
