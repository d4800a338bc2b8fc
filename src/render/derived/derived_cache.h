/// @file derived_cache.h
/// VolumeAnalysis's cache of derived data (dense copies, gradient grids, filters, tables, scalars)
/// and the one getter helper every cached value is built through; internal to the render part.
#pragma once

#include "render/derived/cell_cache.h"
#include "render/derived/chunked_grid.h"
#include "render/derived/shading_gradient.h"

#include <nyqvol/data/sampler.h>
#include <nyqvol/data/vdb_grid.h>
#include <nyqvol/render/empty_space.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/render/volume_analysis.h>
#include <nyqvol/theory/local_bandwidth.h>
#include <nyqvol/theory/preintegration.h>

#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <tuple>
#include <type_traits>
#include <utility>

namespace nyqvol {

/// The OpenVDB grid behind a DerivedGrid.
struct DerivedGrid::Impl {
  openvdb::FloatGrid::ConstPtr grid;
};

/// The OpenVDB grid a DerivedGrid holds.
inline const openvdb::FloatGrid& vdbGrid(const DerivedGrid& grid);

/// Wraps a derived OpenVDB grid for the public getters.
inline std::shared_ptr<const DerivedGrid> wrapGrid(openvdb::FloatGrid::ConstPtr grid) {
  return std::make_shared<const DerivedGrid>(
      std::make_shared<const DerivedGrid::Impl>(DerivedGrid::Impl{std::move(grid)}));
}

/// Key of a cached pre-integration table: segment length, resolution, table oversampling.
using TableKey = std::tuple<double, int, double>;
inline TableKey tableKey(const PreintegratedStep& step) {
  return {step.stepVoxels, step.tableResolution, step.tableOversampling};
}

/// One piece of derived data VolumeAnalysis caches (its getters), with the key of its slot.
struct Need {
  enum Kind {
    Dense,
    DenseGradient,
    Gradient,
    GradientGradient,
    MacroCells,
    DataBandwidth,
    Filtered,
    DenseFiltered,
    DenseFilteredGradientGradient,
    Table,
    GradientCells,
    ShadingRates,
    Chunked,
    ShadingGradient
  };
  Kind kind;
  int filterWindow = 0;       ///< Filtered, DenseFiltered, DenseFilteredGradientGradient
  TableKey table{};           ///< Table: tableKey() of its PreintegratedStep
  double tableEntries = 0.0;  ///< Table: resolution^2
  double threshold = 0.0;     ///< ShadingRates: the gradient threshold
  double fraction = 1.0;      ///< ShadingRates: the cells' percentile (1: the largest)
};

struct VolumeAnalysis::Cache {
  /// Whether the slot of `need` holds its value (the caller holds the lock).
  bool holds(const Need& need) const;

  std::mutex mutex;
  std::shared_ptr<const DenseGrid> dense;
  std::shared_ptr<const ChunkedGrid> chunked;
  std::shared_ptr<const MacroCells> macroCells;
  std::shared_ptr<const MacroCells> gradientCells;
  std::map<std::pair<int, int>, std::shared_ptr<const MacroCells>> slabCells;  ///< macroCellsOfSlab()
  std::shared_ptr<const RangeBandwidth> rangeBandwidth;
  std::shared_ptr<const DerivedGrid> gradient;
  std::map<int, std::shared_ptr<const DerivedGrid>> filtered;
  std::map<int, std::shared_ptr<const DenseGrid>> denseFiltered;
  std::map<TableKey, std::shared_ptr<const PreintegrationTable>> tables;
  std::map<std::pair<double, double>, std::shared_ptr<const std::vector<glm::vec2>>>
      shadingRates;  ///< by (threshold, fraction)
  std::shared_ptr<const DenseGrid> denseGradient;
  std::shared_ptr<const ShadingGradient> shadingGradient;  ///< shadingGradient()
  std::shared_ptr<const DerivedGrid> gradientGradient;
  std::map<int, std::shared_ptr<const DenseGrid>> denseFilteredGradientGradient;
  std::optional<double> tfBandwidth, dataBandwidth, maxGradient, maxGradientGradient, noiseSigma;
  std::optional<VoxelStorage> storage;
  std::filesystem::path cacheFolder;                            ///< setCacheFolder()
  std::string cellCacheState;                                   ///< cellCacheState()
  std::shared_ptr<const CellTables> mappedCells;                ///< a mapped chunked volume's, both at once
  std::function<void(std::size_t, std::size_t)> setupProgress;  ///< setSetupProgress()
};

/// What the render part reaches inside the public DerivedGrid and VolumeAnalysis (both befriend
/// it): the grid's OpenVDB grid and the analysis's cache.
struct AnalysisAccess {
  static const DerivedGrid::Impl& impl(const DerivedGrid& grid) { return *grid.mImpl; }
  static VolumeAnalysis::Cache& cache(const VolumeAnalysis& analysis) { return *analysis.mCache; }
};

inline const openvdb::FloatGrid& vdbGrid(const DerivedGrid& grid) { return *AnalysisAccess::impl(grid).grid; }

/// Fills `slot` with compute() unless it holds a value, and returns that value (a shared_ptr, or
/// the double an optional holds). The caller holds the cache's lock.
template <class Slot, class Compute>
auto fillSlot(Slot& slot, Compute&& compute) {
  if (!slot) slot = compute();
  if constexpr (std::is_same_v<Slot, std::optional<double>>)
    return *slot;
  else
    return slot;
}

/// The cached value in `slot`, computed once under `mutex`. compute() runs under the lock, so it
/// must not call another cached getter: fetch what it reads before calling this.
template <class Slot, class Compute>
auto cached(std::mutex& mutex, Slot& slot, Compute&& compute) {
  std::lock_guard<std::mutex> lock(mutex);
  return fillSlot(slot, compute);
}

/// The same for the slot of `key` in a map of cached values (the slot is looked up under the lock).
template <class Map, class Key, class Compute>
auto cached(std::mutex& mutex, Map& slots, const Key& key, Compute&& compute) {
  std::lock_guard<std::mutex> lock(mutex);
  return fillSlot(slots[key], compute);
}

}  // namespace nyqvol
