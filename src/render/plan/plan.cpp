// The per-render plan: what a step policy needs (read by the memory estimate and the resolution
// alike) and its resolution into a march.
#include "render/plan/plan.h"

#include "render/derived/empty_cells.h"
#include "render/derived/shading_gradient.h"
#include "render/plan/cell_bounds.h"

#include <nyqvol/theory/nyquist.h>
#include <nyqvol/theory/shading_bandwidth.h>
#include <nyqvol/theory/transfer_function_2d.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace nyqvol {

std::uint64_t domainVoxels(const Volume& v) {
  return std::uint64_t(v.dims().x) * std::uint64_t(v.dims().y) * std::uint64_t(v.dims().z);
}

double dataRange(const Volume& volume) { return double(volume.maxValue()) - double(volume.minValue()); }

double clampUniform(double step, double minStep, double diagonal) {
  return std::clamp(step, minStep, std::max(diagonal, minStep));
}

double domainDiagonal(const Volume& volume) { return glm::length(glm::dvec3(volume.dims() - 1)); }

double globalStepVoxels(const RayCaster& caster, const GlobalNyquistStep& p, double tfBandwidth, double shading) {
  const double diagonal = domainDiagonal(caster.volume());
  if (const TransferFunction2D* tf2 = caster.transferFunction2D()) {
    const VolumeAnalysis& analysis = caster.analysis();
    const double v = tf2->boxFrequency(analysis.maxGradient(), analysis.maxGradientGradient()) + shading;
    return clampUniform(v > 0.0 ? 1.0 / (2.0 * p.oversampling * v) : kInf, p.minStepVoxels, diagonal);
  }
  if (shading > 0.0) {
    const double v = tfBandwidth * caster.analysis().maxGradient() + shading;
    return clampUniform(1.0 / (2.0 * p.oversampling * v), p.minStepVoxels, diagonal);
  }
  return clampUniform(nyquistStep(tfBandwidth, caster.analysis().maxGradient(), p.oversampling), p.minStepVoxels,
                      diagonal);
}

std::optional<Material> renderMaterial(const RayCaster& caster, const RenderOptions& options) {
  const TransferFunction2D* tf2 = caster.transferFunction2D();
  const std::optional<Material>& own = tf2 ? std::optional<Material>() : caster.transferFunction().material();
  if (!options.shading.enabled.value_or(own.has_value())) return std::nullopt;
  return options.shading.material ? *options.shading.material : own.value_or(Material{});
}

double ShadingTerm::at(std::size_t i) const {
  if (!rates || empty[i]) return 0.0;
  const glm::vec2 r = (*rates)[i];
  return shadingFrequency(angular, weight, {double(r.x), double(r.y)});
}

namespace {

/// The fade threshold t (normalWeight()), data units per voxel: ShadingOptions::gradientThreshold,
/// else the transfer function's "gradient_threshold" (both a fraction of the data range per
/// voxel), else from the volume's noise.
double gradientThreshold(const RayCaster& caster, const RenderOptions& options) {
  const std::optional<double> fraction = options.shading.gradientThreshold
                                             ? options.shading.gradientThreshold
                                             : caster.transferFunction().gradientThreshold();
  if (fraction) return *fraction * dataRange(caster.volume());
  return noiseGradientThreshold(caster.analysis().noiseSigma());
}

/// Whether a render folds the shading term into its steps (see shadingTerm()).
bool foldsShading(const RayCaster& caster, const RenderOptions& options) {
  const bool bounded =
      std::holds_alternative<GlobalNyquistStep>(options.step) || std::holds_alternative<AdaptiveStep>(options.step);
  return bounded && options.shading.stepTerm != ShadingStepTerm::Off &&
         domainVoxels(caster.volume()) <= kMaxDenseVoxels && renderMaterial(caster, options).has_value() &&
         gradientThreshold(caster, options) > 0.0;
}

}  // namespace

void addShadingNeeds(const RayCaster& caster, const RenderOptions& options, PolicyNeeds& needs) {
  if (!foldsShading(caster, options)) return;
  needs.derived.push_back({Need::Dense});
  needs.derived.push_back({Need::MacroCells});
  Need rates{Need::ShadingRates};
  rates.threshold = gradientThreshold(caster, options);
  rates.fraction = shadingStepFraction(options.shading.stepTerm);
  needs.derived.push_back(rates);
}

bool usesShadingGradient(const RayCaster& caster, const RenderOptions& options, const PolicyNeeds& needs) {
  const std::uint64_t limit = options.engine.normals == "auto" ? kAutoShadingGradientVoxels : kMaxShadingGradientVoxels;
  return options.engine.normals != "central" && needs.fast && needs.dense && !needs.chunked &&
         !caster.transferFunction2D() && domainVoxels(caster.volume()) <= limit &&
         renderMaterial(caster, options).has_value();
}

