// summarizeSampling: what each step rule predicts for a volume, without rendering.
#include <nyqvol/render/sampling_summary.h>

#include "render/derived/derived_cache.h"
#include "render/plan/cell_bounds.h"
#include "render/plan/plan.h"

#include <nyqvol/render/empty_space.h>
#include <nyqvol/theory/local_bandwidth.h>
#include <nyqvol/theory/nyquist.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace nyqvol {

namespace {

/// The composite and the paper's bound per macro-cell (the fields after adaptiveSamplesPerRay),
/// as the plan steps the cells (cellBound()); a constant cell counts one sample per cell width.
void summarizeCells(const RayCaster& caster, double q, int windowVoxels, double minStepVoxels, SamplingSummary& s) {
  const auto table = caster.analysis().rangeBandwidth();
  const auto cells = caster.analysis().macroCells();
  const auto gradients = caster.analysis().gradientCells();
  const std::vector<std::uint8_t> empty = cells->classify(caster.transferFunction());
  const auto& values = cells->ranges();
  const auto& m = gradients->ranges();
  CellBoundRule paperRule = cellBoundRule({q, windowVoxels, minStepVoxels, AdaptiveBound::Paper});
  paperRule.tfBandwidth = s.tfBandwidth;
  CellBoundRule compositeRule = cellBoundRule({q, windowVoxels, minStepVoxels, AdaptiveBound::Composite});
  compositeRule.dataBandwidth = s.dataBandwidth;
  compositeRule.rangeBandwidth = table.get();
  std::vector<double> frequencies;
  double composite = 0.0, paper = 0.0;
  const double cellWidth = MacroCells::kCellVoxels;
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (empty[i]) {
      ++s.emptyCells;
      continue;
    }
    paper += 1.0 / cellBound(paperRule, values[i], double(m[i].y)).step;
    const CellBound c = cellBound(compositeRule, values[i], double(m[i].y));
    if (c.constant) {
      ++s.constantCells;
      composite += 1.0 / cellWidth;
      continue;
    }
    ++s.steppedCells;
    s.maxLocalTfBandwidth = std::max(s.maxLocalTfBandwidth, c.localTfBandwidth);
    frequencies.push_back(c.frequency);
    composite += 1.0 / c.step;
  }
  const double nonEmpty = double(s.constantCells + s.steppedCells);
  if (nonEmpty > 0) {
    s.compositeSamplesPerVoxel = composite / nonEmpty;
    s.paperCellSamplesPerVoxel = paper / nonEmpty;
  }
  if (!frequencies.empty()) {
    std::sort(frequencies.begin(), frequencies.end());
    s.compositeMedianFrequency = frequencies[frequencies.size() / 2];
    s.compositeMaxFrequency = frequencies.back();
  }
  s.rangeTableSeconds = table->buildSeconds();
}

}  // namespace

SamplingSummary summarizeSampling(const RayCaster& caster, double oversampling, int windowVoxels, double minStepVoxels,
                                  std::optional<double> tfBandwidth) {
  RenderOptions check;
  check.step = AdaptiveStep{oversampling, windowVoxels, minStepVoxels};
  check.tfBandwidth = tfBandwidth;
  validate(check);
  const Volume& volume = caster.volume();
  const glm::ivec3 lo = volume.indexMin(), hi = volume.indexMin() + volume.dims() - 1;
  const double diagonal = glm::length(glm::dvec3(hi - lo));
  SamplingSummary s;
  s.tfBandwidth = tfBandwidth ? *tfBandwidth : caster.analysis().tfBandwidth();
  s.maxGradient = caster.analysis().maxGradient();
  s.vh = s.tfBandwidth * s.maxGradient;
  s.globalStep = clampUniform(nyquistStep(s.tfBandwidth, s.maxGradient, oversampling), minStepVoxels, diagonal);
  s.dataBandwidth = caster.analysis().dataBandwidth();
  s.krausStep =
      clampUniform(krausStep(s.tfBandwidth, s.dataBandwidth, dataRange(volume), oversampling), minStepVoxels, diagonal);

  const auto filtered = caster.analysis().filteredGradient(adaptiveFilterWindow(windowVoxels));
  const auto acc = vdbGrid(*filtered).getConstAccessor();
  std::vector<float> values;
  values.reserve(std::size_t(volume.dims().x) * volume.dims().y * volume.dims().z);
  double inverseSteps = 0.0;
  for (int z = lo.z; z <= hi.z; ++z)
    for (int y = lo.y; y <= hi.y; ++y)
      for (int x = lo.x; x <= hi.x; ++x) {
        const float m = acc.getValue(openvdb::Coord(x, y, z));
        values.push_back(m);
        inverseSteps += 1.0 / adaptiveStep(s.tfBandwidth, m, oversampling, minStepVoxels, windowVoxels);
      }
  std::sort(values.begin(), values.end());
  const double fractions[5] = {0.0, 0.5, 0.9, 0.99, 1.0};
  for (int i = 0; i < 5; ++i)
    s.filteredPercentiles[i] = values[std::min(values.size() - 1, std::size_t(fractions[i] * double(values.size())))];
  s.adaptiveSamplesPerVoxel = inverseSteps / double(values.size());
  s.rayLengthVoxels = double(glm::max(glm::max(hi.x - lo.x, hi.y - lo.y), hi.z - lo.z));
  s.globalSamplesPerRay = std::ceil(s.rayLengthVoxels / s.globalStep);
  s.krausSamplesPerRay = std::ceil(s.rayLengthVoxels / s.krausStep);
  s.adaptiveSamplesPerRay = s.rayLengthVoxels * s.adaptiveSamplesPerVoxel;
  summarizeCells(caster, oversampling, windowVoxels, minStepVoxels, s);
  return s;
}

}  // namespace nyqvol
