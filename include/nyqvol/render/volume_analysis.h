/// @file volume_analysis.h
/// What a render derives from one volume and transfer function (dense copies, gradient grids and
/// their max filters, macro-cells, bandwidths, pre-integration tables), built on first use and
/// kept; RayCaster (ray_caster.h) renders from it, and renders that share one analysis share it.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/data/volume.h>
#include <nyqvol/theory/transfer_function.h>

#include <glm/glm.hpp>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace nyqvol {

struct DenseGrid;           // data/sampler.h
class MacroCells;           // render/empty_space.h
class PreintegrationTable;  // theory/preintegration.h
class RangeBandwidth;       // theory/local_bandwidth.h
class TransferFunction2D;   // theory/transfer_function_2d.h
struct PreintegratedStep;   // render/ray_caster.h
struct ShadingGradient;     // the render part's internals (src/render/derived/shading_gradient.h)

/// A float grid the analysis derived (the gradient magnitude, its max filter, ...). The OpenVDB
/// grid stays out of this header; the library reaches it through its render internals.
/// @note Immutable; safe to share between threads.
class NYQVOL_API DerivedGrid {
 public:
  struct Impl;  ///< defined by the library's render internals, which make DerivedGrids
  explicit DerivedGrid(std::shared_ptr<const Impl> impl) : mImpl(std::move(impl)) {}
  /// Bytes the grid occupies (openvdb::Grid::memUsage).
  std::size_t memUsage() const;

 private:
  friend struct AnalysisAccess;  // the render part's internals (src/render/derived/derived_cache.h)
  std::shared_ptr<const Impl> mImpl;
};

/// The derived data of one volume and transfer function, each piece built on first use and kept.
/// Copies share the kept data (as RayCasters made from one analysis do).
/// @note The getters are const and thread safe; set the cache folder and the setup progress
///       before the first render.
class NYQVOL_API VolumeAnalysis {
 public:
  VolumeAnalysis(Volume volume, TransferFunction transferFunction);
  /// With a 2D (value, |grad f|) transfer function (paper §3.5).
  VolumeAnalysis(Volume volume, TransferFunction2D transferFunction);