ShadingTerm shadingTerm(const RayCaster& caster, const RenderOptions& options) {
  ShadingTerm term;
  if (!foldsShading(caster, options)) return term;
  const double threshold = gradientThreshold(caster, options);
  if (!(threshold > 0.0)) return term;  // a constant volume: no gradient, nothing shaded
  term.angular = shadingAngularBandwidth(*renderMaterial(caster, options));
  term.weight = normalWeightBandwidth(threshold);
  term.rates = caster.analysis().shadingCellRates(threshold, shadingStepFraction(options.shading.stepTerm));
  term.empty = caster.transferFunction2D() ? std::vector<std::uint8_t>(term.rates->size(), 0)
                                           : caster.analysis().macroCells()->classify(caster.transferFunction());
  for (std::size_t i = 0; i < term.rates->size(); ++i) term.largest = std::max(term.largest, term.at(i));
  return term;
}

double krausStepVoxels(const RayCaster& caster, const KrausStep& p, double tfBandwidth) {
  const double vf = caster.analysis().dataBandwidth();
  return clampUniform(krausStep(tfBandwidth, vf, dataRange(caster.volume()), p.oversampling), p.minStepVoxels,
                      domainDiagonal(caster.volume()));
}

double renderTfBandwidth(const RayCaster& caster, const RenderOptions& options) {
  return options.tfBandwidth ? *options.tfBandwidth : caster.analysis().tfBandwidth();
}

namespace {

/// 2D transfer functions read |grad f| from a dense grid: the dense path, no skipping.
void addNeeds2D(const RenderOptions& options, PolicyNeeds& needs) {
  needs.dense = true;
  needs.derived = {{Need::Dense}, {Need::DenseGradient}, {Need::Gradient}};
  if (!std::holds_alternative<UniformStep>(options.step)) needs.derived.push_back({Need::GradientGradient});
  if (const auto* a = std::get_if<AdaptiveStep>(&options.step)) {
    const int w = adaptiveFilterWindow(a->windowVoxels);
    needs.derived.push_back({Need::Filtered, w});
    needs.derived.push_back({Need::DenseFiltered, w});
    needs.derived.push_back({Need::DenseFilteredGradientGradient, w});
  }
}

/// Whether an adaptive render takes the paper's two-lookup rule over the max-filtered gradient
/// grid (a float per voxel): the paper's bound on the reference integrator or the tree sampler.
/// The fast path and the composite bound read per-cell maxima from the dense copy instead.
bool needsMaxFilter(const RenderOptions& options) {
  const auto* a = std::get_if<AdaptiveStep>(&options.step);
  return a && a->bound == AdaptiveBound::Paper &&
         !(options.engine.integrator == Integrator::Fast && options.engine.sampler == SamplerKind::Dense);
}

/// A sparse .vdb may span a huge box with few active voxels: the dense paths (dense sampler,
/// macro-cells, per-cell gradient maxima) would allocate the box, so when its dense copy exceeds
/// kMaxDenseBytes the render falls back to the tree and leaves skipping out (the tree allocates
/// nothing per voxel); the paper's max filter stops at kMaxDenseVoxels.
void addNeeds1D(const RenderOptions& options, PolicyNeeds& needs) {
  const bool adaptive = std::holds_alternative<AdaptiveStep>(options.step);
  const auto* preintegrated = std::get_if<PreintegratedStep>(&options.step);
  if (!needs.fitsDense) {
    // The fast path over the chunked copy: uniform, global and the paper's adaptive bound (v_f,
    // which kraus and the composite bound need, is measured on the dense copy).
    const auto* a = std::get_if<AdaptiveStep>(&options.step);
    const bool bounded = adaptive || std::holds_alternative<GlobalNyquistStep>(options.step);
    needs.chunked =
        needs.fitsChunked && options.engine.sampler == SamplerKind::Dense &&
        options.engine.integrator == Integrator::Fast &&
        (std::holds_alternative<UniformStep>(options.step) || std::holds_alternative<GlobalNyquistStep>(options.step) ||
         (a && a->bound == AdaptiveBound::Paper));
    needs.fast = needs.chunked;
    needs.skip = needs.chunked && options.engine.skipEmpty;
    if (needs.chunked || (bounded && needs.fitsChunked)) needs.derived.push_back({Need::Chunked});
    if (needs.skip) needs.derived.push_back({Need::MacroCells});
    if (bounded && needs.fitsChunked) needs.derived.push_back({Need::GradientCells});
    return;
  }
  if (needsMaxFilter(options) && !needs.fitsAnalysis) return;  // refused by requireDenseAnalysis()
  needs.dense = options.engine.sampler == SamplerKind::Dense;
  needs.skip = options.engine.skipEmpty;
  needs.fast = options.engine.integrator == Integrator::Fast && needs.dense && !preintegrated;
  const bool bounded = adaptive || std::holds_alternative<GlobalNyquistStep>(options.step);
  // The macro-cells and the per-cell gradient maxima (max|f'|) are built from the dense copy.
  if (needs.dense || needs.skip || bounded) needs.derived.push_back({Need::Dense});
  if (needs.skip) needs.derived.push_back({Need::MacroCells});
  if (bounded) needs.derived.push_back({Need::GradientCells});
  if (std::holds_alternative<KrausStep>(options.step)) needs.derived.push_back({Need::DataBandwidth});
  const auto* adaptiveStep = std::get_if<AdaptiveStep>(&options.step);
  if (adaptiveStep && adaptiveStep->bound == AdaptiveBound::Composite) {
    // Per-cell bound: the value ranges (the macro-cells, with or without skipping), |grad f| per
    // cell and v_f.
    if (!needs.skip) needs.derived.push_back({Need::MacroCells});
    needs.derived.push_back({Need::DataBandwidth});
    return;
  }
  if (adaptive && needs.fast) return;  // the per-cell bound instead of the max filter
  if (const auto* a = std::get_if<AdaptiveStep>(&options.step)) {
    const int w = adaptiveFilterWindow(a->windowVoxels);
    needs.derived.push_back({Need::Gradient});  // the paper's max filter runs over the gradient grid
    needs.derived.push_back({Need::Filtered, w});
    if (needs.dense) needs.derived.push_back({Need::DenseFiltered, w});
  }
  if (preintegrated)
    needs.derived.push_back({Need::Table, 0, tableKey(*preintegrated),
                             double(preintegrated->tableResolution) * double(preintegrated->tableResolution)});
}

}  // namespace

