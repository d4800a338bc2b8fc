#include "render_command.h"

#include "cli_common.h"
#include "distributed.h"
#include "progress.h"
#include "run_figures.h"
#include "signals.h"
#include "sort_last_command.h"

#include <nyqvol/core/image.h>
#include <nyqvol/core/io.h>
#include <nyqvol/core/memory.h>
#include <nyqvol/core/numeric.h>
#include <nyqvol/output/image_io.h>
#include <nyqvol/output/stats_file.h>
#include <nyqvol/output/stats_json.h>
#include <nyqvol/render/target_snr.h>

#include <cstdio>
#include <filesystem>
#include <system_error>
#include <vector>

namespace nyqvol::app {

namespace fs = std::filesystem;

namespace {

/// The step policy's options and the optics' knobs of `render`.
void addSamplingOptions(CLI::App* renderCmd, RenderArgs& render) {
  renderCmd
      ->add_option("--sampling", render.policy.sampling,
                   "Step policy: uniform (--step), global (eq. 13 over the volume), kraus (pi v_f v_g), "
                   "adaptive (per macro-cell, --adaptive-bound), preintegrated (paper 4.2, at --step)")
      ->capture_default_str();
  renderCmd
      ->add_option("--adaptive-bound", render.policy.adaptiveBound,
                   "Adaptive: composite (max(v_f, v_g(I) m) per macro-cell, docs/theory.md) or paper "
                   "(eq. 13, v_g m, paper 4.1)")
      ->capture_default_str();
  renderCmd
      ->add_option("--adaptive-refine", render.policy.adaptiveRefinements,
                   "Adaptive: auto (what measured best, docs/theory.md), none, or a list of cell-band, pow2, "
                   "amplitude, transmittance, each optionally no-")
      ->capture_default_str();
  renderCmd->add_option("--table-resolution", render.policy.tableResolution, "Pre-integration table entries per axis")
      ->capture_default_str();
  renderCmd
      ->add_option("--table-oversample", render.policy.tableOversampling,
                   "Pre-integration: q of the value-domain step 1/(2 q v_g)")
      ->capture_default_str();
  renderCmd->add_option("--step", render.policy.stepVoxels, "Uniform step in voxels (--sampling uniform)")
      ->capture_default_str();
  renderCmd->add_option("--oversample", render.policy.oversampling, "Oversampling factor q: step = 1/(2 q v_h)")
      ->capture_default_str();
  renderCmd
      ->add_option("--window", render.policy.windowVoxels,
                   "Adaptive: max-filter window W in voxels (also the largest step)")
      ->capture_default_str();
  renderCmd->add_option("--min-step", render.policy.minStepVoxels, "Smallest step in voxels (Nyquist modes)")
      ->capture_default_str();
  renderCmd->add_option("--tf-bandwidth", render.tfBandwidth,
                        "Override v_g, the transfer function's essential bandwidth (cycles per data unit)");
  renderCmd->add_flag("--jitter", render.jitter, "Offset each ray's first step by a per-pixel random fraction");
  renderCmd
      ->add_option("--target-snr", render.targetSnr,
                   "Render the plan (uniform step, global or adaptive q) predicted to reach this SNR in dB in the "
                   "least work, from reduced-resolution pilots (docs/quality.md)")
      ->excludes("--step")
      ->excludes("--oversample")
      ->excludes("--sampling");
}

/// The engine's and the execution's options of `render`.
void addEngineOptions(CLI::App* renderCmd, RenderArgs& render) {
  renderCmd->add_flag("--no-skip", render.noSkip, "Turn empty-space skipping off (for comparisons)");
  renderCmd->add_flag("--no-estimate", render.noEstimate,
                      "Do not estimate the image's error (estimated_snr_db: pilot renders at half and twice the step)");
  renderCmd->add_flag("--precise", render.precise,
                      "Double-precision reference integrator (exact exp per segment) instead of the float hot loop");
  renderCmd
      ->add_option("--simd", render.simd,
                   "Ray packets on the fast uniform march: auto (widest this CPU runs), off, sse2, avx2 or "
                   "avx512; the image is the same bit for bit")
      ->capture_default_str();
  renderCmd
      ->add_option("--normals", render.normals,
                   "Shading normals on the fast path: auto (precomputed up to 64 Mi voxels), central (differences "
                   "at each sample) or precomputed (6 bytes a voxel, built once)")
      ->capture_default_str();
  renderCmd->add_option("--sampler", render.sampler, "Reconstruction path: dense (fast) or openvdb (tree accessors)")
      ->capture_default_str();
  renderCmd->add_option("--early-exit", render.earlyExit, "Stop a ray when its transmittance falls below T (0 = off)")
      ->capture_default_str();
  renderCmd->add_option("--threads", render.threads, kThreadsHelp)->capture_default_str();
  renderCmd->add_option("--max-samples", render.maxSamples, kMaxSamplesHelp)->capture_default_str();
}

/// The outputs, the cache and the sort-last compositing of `render`.
void addOutputOptions(CLI::App* renderCmd, RenderArgs& render) {
  renderCmd->add_option("--out", render.out, "Output image (.png .jpg .exr .tif); default VOLUME_STEM.png");
  renderCmd->add_option("--stats", render.stats, "Write statistics as JSON to this file");
  renderCmd->add_option(
      "--cache-dir", render.cacheDir,
      "Mapped volumes: folder for the per-cell tables kept between runs (default: the output's folder)");
  renderCmd->add_flag("--no-cache", render.noCache, "Mapped volumes: neither read nor write the per-cell table cache");
  renderCmd
      ->add_option("--composite", render.composite,
                   "Under mpirun: binary swap (each rank composites a share) or direct (rank 0 composites all)")
      ->check(CLI::IsMember({"swap", "direct"}))
      ->capture_default_str();
  renderCmd->add_option("--background", render.background,
                        "Composite over this linear RGB colour 'r,g,b' (default: keep alpha)");
  renderCmd->add_flag("--quiet,-q", render.quiet, "Print nothing on success");
}

}  // namespace

void addRenderCommand(CLI::App& app, RenderArgs& render) {
  CLI::App* renderCmd = app.add_subcommand("render", "Render a volume to an image (and statistics)");
  addSceneOptions(renderCmd, render.scene, "512x512");
  addSamplingOptions(renderCmd, render);
  addEngineOptions(renderCmd, render);
  addOutputOptions(renderCmd, render);
}

namespace {

/// --adaptive-bound NAME.
/// The library's policy for the command's options (parseStepPolicy: one vocabulary with Python),
/// its messages naming the options as spelled here.
StepPolicy stepPolicyFromArgs(const StepPolicyRequest& request) {
  try {
    return parseStepPolicy(request);
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    if (what.rfind("adaptive bound ", 0) == 0) throw UsageError("--adaptive-bound " + what.substr(15));
    if (what.rfind("adaptive refinement ", 0) == 0) throw UsageError("--adaptive-refine " + what.substr(20));
    throw UsageError("--" + what);
  }
}

/// --background 'r,g,b' (none when empty).
std::optional<glm::vec3> parseBackground(const std::string& text) {
  if (text.empty()) return std::nullopt;
  const auto bg = parseNumberList("--background", text, ',', 3);
  for (const double c : bg)
    if (!(c >= 0.0 && c <= 1.0))  // also refuses NaN
      throw UsageError("--background '" + text + "': each component must be a number from 0 to 1");
  return glm::vec3(bg[0], bg[1], bg[2]);
}

/// --target-snr DB, refused before any work when it is not a number above 0 and at most 80.
void checkTargetArg(const RenderArgs& a) {
  if (!a.targetSnr) return;
  try {
    checkTargetSnr(*a.targetSnr);
  } catch (const std::invalid_argument&) {
    throw UsageError("--target-snr " + formatShort(*a.targetSnr) + ": must be a number of dB above 0 and at most " +
                     formatShort(kMaxTargetSnrDb));
  }
}

RenderOptions renderOptionsFromArgs(const RenderArgs& a) {
  checkTargetArg(a);
  RenderOptions options;
  StepPolicyRequest policy = a.policy;
  if (a.targetSnr) policy.sampling = "adaptive";  // the target's base: --window, --min-step, --adaptive-bound
  options.step = stepPolicyFromArgs(policy);
  options.tfBandwidth = a.tfBandwidth;
  options.jitter = a.jitter;
  options.shading = shadingFromArgs(a.scene);
  options.clip = clipFromArgs(a.scene);
  options.earlyExitThreshold = a.earlyExit;
  options.engine.skipEmpty = !a.noSkip;
  options.estimateError = !a.noEstimate;
  options.engine.integrator = a.precise ? Integrator::Reference : Integrator::Fast;
  options.engine.simd = a.simd;
  if (a.normals != "auto" && a.normals != "central" && a.normals != "precomputed")
    throw UsageError("--normals '" + a.normals + "': must be auto, central or precomputed");
  options.engine.normals = a.normals;
  try {
    options.engine.sampler = parseSamplerKind(a.sampler);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--") + e.what());
  }
  options.execution.threads = a.threads;
  options.execution.maxSamples = a.maxSamples;
  validate(options);
  return options;
}

/// The premultiplied image composited over an opaque colour (e.g. for pictures in documents).
Image overBackground(const Image& image, const glm::vec3& background) {
  Image opaque = image;
  for (int y = 0; y < opaque.height(); ++y)
    for (int x = 0; x < opaque.width(); ++x) {
      glm::vec4& p = opaque.at(x, y);
      p = glm::vec4(glm::vec3(p) + (1.0f - p.w) * background, 1.0f);
    }
  return opaque;
}

/// Where the render writes, checked before any work (not after it).
struct RenderOutputs {
  fs::path out;  ///< --out, else VOLUME_STEM.png
  std::optional<glm::vec3> background;
};

RenderOutputs prepareOutputs(const RenderArgs& a) {
  const glm::ivec2 requested = parseSize(a.scene.size);
  checkImageSize(requested.x, requested.y);
  RenderOutputs outputs;
  outputs.background = parseBackground(a.background);
  outputs.out = a.out.empty() ? fs::path(fs::path(a.scene.volume.path).stem().string() + ".png") : fs::path(a.out);
  checkImageOutputPath(outputs.out);  // fail before any work, not after it
  if (!a.stats.empty()) checkOutputFolder(a.stats);
  return outputs;
}

/// The scene, each rank reading its slab under mpirun, and no output that would replace an input.
Scene loadRenderScene(const RenderArgs& a, const fs::path& out) {
  SceneArgs sceneArgs = a.scene;
  sceneArgs.volume.rankSlab = true;  // under mpirun: each rank reads its slab of a raw or NRRD file
  Scene scene = loadScene(sceneArgs);
  checkOutputsAreNotInputs({{"--out", out}, {"--stats", a.stats}}, sceneInputs(a.scene, scene));
  return scene;
}

/// A mapped volume's per-cell tables are kept beside the output (or in --cache-dir) for the next run.
void configureCache(VolumeAnalysis& analysis, const Volume& volume, const RenderArgs& a, const fs::path& out) {
  if (!volume.mapped() || a.noCache) return;
  const fs::path folder =
      !a.cacheDir.empty() ? fs::path(a.cacheDir) : (out.parent_path().empty() ? fs::path(".") : out.parent_path());
  if (!a.cacheDir.empty() && !fs::is_directory(folder))
    throw InputError("--cache-dir '" + a.cacheDir + "' is not a folder");
  analysis.setCacheFolder(folder);
}

/// Refuses a render whose memory would not fit, before it starts.
void checkRenderMemory(const RayCaster& caster, const Scene& scene, const RenderOptions& options,
                       const RenderOutputs& outputs, const RenderArgs& a) {
  const glm::ivec2 size = scene.size;
  // The writer's 8-bit copy and the --background composite live beside the image: count them too.
  checkMemory(caster.memoryEstimate(size.x, size.y, options) + imageWriteBytes(size.x, size.y, outputs.out) +
                  (outputs.background ? double(size.x) * double(size.y) * sizeof(glm::vec4) : 0.0),
              stepPolicyName(options.step) + " rendering of '" + scene.volume.name() + "' at " + a.scene.size +
                  " to '" + outputs.out.string() + "'");
}

/// The image, then --stats (the render's statistics and the command's own `figures`); a failure
/// writing the statistics leaves neither file. `imageGuard` (the caller's, held until it returns)
/// removes the image on an interrupt after it is written.
void writeOutputs(const RenderArgs& a, const RenderOutputs& outputs, const Scene& scene,
                  const RayCaster::Result& result, const RunFigures& figures, std::optional<TempFileGuard>& imageGuard,
                  const std::optional<TargetResult>& target) {
  const fs::path& out = outputs.out;
  if (outputs.background)
    writeImage(overBackground(result.image, *outputs.background), out);
  else
    writeImage(result.image, out);
  if (a.stats.empty()) return;
  imageGuard.emplace(out);  // an interrupt while the stats are written removes the image too
  try {
    nlohmann::ordered_json stats = withRunFigures(statsJson(result.stats), figures);
    if (target) stats["target"] = targetJson(*target);  // the plan chosen, its estimate, the passes
    writeTextFile(a.stats, renderStatsJson({scene.volume.sourcePath().string(), scene.tfName(), out.string()},
                                           scene.camera, stats));
  } catch (...) {
    std::error_code ignored;
    fs::remove(out, ignored);  // the command failed: leave neither file
    throw;
  }
}

/// The summary lines on stdout.
void printRenderSummary(const fs::path& out, const RenderStats& s) {
  std::printf("%s: %dx%d, %s step %g, %llu samples (%llu nonzero), %.3f s, %.1f M samples/s on %d threads\n",
              out.string().c_str(), s.width, s.height, s.mode.c_str(),
              s.mode == "adaptive" ? s.meanStepVoxels : s.stepVoxels, (unsigned long long)s.samples,
              (unsigned long long)s.samplesNonzero, s.renderSeconds, s.samplesPerSecond() * 1e-6, s.threads);
  if (s.mapped)
    std::printf("  voxels read through a memory map of the file; setup %.3f s%s%s\n", s.setupSeconds,
                s.cellCache.empty() ? "" : ", per-cell tables ", s.cellCache.c_str());
  if (s.estimatedSnrDb)
    std::printf("  estimated SNR %s dB against the converged image (pilots %.3f s)\n",
                formatShort(*s.estimatedSnrDb).c_str(), s.estimateSeconds);
}

}  // namespace

int runRender(const RenderArgs& a) {
  const RenderOutputs outputs = prepareOutputs(a);
  const Scene scene = loadRenderScene(a, outputs.out);
  const Volume& volume = scene.volume;
  const glm::ivec2 size = scene.size;

  RenderOptions options = renderOptionsFromArgs(a);
  // Under mpirun (NYQVOL_MPI): this rank's box of the domain's cells; rank 0 writes the outputs.
  const Ranks r = ranks();
  const std::vector<CellRegion> boxes = rankBoxes(volume);
  if (r.size > 1 && a.targetSnr) throw UsageError("--target-snr: not under mpirun (its pilots render the whole image)");
  if (r.size > 1) options.sortLast.cells = boxes[std::size_t(r.rank)];
  const bool quiet = a.quiet || r.rank != 0;
  ProgressBar bar("rendering " + volume.name());
  // A mapped volume past the dense limit first streams through its file (setup), with its own bar.
  ProgressBar tablesBar("reading " + volume.name() + " for its per-cell tables");
  if (!quiet)
    options.execution.progress = [&bar, &tablesBar](std::size_t done, std::size_t total) {
      if (done == 1) tablesBar.finish();
      bar.update(done, total);
    };

  const std::shared_ptr<VolumeAnalysis> analysis = scene.analysis();
  configureCache(*analysis, volume, a, outputs.out);
  if (volume.mapped() && !quiet)
    analysis->setSetupProgress([&tablesBar](std::size_t done, std::size_t total) { tablesBar.update(done, total); });
  const RayCaster caster(analysis);
  checkRenderMemory(caster, scene, options, outputs, a);
  std::optional<TargetResult> target;
  if (a.targetSnr) target = renderToTarget(caster, scene.camera, size.x, size.y, options, *a.targetSnr);
  RayCaster::Result result = target ? target->result : caster.render(scene.camera, size.x, size.y, options);
  bar.finish();
  RunFigures figures;
  if (volume.mapped()) figures.mappedResidentBytes = volume.mappedResidentBytes();
  if (r.size > 1) {
    compositeAcrossRanks(result, figures, boxes, volume, scene.camera, size, a.composite);
    if (r.rank != 0) return 0;
    if (!quiet) printSortLast(figures);
  }

  std::optional<TempFileGuard> imageGuard;
  writeOutputs(a, outputs, scene, result, figures, imageGuard, target);
  if (!quiet) printRenderSummary(outputs.out, result.stats);
  if (!quiet && target)
    std::printf("  target %s dB: %s (estimate %s dB, %d pass%s, %d pilots at %dx%d, %.3f s in all)\n",
                formatShort(target->targetDb).c_str(), targetPlanName(target->plan).c_str(),
                formatShort(target->estimatedSnrDb).c_str(), target->passes, target->passes == 1 ? "" : "es",
                target->pilotRenders, target->pilotWidth, target->pilotHeight, target->seconds);
  return 0;
}

}  // namespace nyqvol::app
