// RayCaster's derived data: each getter fetches what its value is computed from, then builds the
// value once through cached() and keeps it.
#include "render/derived_cache.h"

#include <nyqvol/data/max_filter.h>
#include <nyqvol/theory/nyquist.h>

#include <openvdb/tools/Count.h>

#include <algorithm>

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

/// The largest value of a derived grid, at least 0.
double maxOf(const DerivedGrid& grid) {
  return std::max(0.0, double(openvdb::tools::minMax(vdbGrid(grid).tree()).max()));
}

}  // namespace

bool RayCaster::Cache::holds(const Need& need) const {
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
  }
  return false;
}

std::size_t DerivedGrid::memUsage() const { return std::size_t(mImpl->grid->memUsage()); }

std::shared_ptr<const DenseGrid> RayCaster::denseGradient() const {
  const auto gradient = gradientMagnitude();
  return cached(mCache->mutex, mCache->denseGradient, [&] { return denseOver(mVolume, *gradient); });
}

std::shared_ptr<const DerivedGrid> RayCaster::gradientOfGradient() const {
  const auto gradient = gradientMagnitude();
  return cached(mCache->mutex, mCache->gradientGradient, [&] {
    const Volume g = volumeFromGrid(vdbGrid(*gradient).deepCopy(), mVolume.name() + "_gradient", domainBox(mVolume));
    return wrapGrid(gradientMagnitudeGrid(g));
  });
}

double RayCaster::maxGradientGradient() const {
  const auto gg = gradientOfGradient();
  return cached(mCache->mutex, mCache->maxGradientGradient, [&] { return maxOf(*gg); });
}

std::shared_ptr<const DenseGrid> RayCaster::denseFilteredGradientGradient(int filterWindowVoxels) const {
  const auto gg = gradientOfGradient();
  return cached(mCache->mutex, mCache->denseFilteredGradientGradient, filterWindowVoxels, [&] {
    const auto filtered = maxFilter(vdbGrid(*gg), domainBox(mVolume), filterWindowVoxels);
    return std::make_shared<const DenseGrid>(denseCopy(*filtered, mVolume.indexMin(), mVolume.dims()));
  });
}

std::shared_ptr<const DerivedGrid> RayCaster::gradientMagnitude() const {
  return cached(mCache->mutex, mCache->gradient, [&] { return wrapGrid(gradientMagnitudeGrid(mVolume)); });
}

std::shared_ptr<const DerivedGrid> RayCaster::filteredGradient(int windowVoxels) const {
  const auto gradient = gradientMagnitude();
  return cached(mCache->mutex, mCache->filtered, windowVoxels,
                [&] { return wrapGrid(maxFilter(vdbGrid(*gradient), domainBox(mVolume), windowVoxels)); });
}

std::shared_ptr<const DenseGrid> RayCaster::denseVolume() const {
  return cached(mCache->mutex, mCache->dense, [&] { return std::make_shared<const DenseGrid>(denseCopy(mVolume)); });
}

std::shared_ptr<const MacroCells> RayCaster::macroCells() const {
  const auto dense = denseVolume();
  return cached(mCache->mutex, mCache->macroCells, [&] { return std::make_shared<const MacroCells>(*dense); });
}

std::shared_ptr<const MacroCells> RayCaster::gradientCells() const {
  // The dense copy of the gradient is transient: only the cells are kept.
  const auto gradient = gradientMagnitude();
  return cached(mCache->mutex, mCache->gradientCells, [&] {
    return std::make_shared<const MacroCells>(denseCopy(vdbGrid(*gradient), mVolume.indexMin(), mVolume.dims()));
  });
}

std::shared_ptr<const DenseGrid> RayCaster::denseFilteredGradient(int windowVoxels) const {
  const auto filtered = filteredGradient(windowVoxels);
  return cached(mCache->mutex, mCache->denseFiltered, windowVoxels, [&] { return denseOver(mVolume, *filtered); });
}

std::shared_ptr<const PreintegrationTable> RayCaster::preintegrationTable(const PreintegratedStep& step) const {
  const double vg = tfBandwidth();
  return cached(mCache->mutex, mCache->tables, tableKey(step), [&] {
    PreintegrationOptions o;
    o.resolution = step.tableResolution;
    o.oversampling = step.tableOversampling;
    o.tfBandwidth = vg;
    return std::make_shared<const PreintegrationTable>(mTransferFunction, step.stepVoxels, o);
  });
}

double RayCaster::tfBandwidth() const {
  return cached(mCache->mutex, mCache->tfBandwidth, [&] { return transferFunctionBandwidth(mTransferFunction); });
}

double RayCaster::dataBandwidth() const {
  return cached(mCache->mutex, mCache->dataBandwidth, [&] { return nyqvol::dataBandwidth(mVolume); });
}

double RayCaster::maxGradient() const {
  const auto gradient = gradientMagnitude();
  return cached(mCache->mutex, mCache->maxGradient, [&] { return maxOf(*gradient); });
}

}  // namespace nyqvol