PolicyNeeds policyNeeds(const RayCaster& caster, const RenderOptions& options) {
  PolicyNeeds needs;
  needs.fitsDense = caster.analysis().denseBytes() <= kMaxDenseBytes;
  needs.fitsAnalysis = needs.fitsDense && domainVoxels(caster.volume()) <= kMaxDenseVoxels;
  needs.fitsChunked = chunkable(caster.volume());
  if (caster.transferFunction2D())
    addNeeds2D(options, needs);
  else
    addNeeds1D(options, needs);
  addShadingNeeds(caster, options, needs);
  if (usesShadingGradient(caster, options, needs)) needs.derived.push_back({Need::ShadingGradient});
  return needs;
}

double needBytes(const Need& need, const Volume& volume, VoxelStorage denseStorage) {
  constexpr double kFloat = sizeof(float);
  const double voxels = double(domainVoxels(volume));
  // A mapped volume's grid-based needs build its tree first (about 4.5 bytes a voxel).
  const double grid = volume.mapped() && volume.memoryBytes() == 0 ? voxels * 4.5 : double(volume.memoryBytes());
  const double denseCopy = voxels * kFloat;
  switch (need.kind) {
    case Need::Gradient:
    case Need::GradientGradient:
    case Need::Filtered: return grid;
    case Need::DenseFilteredGradientGradient: return grid + denseCopy;  // the filtered grid, then its copy
    case Need::MacroCells: return voxels / 512.0 * (sizeof(glm::vec2) + 1.0);
    case Need::GradientCells: return voxels / 512.0 * sizeof(glm::vec2);  // built from the dense copy
    case Need::ShadingRates: return voxels / 512.0 * sizeof(glm::vec2);
    case Need::Table: return need.tableEntries * sizeof(glm::vec4);
    case Need::Dense: return volume.mapped() ? 0.0 : voxels * double(voxelBytes(denseStorage));  // mapped: a view
    case Need::Chunked:
      if (volume.mapped()) {  // views of the mapped file: only the owner table is allocated
        const glm::ivec3 c = MacroCells::cellsFor(volume.dims());
        return double(c.x) * double(c.y) * double(c.z) * sizeof(std::uint32_t);
      }
      return chunkedBytesEstimate(volume.data().tree(), volume.dims(), denseStorage);
    case Need::DataBandwidth: return voxels * double(voxelBytes(denseStorage));  // from the dense copy
    case Need::ShadingGradient: return voxels * double(kShadingGradientBytes);   // allocated, mapped or not
    default: return denseCopy;                                                   // dense float copies of derived grids
  }
}