  /// Derived data, built on first use and kept (thread safe): the gradient-magnitude grid, its
  /// max-filtered versions per window, v_g, v_f and max|f'|.
  std::shared_ptr<const DerivedGrid> gradientMagnitude() const;
  std::shared_ptr<const DerivedGrid> filteredGradient(int windowVoxels) const;
  double tfBandwidth() const;
  double dataBandwidth() const;
  double maxGradient() const;
  /// The noise sigma per voxel, data units: a robust estimate from the residual r of each voxel
  /// against the mean of its 2k neighbours along the k axes of 3 or more voxels, over at most
  /// 2^20 voxels on a regular lattice (voxels whose neighbours all equal them left out: padding,
  /// masks, background). White noise of sigma gives Var r = sigma^2 (1 + 1/(2k)), so sigma =
  /// 1.4826 median|r| / sqrt(1 + 1/(2k)); a smooth field gives ~0 (its curvature, r = -lap f / (2k)).
  /// Integer storage adds the rounding: at least 1 / sqrt(12). Built on first use and kept.
  double noiseSigma() const;
  /// The dense copy of the domain (DenseSampler), the macro-cells, and a dense copy of a filtered
  /// gradient grid; built on first use and kept.
  std::shared_ptr<const DenseGrid> denseVolume() const;
  /// How denseVolume() holds (or would hold) the voxels: nativeStorage() of the volume's grid,
  /// scanned once; and the bytes that copy takes.
  VoxelStorage denseStorage() const;
  std::uint64_t denseBytes() const;
  std::shared_ptr<const MacroCells> macroCells() const;
  /// For a mapped volume the dense path renders in place (denseBytes() <= kMaxDenseBytes):
  /// macro-cells whose ranges are exact over the z slab of cells [zLo, zHi) and are (0, 0)
  /// elsewhere, read from that slab of the file and one cell either side only (a sort-last rank's
  /// box, whose other cells are another rank's). Every other volume: macroCells(). Kept per slab.
  std::shared_ptr<const MacroCells> macroCellsOfSlab(int zLo, int zHi) const;
  /// Per macro-cell, the range of |grad f| over the voxels a trilinear sample inside the cell reads
  /// (the fast adaptive march's per-cell bound): gradientCellRanges() of the dense copy, or the
  /// gradient-magnitude grid's maxima where the dense copy would exceed kMaxDenseBytes.
  std::shared_ptr<const MacroCells> gradientCells() const;
  /// v_g over value intervals of the transfer function (the composite adaptive bound's table).
  std::shared_ptr<const RangeBandwidth> rangeBandwidth() const;
  /// Per macro-cell (macroCells()' order), the rates of the shading term for a gradient
  /// threshold in data units per voxel: (|dn/ds|, |d|grad f|/ds|) as ShadingRates holds them,
  /// over the voxels where the transfer function's tau > 0 (all voxels for a 2D one): each cell's
  /// largest (fraction 1) or the percentile `fraction` weighted by each voxel's tau(f) w(|grad f|)
  /// (docs/theory.md, "The shading term").
  std::shared_ptr<const std::vector<glm::vec2>> shadingCellRates(double threshold, double fraction = 1.0) const;
  std::shared_ptr<const DenseGrid> denseFilteredGradient(int filterWindowVoxels) const;
  /// The pre-integration table for a segment length (cached per length, resolution and q).
  std::shared_ptr<const PreintegrationTable> preintegrationTable(const PreintegratedStep& step) const;
  /// For 2D transfer functions: |grad f| as a dense grid (what the classifier interpolates),
  /// |grad |grad f|| (central differences of the gradient-magnitude grid), its maximum, and its
  /// max-filtered dense copy.
  std::shared_ptr<const DenseGrid> denseGradient() const;
  std::shared_ptr<const DerivedGrid> gradientOfGradient() const;
  double maxGradientGradient() const;
  std::shared_ptr<const DenseGrid> denseFilteredGradientGradient(int filterWindowVoxels) const;
  /// The fast path's precomputed shading gradient (EngineOptions::normals): central differences
  /// at every voxel of the dense copy, three int16 channels (6 bytes) per voxel, a new allocation
  /// even where the dense copy is a view of a mapped file. Built on first use and kept.
  std::shared_ptr<const ShadingGradient> shadingGradient() const;

  /// Where the per-cell tables (value ranges and gradient maxima) of a mapped volume past
  /// kMaxDenseBytes are kept between runs: one file per volume, `<stem>-<hash>.nyqcells`, reused
  /// when the volume file's path, size, modification time, dims, type and voxel content hash match and the file's own
  /// checksum holds, rebuilt and rewritten (atomically) otherwise; they are the one streaming pass over the whole file
  /// a render needs. Empty (the default): built in memory each time. Set before rendering.
  void setCacheFolder(std::filesystem::path folder);
  /// Called with (slabs done, slabs in all) from the worker threads while the per-cell tables of
  /// a mapped volume past kMaxDenseBytes are built (the streaming pass over its file). Set
  /// before rendering.
  void setSetupProgress(std::function<void(std::size_t, std::size_t)> progress);
  /// What the last build of the per-cell tables did: "read", "written", "write failed: <why>",
  /// or "" (no cache folder, or not built yet).
  std::string cellCacheState() const;

  const Volume& volume() const { return mVolume; }
  /// The 1D transfer function (a transparent stand-in for a 2D one).
  const TransferFunction& transferFunction() const { return mTransferFunction; }
  /// The 2D transfer function, or nullptr for a 1D one.
  const TransferFunction2D* transferFunction2D() const { return mTransferFunction2D.get(); }

 private:
  friend struct AnalysisAccess;  // the render part's internals (src/render/derived/derived_cache.h)
  struct Cache;
  Volume mVolume;
  TransferFunction mTransferFunction;
  std::shared_ptr<const TransferFunction2D> mTransferFunction2D;
  std::shared_ptr<Cache> mCache;
};

}  // namespace nyqvol
