/// @file ray_caster.h
/// Emission–absorption ray casting of a Volume through a TransferFunction (docs/conventions.md).
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/core/geometry.h>
#include <nyqvol/core/image.h>
#include <nyqvol/core/memory.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/shading.h>
#include <nyqvol/render/volume_analysis.h>
#include <nyqvol/theory/nyquist.h>
#include <nyqvol/theory/transfer_function.h>

#include <glm/glm.hpp>

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace nyqvol {

class TransferFunction2D;

/// Uniform steps of a fixed length: samples at t0 + (i + 1/2) d, the last segment shortened to
/// end at the exit point.
struct UniformStep {
  double stepVoxels = 0.5;  ///< segment length d in index-space (voxel) units, > 0
};

/// Eq. 13 over the whole volume: one uniform step d = 1 / (2 q v_g max|f'|), max|f'| the largest
/// voxel of the gradient-magnitude volume; clamped to [minStepVoxels, the domain's diagonal]
/// (v_g max|f'| = 0 means a constant integrand: one segment per ray is exact).
struct GlobalNyquistStep {
  double oversampling = kDefaultOversampling;  ///< q > 0
  double minStepVoxels = kDefaultMinStepVoxels;
};

/// The earlier bound (Kraus): one uniform step d = 1 / (2 q pi v_f v_g), v_f = dataBandwidth();
/// clamped like GlobalNyquistStep. Kept for comparison.
struct KrausStep {
  double oversampling = kDefaultOversampling;
  double minStepVoxels = kDefaultMinStepVoxels;
};

/// Which frequency bound sets the adaptive steps.
enum class AdaptiveBound {
  /// Eq. 13 per segment: v_h = v_g m, v_g the transfer function's global bandwidth and m the
  /// max-filtered |grad f| (the paper's rule, §4.1), read per segment (reference integrator) or
  /// per macro-cell (fast integrator).
  Paper,
  /// Per macro-cell: v_h = max(v_f, v_g(I) m) where g is not constant over the cell's value range
  /// I, v_f the data's essential bandwidth (dataBandwidth()), v_g(I) the transfer function's
  /// bandwidth over I (RangeBandwidth) and m the cell's largest |grad f|; a cell where g is
  /// constant over I is one exact segment. docs/theory.md derives it.
  Composite,
};

/// Name of an adaptive bound: "paper" or "composite".
NYQVOL_API std::string adaptiveBoundName(AdaptiveBound bound);

/// Paper §4.1: each segment's m bounds max|f'| over it, read from the gradient-magnitude volume
/// max-filtered over a cube; the segment length is adaptiveStep(v_g, m, q, minStep, W).
/// The bound: the filter window is adaptiveFilterWindow(W) = 2r+1 with r = ceil(W/2), centred.
/// A CellMaxSampler lookup at a point c covers every voxel within [floor(c) - r, floor(c) + 1 + r]
/// per axis, which holds every cell touched by a segment of length <= 2r >= W whose midpoint is
/// c. The march takes a guess g = step(lookup at the segment start), looks up m at the midpoint
/// of [a, a + g], and steps min(g, step(m)): a sub-segment of the covered one. So m bounds the
/// gradient-magnitude voxels of every cell the segment crosses (tested against brute force).
///
/// Two bounds (AdaptiveBound): the paper's, above, and the composite one (docs/theory.md), which
/// also counts f's own band where g varies and reads v_g over each macro-cell's value range.
/// A refinement of the per-macro-cell adaptive steps (docs/theory.md, "Refinements of the per-cell
/// steps"): Auto takes what measured best for the bound (cellBoundRule(), render/plan/cell_bounds.cpp;
/// never any for the paper's rule, so `paper` stays the paper's rule), Off and On force it.
enum class AdaptiveRefinement : std::uint8_t { Auto, Off, On };

struct AdaptiveStep {
  double oversampling = kDefaultOversampling;
  int windowVoxels = kDefaultWindowVoxels;  ///< W >= 1, also the largest step
  double minStepVoxels = kDefaultMinStepVoxels;
  AdaptiveBound bound = AdaptiveBound::Composite;  ///< the default: it measured best (docs/sampling.md)
  /// Composite: v_f per macro-cell (the data's band over the cell's footprint), not the box's.
  AdaptiveRefinement cellBand = AdaptiveRefinement::Auto;
  /// Each cell's step rounded down to W / 2^k, and runs of equal steps continued across cells.
  AdaptiveRefinement powerOfTwo = AdaptiveRefinement::Auto;
  /// Each cell's step widened where the integrand varies little over the cell's value range.
  AdaptiveRefinement amplitude = AdaptiveRefinement::Auto;
  /// Each cell's step for v^(2/3) v_r^(1/3) instead of its frequency v (v_r = 1/4 cycle per
  /// voxel): the midpoint rule's error balanced across cells rather than each cell at Nyquist.
  AdaptiveRefinement balance = AdaptiveRefinement::Auto;
  /// Steps widened where the ray's transmittance is already low.
  AdaptiveRefinement transmittance = AdaptiveRefinement::Auto;
};

/// Sets a policy's refinements from a list: "auto", "none", or comma-separated names "cell-band",
/// "pow2", "amplitude", "balance", "transmittance", each optionally prefixed "no-" (Off)
/// (`--adaptive-refine`).
/// @throw std::invalid_argument "adaptive refinement 'NAME': must be ..." naming the bad entry.
NYQVOL_API void parseAdaptiveRefinements(const std::string& list, AdaptiveStep& step);
/// The refinements of a policy as parseAdaptiveRefinements() reads them ("auto" when all are Auto).
NYQVOL_API std::string adaptiveRefinementsName(const AdaptiveStep& step);

/// Pre-integrated classification (paper §4.2; preintegration.h): uniform segments of stepVoxels,
/// f read at both ends of each segment, colour and opacity from an Engel–Kraus–Ertl table built
/// for that length with the value-domain step 1 / (2 q v_g). The last, shorter segment of a ray
/// uses the length-normalised approximation alpha' = 1 - (1 - alpha)^(l/d), colour scaled by
/// alpha'/alpha (exact for a constant segment; its error is measured in the tests and docs/performance.md).
/// Empty-space skipping does not apply to this mode.
/// Defaults of the pre-integration table (PreintegratedStep), shared by every front end.
inline constexpr int kDefaultTableResolution = 256;
inline constexpr double kDefaultTableOversampling = 16.0;

struct PreintegratedStep {
  double stepVoxels = 1.0;
  int tableResolution = kDefaultTableResolution;  ///< entries per axis over the transfer function's value range
  double tableOversampling =
      kDefaultTableOversampling;  ///< q of the value-domain step (4 leaves ~6e-4 at kinks: tests)
};

/// Largest adaptive window: keeps adaptiveFilterWindow() within int (larger windows cover any volume).
inline constexpr int kMaxWindowVoxels = (1 << 30) - 1;

/// The max-filter window the adaptive march reads for a largest step of W voxels: 2 ceil(W/2) + 1.
/// Computed in 64 bits and clamped to int, so no window overflows.
inline int adaptiveFilterWindow(int windowVoxels) {
  const long long w = 2LL * ((static_cast<long long>(windowVoxels) + 1) / 2) + 1;
  return w > 2147483647LL ? 2147483647 : static_cast<int>(w);
}

/// How the ray caster chooses segment lengths. A closed set; the marching kernel is
/// instantiated per alternative, so the choice costs nothing per sample.
using StepPolicy = std::variant<UniformStep, GlobalNyquistStep, KrausStep, AdaptiveStep, PreintegratedStep>;

/// Name of a step policy for statistics: "uniform", "global", "kraus", "adaptive", "preintegrated".
NYQVOL_API std::string stepPolicyName(const StepPolicy& policy);

/// The sampling every front end takes when none is named (the CLI's --sampling, Python's
/// sampling=): uniform steps of kDefaultStepVoxels, with empty-space skipping the fastest way to
/// every SNR measured on the bundled data (docs/performance.md).
inline constexpr const char* kDefaultSamplingName = "uniform";
inline constexpr double kDefaultStepVoxels = 0.5;
/// The names parseStepPolicy() takes, for messages and help texts.
inline constexpr const char* kStepPolicyNames = "uniform, global, kraus, adaptive or preintegrated";

/// A step policy by name with every parameter a front end may set, each defaulted as the
/// policies default them; parseStepPolicy() keeps those its policy reads.
struct StepPolicyRequest {
  std::string sampling = kDefaultSamplingName;
  double stepVoxels = kDefaultStepVoxels;                ///< uniform and preintegrated
  double oversampling = kDefaultOversampling;            ///< q: global, kraus, adaptive
  int windowVoxels = kDefaultWindowVoxels;               ///< adaptive
  double minStepVoxels = kDefaultMinStepVoxels;          ///< global, kraus, adaptive
  std::string adaptiveBound = "composite";               ///< adaptive: "composite" or "paper"
  std::string adaptiveRefinements = "auto";              ///< adaptive: parseAdaptiveRefinements()
  int tableResolution = kDefaultTableResolution;         ///< preintegrated
  double tableOversampling = kDefaultTableOversampling;  ///< preintegrated
};

/// The policy a request names (the CLI and Python both call it, so a name means one thing).
/// @throw std::invalid_argument "sampling 'NAME': must be uniform, global, ..." or
///        "adaptive bound 'NAME': must be composite or paper" (the values are checked by validate()).
NYQVOL_API StepPolicy parseStepPolicy(const StepPolicyRequest& request);
/// "composite" or "paper". @throw std::invalid_argument naming the bound.
NYQVOL_API AdaptiveBound parseAdaptiveBound(const std::string& name);

/// The name of a shading step term: "off", "median" or "max" (`--shading-step`, Python's
/// `shading_step`).
NYQVOL_API std::string shadingStepTermName(ShadingStepTerm term);
/// The term a name gives ("on" is the default, "median").
/// @throw std::invalid_argument naming the choices for any other name.
NYQVOL_API ShadingStepTerm parseShadingStepTerm(const std::string& name);

/// Which reconstruction the march reads: a dense copy of the domain (the fast path, default) or
/// the OpenVDB tree through accessors (kept for comparison). Same values to float rounding.
enum class SamplerKind { Dense, OpenVdb };

/// The sampler a name gives: "dense" or "openvdb" (`--sampler`, Python's `sampler`).
/// @throw std::invalid_argument naming the choices for any other name.
NYQVOL_API SamplerKind parseSamplerKind(const std::string& name);

/// Which integrator marches the rays.
enum class Integrator {
  /// The float hot loop (default): trilinear in float from the dense copy, the transfer function
  /// from 16384-entry tables interpolated linearly (for the uniform policies holding alpha and
  /// premultiplied colour for the step, so no exp per sample), compositing in float, and a 3D
  /// DDA over the macro-cells that skips empty cells whole and gives adaptive sampling one step
  /// per cell. Used for 1D transfer functions on the dense path with the uniform, global, kraus
  /// and adaptive policies, at uniform steps of at least kFastMinStepVoxels; everything else takes
  /// the reference (RenderStats::integrator says which ran). Measured >= 58 dB from the reference
  /// on the bundled data at steps >= 1/8 voxel (tests, docs/performance.md).
  Fast,
  /// The double-precision marches (exact exp per segment, double compositing): what ground
  /// truths are rendered with (`--precise`).
  Reference,
};

/// Smallest uniform step the float integrator takes: float compositing loses about n float
/// epsilons of transmittance over n segments, so finer steps (ground truths, convergence studies;
/// tested down to 1e-7) take the reference integrator.
inline constexpr double kFastMinStepVoxels = 1.0 / 64.0;

/// Largest dense copy of a domain the renderer makes (1 GiB): 2^28 voxels of a float volume, 2^29
/// of a 16-bit one, 2^30 (1024^3) of an 8-bit one, each held in its native storage
/// (VoxelStorage). Beyond it the fast integrator reads a chunked copy instead (dense chunks over
/// the macro-cells that hold anything but the background, none larger than this): uniform,
/// global and adaptive sampling (the paper's bound) with skipping; the reference integrator uses
/// the OpenVDB tree without skipping, and kraus sampling and the composite bound (v_f is
/// measured on the dense copy) are refused with a clear error.
inline constexpr std::uint64_t kMaxDenseBytes = std::uint64_t(1) << 30;

/// Largest domain (voxels) for which EngineOptions::normals = "auto" precomputes shading normals.
inline constexpr std::uint64_t kAutoShadingGradientVoxels = std::uint64_t(1) << 26;

/// Largest domain (voxels) the analyses that hold a float per voxel are built for (1 GiB of
/// floats): 2D transfer functions (a dense gradient grid), the paper's adaptive rule on the
/// reference integrator (the max-filtered gradient grid), the shading term of the bounded
/// policies. Every other 1D policy goes on up to kMaxDenseBytes.
inline constexpr std::uint64_t kMaxDenseVoxels = std::uint64_t(1) << 28;

/// Default early-termination threshold: the colour it leaves out is at most 1e-6 of the largest
/// colour per channel, below the ground truth's own convergence error (~1e-5 relative, docs/performance.md).
inline constexpr double kDefaultEarlyExit = 1e-6;

/// Default work limit of a render (ExecutionOptions::maxSamples, `--max-samples`): about two hours
/// on two cores (~12 M samples/s), minutes on a workstation. The bundled volumes at 512x512 and
/// `nyqvol compare`'s defaults (also at 512x512) stay an order of magnitude below it.
inline constexpr double kDefaultMaxSamples = 1e11;

/// A box of macro-cells [lo, hi) (cells of MacroCells::kCellVoxels^3 voxels of the domain box,
/// cell (0,0,0) at indexMin()).
struct CellRegion {
  glm::ivec3 lo{0}, hi{0};
};

/// How the image is computed: the engine that runs the plan. None of it changes what the picture
/// converges to; the integrator and the sampler path change its rounding (documented on each).
struct EngineOptions {
  /// Reconstruction path (see SamplerKind).
  SamplerKind sampler = SamplerKind::Dense;
  /// Float hot loop or double reference (see Integrator).
  Integrator integrator = Integrator::Fast;
  /// Ray packets on the fast path's uniform march and, over the dense copy, its adaptive march
  /// (unshaded): "auto" takes the widest kernel this
  /// CPU runs (avx512: 16 rays, avx2: 8, sse2: 4), "off" the scalar loop, or one by name (an
  /// error where the CPU or the build lacks it). The image is the scalar loop's bit for bit
  /// whichever runs; RenderStats::simd says which did.
  std::string simd = "auto";
  /// The fast path's shading normals over the dense copy: "central", central differences of the
  /// trilinear field at each shaded sample (six more trilinear samples); "precomputed", the same
  /// gradient from three trilinear lookups into differences of neighbouring voxels built once
  /// (VolumeAnalysis::shadingGradient(), 6 bytes per voxel, int16; exact for 8-bit voxels,
  /// measured 1.2x the shaded packets' rate); "auto" (the default), precomputed for domains of
  /// up to kAutoShadingGradientVoxels (64 Mi voxels, 384 MiB of differences), central beyond.
  /// Elsewhere (the reference integrator, the chunked copy) central differences. The images of
  /// the two agree to float rounding (62-63 dB from the reference integrator's, either way).
  std::string normals = "auto";
  /// Transfer-function-aware empty-space skipping over macro-cells (empty_space.h): exact for the
  /// uniform policies and pre-integration (bit for bit; pre-integrated segments inside a cell the
  /// table reads as empty are passed over); for adaptive, skipped intervals have tau = 0 exactly.
  bool skipEmpty = true;
};

/// Where and how long the render runs: threads, tiles, the work limit and progress. The image does
/// not depend on any of it.
struct ExecutionOptions {
  /// Worker threads; 0 = all hardware threads. More than TBB may run (its max_allowed_parallelism,
  /// the hardware threads unless a tbb::global_control lowers it) are clamped to that;
  /// RenderStats::threads reports the count used. The image does not depend on it.
  int threads = 0;
  /// Side of the square image tiles that form the parallel tasks, in pixels.
  int tileSize = 16;
  /// Work limit: render() refuses, before building anything, a render whose sampleBound() exceeds
  /// this many samples (std::invalid_argument naming the step and the bound); 0 = no limit.
  double maxSamples = kDefaultMaxSamples;
  /// Called after each finished tile with (tiles done, tiles in all), from worker threads,
  /// possibly concurrently. May be empty.
  std::function<void(std::size_t, std::size_t)> progress;
};

/// Sort-last rendering (render/sort_last.h): one part of a partition of the domain.
struct SortLastOptions {
  /// Where set, only the macro-cells of this region
  /// are sampled and every other cell is treated as empty, on the lattices and steps the whole
  /// domain's render takes, so the renders of a partition of the cells composite, in visibility
  /// order, into the whole render (to float rounding: the composite regroups the sums). The
  /// uniform policies (uniform, global, kraus) need empty-space skipping (EngineOptions::skipEmpty):
  /// the other cells are skipped; the per-cell adaptive marches (the fast integrator, or the
  /// composite bound) and the pre-integrated march walk the whole ray's segments and composite
  /// those whose midpoint is in the region (pre-integration samples a segment's front afresh after
  /// another region's segments, so its sample counts exceed the whole render's; its segments do
  /// not). 1D transfer functions only; the paper's bound on the reference integrator is refused.
  std::optional<CellRegion> cells;
};

/// Render settings, by concern: the picture (the step policy and the optical model's settings, at
/// the top), the engine that computes it, the execution, and the sort-last part.
struct RenderOptions {
  // The picture: what the rays integrate and how finely.
  StepPolicy step = UniformStep{};
  /// Stop a ray once its transmittance T falls below this; 0 turns early termination off.
  /// The colour left out is at most T times the largest emitted colour.
  double earlyExitThreshold = kDefaultEarlyExit;
  /// v_g override in cycles per data unit (`--tf-bandwidth`); default: transferFunctionBandwidth().
  std::optional<double> tfBandwidth;
  /// Offset each ray's first segment boundary by a per-pixel pseudo-random fraction of the step
  /// (seeded from the pixel, not the thread): aliasing becomes noise (paper, Fig. 7).
  bool jitter = false;
  /// Gradient shading (render/shading.h): by default on when the transfer function has a
  /// material. Not with pre-integration.
  ShadingOptions shading;
  /// Clip box and planes (none by default).
  ClipOptions clip;
  /// Estimate the image's own error (RenderStats::estimatedSnrDb): pilots at half and twice the
  /// step over every m-th column and row (at least 4096 pixels, the image's own pixels bit for
  /// bit), about 0.05 to 0.3 of the render's time at 256x256 and larger, reported apart
  /// (RenderStats::estimateSeconds); off (`--no-estimate`) renders nothing more. Not for a
  /// sort-last part.
  bool estimateError = true;

  EngineOptions engine;        ///< how it is computed
  ExecutionOptions execution;  ///< threads, tiles, work limit, progress
  SortLastOptions sortLast;    ///< one part of a sort-last render
};

/// Statistics of one render (docs/conventions.md, "Statistics").
struct NYQVOL_API RenderStats {
  std::string mode;            ///< step policy name
  double stepVoxels = 0.0;     ///< uniform step (0 for other policies)
  double oversampling = 0.0;   ///< Nyquist oversampling factor q (0 for uniform)
  double windowVoxels = 0.0;   ///< max-filter window W (0 unless adaptive)
  double minStepVoxels = 0.0;  ///< the minimum-step clamp (0 for uniform)
  double tfBandwidth = 0.0;    ///< v_g used, cycles per data unit (0 for uniform)
  double maxGradient = 0.0;    ///< global max|f'| (global), data units per voxel
  double dataBandwidth = 0.0;  ///< v_f (kraus, composite adaptive), cycles per voxel
  std::string adaptiveBound;   ///< "paper" or "composite" (adaptive only, else empty)
  /// The refinements that applied (adaptiveRefinementsName() of the resolved ones: "none" or e.g.
  /// "pow2,amplitude"; adaptive only, else empty).
  std::string adaptiveRefinements;
  /// Composite adaptive: macro-cells where g is constant over the value range (one exact segment
  /// each) and those stepped (the rest of the non-empty ones); 0 otherwise.
  std::uint64_t constantCells = 0, steppedCells = 0;
  std::string sampler;       ///< "dense", "chunked" (past kMaxDenseBytes) or "openvdb"
  std::string denseStorage;  ///< the dense copy's voxels ("uint8", "float32", ...; VoxelStorage), "" for openvdb
  std::string integrator;    ///< "fast" or "reference": the one that ran
  bool mapped = false;       ///< the volume's voxels are read from a memory map of its file
  /// The per-cell tables of a mapped volume past kMaxDenseBytes: "read" from the cache file,
  /// "written" to it, "" when no cache folder is set or none was needed (setCacheFolder()).
  std::string cellCache;
  std::string simd;  ///< the packet kernel that ran ("avx512", "avx2", "sse2"), or "off"
  /// Lanes x lockstep iterations of the packet kernels (0 without packets): samples / this is the
  /// share of lanes that did work.
  std::uint64_t packetLaneSteps = 0;
  bool skipping = false;  ///< empty-space skipping on
  bool shaded = false;    ///< gradient shading on
  /// The shading fade's threshold t (normalWeight()), data units per voxel: from
  /// ShadingOptions::gradientThreshold, the material's "gradient_threshold" or the volume's noise;
  /// 0 when unshaded.
  double shadingThreshold = 0.0;
  /// The shading term folded into the global or adaptive step (ShadingOptions::stepTerm): its
  /// largest value over the non-empty macro-cells, cycles per voxel; 0 when none is folded in.
  double shadingFrequency = 0.0;
  bool clipped = false;             ///< a clip box or plane cut the rays
  double tableSeconds = 0.0;        ///< pre-integration table build (included in setupSeconds)
  std::size_t tableBytes = 0;       ///< pre-integration table memory
  double meanStepVoxels = 0.0;      ///< marched length / segments
  double smallestStepVoxels = 0.0;  ///< smallest step chosen (before shortening at the exit)
  bool jitter = false;
  int width = 0, height = 0;
  std::uint64_t rays = 0;     ///< one per pixel
  std::uint64_t raysHit = 0;  ///< rays that intersect the domain
  std::uint64_t raysTerminatedEarly = 0;
  std::uint64_t samples = 0;         ///< every reconstruction of f
  std::uint64_t samplesNonzero = 0;  ///< samples where tau > 0 (the paper's count)
  std::uint64_t samplesSkipped = 0;  ///< uniform segments skipped in empty macro-cells
  double marchedLength = 0.0;        ///< sum of clipped ray lengths marched, voxels
  double skippedLength = 0.0;        ///< ray length skipped in empty macro-cells, voxels
  double earlyExitThreshold = 0.0;
  int threads = 0;             ///< worker threads used (ExecutionOptions::threads, clamped)
  double setupSeconds = 0.0;   ///< building derived data for this render
  double renderSeconds = 0.0;  ///< marching rays only
  /// The paper's SNR of this image against the converged image of its plan, estimated without a
  /// truth (RenderOptions::estimateError): 10 log10(||I(s)|| / e) over the pilots' pixels, with
  /// e = ||I(s) - I(s/2)|| / sqrt(1 + 1/k^2) and k = ||I(2s) - I(s)|| / ||I(s) - I(s/2)|| measured
  /// (docs/quality.md; within 0.9 dB of the truth on the bundled data); +infinity where the pilots
  /// equal the image; absent when off.
  std::optional<double> estimatedSnrDb;
  double estimateSeconds = 0.0;  ///< the pilots' time (not in renderSeconds; 0 when off)
  double samplesPerSecond() const { return renderSeconds > 0.0 ? double(samples) / renderSeconds : 0.0; }
  // As JSON: statsJson() (nyqvol/output/stats_json.h).
};

/// Result of tracing one ray.
struct RayResult {
  glm::vec4 rgba{0.0f};  ///< premultiplied colour, alpha = 1 - T
  std::uint64_t samples = 0;
  std::uint64_t samplesNonzero = 0;
  std::uint64_t samplesSkipped = 0;  ///< segments skipped in empty macro-cells (uniform policies)
  double marchedLength = 0.0;        ///< length covered by sampled segments, voxels
  double skippedLength = 0.0;        ///< length skipped, voxels
  double smallestStep = 0.0;         ///< smallest step chosen (infinity when no segment)
  bool hit = false;
  bool terminatedEarly = false;
};

/// Casts rays through one volume and transfer function; what it derives from them (dense copies,
/// gradient grids, macro-cells, bandwidths, tables) is its VolumeAnalysis's (analysis()).
/// @note render() and traceRay() are const and thread safe.
class NYQVOL_API RayCaster {
 public:
  RayCaster(Volume volume, TransferFunction transferFunction);
  /// With a 2D (value, |grad f|) transfer function (paper §3.5): uniform, global (eq. 21 with the
  /// global maxima) and adaptive (eq. 21 bound on filtered |grad f| and |grad |grad f||) steps,
  /// on the dense path, without empty-space skipping; other policies throw std::invalid_argument.
  RayCaster(Volume volume, TransferFunction2D transferFunction);
  /// Renders from an analysis another caster may share: its derived data is built once for all
  /// of them (a cache folder or setup progress is set on the analysis before rendering).
  /// @throw std::invalid_argument for a null analysis.
  explicit RayCaster(std::shared_ptr<const VolumeAnalysis> analysis);

  /// Renders a width x height image. The same image bit for bit whatever options.threads.
  /// @throw std::invalid_argument for a zero-size image or invalid options.
  struct Result {
    Image image;
    RenderStats stats;
  };
  Result render(const Camera& camera, int width, int height, const RenderOptions& options) const;

  /// Bytes a render would still allocate: the image plus the derived data its options need that
  /// its analysis() has not built yet (dense copies, gradient and filtered grids, macro-cells, the
  /// pre-integration table). render() checks it against availableMemoryBytes() before any work
  /// and throws std::invalid_argument naming both sizes.
  double memoryEstimate(int width, int height, const RenderOptions& options) const;

  /// How tight sampleBound() is, against what it costs.
  enum class Bound {
    /// O(1), builds nothing: every pixel's ray as long as the domain box's diagonal, the Nyquist
    /// policies at their minimum step.
    Quick,
    /// Each pixel's ray clipped to the domain box (a pass over the pixels), global and kraus at
    /// their resolved step, adaptive at the step of the largest gradient (which builds the derived
    /// data render() would build anyway: max|f'|, v_f).
    Tight,
  };
  /// An upper bound on RenderStats::samples for this render: the sum over the rays of (length
  /// through the domain box, voxels) / (the smallest step the policy can take) + 2 for the
  /// shortened first and last segments (+1 for the pre-integrated march's front sample). Skipping
  /// and early termination only lower the count. Quick >= Tight >= the samples taken (tested).
  /// render() checks Quick, and Tight only when Quick exceeds options.maxSamples.
  /// @throw std::invalid_argument for invalid options or a zero-size image.
  double sampleBound(const Camera& camera, int width, int height, const RenderOptions& options,
                     Bound precision = Bound::Tight) const;
  /// sampleBound() for several renders of one camera and image size, element by element the same
  /// figures; the tight bound's pass over the pixels is taken once, not once per render (a
  /// comparison's 54 renders at 512x512 are refused at once).
  std::vector<double> sampleBounds(const Camera& camera, int width, int height,
                                   const std::vector<RenderOptions>& options, Bound precision = Bound::Tight) const;

  /// Traces one world-space ray (what render() does per pixel; `pixel` seeds the jitter).
  RayResult traceRay(const Ray& worldRay, const RenderOptions& options, glm::ivec2 pixel = {0, 0}) const;

  /// The derived data this caster renders from (shared by the casters made from one analysis).
  const VolumeAnalysis& analysis() const { return *mAnalysis; }
  const std::shared_ptr<const VolumeAnalysis>& analysisPtr() const { return mAnalysis; }

  const Volume& volume() const { return mAnalysis->volume(); }
  const TransferFunction& transferFunction() const { return mAnalysis->transferFunction(); }
  /// The 2D transfer function, or nullptr for a 1D one.
  const TransferFunction2D* transferFunction2D() const { return mAnalysis->transferFunction2D(); }

 private:
  std::shared_ptr<const VolumeAnalysis> mAnalysis;
};

/// Throws std::invalid_argument if the options are unusable (non-positive step, threshold outside
/// [0,1), negative threads, tile size < 1, a negative or NaN maxSamples), naming the option.
NYQVOL_API void validate(const RenderOptions& options);

/// Throws std::invalid_argument "<what>: about N samples, more than the limit L (ExecutionOptions::
/// maxSamples; raise it with --max-samples, 0 = no limit)" when samples > limit > 0.
NYQVOL_API void checkSamples(double samples, double limit, const std::string& what);

/// The worker threads a render with ExecutionOptions::threads = `requested` uses (see there).
NYQVOL_API int effectiveThreads(int requested);

/// The ray-packet kernels (EngineOptions::simd) this build runs on this CPU, widest first, e.g.
/// {"avx512", "avx2", "sse2"}; "auto" takes the first. Empty where none is built (not x86).
NYQVOL_API std::vector<std::string> simdKernels();

}  // namespace nyqvol