namespace {

/// Refuses a render whose dense analysis cannot hold the domain: any 2D transfer function (it
/// reads |grad f| from a dense grid), adaptive and kraus sampling.
void requireDenseAnalysis(const RayCaster& caster, const RenderOptions& options, const PolicyNeeds& needs) {
  const Volume& volume = caster.volume();
  if (needs.fitsAnalysis) return;
  if (caster.transferFunction2D())
    throw std::invalid_argument("2D transfer function on '" + volume.name() + "': its domain of " +
                                std::to_string(domainVoxels(volume)) +
                                " voxels is too large for the dense "
                                "gradient grid (limit " +
                                std::to_string(kMaxDenseVoxels) + ")");
  const bool kraus = std::holds_alternative<KrausStep>(options.step);
  if ((kraus || std::holds_alternative<AdaptiveStep>(options.step)) && !needs.fitsDense && !needs.chunked) {
    const auto* a = std::get_if<AdaptiveStep>(&options.step);
    const std::string why = kraus ? "v_f is measured on the domain's dense copy"
                            : a->bound == AdaptiveBound::Composite
                                ? "the composite bound needs v_f, measured on the domain's dense copy"
                                : "the paper's bound on the reference integrator reads the domain's dense copy";
    throw std::invalid_argument(
        stepPolicyName(options.step) + " sampling of '" + volume.name() + "': " + why + ", whose " +
        std::to_string(caster.analysis().denseBytes()) + " bytes (" +
        std::string(toString(caster.analysis().denseStorage())) + ") exceed the " + std::to_string(kMaxDenseBytes) +
        (needs.fitsChunked ? "-byte limit; use the paper's adaptive bound on the fast integrator "
                             "(the chunked copy), or uniform or global sampling"
                           : "-byte limit; use uniform or global sampling"));
  }
  if (needsMaxFilter(options))
    throw std::invalid_argument(
        "adaptive sampling with the paper's bound on the reference integrator of '" + volume.name() +
        "': its domain of " + std::to_string(domainVoxels(volume)) + " voxels exceeds the " +
        std::to_string(kMaxDenseVoxels) +
        " its max-filtered gradient grid can hold; use the composite bound or the fast integrator");
}

/// Refuses the sort-last region where the plan cannot honour it.
void requireRegionSupport(const RayCaster& caster, const RenderOptions& options, const PolicyNeeds& needs) {
  if (!options.sortLast.cells) return;
  if (caster.transferFunction2D())
    throw std::invalid_argument(
        "a sample region (sort-last rendering) needs empty-space skipping, which 2D "
        "transfer functions do not have");
  const auto* adaptive = std::get_if<AdaptiveStep>(&options.step);
  // Uniform lattices take the region through the skipping tables; adaptive and pre-integrated
  // segments through foreign flags on the midpoints of the whole render's segments.
  const bool byMidpoint = adaptive || std::holds_alternative<PreintegratedStep>(options.step);
  if (!byMidpoint && !needs.skip)
    throw std::invalid_argument("a sample region (sort-last rendering) of '" + caster.volume().name() +
                                "' needs empty-space skipping: this render does not skip" +
                                (options.engine.skipEmpty ? "" : " (skipping is turned off)"));
  // The per-cell marches (resolveAdaptive): the composite bound, or the fast integrator.
  if (adaptive && !(adaptive->bound == AdaptiveBound::Composite || needs.fast))
    throw std::invalid_argument("adaptive sampling with a sample region (sort-last rendering) of '" +
                                caster.volume().name() +
                                "': the paper's bound on the reference integrator walks "
                                "the max-filtered grid, not the cells; use the fast integrator or the composite bound");
}

}  // namespace

void acceptPlan(const RayCaster& caster, const RenderOptions& options, const PolicyNeeds& needs) {
  requireDenseAnalysis(caster, options, needs);
  requireRegionSupport(caster, options, needs);
  if (renderMaterial(caster, options) && std::holds_alternative<PreintegratedStep>(options.step))
    throw std::invalid_argument(
        "shading does not apply to pre-integrated sampling (its table holds unshaded "
        "colour); use another sampling or turn shading off");
}

