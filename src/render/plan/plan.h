/// @file plan.h
/// The per-render plan of a step policy: which derived data it needs (the one description the
/// memory estimate and the resolution both read), the steps it resolves to, and the resolved
/// march with what it reads; internal to the render part.
#pragma once

#include "render/derived/analysis_internals.h"
#include "render/integrate/fast/fast_march.h"
#include "render/integrate/reference/reference_march.h"
#include "render/shading/shade.h"

#include <nyqvol/render/ray_caster.h>

#include <cstdint>
#include <initializer_list>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace nyqvol {

/// Voxels of the volume's domain box.
std::uint64_t domainVoxels(const Volume& v);
/// The range R the Kraus bound scales v_g by (the bound is derived for data in [0, 1]).
double dataRange(const Volume& volume);
/// A uniform step clamped to [minStep, the domain's diagonal].
double clampUniform(double step, double minStep, double diagonal);
/// Length of the domain box's diagonal, voxels.
double domainDiagonal(const Volume& volume);
/// The uniform step global (eq. 13) sampling resolves to; for a 2D transfer function the box
/// reading of eq. 21 (TransferFunction2D::boxFrequency), equal to eq. 13 for a value-only one;
/// `shading` (cycles per voxel) is the shading term added to the frequency (ShadingTerm::largest).
double globalStepVoxels(const RayCaster& caster, const GlobalNyquistStep& p, double tfBandwidth, double shading = 0.0);
/// The uniform step kraus sampling resolves to.
double krausStepVoxels(const RayCaster& caster, const KrausStep& p, double tfBandwidth);
/// v_g a 1D render uses: the override, else the transfer function's.
double renderTfBandwidth(const RayCaster& caster, const RenderOptions& options);

/// What a render with some options needs: the sampler path, skipping, and the derived data.
struct PolicyNeeds {
  bool fitsDense = true;      ///< the domain's dense copy is within kMaxDenseBytes
  bool fitsAnalysis = true;   ///< and the domain within kMaxDenseVoxels (float-per-voxel analyses)
  bool fitsChunked = true;    ///< the domain is within kMaxChunkedCells (chunkable())
  bool dense = false;         ///< the dense sampler (else the OpenVDB tree)
  bool chunked = false;       ///< the fast path over the chunked copy (the dense copy would not fit)
  bool skip = false;          ///< empty-space skipping over macro-cells
  bool fast = false;          ///< the float integrator (Integrator::Fast where it applies)
  std::vector<Need> derived;  ///< in the order the estimate sums them
};

/// The needs of a render of `caster` with `options` (builds nothing, takes no lock).
PolicyNeeds policyNeeds(const RayCaster& caster, const RenderOptions& options);

/// Bytes a piece of derived data of `volume` takes once built (OpenVDB grids derived from the
/// volume have about its topology; a dense copy holds every voxel of the domain box).
double needBytes(const Need& need, const Volume& volume, VoxelStorage denseStorage = VoxelStorage::Float32);

/// The material a render shades with, when shading is on (options, else the transfer function's).
std::optional<Material> renderMaterial(const RayCaster& caster, const RenderOptions& options);

/// The shading term of a render's step bound (theory/shading_bandwidth.h), per macro-cell.
struct ShadingTerm {
  double angular = 0.0;                                 ///< v_Phi, cycles per radian
  double weight = 0.0;                                  ///< v_w, cycles per data unit of |grad f|
  std::shared_ptr<const std::vector<glm::vec2>> rates;  ///< per macro-cell (VolumeAnalysis::shadingCellRates)
  std::vector<std::uint8_t> empty;                      ///< per macro-cell: tau = 0 over it (it emits nothing to shade)
  double largest = 0.0;                                 ///< the largest term over the cells
  /// The term of cell i, cycles per voxel (0 without rates, and in an empty cell).
  double at(std::size_t i) const;
};
/// The term for a render: none (all 0) unless shading is on, ShadingOptions::stepTerm is not Off, the
/// policy is global or adaptive and the domain fits the dense analysis.
ShadingTerm shadingTerm(const RayCaster& caster, const RenderOptions& options);
/// The needs of shadingTerm() (appended to a policy's).
void addShadingNeeds(const RayCaster& caster, const RenderOptions& options, PolicyNeeds& needs);
/// Whether a render shades from the precomputed gradient (EngineOptions::normals not "central"):
/// shaded, on the fast path over the dense copy, 1D transfer function, the domain within
/// kMaxShadingGradientVoxels. Such a render needs Need::ShadingGradient.
bool usesShadingGradient(const RayCaster& caster, const RenderOptions& options, const PolicyNeeds& needs);

/// What a StepPolicy resolves to for one render: a concrete march (holding what it reads).
using Resolved = std::variant<UniformMarch, AdaptiveMarch, DenseAdaptiveMarch, PreintegratedMarch, Adaptive2DMarch,
                              CellAdaptiveMarch, FastUniformMarch, FastAdaptiveMarch>;