namespace {

/// A uniform march of `stepVoxels` (uniform, global and kraus policies).
void resolveUniform(double stepVoxels, ResolvedPolicy& out, RenderStats& stats) {
  stats.stepVoxels = stepVoxels;
  out.march = UniformMarch{stepVoxels};
}

/// The march of a policy over a 2D transfer function (uniform, global or adaptive).
void resolveMarch2D(const RayCaster& caster, const TransferFunction2D& tf2, const RenderOptions& options,
                    const ShadingTerm& term, ResolvedPolicy& out, RenderStats& stats) {
  if (const auto* uniform = std::get_if<UniformStep>(&options.step))
    return resolveUniform(uniform->stepVoxels, out, stats);
  std::visit(
      [&](const auto& p) {
        using P = std::decay_t<decltype(p)>;
        if constexpr (std::is_same_v<P, GlobalNyquistStep>) {
          stats.oversampling = p.oversampling;
          stats.minStepVoxels = p.minStepVoxels;
          stats.maxGradient = caster.analysis().maxGradient();
          // The box reading of eq. 21 (TransferFunction2D::boxFrequency): exact over the directions
          // f' can take, equal to eq. 13 for a value-only function; computed once per render.
          resolveUniform(globalStepVoxels(caster, p, stats.tfBandwidth, term.largest), out, stats);
        } else if constexpr (std::is_same_v<P, AdaptiveStep>) {
          stats.oversampling = p.oversampling;
          stats.minStepVoxels = p.minStepVoxels;
          stats.windowVoxels = p.windowVoxels;
          stats.maxGradient = caster.analysis().maxGradient();
          const int filterWindow = adaptiveFilterWindow(p.windowVoxels);
          out.denseFiltered = caster.analysis().denseFilteredGradient(filterWindow);
          out.denseFilteredGradientGradient = caster.analysis().denseFilteredGradientGradient(filterWindow);
          out.march = Adaptive2DMarch{out.denseFiltered.get(),
                                      out.denseFilteredGradientGradient.get(),
                                      tf2.eq21FrequencyBound(1.0, 0.0),
                                      tf2.eq21FrequencyBound(0.0, 1.0),
                                      p.oversampling,
                                      p.minStepVoxels,
                                      double(p.windowVoxels),
                                      term.largest};
        } else {
          throw std::invalid_argument("sampling '" + stepPolicyName(options.step) +
                                      "' needs a 1D transfer function (2D ones support uniform, global and adaptive)");
        }
      },
      options.step);
}

/// The paper's bound per macro-cell (cellBound()): eq. 13 over each cell's largest |grad f|.
/// With shading, the cell's shading term adds to v_g m.
void paperCellSteps(const AdaptiveStep& p, const ShadingTerm& term, ResolvedPolicy& out, RenderStats& stats) {
  const auto& ranges = out.gradientCells->ranges();
  CellBoundRule rule = cellBoundRule(p);
  rule.tfBandwidth = stats.tfBandwidth;
  out.cellSteps.resize(ranges.size());
  for (std::size_t i = 0; i < ranges.size(); ++i)
    out.cellSteps[i] = cellBound(rule, glm::vec2(0.0f), double(ranges[i].y), term.at(i)).step;
}

/// The composite bound per macro-cell (cellBound()): v_g over the cell's value range, its
/// largest |grad f| and v_f; +infinity (one exact segment) where g is constant over the range and
/// the cell's shading term is 0. The shading term adds to the frequency (a shaded constant cell
/// is stepped by it alone).
void compositeCellSteps(const RayCaster& caster, const AdaptiveStep& p, const ShadingTerm& term, ResolvedPolicy& out,
                        RenderStats& stats) {
  const auto table = caster.analysis().rangeBandwidth();
  const auto cells = caster.analysis().macroCells();
  stats.dataBandwidth = caster.analysis().dataBandwidth();
  CellBoundRule rule = cellBoundRule(p);
  rule.dataBandwidth = stats.dataBandwidth;
  rule.rangeBandwidth = table.get();
  const auto& gradients = out.gradientCells->ranges();
  const auto& values = cells->ranges();
  // The cell-band refinement's v_f per cell (over the dense copy; the composite bound needs one).
  std::vector<double> bands;
  if (rule.refine.cellBand)
    bands = cellDataBandwidths(*caster.analysis().denseVolume(), cells->cells(), stats.dataBandwidth);
  out.cellSteps.resize(values.size());
  for (std::size_t i = 0; i < values.size(); ++i)
    out.cellSteps[i] =
        cellBound(rule, values[i], double(gradients[i].y), term.at(i), bands.empty() ? -1.0 : bands[i]).step;
}

/// The adaptive march of a 1D transfer function: per cell (the composite bound on either
/// integrator, the paper's on the fast one), else the paper's per segment on the dense filtered
/// grid or the tree's.
void resolveAdaptive(const RayCaster& caster, const AdaptiveStep& p, bool dense, bool fast, const ShadingTerm& term,
                     ResolvedPolicy& out, RenderStats& stats) {
  const Volume& volume = caster.volume();
  const glm::ivec3 lo = volume.indexMin(), hi = volume.indexMin() + volume.dims() - 1;
  stats.windowVoxels = p.windowVoxels;
  stats.maxGradient = caster.analysis().maxGradient();
  stats.adaptiveBound = adaptiveBoundName(p.bound);
  const bool composite = p.bound == AdaptiveBound::Composite;
  if (composite || fast) {
    out.gradientCells = caster.analysis().gradientCells();
    if (composite)
      compositeCellSteps(caster, p, term, out, stats);
    else
      paperCellSteps(p, term, out, stats);
    // The walk's cells; their empty flags are set by attachCellFlags.
    CellSteps steps{
        out.cellSteps.data(), {nullptr, out.gradientCells->cells(), glm::dvec3(out.gradientCells->lo())}, {}};
    const CellRefinements refine = resolveRefinements(p);  // (cell_bounds.h)
    stats.adaptiveRefinements = refinementsName(refine);
    steps.maxStep = double(p.windowVoxels);
    steps.continueRuns = refine.powerOfTwo;
    steps.transmittance = refine.transmittance;
    if (fast)
      out.march = FastAdaptiveMarch{nullptr, nullptr, steps};
    else
      out.march = CellAdaptiveMarch{steps};
    return;
  }
  const int filterWindow = adaptiveFilterWindow(p.windowVoxels);
  if (dense) {
    out.denseFiltered = caster.analysis().denseFilteredGradient(filterWindow);
    out.march =
        DenseAdaptiveMarch{out.denseFiltered.get(), lo,          hi, stats.tfBandwidth, p.oversampling, p.minStepVoxels,
                           double(p.windowVoxels),  term.largest};
  } else {
    out.filtered = caster.analysis().filteredGradient(filterWindow);
    out.march =
        AdaptiveMarch{&vdbGrid(*out.filtered), lo,          hi, stats.tfBandwidth, p.oversampling, p.minStepVoxels,
                      double(p.windowVoxels),  term.largest};
  }
}

/// The march of a policy over a 1D transfer function.
void resolveMarch1D(const RayCaster& caster, const RenderOptions& options, const PolicyNeeds& needs,
                    const ShadingTerm& term, ResolvedPolicy& out, RenderStats& stats) {
  std::visit(
      [&](const auto& p) {
        using P = std::decay_t<decltype(p)>;
        if constexpr (std::is_same_v<P, UniformStep>) {
          resolveUniform(p.stepVoxels, out, stats);
        } else if constexpr (std::is_same_v<P, PreintegratedStep>) {
          stats.stepVoxels = p.stepVoxels;
          stats.oversampling = p.tableOversampling;
          out.table = caster.analysis().preintegrationTable(p);
          stats.tableSeconds = out.table->buildSeconds();
          stats.tableBytes = out.table->memoryBytes();
          stats.tfBandwidth = out.table->tfBandwidth();
          out.march = PreintegratedMarch{out.table.get(), p.stepVoxels, {}};
        } else {
          stats.oversampling = p.oversampling;
          stats.minStepVoxels = p.minStepVoxels;
          stats.tfBandwidth = renderTfBandwidth(caster, options);
          if constexpr (std::is_same_v<P, GlobalNyquistStep>) {
            stats.maxGradient = caster.analysis().maxGradient();
            resolveUniform(globalStepVoxels(caster, p, stats.tfBandwidth, term.largest), out, stats);
          } else if constexpr (std::is_same_v<P, KrausStep>) {
            stats.dataBandwidth = caster.analysis().dataBandwidth();
            resolveUniform(krausStepVoxels(caster, p, stats.tfBandwidth), out, stats);
          } else {
            resolveAdaptive(caster, p, needs.dense, needs.fast, term, out, stats);
          }
        }
      },
      options.step);
}

/// Per macro-cell of the domain: 1 outside the region.
std::vector<std::uint8_t> outsideRegion(const Volume& volume, const CellRegion& region) {
  const glm::ivec3 n = MacroCells::cellsFor(volume.dims());
  std::vector<std::uint8_t> flags(std::size_t(n.x) * std::size_t(n.y) * std::size_t(n.z), 0);
  for (int z = 0; z < n.z; ++z)
    for (int y = 0; y < n.y; ++y)
      for (int x = 0; x < n.x; ++x) {
        const glm::ivec3 c(x, y, z);
        flags[(std::size_t(z) * std::size_t(n.y) + std::size_t(y)) * std::size_t(n.x) + std::size_t(x)] =
            glm::any(glm::lessThan(c, region.lo)) || glm::any(glm::greaterThanEqual(c, region.hi));
      }
  return flags;
}

/// The macro-cells and their classification for this transfer function (the cells are kept per
/// volume; only the classification depends on the transfer function): by the function itself for
/// the reference marches, by the fast path's tables for its own (what it samples).
void resolveSkipping(const RayCaster& caster, ResolvedPolicy& out, const std::optional<CellRegion>& region,
                     const std::optional<CellRegion>& readCells) {
  // A sort-last box whose other cells are never sampled: only its slab's ranges are needed.
  out.macroCells =
      readCells ? caster.analysis().macroCellsOfSlab(readCells->lo.z, readCells->hi.z) : caster.analysis().macroCells();
  if (out.table)
    out.empty = out.macroCells->classify(*out.table);  // what the pre-integrated segments read
  else if (out.tables)
    out.empty = classifyEmptyCells(
        out.macroCells->ranges(), [&](float lo, float hi) { return out.tables->zeroOver(lo, hi); }, false);
  else
    out.empty = out.macroCells->classify(caster.transferFunction());
  if (region) {  // sort-last, uniform lattices: the cells outside the region are another renderer's
    const std::vector<std::uint8_t> outside = outsideRegion(caster.volume(), *region);
    for (std::size_t i = 0; i < out.empty.size(); ++i) out.empty[i] |= outside[i];
  }
  out.skipper = {out.empty.data(), out.macroCells->cells(), glm::dvec3(out.macroCells->lo())};
  out.skip = true;
}

/// Turns a resolved uniform march into the fast one and completes the fast adaptive march: the
/// tables (for the uniform step, alpha tabulated for it), the dense volume, and for adaptive the
/// walk's empty flags (the skipper's, or none).
/// False (and nothing changed) for a uniform step below kFastMinStepVoxels: that render takes the
/// reference integrator.
bool resolveFastPath(const RayCaster& caster, const PolicyNeeds& needs, ResolvedPolicy& out,
                     const std::optional<CellRegion>& region, const std::optional<CellRegion>& readCells) {
  const DenseGrid* grid = out.dense.get();
  if (const auto* u = std::get_if<UniformMarch>(&out.march)) {
    const double step = u->step;
    if (step < kFastMinStepVoxels) return false;
    out.tables = std::make_shared<const FastTables>(caster.transferFunction(), step);
    FastUniformMarch m{grid, out.tables.get(), step, nullptr, out.chunked.get()};
    if (const ChunkedGrid* c = out.chunked.get()) {
      out.noneEmpty.assign(c->owner.size(), 0);
      m.chunkCells = {out.noneEmpty.data(), c->cells, glm::dvec3(c->lo)};
    }
    out.march = m;
  } else {
    out.tables = std::make_shared<const FastTables>(caster.transferFunction(), 0.0);
  }
  if (needs.skip) resolveSkipping(caster, out, region, readCells);
  if (auto* a = std::get_if<FastAdaptiveMarch>(&out.march)) {
    a->grid = grid;
    a->chunks = out.chunked.get();
    a->tables = out.tables.get();
  }
  return true;
}

/// The per-cell adaptive marches' empty flags: the skipper's, or none without skipping.
void attachCellFlags(ResolvedPolicy& out) {
  CellSteps* steps = nullptr;
  if (auto* a = std::get_if<FastAdaptiveMarch>(&out.march)) steps = &a->steps;
  if (auto* c = std::get_if<CellAdaptiveMarch>(&out.march)) steps = &c->steps;
  if (!steps) return;
  if (!out.skip) out.empty.assign(out.cellSteps.size(), 0);
  steps->cells.empty = out.empty.data();
  if (!out.foreign.empty()) steps->foreign = {out.foreign.data(), steps->cells.cells, steps->cells.lo};
}

/// Counts the composite bound's cell classes into stats.
void countCells(const ResolvedPolicy& out, RenderStats& stats) {
  if (stats.adaptiveBound != "composite") return;
  for (std::size_t i = 0; i < out.cellSteps.size(); ++i) {
    if (out.empty[i]) continue;
    if (std::isinf(out.cellSteps[i]))
      ++stats.constantCells;
    else
      ++stats.steppedCells;
  }
}

}  // namespace

void resolveCameraClip(const RenderPlan& plan, ResolvedPolicy& out, RenderStats& stats) {
  const RayCaster& caster = *plan.caster;
  const RenderOptions& options = *plan.options;
  const ClipOptions& own = plan.camera->clip();
  if (!own.box && own.planes.empty()) return;
  out.clip = indexClip(caster.volume(), {&options.clip, &own});
  stats.clipped = true;
}

void resolveShading(const RenderPlan& plan, const WorldLight& light, ResolvedPolicy& out, RenderStats& stats) {
  const RayCaster& caster = *plan.caster;
  const RenderOptions& options = *plan.options;
  const std::optional<Material> material = renderMaterial(caster, options);
  if (!material) return;  // (with pre-integration refused by acceptPlan)
  auto setup = std::make_shared<ShadeSetup>();
  setup->material = *material;
  setup->normalMatrix = glm::inverse(glm::transpose(glm::dmat3(caster.volume().indexToWorld())));
  setup->l = light.l;
  setup->h = light.h;
  setup->threshold = stats.shadingThreshold = gradientThreshold(caster, options);
  setup->domainLo = glm::dvec3(caster.volume().indexMin());
  setup->domainHi = glm::dvec3(caster.volume().indexMin() + caster.volume().dims() - 1);
  setup->cutNormals = out.clip.worldNormals;
  out.shade = setup;
  if (usesShadingGradient(caster, options, plan.needs)) out.shadingGradient = caster.analysis().shadingGradient();
  if (auto* u = std::get_if<FastUniformMarch>(&out.march)) u->shade = setup.get();
  if (auto* a = std::get_if<FastAdaptiveMarch>(&out.march)) a->shade = setup.get();
  stats.shaded = true;
}