struct ResolvedPolicy {
  Resolved march;
  std::shared_ptr<const DerivedGrid> filtered;     ///< keeps AdaptiveMarch's grid alive
  std::shared_ptr<const DenseGrid> denseFiltered;  ///< keeps DenseAdaptiveMarch's grid alive
  std::shared_ptr<const DenseGrid> dense;          ///< the dense volume (dense sampler)
  std::shared_ptr<const ChunkedGrid> chunked;      ///< the chunked volume (fast path beyond the dense limit)
  std::vector<std::uint8_t> noneEmpty;             ///< the chunked copy's cells, all non-empty (its packet walk)
  std::shared_ptr<const MacroCells> macroCells;
  std::shared_ptr<const PreintegrationTable> table;  ///< keeps PreintegratedMarch's table alive
  std::shared_ptr<const DenseGrid> denseGradient, denseFilteredGradientGradient;  ///< 2D transfer functions
  std::shared_ptr<const FastTables> tables;         ///< the fast path's transfer-function tables
  std::shared_ptr<const MacroCells> gradientCells;  ///< fast adaptive: |grad f| range per macro-cell
  std::vector<double> cellSteps;                    ///< per-cell adaptive: the step of each macro-cell
  std::vector<std::uint8_t> empty;                  ///< per macro-cell, for this transfer function
  std::vector<std::uint8_t> foreign;  ///< per macro-cell: outside sampleCells (adaptive, pre-integrated sort-last)
  std::shared_ptr<const ShadeSetup> shade;                 ///< gradient shading, when on
  std::shared_ptr<const ShadingGradient> shadingGradient;  ///< the fast path's precomputed normals, when on
  IndexClip clip;                                          ///< clip box and planes in index space
  EmptySpaceSkipper skipper;
  bool skip = false;
};

/// Refuses a combination of options, volume and transfer function the plan cannot render (a
/// dense analysis the domain exceeds, a sort-last region the march cannot honour, shading with
/// pre-integration), naming why; the one place the accepted combinations are decided.
/// @throw std::invalid_argument
void acceptPlan(const RayCaster& caster, const RenderOptions& options, const PolicyNeeds& needs);

/// One render's plan, made once per render before anything is built: the options, validated here
/// once; the combination of options, volume and transfer function accepted (or refused, naming
/// why) in one place; what it needs and what it would cost. Resolution and the tile loop read it;
/// nothing downstream validates or re-derives it. It refers to the caster, options and camera it
/// was made from, which outlive it.
struct RenderPlan {
  const RayCaster* caster = nullptr;
  const RenderOptions* options = nullptr;
  const Camera* camera = nullptr;  ///< null for a single ray (traceRay)
  int width = 0, height = 0;       ///< 0 for a single ray
  std::string what;                ///< "<policy> rendering of '<volume>' at WxH", for messages
  PolicyNeeds needs;
  /// The shading term of the steps, once computed (by the work bound's tight check, or by the
  /// resolution); computed at most once per render.
  std::optional<ShadingTerm> shading;
};

/// The plan of a single ray (traceRay): options validated, the combination accepted, the needs.
/// @throw std::invalid_argument for invalid options or a combination that does not apply.
RenderPlan planRay(const RayCaster& caster, const RenderOptions& options);
/// The plan of a render of width x height through `camera`: planRay()'s, then the image size, and
/// the memory and work the render would take checked against what is available and
/// ExecutionOptions::maxSamples (each refused with its figures before anything is built).
RenderPlan planRender(const RayCaster& caster, const Camera& camera, int width, int height,
                      const RenderOptions& options);
/// Bytes a render of `needs` at width x height takes beyond what the analysis holds already.
double planBytes(const RayCaster& caster, int width, int height, const PolicyNeeds& needs);
/// The plan's shading term, computed on first use.
const ShadingTerm& planShading(RenderPlan& plan);

/// Builds the derived data the plan needs (v_g, gradients, filters) and fills the policy's fields
/// of stats; done once per render, never per sample.
ResolvedPolicy resolvePolicy(RenderPlan& plan, RenderStats& stats);

/// Adds the camera's own clip region (Camera::clip) to the options' in a resolved policy; call
/// before resolveShading (which takes the cut planes' normals).
void resolveCameraClip(const RenderPlan& plan, ResolvedPolicy& out, RenderStats& stats);

/// Turns gradient shading on in a resolved policy when options (or the transfer function's
/// material) ask for it: the setup for `light`, handed to the fast marches too.
void resolveShading(const RenderPlan& plan, const WorldLight& light, ResolvedPolicy& out, RenderStats& stats);

/// The clip boxes and planes of `clips` together, as planes in the volume's index space (each box
/// becomes six).
IndexClip indexClip(const Volume& volume, std::initializer_list<const ClipOptions*> clips);

}  // namespace nyqvol