IndexClip indexClip(const Volume& volume, std::initializer_list<const ClipOptions*> clips) {
  IndexClip out;
  std::vector<glm::dvec4> world, indexFaces;
  for (const ClipOptions* clip : clips) {
    if (!clip) continue;
    world.insert(world.end(), clip->planes.begin(), clip->planes.end());
    if (!clip->box) continue;
    const glm::dvec3 lo = glm::min(clip->box->lo, clip->box->hi), hi = glm::max(clip->box->lo, clip->box->hi);
    std::vector<glm::dvec4>& faces = clip->box->world ? world : indexFaces;
    for (int a = 0; a < 3; ++a) {
      glm::dvec4 low(0.0), high(0.0);
      low[a] = 1.0;  // x_a - lo_a >= 0
      low.w = -lo[a];
      high[a] = -1.0;  // hi_a - x_a >= 0
      high.w = hi[a];
      faces.push_back(low);
      faces.push_back(high);
    }
  }
  // World point x = A p + b: n.x + d = (A^T n).p + (n.b + d); an index-space normal n_i is the
  // world normal A^-T n_i.
  const glm::dmat4& m = volume.indexToWorld();
  const glm::dmat3 a(m);
  const glm::dvec3 b(m[3]);
  for (const glm::dvec4& p : world) {
    const glm::dvec3 n(p);
    out.planes.emplace_back(glm::transpose(a) * n, glm::dot(n, b) + p.w);
    out.worldNormals.push_back(glm::normalize(n));
  }
  const glm::dmat3 normalMatrix = glm::inverse(glm::transpose(a));
  for (const glm::dvec4& p : indexFaces) {
    out.planes.push_back(p);
    out.worldNormals.push_back(glm::normalize(normalMatrix * glm::dvec3(p)));
  }
  return out;
}

namespace {

/// The march and the data it reads of a 2D transfer function's render.
void resolve2D(const RayCaster& caster, const TransferFunction2D& tf2, const RenderOptions& options,
               const ShadingTerm& term, ResolvedPolicy& out, RenderStats& stats) {
  out.dense = caster.analysis().denseVolume();
  out.denseGradient = caster.analysis().denseGradient();
  stats.sampler = "dense";
  stats.denseStorage = toString(out.dense->storage);
  stats.integrator = "reference";
  stats.tfBandwidth = tf2.axisBandwidths()[0];
  resolveMarch2D(caster, tf2, options, term, out, stats);
}

/// Sort-last by segment midpoints (adaptive and pre-integrated segments run across cell
/// borders): the flags of the cells outside the region, attached to the march.
void resolveForeign(const RayCaster& caster, const CellRegion& region, ResolvedPolicy& out) {
  out.foreign = outsideRegion(caster.volume(), region);
  if (auto* p = std::get_if<PreintegratedMarch>(&out.march))
    p->foreign = {out.foreign.data(), MacroCells::cellsFor(caster.volume().dims()),
                  glm::dvec3(caster.volume().indexMin())};
}

/// The render-wide fields of stats a 1D render reports: which sampler, storage and integrator ran.
void reportEngine(const RayCaster& caster, const PolicyNeeds& needs, bool fast, const ResolvedPolicy& out,
                  RenderStats& stats) {
  stats.sampler = needs.dense ? "dense" : needs.chunked && fast ? "chunked" : "openvdb";
  if (out.dense) stats.denseStorage = toString(out.dense->storage);
  if (out.chunked && fast) stats.denseStorage = toString(out.chunked->storage);
  stats.integrator = fast ? "fast" : "reference";
  stats.skipping = out.skip;
  stats.mapped = caster.volume().mapped();
  stats.cellCache = caster.analysis().cellCacheState();
}

}  // namespace

ResolvedPolicy resolvePolicy(RenderPlan& plan, RenderStats& stats) {
  const RayCaster& caster = *plan.caster;
  const RenderOptions& options = *plan.options;
  const PolicyNeeds& needs = plan.needs;
  ResolvedPolicy out;
  out.march = UniformMarch{0.0};
  out.clip = indexClip(caster.volume(), {&options.clip});
  stats.clipped = out.clip.any();
  const ShadingTerm& term = planShading(plan);
  stats.shadingFrequency = term.largest;
  if (const TransferFunction2D* tf2 = caster.transferFunction2D()) {
    resolve2D(caster, *tf2, options, term, out, stats);
    return out;
  }
  const bool preintegrated = std::holds_alternative<PreintegratedStep>(options.step);
  const bool byMidpoint = std::holds_alternative<AdaptiveStep>(options.step) || preintegrated;
  const std::optional<CellRegion>& region = options.sortLast.cells;
  // Uniform lattices: the region through the skipping tables (acceptPlan requires skipping).
  const std::optional<CellRegion> skipRegion = byMidpoint ? std::nullopt : region;
  resolveMarch1D(caster, options, needs, term, out, stats);
  if (needs.dense) out.dense = caster.analysis().denseVolume();
  if (needs.chunked) out.chunked = chunkedVolume(caster.analysis());
  // Uniform steps and pre-integration sample only their region's cells (and one voxel round
  // them), so only those cells' ranges are read; the other policies' plans span the whole volume.
  const bool localPlan = std::holds_alternative<UniformStep>(options.step) || preintegrated;
  const std::optional<CellRegion> readCells = localPlan ? region : std::nullopt;
  const bool fast = needs.fast && resolveFastPath(caster, needs, out, skipRegion, readCells);
  if (!fast && needs.skip) resolveSkipping(caster, out, skipRegion, readCells);
  if (region && byMidpoint) resolveForeign(caster, *region, out);
  attachCellFlags(out);
  countCells(out, stats);
  reportEngine(caster, needs, fast, out, stats);
  return out;
}

}  // namespace nyqvol
