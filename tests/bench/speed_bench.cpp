// The speed benchmark of issue 6 (ctest label "bench"): throughput per core, time to reach a
// target SNR, parallel efficiency, setup and transfer-function change cost, memory of the derived
// structures, and a side-by-side run of openvdb::tools::VolumeRender. Everything is printed as
// tables; ratios are measured side by side in the same run. Wall time is never asserted (these
// machines are shared and noisy): only deterministic facts are — sample counts, images identical
// with and without skipping and across thread counts, the ground truth's convergence.
//
// NYQVOL_BENCH=small (what CI runs) renders tiny versions (hipip at 64x64, one row per table) so
// every path is exercised in seconds; anything else runs the full tables.
#include <nyqvol/core/geometry.h>
#include <nyqvol/data/max_filter.h>
#include <nyqvol/data/sampler.h>
#include <nyqvol/data/vdb_grid.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/evaluation/evaluation.h>
#include <nyqvol/evaluation/metrics.h>
#include <nyqvol/render/empty_space.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/nyquist.h>
#include <nyqvol/theory/presets.h>
#include "render/derived/analysis_internals.h"
#include "render/derived/chunked_grid.h"
#include "render/derived/shading_gradient.h"

#include <openvdb/tools/RayTracer.h>
#include <tbb/task_arena.h>

#include "render/integrate/fast/fast_march.h"
#include "render/plan/plan.h"

#include "support/bench_scene.h"
#include "support/images.h"
#include "support/synthetic_ct.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <sys/resource.h>

using namespace nyqvol;
using namespace nyqvol::test;
namespace fs = std::filesystem;

namespace {

// Timings are the best of this many runs: the fastest run is the one least disturbed by the other
// engineers' jobs on the shared cores (the median would still carry their noise).
constexpr int kTimingRuns = 3;
constexpr int kFullImage = 512;   // issue 6: throughput, efficiency and VolumeRender at 512x512
constexpr int kSmallImage = 64;   // NYQVOL_BENCH=small
constexpr int kSweepImage = 128;  // time-to-SNR sweep: 128x128 keeps the 1/64 truth affordable
constexpr int kSmallSweepImage = 32;
constexpr double kBenchStep = 0.5;  // the uniform step every speed figure is quoted at (voxels)
constexpr double kSweepTruthStep = 1.0 / 64.0;
constexpr int kMaxTruthRefinements = 2;
// 512x512 at 1/64 would take minutes; 1/16 is the evaluation's default truth (SweepConfig).
constexpr double kFullTruthStep = 1.0 / 16.0;
constexpr int kMarschnerLobbSize = 256;  // issue 6: "a 256^3 volume"
constexpr int kSmallMarschnerLobbSize = 64;
constexpr int kAdaptiveWindow = 4;  // W of every adaptive run (the paper's and our default)
constexpr double kMega = 1e6;
constexpr double kMiB = 1024.0 * 1024.0;

// Issue 6 and 14 targets, printed next to the measurements (never asserted: wall time).
constexpr double kTargetSamplesPerCore = 150e6;  // issue 14 (issue 6 asked 50)
constexpr double kTargetSkipEffective = 1.6;     // issue 14: effective / taken with half skipped
constexpr double kTargetAdaptiveCost = 1.15;     // issue 14: adaptive's per-sample cost / uniform's
constexpr double kTargetAdaptiveTimeRatio = 1.0 / 3.0;
constexpr double kTargetVsVolumeRender = 3.0;
constexpr double kTargetEfficiency = 0.95;
constexpr double kTargetSetupSeconds = 0.5;
constexpr double kTargetTfChangeSeconds = 0.05;
constexpr double kTargetMemoryFraction = 0.5;

int timingRuns() { return smallConfig() ? 1 : kTimingRuns; }

using Clock = std::chrono::steady_clock;
double secondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

/// The fastest of timingRuns() calls of f (which returns seconds).
double bestSeconds(const std::function<double()>& f) {
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < timingRuns(); ++i) best = std::min(best, f());
  return best;
}

/// A scene ready to render: its volume, caster and camera.
struct Setup {
  Scene scene;
  Volume volume;
  RayCaster caster;
  Camera camera;
  explicit Setup(const Scene& s)
      : scene(s),
        volume(s.volume()),
        caster(volume, TransferFunction::load(resolveTransferFunction(s.preset))),
        camera(cameraFor(volume, s)) {}
};

RenderOptions options(StepPolicy step, SamplerKind sampler, bool skip, int threads) {
  RenderOptions o;
  o.step = step;
  o.engine.sampler = sampler;
  o.engine.skipEmpty = skip;
  o.execution.threads = threads;
  return o;
}

/// Renders timingRuns() times and keeps the fastest run (images and counts are deterministic).
RayCaster::Result bestRender(const Setup& s, int size, const RenderOptions& o) {
  std::optional<RayCaster::Result> best;
  for (int i = 0; i < timingRuns(); ++i) {
    RayCaster::Result r = s.caster.render(s.camera, size, size, o);
    if (!best || r.stats.renderSeconds < best->stats.renderSeconds) best = std::move(r);
  }
  return std::move(*best);
}

const char* metOrNot(bool met) { return met ? "MET" : "NOT MET"; }

void printTimingNote() {
  std::printf("(timings: best of %d runs; the machine's cores are shared with other jobs, so expect +-20%%)\n",
              timingRuns());
}

// ------------------------------------------------------------------------------------------------
// Time to a target SNR

struct SweepPoint {
  double seconds, snr;
  std::uint64_t samples;
};

/// Seconds a mode's (seconds, SNR) Pareto front needs for `snr`, interpolated in log time
/// (samplesForSnr works on any (x, snr) front).
std::optional<double> secondsFor(const std::vector<SweepPoint>& points, double snr) {
  std::vector<std::pair<double, double>> xy;
  for (const SweepPoint& p : points) xy.emplace_back(p.seconds, p.snr);
  return samplesForSnr(paretoFront(xy), snr);
}

void printTime(const std::optional<double>& t, const std::optional<double>& reference) {
  if (!t) {
    std::printf(" %10s %7s", "never", "");
    return;
  }
  if (reference)
    std::printf(" %10.4f %6.2fx", *t, *t / *reference);
  else
    std::printf(" %10.4f %7s", *t, "");
}

/// One rendered sweep run, kept until the truth is known.
struct TimedRun {
  std::string label;
  RayCaster::Result result;
};

void timeToSnr(const Scene& scene) {
  const bool small = smallConfig();
  const int size = small ? kSmallSweepImage : kSweepImage;
  const std::vector<double> steps =
      small ? std::vector<double>{1.0, 0.5} : std::vector<double>{2, 1, 0.5, 0.25, 0.125, 0.0625};
  const std::vector<double> qs = small ? std::vector<double>{2.0} : std::vector<double>{0.5, 1, 2, 4, 8};
  const Setup s(scene);
  // Per mode, the runs in sweep order; all on one thread (per-core time, least disturbed by the
  // other jobs on these cores).
  std::vector<TimedRun> uniformNoSkipRuns, uniformSkipRuns, adaptiveNoSkipRuns, adaptiveSkipRuns;
  auto render = [&](StepPolicy step, bool skip) {
    return bestRender(s, size, options(step, SamplerKind::Dense, skip, 1));
  };
  for (double d : steps) {
    char label[64];
    std::snprintf(label, sizeof label, "uniform-%g", d);
    uniformNoSkipRuns.push_back({label, render(UniformStep{d}, false)});
    uniformSkipRuns.push_back({std::string(label) + " +skip", render(UniformStep{d}, true)});
    // The claim skipping rests on: for uniform steps it changes nothing, bit for bit.
    CHECK(sameImage(uniformNoSkipRuns.back().result.image, uniformSkipRuns.back().result.image));
  }
  for (double q : qs) {
    char label[64];
    std::snprintf(label, sizeof label, "adaptive-q%g-W%d", q, kAdaptiveWindow);
    AdaptiveStep a;
    a.oversampling = q;
    a.windowVoxels = kAdaptiveWindow;
    adaptiveNoSkipRuns.push_back({label, render(a, false)});
    adaptiveSkipRuns.push_back({std::string(label) + " +skip", render(a, true)});
  }

  // Ground truth: uniform 1/64 with skipping (exact for uniform steps), all threads; halved, as
  // runComparison does, while its convergence against twice its step is not kTruthMarginDb above
  // the best run it ranks (evaluation.h's convention).
  const auto all = {&uniformNoSkipRuns, &uniformSkipRuns, &adaptiveNoSkipRuns, &adaptiveSkipRuns};
  double truthStep = kSweepTruthStep;
  auto renderTruth = [&](double d) {
    RenderOptions o = options(UniformStep{d}, SamplerKind::Dense, true, 0);
    o.engine.integrator = Integrator::Reference;  // truths: the double-precision integrator
    return s.caster.render(s.camera, size, size, o).image;
  };
  Image coarser = renderTruth(2 * truthStep), truth = renderTruth(truthStep);
  auto bestSnr = [&] {
    double best = -std::numeric_limits<double>::infinity();
    for (const auto* runs : all)
      for (const TimedRun& r : *runs) best = std::max(best, paperSnr(truth, r.result.image));
    return best;
  };
  double truthConvergence = paperSnr(truth, coarser), bestSweepSnr = bestSnr();
  int refinements = 0;
  while (truthConvergence < bestSweepSnr + kTruthMarginDb && refinements < kMaxTruthRefinements) {
    truthStep /= 2;
    ++refinements;
    coarser = std::move(truth);
    truth = renderTruth(truthStep);
    truthConvergence = paperSnr(truth, coarser);
    bestSweepSnr = bestSnr();
  }

  std::printf("\n== time to SNR: %s %dx%d, truth uniform %g%s (convergence vs %g: %.2f dB), threads 1 ==\n",
              scene.name.c_str(), size, size, truthStep, refinements ? " (refined from 1/64)" : "", 2 * truthStep,
              truthConvergence);
  printTimingNote();
  std::printf("%-26s %12s %12s %10s %8s\n", "run", "samples", "skipped", "seconds", "SNR dB");
  std::vector<SweepPoint> uniformNoSkip, uniformSkip, adaptiveNoSkip, adaptiveSkip;
  auto toPoints = [&](const std::vector<TimedRun>& runs, std::vector<SweepPoint>& out) {
    for (const TimedRun& r : runs)
      out.push_back({r.result.stats.renderSeconds, paperSnr(truth, r.result.image), r.result.stats.samples});
  };
  toPoints(uniformNoSkipRuns, uniformNoSkip);
  toPoints(uniformSkipRuns, uniformSkip);
  toPoints(adaptiveNoSkipRuns, adaptiveNoSkip);
  toPoints(adaptiveSkipRuns, adaptiveSkip);
  auto printRun = [](const TimedRun& r, const SweepPoint& p) {
    std::printf("%-26s %12llu %12llu %10.4f %8.2f\n", r.label.c_str(), (unsigned long long)r.result.stats.samples,
                (unsigned long long)r.result.stats.samplesSkipped, p.seconds, p.snr);
  };
  for (std::size_t i = 0; i < steps.size(); ++i) {
    printRun(uniformNoSkipRuns[i], uniformNoSkip[i]);
    printRun(uniformSkipRuns[i], uniformSkip[i]);
  }
  for (std::size_t i = 0; i < qs.size(); ++i) {
    printRun(adaptiveNoSkipRuns[i], adaptiveNoSkip[i]);
    printRun(adaptiveSkipRuns[i], adaptiveSkip[i]);
  }
  CHECK(truthConvergence >= bestSweepSnr + kTruthMarginDb);
  double uniformHalfSnr = 0.0, uniformHalfSeconds = 0.0;
  for (std::size_t i = 0; i < steps.size(); ++i)
    if (steps[i] == kBenchStep) {
      uniformHalfSnr = uniformNoSkip[i].snr;
      uniformHalfSeconds = uniformNoSkip[i].seconds;
    }

  double uniformMax = -std::numeric_limits<double>::infinity();
  for (const SweepPoint& p : uniformNoSkip) uniformMax = std::max(uniformMax, p.snr);
  struct Target {
    std::string name;
    double snr;
  };
  const std::vector<Target> targets{
      {"30 dB", 30.0}, {"40 dB", 40.0}, {"uniform 0.5's SNR", uniformHalfSnr}, {"uniform's best SNR", uniformMax}};
  std::printf(
      "\nseconds to reach a target (interpolated in log time along each mode's Pareto front;\n"
      "ratio = to uniform without skipping)\n");
  std::printf("%-26s %9s | %18s | %18s | %18s | %18s\n", "target", "SNR dB", "uniform", "uniform +skip", "adaptive",
              "adaptive +skip");
  for (const Target& t : targets) {
    const auto reference = secondsFor(uniformNoSkip, t.snr);
    std::printf("%-26s %9.2f |", t.name.c_str(), t.snr);
    for (const auto* points : {&uniformNoSkip, &uniformSkip, &adaptiveNoSkip, &adaptiveSkip}) {
      printTime(secondsFor(*points, t.snr), reference);
      std::printf(" |");
    }
    std::printf("\n");
  }
  // Issue 6's target, measured against the uniform 0.5 render itself (not an interpolation).
  const auto adaptiveAtHalf = secondsFor(adaptiveSkip, uniformHalfSnr);
  if (adaptiveAtHalf)
    std::printf(
        "target: adaptive +skip reaches uniform 0.5's %.2f dB in %.4f s = %.2f of uniform 0.5 without "
        "skipping (%.4f s); target <= %.2f: %s\n",
        uniformHalfSnr, *adaptiveAtHalf, *adaptiveAtHalf / uniformHalfSeconds, uniformHalfSeconds,
        kTargetAdaptiveTimeRatio, metOrNot(*adaptiveAtHalf <= kTargetAdaptiveTimeRatio * uniformHalfSeconds));
  else
    std::printf("target: adaptive +skip never reaches uniform 0.5's %.2f dB in this sweep: NOT MET\n", uniformHalfSnr);
  std::fflush(stdout);
}

// ------------------------------------------------------------------------------------------------
// openvdb::tools::VolumeRender

/// Extinction per data unit VolumeRender uses: its density is the raw data value and its
/// extinction is (scattering + absorption) * density, so scale both so that the volume's largest
/// value is as opaque as our transfer function's largest extinction: comparable ray depths.
struct VolumeRenderSettings {
  double extinctionPerUnit;
  double shadowStep;
};

// OpenVDB's own defaults (RayTracer.h): scattering 1.5, absorption 0.1, shadow step 3 voxels.
constexpr double kVdbScattering = 1.5, kVdbAbsorption = 0.1, kVdbDefaultShadowStep = 3.0;
// A shadow step longer than any ray: each shadow ray then takes one sample (at its start); the
// shadow ray's set-up and node traversal per lit primary sample remain, and cannot be turned off.
constexpr double kVdbMinimalShadowStep = 1e6;

/// VolumeRender's best time, and the fraction of its pixels with alpha > 0 (a check that both
/// renderers frame the volume alike).
struct VolumeRenderRun {
  double seconds;
  double coverage;
};

VolumeRenderRun volumeRender(const Volume& volume, openvdb::FloatGrid& grid, const Camera& camera, int size,
                             const VolumeRenderSettings& settings, int threads) {
  using Intersector = openvdb::tools::VolumeRayIntersector<openvdb::FloatGrid>;
  // Our domain box of voxel centres, so both renderers march rays of the same length.
  const glm::ivec3 lo = volume.indexMin(), hi = volume.indexMin() + volume.dims() - 1;
  const Intersector intersector(grid,
                                openvdb::CoordBBox(openvdb::Coord(lo.x, lo.y, lo.z), openvdb::Coord(hi.x, hi.y, hi.z)));
  openvdb::tools::Film film(size, size);
  // Same eye, target and field of view as ours: aperture / focal length = 2 tan(fov / 2).
  constexpr double kFocalLength = 50.0;
  const double aperture = 2.0 * kFocalLength * std::tan(0.5 * glm::radians(camera.fovYDeg()));
  const glm::dvec3 eye = camera.eye(), target = camera.target(), up = camera.trueUp();
  openvdb::tools::PerspectiveCamera vdbCamera(film, openvdb::Vec3R(0.0), openvdb::Vec3R(eye.x, eye.y, eye.z),
                                              kFocalLength, aperture);
  vdbCamera.lookAt(openvdb::Vec3R(target.x, target.y, target.z), openvdb::Vec3R(up.x, up.y, up.z));
  openvdb::tools::VolumeRender<Intersector, openvdb::tools::BoxSampler> renderer(intersector, vdbCamera);
  renderer.setPrimaryStep(kBenchStep);  // its steps are in index (voxel) units: the index ray is unit length
  renderer.setShadowStep(settings.shadowStep);
  const double k = settings.extinctionPerUnit / (kVdbScattering + kVdbAbsorption);
  renderer.setScattering(kVdbScattering * k, kVdbScattering * k, kVdbScattering * k);
  renderer.setAbsorption(kVdbAbsorption * k, kVdbAbsorption * k, kVdbAbsorption * k);
  tbb::task_arena arena(threads);
  const double seconds = bestSeconds([&] {
    const auto start = Clock::now();
    arena.execute([&] { renderer.render(threads > 1); });
    return secondsSince(start);
  });
  std::size_t covered = 0;
  for (int j = 0; j < size; ++j)
    for (int i = 0; i < size; ++i) covered += film.pixel(std::size_t(i), std::size_t(j)).a > 0.0f ? 1 : 0;
  return {seconds, double(covered) / (double(size) * size)};
}

double coverage(const Image& image) {
  std::size_t covered = 0;
  for (int j = 0; j < image.height(); ++j)
    for (int i = 0; i < image.width(); ++i) covered += image.at(i, j).a > 0.0f ? 1 : 0;
  return double(covered) / (double(image.width()) * image.height());
}

void versusVolumeRender(const Scene& scene) {
  const int size = smallConfig() ? kSmallImage : kFullImage;
  const Setup s(scene);
  RenderOptions truthOptions = options(UniformStep{kFullTruthStep}, SamplerKind::Dense, true, 0);
  truthOptions.engine.integrator = Integrator::Reference;
  const RayCaster::Result truth = s.caster.render(s.camera, size, size, truthOptions);
  // VolumeRender takes a non-const grid; a deep copy of the same tree and transform.
  const openvdb::FloatGrid::Ptr grid = s.volume.data().grid->deepCopy();
  const VolumeRenderSettings minimal{
      s.caster.transferFunction().maxExtinction() / std::max(1e-30, double(s.volume.maxValue())),
      kVdbMinimalShadowStep};
  VolumeRenderSettings defaults = minimal;
  defaults.shadowStep = kVdbDefaultShadowStep;

  std::printf("\n== versus openvdb::tools::VolumeRender: %s %dx%d, step %g voxels ==\n", scene.name.c_str(), size, size,
              kBenchStep);
  printTimingNote();
  std::printf(
      "VolumeRender: same grid (deep copy), same camera and domain box, primary step %g voxels, extinction\n"
      "%.3g per data unit (max value as opaque as our TF's max tau), its default cut-off 0.005 (stops at\n"
      "T < 0.04; ours at T < %g). Its optical model (single scattering + shadow rays toward a light) differs\n"
      "from our emission-absorption one, so its image is not compared pixel-wise with ours.\n",
      kBenchStep, minimal.extinctionPerUnit, kDefaultEarlyExit);
  std::printf("%-8s %12s %12s %12s %12s %13s %13s\n", "threads", "ours dense", "ours openvdb", "VR shadow 1e6",
              "VR shadow 3", "VR1e6 / ours", "VR3 / ours");
  for (int threads : {1, 2}) {
    const RayCaster::Result dense =
        bestRender(s, size, options(UniformStep{kBenchStep}, SamplerKind::Dense, true, threads));
    const RayCaster::Result vdb =
        bestRender(s, size, options(UniformStep{kBenchStep}, SamplerKind::OpenVdb, false, threads));
    const VolumeRenderRun vrMinimalRun = volumeRender(s.volume, *grid, s.camera, size, minimal, threads);
    const double vrMinimal = vrMinimalRun.seconds;
    const double vrDefault = volumeRender(s.volume, *grid, s.camera, size, defaults, threads).seconds;
    const double ours = dense.stats.renderSeconds;
    std::printf("%-8d %12.4f %12.4f %12.4f %12.4f %12.2fx %12.2fx   target >= %gx (vs shadow 1e6): %s\n", threads, ours,
                vdb.stats.renderSeconds, vrMinimal, vrDefault, vrMinimal / ours, vrDefault / ours,
                kTargetVsVolumeRender, metOrNot(vrMinimal >= kTargetVsVolumeRender * ours));
    if (threads == 1) {
      std::printf("our error at step %g against our truth (uniform %g): dense +skip %.2f dB, openvdb %.2f dB\n",
                  kBenchStep, kFullTruthStep, paperSnr(truth.image, dense.image), paperSnr(truth.image, vdb.image));
      // A framing check: VolumeRender's lit pixels can only be pixels whose ray meets the box.
      std::printf(
          "framing: our rays meeting the box %.1f%%; VolumeRender pixels with alpha > 0 %.1f%% (ours %.1f%%: "
          "its density cut-off differs from our transfer function's zero)\n",
          100.0 * double(dense.stats.raysHit) / double(dense.stats.rays), 100.0 * vrMinimalRun.coverage,
          100.0 * coverage(dense.image));
      CHECK(vrMinimalRun.coverage > 0.0);
      // The two samplers agree to float rounding, so the errors must too.
      CHECK(std::abs(paperSnr(truth.image, dense.image) - paperSnr(truth.image, vdb.image)) < 0.5);
    }
    std::fflush(stdout);
  }
}

}  // namespace

namespace {

/// The domain box as dense floats (SETUP.md's loops read floats, whatever the renderer stores).
DenseGrid floatCopy(const Volume& volume) {
  return denseCopy(*volume.data().grid, volume.indexMin(), volume.dims(), VoxelStorage::Float32);
}

/// The best samples per second of timingRuns() passes of `pass`, which returns the samples it took.
double bestRateOf(const std::function<std::uint64_t()>& pass) {
  double best = 0.0;
  for (int run = 0; run < timingRuns(); ++run) {
    const auto start = Clock::now();
    const std::uint64_t samples = pass();
    best = std::max(best, double(samples) / secondsSince(start));
  }
  return best;
}

/// The speed of light the fast path is measured against (SETUP.md's "tight scalar loop"): the same
/// rays, dense float copy and uniform step, a 4096-entry (c alpha, alpha) table read at the
/// nearest entry, float compositing with early exit, and nothing else (no statistics, no
/// skipping, no shortened end segments, no tiles or threads). Returns samples per second.
double bareLoopRate(const Setup& s, int size, double step) {
  const DenseGrid g = floatCopy(s.volume);
  const TransferFunction& tf = s.caster.transferFunction();
  constexpr int kEntries = 4096;
  const double lo = tf.points().front().value, hi = tf.points().back().value;
  const double h = hi > lo ? (hi - lo) / (kEntries - 1) : 1.0;
  std::vector<glm::vec4> table(kEntries);
  for (int i = 0; i < kEntries; ++i) {
    const TfSampleD t = tf.evaluateDouble(lo + i * h);
    const double a = -std::expm1(-t.extinction * step);
    table[std::size_t(i)] = glm::vec4(glm::vec3(t.color * a), float(a));
  }
  const float scale = float(1.0 / h), offset = float(lo);
  const std::size_t sy = std::size_t(g.dims.x), sz = sy * std::size_t(g.dims.y);
  const glm::dvec3 boxLo(g.lo), boxHi = glm::dvec3(g.lo + g.dims - 1);
  return bestRateOf([&] {
    std::uint64_t samples = 0;
    float checksum = 0.0f;
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x) {
        const Ray wr = s.camera.ray(x + 0.5, y + 0.5, size, size);
        const glm::dvec3 o = glm::dvec3(s.volume.worldToIndex() * glm::dvec4(wr.origin, 1.0)) - boxLo;
        const glm::dvec3 d = glm::normalize(glm::dmat3(s.volume.worldToIndex()) * wr.direction);
        const auto span = clipRayToBox(o + boxLo, d, boxLo, boxHi);
        if (!span) continue;
        const int n = int((span->second - span->first) / step);
        glm::vec4 acc(0.0f);
        float T = 1.0f;
        for (int k = 0; k < n; ++k) {
          const glm::dvec3 p = glm::clamp(o + d * (span->first + (k + 0.5) * step), glm::dvec3(0.0), boxHi - boxLo);
          const int i = std::min(int(p.x), std::max(g.dims.x - 2, 0)),
                    j = std::min(int(p.y), std::max(g.dims.y - 2, 0)),
                    l = std::min(int(p.z), std::max(g.dims.z - 2, 0));
          const float wx = float(p.x - i), wy = float(p.y - j), wz = float(p.z - l);
          const float* v = g.values.data() + std::size_t(i) + std::size_t(j) * sy + std::size_t(l) * sz;
          const float c00 = v[0] + wx * (v[1] - v[0]), c01 = v[sy] + wx * (v[sy + 1] - v[sy]);
          const float c10 = v[sz] + wx * (v[sz + 1] - v[sz]), c11 = v[sz + sy] + wx * (v[sz + sy + 1] - v[sz + sy]);
          const float c0 = c00 + wy * (c01 - c00), c1 = c10 + wy * (c11 - c10);
          const float u = std::clamp(((c0 + wz * (c1 - c0)) - offset) * scale, 0.0f, float(kEntries - 1));
          const glm::vec4& e = table[std::size_t(u + 0.5f)];
          acc += T * e;
          T *= 1.0f - e.w;
          ++samples;
          if (T < float(kDefaultEarlyExit)) break;
        }
        checksum += acc.w;
      }
    if (!(checksum >= 0.0f)) std::printf("(bare loop checksum %g)\n", double(checksum));  // keeps the loop alive
    return samples;
  });
}

/// The same bare loop over packets of 8 neighbouring rays in lockstep (structure of arrays, lane
/// loops the compiler may vectorise, a lane mask for rays that are done): what ray packets could
/// give on this machine before any SIMD library, at the baseline instruction set. Samples per
/// second counts lanes that did work.
double barePacketLoopRate(const Setup& s, int size, double step) {
  const DenseGrid g = floatCopy(s.volume);
  const TransferFunction& tf = s.caster.transferFunction();
  constexpr int kEntries = 4096, kLanes = 8;
  const double lo = tf.points().front().value, hi = tf.points().back().value;
  const double h = hi > lo ? (hi - lo) / (kEntries - 1) : 1.0;
  std::vector<float> tr(kEntries), tg(kEntries), tb(kEntries), ta(kEntries);
  for (int i = 0; i < kEntries; ++i) {
    const TfSampleD t = tf.evaluateDouble(lo + i * h);
    const double a = -std::expm1(-t.extinction * step);
    tr[std::size_t(i)] = float(t.color.r * a);
    tg[std::size_t(i)] = float(t.color.g * a);
    tb[std::size_t(i)] = float(t.color.b * a);
    ta[std::size_t(i)] = float(a);
  }
  const float scale = float(1.0 / h), offset = float(lo);
  const int sy = g.dims.x, sz = g.dims.x * g.dims.y;
  const glm::ivec3 maxBase = glm::max(g.dims - 2, glm::ivec3(0));
  const glm::dvec3 boxLo(g.lo), boxHi = glm::dvec3(g.lo + g.dims - 1), extent = boxHi - boxLo;
  return bestRateOf([&] {
    std::uint64_t samples = 0;
    float checksum = 0.0f;
    for (int y = 0; y < size; ++y)
      for (int x0 = 0; x0 < size; x0 += kLanes) {
        double ox[kLanes], oy[kLanes], oz[kLanes], dx[kLanes], dy[kLanes], dz[kLanes], t0[kLanes];
        int n[kLanes], longest = 0;
        float T[kLanes], acc[kLanes];
        for (int l = 0; l < kLanes; ++l) {
          n[l] = 0;
          T[l] = 1.0f;
          acc[l] = 0.0f;
          ox[l] = oy[l] = oz[l] = dx[l] = dy[l] = dz[l] = t0[l] = 0.0;
          if (x0 + l >= size) continue;
          const Ray wr = s.camera.ray(x0 + l + 0.5, y + 0.5, size, size);
          const glm::dvec3 o = glm::dvec3(s.volume.worldToIndex() * glm::dvec4(wr.origin, 1.0));
          const glm::dvec3 d = glm::normalize(glm::dmat3(s.volume.worldToIndex()) * wr.direction);
          const auto span = clipRayToBox(o, d, boxLo, boxHi);
          if (!span) continue;
          n[l] = int((span->second - span->first) / step);
          longest = std::max(longest, n[l]);
          ox[l] = o.x - boxLo.x, oy[l] = o.y - boxLo.y, oz[l] = o.z - boxLo.z;
          dx[l] = d.x, dy[l] = d.y, dz[l] = d.z, t0[l] = span->first;
        }
        for (int k = 0; k < longest; ++k) {
          float value[kLanes];
          for (int l = 0; l < kLanes; ++l) {
            const double t = t0[l] + (k + 0.5) * step;
            const double px = std::clamp(ox[l] + dx[l] * t, 0.0, extent.x);
            const double py = std::clamp(oy[l] + dy[l] * t, 0.0, extent.y);
            const double pz = std::clamp(oz[l] + dz[l] * t, 0.0, extent.z);
            const int i = std::min(int(px), maxBase.x), j = std::min(int(py), maxBase.y),
                      m = std::min(int(pz), maxBase.z);
            const float wx = float(px - i), wy = float(py - j), wz = float(pz - m);
            const float* v = g.values.data() + (i + j * sy + m * sz);
            const float c00 = v[0] + wx * (v[1] - v[0]), c01 = v[sy] + wx * (v[sy + 1] - v[sy]);
            const float c10 = v[sz] + wx * (v[sz + 1] - v[sz]), c11 = v[sz + sy] + wx * (v[sz + sy + 1] - v[sz + sy]);
            const float c0 = c00 + wy * (c01 - c00), c1 = c10 + wy * (c11 - c10);
            value[l] = c0 + wz * (c1 - c0);
          }
          int live = 0;
          for (int l = 0; l < kLanes; ++l) {
            const bool on = k < n[l] && !(T[l] < float(kDefaultEarlyExit));
            const int e = int(std::clamp((value[l] - offset) * scale, 0.0f, float(kEntries - 1)) + 0.5f);
            const float a = on ? ta[std::size_t(e)] : 0.0f;
            acc[l] +=
                T[l] * (tr[std::size_t(e)] + tg[std::size_t(e)] + tb[std::size_t(e)]) * (on ? 1.0f : 0.0f) + T[l] * a;
            T[l] *= 1.0f - a;
            live += on;
          }
          samples += std::uint64_t(live);
          if (live == 0) break;
        }
        for (int l = 0; l < kLanes; ++l) checksum += acc[l];
      }
    if (!(checksum >= 0.0f)) std::printf("(packet loop checksum %g)\n", double(checksum));
    return samples;
  });
}

}  // namespace

TEST_CASE("throughput is measured in samples per second per core for each policy, integrator and sampler", "[bench]") {
  const bool small = smallConfig();
  const int size = small ? kSmallImage : kFullImage;
  std::vector<Scene> scenes{hipipScene()};
  if (!small) scenes = {toothScene(), hipipScene(), cloudScene(), marschnerLobbScene(kMarschnerLobbSize)};
  std::printf("\n== throughput: %dx%d, threads 1 (issue 14) ==\n", size, size);
  printTimingNote();
  std::printf(
      "M/s = samples taken per second; effective = (taken + skipped) per second; fast vs ref = paper SNR of\n"
      "the fast image against the reference integrator's image of the same policy\n");
  std::printf("%-18s %-22s %-12s %-6s %11s %11s %8s %8s %9s %11s\n", "data", "policy", "integrator", "skip", "samples",
              "skipped", "seconds", "M/s", "effective", "fast vs ref");
  for (const Scene& scene : scenes) {
    const Setup s(scene);
    s.caster.analysis().denseVolume();  // build derived data outside the timed runs
    s.caster.analysis().macroCells();
    struct Row {
      std::string policy;
      StepPolicy step;
    };
    const std::vector<Row> policies{
        {"uniform 0.5", UniformStep{kBenchStep}},
        {"global q2", GlobalNyquistStep{2.0}},
        {"kraus q2", KrausStep{2.0}},
        {"adaptive q2 W4", AdaptiveStep{2.0, kAdaptiveWindow}},
        {"paper's rule q2 W4", AdaptiveStep{2.0, kAdaptiveWindow, kDefaultMinStepVoxels, AdaptiveBound::Paper}}};
    double uniformFastNsPerSample = 0.0, uniformScalarNsPerSample = 0.0, uniformSkipNsPerSample = 0.0,
           uniformFastRate = 0.0, uniformScalarRate = 0.0, uniformRefRate = 0.0, skipRatio = 0.0, skippedFraction = 0.0,
           packetOccupancy = 0.0;
    std::string simd = "off";
    for (const Row& p : policies) {
      // The reference, the fast path's scalar loop (--simd off) and the fast path as it runs by
      // default (ray packets of the widest kernel this CPU runs, for the uniform lattices).
      RayCaster::Result ref[2], scalar[2], fast[2];
      for (int skip = 0; skip < 2; ++skip) {
        RenderOptions o = options(p.step, SamplerKind::Dense, skip == 1, 1);
        o.engine.integrator = Integrator::Reference;
        ref[skip] = bestRender(s, size, o);
        o.engine.integrator = Integrator::Fast;
        o.engine.simd = "off";
        scalar[skip] = bestRender(s, size, o);
        o.engine.simd = "auto";
        fast[skip] = bestRender(s, size, o);
        CHECK(sameImage(scalar[skip].image, fast[skip].image));  // packets change nothing but the time
        CHECK(scalar[skip].stats.samples == fast[skip].stats.samples);
        // Bit for bit with and without skipping on the uniform lattices, on both integrators.
        if (skip == 1 && !std::holds_alternative<AdaptiveStep>(p.step)) {
          CHECK(sameImage(ref[0].image, ref[1].image));
          CHECK(sameImage(fast[0].image, fast[1].image));
        }
      }
      for (int skip = 0; skip < 2; ++skip)
        for (const RayCaster::Result* r : {&ref[skip], &scalar[skip], &fast[skip]}) {
          if (r == &fast[skip] && r->stats.simd == "off") continue;  // no packets: the scalar row says it
          const double t = r->stats.renderSeconds;
          const bool isFast = r != &ref[skip];
          char snr[32] = "";
          if (isFast) std::snprintf(snr, sizeof snr, "%.2f dB", paperSnr(ref[skip].image, r->image));
          const std::string integrator = isFast ? "fast/" + r->stats.simd : r->stats.integrator;
          std::printf("%-18s %-22s %-12s %-6s %11llu %11llu %8.4f %8.2f %9.2f %11s\n", scene.name.c_str(),
                      p.policy.c_str(), integrator.c_str(), skip ? "yes" : "no", (unsigned long long)r->stats.samples,
                      (unsigned long long)r->stats.samplesSkipped, t, double(r->stats.samples) / t / kMega,
                      double(r->stats.samples + r->stats.samplesSkipped) / t / kMega, snr);
        }
      if (std::holds_alternative<UniformStep>(p.step)) {
        uniformFastNsPerSample = fast[0].stats.renderSeconds / double(fast[0].stats.samples);
        uniformScalarNsPerSample = scalar[0].stats.renderSeconds / double(scalar[0].stats.samples);
        uniformSkipNsPerSample = fast[1].stats.renderSeconds / double(fast[1].stats.samples);
        uniformFastRate = fast[0].stats.samplesPerSecond();
        uniformScalarRate = scalar[0].stats.samplesPerSecond();
        simd = fast[0].stats.simd;
        if (fast[0].stats.packetLaneSteps > 0)
          packetOccupancy = double(fast[0].stats.samples) / double(fast[0].stats.packetLaneSteps);
        uniformRefRate = ref[0].stats.samplesPerSecond();
        const auto& k = fast[1].stats;
        skipRatio = double(k.samples + k.samplesSkipped) / double(k.samples);  // effective / taken
        skippedFraction = double(k.samplesSkipped) / double(k.samples + k.samplesSkipped);
        CHECK(fast[0].stats.integrator == "fast");
        CHECK(fast[1].stats.samplesSkipped > 0);
      }
      if (std::holds_alternative<AdaptiveStep>(p.step)) {
        const double ns = fast[0].stats.renderSeconds / double(fast[0].stats.samples);
        const double refNs = ref[0].stats.renderSeconds / double(ref[0].stats.samples);
        std::printf(
            "%-18s per-sample cost of adaptive relative to uniform 0.5 (no skipping): fast %.2fx uniform's "
            "default (%s; target <= %.2fx: %s), %.2fx uniform's scalar loop; reference %.2fx\n",
            scene.name.c_str(), ns / uniformFastNsPerSample, simd.c_str(), kTargetAdaptiveCost,
            metOrNot(ns <= kTargetAdaptiveCost * uniformFastNsPerSample), ns / uniformScalarNsPerSample,
            refNs * uniformRefRate);
        // Adaptive steps skip nothing but spend their samples where the data changes; uniform's
        // samples without skipping are half in empty space, which costs less per sample (cached
        // voxels, entry 0). Its taken samples with skipping are the like-for-like comparison.
        std::printf(
            "%-18s per-sample cost of adaptive relative to uniform 0.5's taken samples with skipping: "
            "%.2fx (%s)\n",
            scene.name.c_str(), ns / uniformSkipNsPerSample, simd.c_str());
      }
    }
    {
      // Gradient shading (issue 16): six more trilinear samples where tau > 0.
      RenderOptions o = options(UniformStep{kBenchStep}, SamplerKind::Dense, false, 1);
      o.shading.enabled = true;
      const RayCaster::Result shadedFast = bestRender(s, size, o);
      o.engine.integrator = Integrator::Reference;
      const RayCaster::Result shadedRef = bestRender(s, size, o);
      CHECK(shadedFast.stats.shaded);
      std::printf(
          "%-18s shading, uniform 0.5 without skipping: fast %.2f M/s (%.2fx the unshaded per-sample cost), "
          "reference %.2f M/s (%.2fx); shaded fast vs reference %.2f dB\n",
          scene.name.c_str(), shadedFast.stats.samplesPerSecond() / kMega,
          uniformFastRate / shadedFast.stats.samplesPerSecond(), shadedRef.stats.samplesPerSecond() / kMega,
          uniformRefRate / shadedRef.stats.samplesPerSecond(), paperSnr(shadedRef.image, shadedFast.image));
    }
    std::printf("%-18s fast / reference, uniform 0.5 without skipping: %.2fx (%.1f against %.1f M/s)\n",
                scene.name.c_str(), uniformFastRate / uniformRefRate, uniformFastRate / kMega, uniformRefRate / kMega);
    std::printf(
        "%-18s ray packets (%s) / scalar loop, uniform 0.5 without skipping: %.2fx (%.1f against %.1f M/s); "
        "%.3f samples per lane-step (a lane-step is one lane of one lockstep iteration; each ray's first and "
        "last segments are scalar, so ~1 means no lane idled)\n",
        scene.name.c_str(), simd.c_str(), uniformFastRate / uniformScalarRate, uniformFastRate / kMega,
        uniformScalarRate / kMega, packetOccupancy);
    for (const std::string& kernel : simdKernels()) {
      RenderOptions o = options(UniformStep{kBenchStep}, SamplerKind::Dense, false, 1);
      o.engine.simd = kernel;
      const RayCaster::Result r = bestRender(s, size, o);
      std::printf(
          "%-18s   kernel %-6s (%2d rays a packet), uniform 0.5 without skipping: %.1f M/s = %.2fx the scalar "
          "loop\n",
          scene.name.c_str(), kernel.c_str(),
          kernel == "avx512" ? 16
          : kernel == "avx2" ? 8
                             : 4,
          r.stats.samplesPerSecond() / kMega, r.stats.samplesPerSecond() / uniformScalarRate);
    }
    const double bare = bareLoopRate(s, size, kBenchStep);
    std::printf(
        "%-18s bare scalar loop (same rays and step, nearest entry, no statistics or skipping): %.1f M/s; the "
        "fast path runs at %.0f%% of it\n",
        scene.name.c_str(), bare / kMega, 100.0 * uniformFastRate / bare);
    const double packets = barePacketLoopRate(s, size, kBenchStep);
    std::printf(
        "%-18s the bare loop over 8-ray packets in lockstep (baseline instruction set): %.1f M/s = %.2fx the "
        "bare scalar loop\n",
        scene.name.c_str(), packets / kMega, packets / bare);
    std::printf("%-18s skipping on the fast path: effective / taken %.2fx with %.0f%% of the lattice skipped\n",
                scene.name.c_str(), skipRatio, 100.0 * skippedFraction);
    if (scene.name == "tooth")
      std::printf(
          "target: >= %.0f M samples/s per core, tooth uniform 0.5 without skipping: %.1f M/s: %s\n"
          "target: effective >= %.1fx taken where about half is skipped: %.2fx: %s\n",
          kTargetSamplesPerCore / kMega, uniformFastRate / kMega, metOrNot(uniformFastRate >= kTargetSamplesPerCore),
          kTargetSkipEffective, skipRatio, metOrNot(skipRatio >= kTargetSkipEffective));
    // The tree sampler (reference integrator only) as before.
    const RayCaster::Result vdb = bestRender(s, size, options(UniformStep{kBenchStep}, SamplerKind::OpenVdb, false, 1));
    std::printf("%-18s %-22s %-12s %-6s %11llu %11s %8.4f %8.2f   (OpenVDB tree sampler)\n", scene.name.c_str(),
                "uniform 0.5", vdb.stats.integrator.c_str(), "no", (unsigned long long)vdb.stats.samples, "",
                vdb.stats.renderSeconds, vdb.stats.samplesPerSecond() / kMega);
    std::fflush(stdout);
  }
}

namespace {

/// A precomputed gradient volume: central differences at the voxels, interleaved (x, y, z) per
/// voxel, sampled trilinearly (issue 16's alternative to differencing the trilinear field).
struct GradientVolume {
  glm::ivec3 dims{1};
  std::vector<glm::vec3> g;

  explicit GradientVolume(const DenseGrid& d) : dims(d.dims), g(std::size_t(d.dims.x) * d.dims.y * d.dims.z) {
    const auto at = [&](int i, int j, int k) {
      return d.at(std::clamp(i, 0, dims.x - 1), std::clamp(j, 0, dims.y - 1), std::clamp(k, 0, dims.z - 1));
    };
    for (int k = 0; k < dims.z; ++k)
      for (int j = 0; j < dims.y; ++j)
        for (int i = 0; i < dims.x; ++i)
          g[(std::size_t(k) * dims.y + j) * dims.x + i] =
              0.5f * glm::vec3(at(i + 1, j, k) - at(i - 1, j, k), at(i, j + 1, k) - at(i, j - 1, k),
                               at(i, j, k + 1) - at(i, j, k - 1));
  }
  glm::vec3 value(const glm::dvec3& p) const {
    int i0[3];
    float w[3];
    for (int a = 0; a < 3; ++a) {
      const double x = std::clamp(p[a], 0.0, double(dims[a] - 1));
      int i = std::min(int(x), std::max(dims[a] - 2, 0));
      i0[a] = i;
      w[a] = float(x - i);
    }
    const auto c = [&](int dx, int dy, int dz) {
      return g[(std::size_t(i0[2] + dz) * dims.y + std::size_t(i0[1] + dy)) * dims.x + std::size_t(i0[0] + dx)];
    };
    const glm::vec3 x00 = glm::mix(c(0, 0, 0), c(1, 0, 0), w[0]), x10 = glm::mix(c(0, 1, 0), c(1, 1, 0), w[0]);
    const glm::vec3 x01 = glm::mix(c(0, 0, 1), c(1, 0, 1), w[0]), x11 = glm::mix(c(0, 1, 1), c(1, 1, 1), w[0]);
    return glm::mix(glm::mix(x00, x10, w[1]), glm::mix(x01, x11, w[1]), w[2]);
  }
};

}  // namespace

TEST_CASE("the shading gradient: central differences of the trilinear field against a precomputed volume", "[bench]") {
  // What a shaded sample pays for its normal: six trilinear samples (the renderer's choice) or one
  // trilinear sample of a precomputed three-channel gradient volume (12 bytes per voxel more).
  const Scene scene = smallConfig() ? hipipScene() : toothScene();
  const Volume volume = scene.volume();
  const DenseGrid dense = denseCopy(volume);
  const DenseSampler sampler(dense);
  const auto buildStart = Clock::now();
  const GradientVolume precomputed(dense);
  const double buildSeconds = secondsSince(buildStart);
  // Points along parallel rays through the box, every half voxel (coherent, as a march reads).
  std::vector<glm::dvec3> points;
  const glm::dvec3 hi = glm::dvec3(dense.dims - 1), dir = glm::normalize(glm::dvec3(0.8, 0.5, 0.33));
  for (int v = 0; v < dense.dims.z; v += 2)
    for (int u = 0; u < dense.dims.y; u += 2)
      for (double t = 0.0;; t += 0.5) {
        const glm::dvec3 p = glm::dvec3(0.3, u + 0.4, v + 0.7) + t * dir;
        if (p.x > hi.x || p.y > hi.y || p.z > hi.z) break;
        points.push_back(p);
      }
  REQUIRE(points.size() > 10000);
  // The renderer's rule (src/render/shading/shade.h): half a voxel either side, one-sided at the border.
  const auto centralAt = [&](const glm::dvec3& p) {
    glm::dvec3 g;
    for (int a = 0; a < 3; ++a) {
      glm::dvec3 lo = p, up = p;
      lo[a] = std::max(p[a] - 0.5, 0.0);
      up[a] = std::min(p[a] + 0.5, hi[a]);
      g[a] = (double(sampler.value(up)) - double(sampler.value(lo))) / (up[a] - lo[a]);
    }
    return g;
  };
  glm::dvec3 sink(0.0);
  const auto timed = [](const std::function<void()>& f) {
    return bestSeconds([&] {
      const auto start = Clock::now();
      f();
      return secondsSince(start);
    });
  };
  const double central = timed([&] {
    for (const glm::dvec3& p : points) sink += centralAt(p);
  });
  const double table = timed([&] {
    for (const glm::dvec3& p : points) sink += glm::dvec3(precomputed.value(p));
  });
  // How far apart the two normals are where the gradient gives one (|g| above 1% of the range).
  double sumAngle = 0.0, maxAngle = 0.0;
  std::size_t compared = 0;
  const double threshold = 0.01 * (double(volume.maxValue()) - double(volume.minValue()));
  for (const glm::dvec3& p : points) {
    const glm::dvec3 g = centralAt(p), q(precomputed.value(p));
    if (glm::length(g) < 2.0 * threshold || glm::length(q) < 2.0 * threshold) continue;
    const double angle = std::acos(std::clamp(glm::dot(glm::normalize(g), glm::normalize(q)), -1.0, 1.0));
    sumAngle += angle;
    maxAngle = std::max(maxAngle, angle);
    ++compared;
  }
  const double n = double(points.size());
  std::printf("\n== shading gradient (issue 16): %s, %zu points along rays, 1 thread ==\n", scene.name.c_str(),
              points.size());
  std::printf(
      "central differences of the trilinear field (6 samples): %.1f M gradients/s\n"
      "precomputed gradient volume, one trilinear vec3 sample:  %.1f M gradients/s (%.2fx), built in %.3f s, "
      "%.1f MB (%.1fx the dense copy)\n"
      "normals where |g| >= 2 t: mean %.2f deg apart, largest %.1f deg (%zu points)%s\n",
      n / central / kMega, n / table / kMega, central / table, buildSeconds,
      double(precomputed.g.size() * sizeof(glm::vec3)) / 1e6,
      double(precomputed.g.size() * sizeof(glm::vec3)) / double(dense.memoryBytes()),
      compared ? sumAngle / compared * 180.0 / M_PI : 0.0, maxAngle * 180.0 / M_PI, compared,
      sink.x == 12345.678 ? " " : "");
  CHECK(compared > 0);
}

TEST_CASE("time to reach a target SNR is compared for uniform and adaptive steps with and without skipping",
          "[bench]") {
  timeToSnr(hipipScene());
  if (!smallConfig()) timeToSnr(toothScene());
}

TEST_CASE("parallel efficiency is measured at 1 and 2 threads and all cores with identical images", "[bench]") {
  const bool small = smallConfig();
  const int size = small ? kSmallImage : kFullImage;
  const Setup s(small ? hipipScene() : toothScene());
  std::vector<int> threadCounts{1, 2};
  const int hardware = int(std::thread::hardware_concurrency());
  if (hardware > 2) threadCounts.push_back(hardware);
  std::printf("\n== parallel efficiency: %s %dx%d, uniform %g, dense +skip (%d hardware threads) ==\n",
              s.scene.name.c_str(), size, size, kBenchStep, hardware);
  printTimingNote();
  std::printf("%-8s %10s %9s %11s\n", "threads", "seconds", "speedup", "efficiency");
  std::optional<RayCaster::Result> one;
  for (int threads : threadCounts) {
    RayCaster::Result r = bestRender(s, size, options(UniformStep{kBenchStep}, SamplerKind::Dense, true, threads));
    if (!one) one = r;
    const double speedup = one->stats.renderSeconds / r.stats.renderSeconds;
    std::printf("%-8d %10.4f %8.2fx %10.1f%%", threads, r.stats.renderSeconds, speedup, 100.0 * speedup / threads);
    if (threads == 2)
      std::printf("   target >= %.0f%%: %s", 100.0 * kTargetEfficiency,
                  metOrNot(speedup / threads >= kTargetEfficiency));
    std::printf("\n");
    // Tiles are independent and jitter is seeded per pixel: the thread count cannot change a pixel.
    CHECK(sameImage(one->image, r.image));
    CHECK(r.stats.samples == one->stats.samples);
  }
  if (hardware <= 2)
    std::printf(
        "(this machine has %d hardware threads, and other jobs share them: 2-thread numbers are a lower bound)\n",
        hardware);
  std::fflush(stdout);
}

TEST_CASE("setup cost and transfer function change cost are measured for a 256 cubed volume", "[bench]") {
  const int n = smallConfig() ? kSmallMarschnerLobbSize : kMarschnerLobbSize;
  const Scene scene = marschnerLobbScene(n);
  const Volume volume = scene.volume();
  const TransferFunction tf = TransferFunction::load(resolveTransferFunction(scene.preset));
  const int filterWindow = adaptiveFilterWindow(kAdaptiveWindow);
  std::printf("\n== setup cost: Marschner-Lobb %d^3 (all threads; each structure built once, on a fresh caster) ==\n",
              n);
  printTimingNote();
  struct Step {
    const char* name;
    std::function<void(const RayCaster&)> build;
  };
  // In dependency order, so each time is that structure alone (its inputs are already built).
  const std::vector<Step> steps{
      {"denseVolume()", [](const RayCaster& c) { c.analysis().denseVolume(); }},
      {"macroCells()", [](const RayCaster& c) { c.analysis().macroCells(); }},
      {"tfBandwidth()", [](const RayCaster& c) { c.analysis().tfBandwidth(); }},
      {"gradientCells()", [](const RayCaster& c) { c.analysis().gradientCells(); }},
      {"maxGradient()", [](const RayCaster& c) { c.analysis().maxGradient(); }},
      {"dataBandwidth() (v_f)", [](const RayCaster& c) { c.analysis().dataBandwidth(); }},
      {"gradientMagnitude()", [](const RayCaster& c) { c.analysis().gradientMagnitude(); }},
      {"filteredGradient(W=4 -> 5)",
       [filterWindow](const RayCaster& c) { c.analysis().filteredGradient(filterWindow); }},
      {"denseFilteredGradient()",
       [filterWindow](const RayCaster& c) { c.analysis().denseFilteredGradient(filterWindow); }},
  };
  std::vector<double> best(steps.size(), std::numeric_limits<double>::infinity());
  for (int run = 0; run < timingRuns(); ++run) {
    const RayCaster caster(volume, tf);
    for (std::size_t i = 0; i < steps.size(); ++i) {
      const auto start = Clock::now();
      steps[i].build(caster);
      best[i] = std::min(best[i], secondsSince(start));
    }
  }
  double total = 0.0, uniformTotal = 0.0, fastAdaptiveTotal = 0.0;
  std::printf("%-30s %10s\n", "structure", "seconds");
  for (std::size_t i = 0; i < steps.size(); ++i) {
    std::printf("%-30s %10.4f\n", steps[i].name, best[i]);
    const std::string name = steps[i].name;
    // The paper's bound on the reference march reads the max filter over the gradient grid (and
    // max|f'| from the per-cell maxima); the composite bound (the default, both integrators) reads
    // the per-cell maxima, built from the dense copy, and v_f instead.
    const bool gradientGrid =
        name == "gradientMagnitude()" || name == "filteredGradient(W=4 -> 5)" || name == "denseFilteredGradient()";
    if (name != "dataBandwidth() (v_f)") total += best[i];
    if (name == "denseVolume()" || name == "macroCells()") uniformTotal += best[i];
    if (!gradientGrid) fastAdaptiveTotal += best[i];
  }
  std::printf("%-30s %10.4f   (uniform + skipping needs only denseVolume + macroCells: %.4f s)\n",
              "total (paper's bound, reference + skipping)", total, uniformTotal);
  std::printf(
      "%-30s %10.4f   (the default: no gradient grid; dense copy, macro-cells, v_g, per-cell gradient maxima, max|f'|, "
      "v_f)\n",
      "total (composite bound + skipping)", fastAdaptiveTotal);
  std::printf("target: setup under %.1f s: paper's bound %s, composite bound %s\n", kTargetSetupSeconds,
              metOrNot(total < kTargetSetupSeconds), metOrNot(fastAdaptiveTotal < kTargetSetupSeconds));

  // What the renderer does itself on a first render, as a cross-check of the sum above.
  {
    const RayCaster caster(volume, tf);
    RenderOptions o = options(AdaptiveStep{kDefaultOversampling, kAdaptiveWindow}, SamplerKind::Dense, true, 0);
    const auto r = caster.render(cameraFor(volume, scene), 16, 16, o);
    std::printf("first adaptive +skip render on a fresh caster: setupSeconds %.4f\n", r.stats.setupSeconds);
  }

  // A transfer-function change: only the macro-cell classification and v_g depend on it.
  const TransferFunction spike({{0.45, {0, 0, 0}, 0.0}, {0.5, {1, 0.8, 0.6}, 2.0}, {0.55, {0, 0, 0}, 0.0}}, {0.0, 1.0},
                               "narrow spike");
  const RayCaster caster(volume, tf);
  const auto cells = caster.analysis().macroCells();
  std::size_t emptyCells = 0;
  const double classify = bestSeconds([&] {
    const auto start = Clock::now();
    const std::vector<std::uint8_t> empty = cells->classify(spike);
    const double t = secondsSince(start);
    emptyCells = std::size_t(std::count(empty.begin(), empty.end(), std::uint8_t(1)));
    return t;
  });
  double vg = 0.0;
  const double bandwidth = bestSeconds([&] {
    const auto start = Clock::now();
    vg = transferFunctionBandwidth(spike);
    return secondsSince(start);
  });
  const glm::ivec3 c = cells->cells();
  std::printf("\ntransfer-function change (to a narrow spike at 0.5):\n");
  std::printf("%-42s %10.4f   (%d x %d x %d cells, %zu empty)\n", "MacroCells::classify(newTf)", classify, c.x, c.y,
              c.z, emptyCells);
  std::printf("%-42s %10.4f   (v_g = %.4g, needed by Nyquist policies)\n", "transferFunctionBandwidth(newTf)",
              bandwidth, vg);
  std::printf("%-42s %10.4f   target under %.0f ms: %s\n", "total", classify + bandwidth, 1e3 * kTargetTfChangeSeconds,
              metOrNot(classify + bandwidth < kTargetTfChangeSeconds));
  // Through the public API a new transfer function means a new RayCaster, whose cache starts empty:
  // everything above is rebuilt, including the transfer-function-independent structures.
  {
    const auto start = Clock::now();
    const RayCaster changed(volume, spike);
    RenderOptions o = options(UniformStep{kBenchStep}, SamplerKind::Dense, true, 0);
    const auto r = changed.render(cameraFor(volume, scene), 16, 16, o);
    std::printf("%-42s %10.4f   (setupSeconds %.4f: a new RayCaster rebuilds the dense copy and macro-cells)\n",
                "new RayCaster(volume, newTf) + first render", secondsSince(start), r.stats.setupSeconds);
  }
  std::fflush(stdout);
  CHECK(vg > 0.0);
  CHECK(emptyCells > 0);
}

TEST_CASE("memory of the derived structures is reported relative to the volume", "[bench]") {
  const bool small = smallConfig();
  std::vector<Scene> scenes{marschnerLobbScene(kSmallMarschnerLobbSize)};
  if (!small) scenes = {marschnerLobbScene(kMarschnerLobbSize), toothScene(), hipipScene(), cloudScene()};
  const int filterWindow = adaptiveFilterWindow(kAdaptiveWindow);
  std::printf("\n== memory of derived structures (MiB, and as a fraction of the volume's grid) ==\n");
  std::printf("%-20s %9s | %15s %15s | %15s %15s %15s | %15s %15s %15s\n", "data", "volume", "dense copy",
              "macro-cells", "gradient", "filtered W=4", "dense filtered", "uniform+skip", "adaptive+skip",
              "fast adaptive");
  for (const Scene& scene : scenes) {
    const Setup s(scene);
    const double volumeBytes = double(s.volume.memoryBytes());
    const double dense = double(s.caster.analysis().denseVolume()->memoryBytes());
    const double cells = double(s.caster.analysis().macroCells()->memoryBytes());
    const double gradient = double(s.caster.analysis().gradientMagnitude()->memUsage());
    const double filtered = double(s.caster.analysis().filteredGradient(filterWindow)->memUsage());
    const double denseFiltered = double(s.caster.analysis().denseFilteredGradient(filterWindow)->memoryBytes());
    // What each default render keeps: the dense sampler and macro-cells; adaptive adds the
    // gradient, its filtered grid and the dense copy of the latter (all cached in the caster).
    const double uniformTotal = dense + cells, adaptiveTotal = uniformTotal + gradient + filtered + denseFiltered;
    // The fast adaptive march keeps the gradient grid (max|f'|) and its per-cell ranges instead.
    const double fastAdaptiveTotal =
        uniformTotal + gradient + double(s.caster.analysis().gradientCells()->memoryBytes());
    std::printf("%-20s %9.2f |", scene.name.c_str(), volumeBytes / kMiB);
    for (double b : {dense, cells, gradient, filtered, denseFiltered, uniformTotal, adaptiveTotal, fastAdaptiveTotal})
      std::printf(" %8.2f (%4.2f)", b / kMiB, b / volumeBytes);
    std::printf("\n");
    CHECK(dense >= 4.0 * double(s.volume.dims().x) * s.volume.dims().y * s.volume.dims().z);
  }
  std::printf("target: derived structures under %.1f of the volume's memory (see the fractions above)\n",
              kTargetMemoryFraction);
  std::fflush(stdout);
}

TEST_CASE("our renderer runs side by side with OpenVDB VolumeRender at equal step and image size", "[bench]") {
  if (smallConfig()) {
    versusVolumeRender(hipipScene());
    return;
  }
  versusVolumeRender(toothScene());
  versusVolumeRender(cloudScene());
}

namespace {

/// A CT-like 8-bit volume of n^3 voxels: a smooth ellipsoidal body (about 90) with noise (+-6
/// inside it), and two thin high-contrast shells (about 240 at radii 0.5 and 0.3 of the box),
/// rounded to integers in [0, 255], so the renderer holds it as uint8.
Volume syntheticCt(int n) {
  std::vector<float> values(std::size_t(n) * std::size_t(n) * std::size_t(n));
  const glm::ivec3 dims(n);
  tbb::parallel_for(0, n, [&](int k) {
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i)
        values[(std::size_t(k) * std::size_t(n) + std::size_t(j)) * std::size_t(n) + std::size_t(i)] =
            float(test::syntheticCtValue(i, j, k, dims));
  });
  return makeDenseVolume({n, n, n}, values, "synthetic_ct_" + std::to_string(n));
}

/// The synthetic CT's transfer function: soft tissue faint, the shells opaque.
TransferFunction syntheticCtTransferFunction() {
  return TransferFunction({{0.0, {0.0f, 0.0f, 0.0f}, 0.0},
                           {60.0, {0.9f, 0.6f, 0.5f}, 0.0},
                           {95.0, {0.9f, 0.6f, 0.5f}, 0.004},
                           {160.0, {1.0f, 1.0f, 0.9f}, 0.0},
                           {200.0, {1.0f, 1.0f, 0.9f}, 0.3},
                           {255.0, {1.0f, 1.0f, 1.0f}, 0.6}},
                          {0.0, 255.0}, "synthetic ct");
}

}  // namespace

TEST_CASE("a 1024 cubed 8-bit CT-like volume renders with every policy from its native-precision copy", "[bench]") {
  // Issue 14: "A synthetic 1024^3 uint8 volume must render with every policy on this 24 GB
  // machine"; derived structures <= 0.5x a float copy, setup <= 3 s on 2 threads.
  const char* env = std::getenv("NYQVOL_BENCH_LARGE");
  const int n = env ? std::atoi(env) : smallConfig() ? 160 : 1024;
  const int size = smallConfig() ? 128 : 512;
  constexpr int kThreads = 2;
  const auto buildStart = Clock::now();
  const Volume volume = syntheticCt(n);
  const double buildSeconds = secondsSince(buildStart);
  const TransferFunction tf = syntheticCtTransferFunction();
  const RayCaster caster(volume, tf);
  const double voxels = double(n) * n * n, floatCopy = voxels * sizeof(float);
  std::printf("\n== large volume: synthetic CT %d^3 uint8 (%.0f M voxels; built in %.1f s; OpenVDB grid %.2f GiB) ==\n",
              n, voxels / kMega, buildSeconds, double(volume.memoryBytes()) / (kMiB * 1024.0));
  std::printf("setup on %d threads, each structure once on this caster:\n", kThreads);
  tbb::task_arena arena(kThreads);
  double setup = 0.0;
  const auto timed = [&](const char* name, const std::function<void()>& f) {
    const auto start = Clock::now();
    arena.execute(f);
    const double t = secondsSince(start);
    setup += t;
    std::printf("  %-34s %8.3f s\n", name, t);
  };
  timed("denseStorage() (the scan)", [&] { caster.analysis().denseStorage(); });
  timed("denseVolume()", [&] { caster.analysis().denseVolume(); });
  timed("macroCells()", [&] { caster.analysis().macroCells(); });
  timed("gradientCells() (from the dense copy)", [&] { caster.analysis().gradientCells(); });
  timed("dataBandwidth() (v_f)", [&] { caster.analysis().dataBandwidth(); });
  timed("tfBandwidth() (v_g)", [&] { caster.analysis().tfBandwidth(); });
  const double derived =
      double(caster.analysis().denseVolume()->memoryBytes() + caster.analysis().macroCells()->memoryBytes() +
             caster.analysis().gradientCells()->memoryBytes());
  std::printf("storage %s; derived structures %.2f GiB = %.3fx a float copy (%.2f GiB): target <= %.1fx %s\n",
              std::string(toString(caster.analysis().denseStorage())).c_str(), derived / (kMiB * 1024.0),
              derived / floatCopy, floatCopy / (kMiB * 1024.0), kTargetMemoryFraction,
              metOrNot(derived / floatCopy <= kTargetMemoryFraction));
  std::printf("setup total %.2f s: target <= 3 s on %d threads %s\n", setup, kThreads, metOrNot(setup <= 3.0));

  const Camera camera = Camera::orbit(volume, 30.0, 20.0, 1.0);
  std::printf("%-30s %12s %12s %9s %9s %-10s\n", "policy (+skip, fast)", "samples", "skipped", "seconds", "M/s",
              "sampler");
  for (const StepPolicy& policy :
       std::vector<StepPolicy>{UniformStep{1.0}, GlobalNyquistStep{1.0}, KrausStep{1.0}, AdaptiveStep{},
                               AdaptiveStep{2.0, 4, kDefaultMinStepVoxels, AdaptiveBound::Paper}}) {
    RenderOptions o;
    o.step = policy;
    o.execution.threads = kThreads;
    const auto r = caster.render(camera, size, size, o);
    std::printf("%-30s %12llu %12llu %9.3f %9.1f %-10s\n", stepPolicyName(policy).c_str(),
                (unsigned long long)r.stats.samples, (unsigned long long)r.stats.samplesSkipped, r.stats.renderSeconds,
                double(r.stats.samples) / r.stats.renderSeconds / kMega, r.stats.sampler.c_str());
    CHECK(r.stats.sampler == "dense");
    CHECK(r.stats.integrator == "fast");
    CHECK(r.stats.samples > 0);
  }
  std::fflush(stdout);
  CHECK(caster.analysis().denseStorage() == VoxelStorage::UInt8);
}

namespace {

/// `copies` copies of a synthetic CT of n^3 as floats (each value + 1/4, so the storage is float),
/// `gap` voxels apart along the diagonal, in one sparse grid.
Volume sparseCopies(int n, int copies, int gap) {
  const Volume ct = syntheticCt(n);
  auto grid = openvdb::FloatGrid::create(0.0f);
  auto out = grid->getAccessor();
  auto in = ct.data().grid->getConstAccessor();
  for (int c = 0; c < copies; ++c)
    for (int k = 0; k < n; ++k)
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
          const float v = in.getValue(openvdb::Coord(i, j, k));
          if (v != 0.0f) out.setValue(openvdb::Coord(i + c * gap, j + c * gap, k + c * gap), v + 0.25f);
        }
  return volumeFromGrid(grid, "sparse_ct_" + std::to_string(copies) + "x" + std::to_string(n));
}

}  // namespace

TEST_CASE(
    "volumes past the dense limit render from the chunked copy: per-sample cost against the dense copy and the tree",
    "[bench]") {
  // Issue 14, item 4: no box limit on the fast path, skipping and adaptive sampling. Part 1: the
  // same rays through the scalar uniform loop over the dense copy and over chunked copies of one
  // volume that fits both (images bit for bit equal); part 2: a sparse volume whose dense float
  // copy would exceed kMaxDenseBytes, on the fast path over its chunked copy against the reference
  // integrator on the OpenVDB tree (what such a volume rendered with before).
  const Scene scene = smallConfig() ? hipipScene() : toothScene();
  const int size = smallConfig() ? kSmallImage : kFullImage;
  const Volume volume = scene.volume();
  const RayCaster caster(volume, TransferFunction::load(resolveTransferFunction(scene.preset)));
  const Camera camera = cameraFor(volume, scene);
  RenderOptions o;
  o.step = UniformStep{kBenchStep};
  o.engine.skipEmpty = false;
  o.execution.threads = 1;
  RenderStats stats;
  RenderPlan plan = planRay(caster, o);
  const ResolvedPolicy resolved = resolvePolicy(plan, stats);
  const auto* dense = std::get_if<FastUniformMarch>(&resolved.march);
  REQUIRE(dense);
  REQUIRE(dense->grid);
  std::vector<IndexRay> rays;
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x)
      if (auto ray = toIndexRay(volume, camera.ray(x + 0.5, y + 0.5, size, size))) rays.push_back(*ray);
  const auto march = [&](const FastUniformMarch& m, std::vector<glm::vec4>& out) {
    std::uint64_t samples = 0;
    double best = std::numeric_limits<double>::infinity();
    for (int run = 0; run < timingRuns(); ++run) {
      out.clear();
      samples = 0;
      const auto start = Clock::now();
      for (const IndexRay& ray : rays) {
        RayResult r;
        FastCompositor comp;
        m.run(ray, float(kDefaultEarlyExit), nullptr, comp, r);
        out.push_back(comp.rgba());
        samples += r.samples;
      }
      best = std::min(best, secondsSince(start));
    }
    return std::make_pair(samples, best);
  };
  std::printf("\n== the chunked copy: %s %dx%d, uniform step %.2g, no skipping, 1 thread, same rays ==\n",
              scene.name.c_str(), size, size, kBenchStep);
  std::printf("%-34s %8s %12s %9s %9s %8s\n", "copy", "chunks", "samples", "seconds", "M/s", "vs dense");
  std::vector<glm::vec4> want, got;
  const auto [denseSamples, denseSeconds] = march(*dense, want);
  std::printf("%-34s %8d %12llu %9.3f %9.1f %8s\n", "dense (the box)", 1, (unsigned long long)denseSamples,
              denseSeconds, double(denseSamples) / denseSeconds / kMega, "1.00x");
  for (const std::uint64_t limit : {kMaxDenseBytes, std::uint64_t(64) << 10}) {
    const ChunkedGrid chunked =
        chunkedCopy(*volume.data().grid, volume.indexMin(), volume.dims(), caster.analysis().denseStorage(), limit);
    FastUniformMarch m = *dense;
    m.grid = nullptr;
    m.chunks = &chunked;
    const auto [samples, seconds] = march(m, got);
    const std::string name = limit == kMaxDenseBytes ? "chunked, 1 GiB chunks" : "chunked, 64 KiB chunks";
    std::printf("%-34s %8zu %12llu %9.3f %9.1f %7.2fx\n", name.c_str(), chunked.chunks.size(),
                (unsigned long long)samples, seconds, double(samples) / seconds / kMega, seconds / denseSeconds);
    CHECK(samples == denseSamples);
    CHECK(std::memcmp(got.data(), want.data(), want.size() * sizeof(glm::vec4)) == 0);
  }
  // The same rays through the ray packets (the widest kernel this CPU runs).
  const packet::Kernel* kernel = packetKernel("auto");
  for (const std::uint64_t limit : {kMaxDenseBytes, std::uint64_t(64) << 10}) {
    if (!kernel) break;
    const ChunkedGrid chunked =
        chunkedCopy(*volume.data().grid, volume.indexMin(), volume.dims(), caster.analysis().denseStorage(), limit);
    const std::vector<std::uint8_t> noneEmpty(chunked.owner.size(), 0);
    FastUniformMarch m = *dense;
    m.grid = nullptr;
    m.chunks = &chunked;
    m.chunkCells = {noneEmpty.data(), chunked.cells, glm::dvec3(chunked.lo)};
    const auto packets = [&](const FastUniformMarch& march, std::vector<RayResult>& out) {
      double best = std::numeric_limits<double>::infinity();
      for (int run = 0; run < timingRuns(); ++run) {
        out.assign(rays.size(), RayResult{});
        const auto start = Clock::now();
        march.runPackets(*kernel, rays.data(), rays.size(), float(kDefaultEarlyExit), nullptr, out.data());
        best = std::min(best, secondsSince(start));
      }
      std::uint64_t samples = 0;
      for (const RayResult& r : out) samples += r.samples;
      return std::make_pair(samples, best);
    };
    std::vector<RayResult> a, b;
    const auto [ds, dt] = packets(*dense, a);
    const auto [cs, ct] = packets(m, b);
    if (limit == kMaxDenseBytes)
      std::printf("%-34s %8d %12llu %9.3f %9.1f %7.2fx\n", ("dense, " + std::string(kernel->name) + " packets").c_str(),
                  1, (unsigned long long)ds, dt, double(ds) / dt / kMega, dt / denseSeconds);
    const std::string name =
        std::string(limit == kMaxDenseBytes ? "chunked 1 GiB, " : "chunked 64 KiB, ") + kernel->name;
    std::printf("%-34s %8zu %12llu %9.3f %9.1f %7.2fx (%.2fx the dense packets)\n", (name + " packets").c_str(),
                chunked.chunks.size(), (unsigned long long)cs, ct, double(cs) / ct / kMega, ct / denseSeconds, ct / dt);
    std::size_t differ = 0;
    for (std::size_t i = 0; i < a.size(); ++i) differ += std::memcmp(&a[i].rgba, &b[i].rgba, sizeof(glm::vec4)) != 0;
    CHECK(ds == cs);
    CHECK(differ == 0);
  }

  // Part 2.
  const int n = smallConfig() ? 48 : 160, gap = smallConfig() ? 660 : 700;
  const Volume sparse = sparseCopies(n, 2, gap);
  const TransferFunction tf = syntheticCtTransferFunction();
  const RayCaster far(sparse, tf);
  REQUIRE(far.analysis().denseBytes() > kMaxDenseBytes);
  const int farSize = smallConfig() ? 48 : 256;
  const Camera farCamera = Camera::orbit(sparse, 30.0, 20.0, 1.0);
  std::printf(
      "\n== past the dense limit: two %d^3 CT copies %d voxels apart as floats (box %dx%dx%d, dense copy "
      "%.2f GiB), %dx%d, 2 threads ==\n",
      n, gap, sparse.dims().x, sparse.dims().y, sparse.dims().z, double(far.analysis().denseBytes()) / (kMiB * 1024.0),
      farSize, farSize);
  const auto setupStart = Clock::now();
  const auto chunks = chunkedVolume(far.analysis());
  const double chunkSeconds = secondsSince(setupStart);
  std::printf("chunked copy: %zu chunks, %.1f MiB (%.4fx the dense copy), built in %.2f s\n", chunks->chunks.size(),
              double(chunks->memoryBytes()) / kMiB, double(chunks->memoryBytes()) / double(far.analysis().denseBytes()),
              chunkSeconds);
  std::printf("%-36s %-9s %12s %12s %9s %9s %9s\n", "policy", "sampler", "samples", "skipped", "seconds", "M/s",
              "dB vs ref");
  RenderOptions fo;
  fo.execution.threads = 2;
  fo.step = UniformStep{1.0};
  fo.engine.integrator = Integrator::Reference;
  const auto reference = far.render(farCamera, farSize, farSize, fo);
  const auto row = [&](const std::string& name, const RayCaster::Result& r) {
    std::printf("%-36s %-9s %12llu %12llu %9.3f %9.1f %9.1f\n", name.c_str(), r.stats.sampler.c_str(),
                (unsigned long long)r.stats.samples, (unsigned long long)r.stats.samplesSkipped, r.stats.renderSeconds,
                double(r.stats.samples) / r.stats.renderSeconds / kMega, paperSnr(reference.image, r.image));
  };
  row("uniform 1, reference (tree)", reference);
  fo.engine.integrator = Integrator::Fast;
  const auto fast = far.render(farCamera, farSize, farSize, fo);
  row("uniform 1, fast (chunked, skipping)", fast);
  CHECK(fast.stats.sampler == "chunked");
  std::printf("fast over the chunked copy: %.1fx the tree's speed in wall time\n",
              reference.stats.renderSeconds / fast.stats.renderSeconds);
  {
    // The fast path's own error on this data and transfer function, where the dense copy fits:
    // one copy alone, fast against reference, both dense.
    const Volume one = sparseCopies(n, 1, 0);
    const RayCaster single(one, tf);
    const Camera oneCamera = Camera::orbit(one, 30.0, 20.0, 1.0);
    RenderOptions so = fo;
    const auto f = single.render(oneCamera, farSize, farSize, so);
    so.engine.integrator = Integrator::Reference;
    const auto ref = single.render(oneCamera, farSize, farSize, so);
    const double oneSnr = paperSnr(ref.image, f.image), farSnr = paperSnr(reference.image, fast.image);
    std::printf("fast vs reference: %.1f dB over the chunked copy; one copy alone (%s copy): %.1f dB\n", farSnr,
                f.stats.sampler.c_str(), oneSnr);
    CHECK(f.stats.sampler == "dense");
    CHECK(farSnr >= 45.0);  // the float path's error on this function, not the copy's (bit for bit: chunked_grid_test)
  }
  for (const StepPolicy& policy : std::vector<StepPolicy>{
           GlobalNyquistStep{1.0}, AdaptiveStep{2.0, 4, kDefaultMinStepVoxels, AdaptiveBound::Paper}}) {
    fo.step = policy;
    const auto r = far.render(farCamera, farSize, farSize, fo);
    row(stepPolicyName(policy) + ", fast (chunked, skipping)", r);
    CHECK(r.stats.sampler == "chunked");
  }
  std::fflush(stdout);
}

namespace {

/// A field of /proc/self/status in bytes ("VmHWM", "RssAnon", ...), 0 where absent.
double procStatusBytes(const std::string& field) {
  std::FILE* f = std::fopen("/proc/self/status", "r");
  if (!f) return 0.0;
  char line[256];
  double kib = 0.0;
  while (std::fgets(line, sizeof line, f))
    if (std::strncmp(line, (field + ":").c_str(), field.size() + 1) == 0) kib = std::atof(line + field.size() + 1);
  std::fclose(f);
  return kib * 1024.0;
}

}  // namespace

TEST_CASE(
    "out of core: a raw file several times the memory budget renders through a memory map under an address-space "
    "limit",
    "[bench]") {
  // Issue 19, part 1: a CT-like uint8 raw (1536^3, 3.4 GiB; CI's small configuration 512^3) is
  // written to disk, then loaded under a 1 GiB budget (small: 64 MiB) with the address space
  // limited to the file plus 1.5 GiB, so neither a copy of the file nor its 4-byte-a-voxel forms
  // can exist. Setup is timed twice: building the per-cell tables (the one streaming pass over
  // the file) and reading them back from the cache file.
  const bool small = smallConfig();
  const int n = small ? 512 : 1536;
  const glm::ivec3 dims(n);
  const double budget = small ? 64.0 * kMiB : 1024.0 * kMiB;
  const fs::path dir = fs::path(NYQVOL_BENCH_OUT_DIR) / "out_of_core";
  fs::create_directories(dir);
  const fs::path raw =
      dir / ("synthetic_ct_" + std::to_string(n) + "x" + std::to_string(n) + "x" + std::to_string(n) + "_uint8.raw");
  const double fileBytes = double(n) * n * n;
  auto start = Clock::now();
  if (!fs::exists(raw) || double(fs::file_size(raw)) != fileBytes) test::writeSyntheticCtRaw(raw, dims);
  const double writeSeconds = secondsSince(start);
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".nyqcells") fs::remove(e.path());

  rlimit old{};
  REQUIRE(::getrlimit(RLIMIT_AS, &old) == 0);
  const double limitBytes = fileBytes + procStatusBytes("VmSize") + 1.5 * 1024.0 * kMiB;
  rlimit tight = old;
  tight.rlim_cur = rlim_t(limitBytes);
  REQUIRE(::setrlimit(RLIMIT_AS, &tight) == 0);
  std::printf(
      "\n== out of core: synthetic CT %d^3 uint8, %.2f GiB raw file (written in %.1f s), budget %.2f GiB, "
      "address space limited to %.2f GiB ==\n",
      n, fileBytes / (1024.0 * kMiB), writeSeconds, budget / (1024.0 * kMiB), limitBytes / (1024.0 * kMiB));
  LoadOptions o;
  o.memoryBudgetBytes = budget;
  start = Clock::now();
  const Volume volume = loadVolume(raw, o);
  const double loadSeconds = secondsSince(start);
  CHECK(volume.mapped());
  std::printf("load (map + one parallel scan: range, non-zero count): %.2f s; mapped %s\n", loadSeconds,
              volume.mapped() ? "yes" : "NO");
  const TransferFunction tf = syntheticCtTransferFunction();
  const Camera camera = Camera::orbit(volume, 30.0, 20.0, 1.0);
  const int size = small ? kSmallImage : 512;
  std::printf("%-34s %9s %9s %12s %9s %10s %9s\n", "run (2 threads, skipping)", "setup s", "render s", "samples", "M/s",
              "tables", "anon GiB");
  std::optional<Image> first;
  for (int run = 0; run < 2; ++run) {
    const auto analysis = std::make_shared<VolumeAnalysis>(volume, tf);
    analysis->setCacheFolder(dir);
    const RayCaster caster(analysis);
    for (const StepPolicy& policy :
         std::vector<StepPolicy>{UniformStep{1.0}, GlobalNyquistStep{1.0},
                                 AdaptiveStep{2.0, 4, kDefaultMinStepVoxels, AdaptiveBound::Paper}}) {
      if (run == 1 && !std::holds_alternative<UniformStep>(policy)) continue;
      RenderOptions ro;
      ro.step = policy;
      ro.execution.threads = 2;
      const auto r = caster.render(camera, size, size, ro);
      std::printf(
          "%-34s %9.3f %9.3f %12llu %9.1f %10s %9.3f\n", ((run ? "again, " : "") + stepPolicyName(policy)).c_str(),
          r.stats.setupSeconds, r.stats.renderSeconds, (unsigned long long)r.stats.samples,
          double(r.stats.samples) / r.stats.renderSeconds / kMega,
          r.stats.cellCache.empty() ? "-" : r.stats.cellCache.c_str(), procStatusBytes("RssAnon") / (1024.0 * kMiB));
      CHECK(r.stats.mapped);
      CHECK(r.stats.integrator == "fast");
      CHECK(r.stats.samples > 0);
      if (std::holds_alternative<UniformStep>(policy)) {
        if (!first) first = r.image;
        CHECK(test::sameImage(*first, r.image));
        CHECK(r.stats.cellCache == (small ? "" : run ? "read" : "written"));
      }
    }
  }
  // Kraus and the composite bound need v_f from a dense copy of the whole domain: refused past it.
  std::printf(
      "peak resident %.2f GiB (file pages included: the page cache's, dropped under pressure), "
      "anonymous now %.3f GiB\n",
      procStatusBytes("VmHWM") / (1024.0 * kMiB), procStatusBytes("RssAnon") / (1024.0 * kMiB));
  REQUIRE(::setrlimit(RLIMIT_AS, &old) == 0);
  if (small) {
    // Where both fit: the in-memory render is the same image.
    LoadOptions never;
    never.map = MapMode::Never;
    RenderOptions ro;
    ro.step = UniformStep{1.0};
    const auto r = RayCaster(loadVolume(raw, never), tf).render(camera, size, size, ro);
    CHECK(test::sameImage(*first, r.image));
    std::printf("in-memory render of the same file: %s\n",
                test::sameImage(*first, r.image) ? "the same image, bit for bit" : "DIFFERS");
  }
  std::fflush(stdout);
}

namespace {

/// The analytic gradient of the trilinear cell that holds q (box-relative, clamped as valueAt
/// clamps), from its eight corners: the alternative to central differences measured below.
template <class T>
glm::vec3 trilinearCellGradient(const FastVolume<T>& volume, const glm::vec3& q) {
  std::size_t base = 0;
  float w[3];
  for (int a = 0; a < 3; ++a) {
    const float x = std::clamp(q[a], 0.0f, volume.hiF(a));
    const float i = std::min(float(int(x)), volume.maxBaseF(a));
    w[a] = x - i;
    base += std::size_t(i) * volume.strides()[a];
  }
  const T* v = volume.values() + base;
  const std::size_t nx = volume.next()[0], ny = volume.next()[1], nz = volume.next()[2];
  const float f000 = float(v[0]), f100 = float(v[nx]), f010 = float(v[ny]), f110 = float(v[nx + ny]);
  const float f001 = float(v[nz]), f101 = float(v[nx + nz]), f011 = float(v[ny + nz]), f111 = float(v[nx + ny + nz]);
  const auto lerp = [](float a, float b, float t) { return a + t * (b - a); };
  const float gx = lerp(lerp(f100 - f000, f110 - f010, w[1]), lerp(f101 - f001, f111 - f011, w[1]), w[2]);
  const float c00 = lerp(f000, f100, w[0]), c01 = lerp(f010, f110, w[0]);
  const float c10 = lerp(f001, f101, w[0]), c11 = lerp(f011, f111, w[0]);
  const float gy = lerp(c01 - c00, c11 - c10, w[2]);
  const float gz = lerp(c10, c11, w[1]) - lerp(c00, c01, w[1]);
  return {gx, gy, gz};
}

/// Angles (degrees) between normals, summarised.
struct AngleStats {
  std::vector<double> degrees;
  void add(const glm::dvec3& a, const glm::dvec3& b) {
    if (!(glm::length(b) > 0.0)) {
      degrees.push_back(90.0);  // no normal where the reference has one
      return;
    }
    degrees.push_back(std::acos(std::clamp(glm::dot(glm::normalize(a), glm::normalize(b)), -1.0, 1.0)) * 180.0 / M_PI);
  }
  double mean() const {
    double s = 0.0;
    for (double d : degrees) s += d;
    return degrees.empty() ? 0.0 : s / double(degrees.size());
  }
  double quantile(double q) {
    if (degrees.empty()) return 0.0;
    std::sort(degrees.begin(), degrees.end());
    return degrees[std::min(degrees.size() - 1, std::size_t(q * double(degrees.size())))];
  }
};

/// The rejected precomputed normals, for the comparison: central differences at the voxels
/// (int16, scaled by a power of two), trilinearly interpolated or at the nearest voxel.
struct VoxelGradients {
  std::vector<std::int16_t> g;  ///< (gx, gy, gz) per voxel
  glm::ivec3 dims;
  explicit VoxelGradients(const DenseGrid& dense)
      : g(3 * std::size_t(dense.dims.x) * std::size_t(dense.dims.y) * std::size_t(dense.dims.z)), dims(dense.dims) {
    ShadeSetup setup;
    setup.domainLo = glm::dvec3(dense.lo);
    setup.domainHi = glm::dvec3(dense.lo + dims - 1);
    const DenseSampler sampler(dense);
    for (int z = 0; z < dims.z; ++z)
      for (int y = 0; y < dims.y; ++y)
        for (int x = 0; x < dims.x; ++x) {
          const glm::dvec3 d = setup.gradientAt(sampler, glm::dvec3(dense.lo + glm::ivec3(x, y, z)));
          for (int a = 0; a < 3; ++a)  // the bench's 8-bit scenes: |g| <= 255
            g[3 * dense.index(x, y, z) + std::size_t(a)] = std::int16_t(std::lround(d[a] * 64.0));
        }
  }
  glm::vec3 at(int x, int y, int z) const {
    const std::int16_t* v =
        &g[3 * ((std::size_t(z) * std::size_t(dims.y) + std::size_t(y)) * std::size_t(dims.x) + std::size_t(x))];
    return glm::vec3(v[0], v[1], v[2]);
  }
  glm::vec3 nearest(const glm::vec3& p) const {
    const glm::ivec3 i = glm::ivec3(glm::clamp(p, glm::vec3(0.0f), glm::vec3(dims - 1)) + 0.5f);
    return at(i.x, i.y, i.z);
  }
  glm::vec3 trilinear(const glm::vec3& p) const {
    const glm::vec3 q = glm::clamp(p, glm::vec3(0.0f), glm::vec3(dims - 1));
    const glm::ivec3 i = glm::min(glm::ivec3(q), glm::max(dims - 2, 0));
    const glm::vec3 w = q - glm::vec3(i);
    const glm::ivec3 j = glm::min(i + 1, dims - 1);
    const auto lx = [&](int y, int z) { return glm::mix(at(i.x, y, z), at(j.x, y, z), w.x); };
    return glm::mix(glm::mix(lx(i.y, i.z), lx(j.y, i.z), w.y), glm::mix(lx(i.y, j.z), lx(j.y, j.z), w.y), w.z);
  }
};

/// The fast path's two candidate normals against the reference's double central differences
/// (ShadeSetup::gradientAt) at points along rays where |g| >= 2 t: cost per gradient and angle.
void compareFloatNormals(const Scene& scene) {
  const Volume volume = scene.volume();
  const DenseGrid dense = denseCopy(volume);
  const DenseSampler sampler(dense);
  ShadeSetup setup;
  setup.domainLo = glm::dvec3(dense.lo);
  setup.domainHi = glm::dvec3(dense.lo + dense.dims - 1);
  const FastShade fast(setup, dense.lo);
  const ShadingGradient stored = buildShadingGradient(dense);
  const FastShade precomputed(setup, dense.lo, &stored);
  const VoxelGradients atVoxels(dense);
  std::vector<glm::vec3> points;  // box-relative, every half voxel along parallel oblique rays
  const glm::vec3 hi = glm::vec3(dense.dims - 1), dir = glm::normalize(glm::vec3(0.8f, 0.5f, 0.33f));
  for (int v = 0; v < dense.dims.z; v += 2)
    for (int u = 0; u < dense.dims.y; u += 2)
      for (float t = 0.0f;; t += 0.5f) {
        const glm::vec3 p = glm::vec3(0.3f, float(u) + 0.4f, float(v) + 0.7f) + t * dir;
        if (p.x > hi.x || p.y > hi.y || p.z > hi.z) break;
        points.push_back(p);
      }
  const double threshold = 0.01 * (double(volume.maxValue()) - double(volume.minValue()));
  withFastVolume(dense, [&](const auto& fv) {
    glm::vec3 sink(0.0f);
    const auto timed = [&](auto&& gradient) {
      return bestSeconds([&] {
        const auto start = Clock::now();
        for (const glm::vec3& p : points) sink += glm::vec3(gradient(p));
        return secondsSince(start);
      });
    };
    const glm::dvec3 lo(dense.lo);
    const auto reference = [&](const glm::vec3& p) { return setup.gradientAt(sampler, glm::dvec3(p) + lo); };
    const auto central = [&](const glm::vec3& p) { return floatGradient(fast.params(), fv, p); };
    const auto analytic = [&](const glm::vec3& p) { return trilinearCellGradient(fv, p); };
    const auto staggered = [&](const glm::vec3& p) { return storedGradient(precomputed.params(), p); };
    const auto trilinear = [&](const glm::vec3& p) { return atVoxels.trilinear(p); };
    const auto nearest = [&](const glm::vec3& p) { return atVoxels.nearest(p); };
    const double tRef = timed(reference), tCentral = timed(central), tAnalytic = timed(analytic);
    const double tStaggered = timed(staggered), tTrilinear = timed(trilinear), tNearest = timed(nearest);
    AngleStats centralAngles, analyticAngles, staggeredAngles, trilinearAngles, nearestAngles;
    for (const glm::vec3& p : points) {
      const glm::dvec3 g = reference(p);
      if (glm::length(g) < 2.0 * threshold) continue;
      centralAngles.add(g, glm::dvec3(central(p)));
      analyticAngles.add(g, glm::dvec3(analytic(p)));
      staggeredAngles.add(g, glm::dvec3(staggered(p)));
      trilinearAngles.add(g, glm::dvec3(trilinear(p)));
      nearestAngles.add(g, glm::dvec3(nearest(p)));
    }
    const double n = double(points.size());
    std::printf("normals on the fast path, %s, %zu points along rays (%zu with |g| >= 2 t), 1 thread%s:\n",
                scene.name.c_str(), points.size(), centralAngles.degrees.size(), sink.x == 1234.5f ? " " : "");
    std::printf("  reference double central differences: %7.1f M gradients/s\n", n / tRef / kMega);
    std::printf(
        "  float central differences (kept):     %7.1f M gradients/s; vs reference mean %.2g deg, 99%% %.2g, max "
        "%.2g\n",
        n / tCentral / kMega, centralAngles.mean(), centralAngles.quantile(0.99), centralAngles.quantile(1.0));
    std::printf(
        "  analytic trilinear cell gradient:     %7.1f M gradients/s; vs reference mean %.2g deg, 99%% %.2g, max "
        "%.2g\n",
        n / tAnalytic / kMega, analyticAngles.mean(), analyticAngles.quantile(0.99), analyticAngles.quantile(1.0));
    std::printf(
        "  precomputed staggered (kept):         %7.1f M gradients/s; vs reference mean %.2g deg, 99%% %.2g, max "
        "%.2g (%d bytes per voxel)\n",
        n / tStaggered / kMega, staggeredAngles.mean(), staggeredAngles.quantile(0.99), staggeredAngles.quantile(1.0),
        kShadingGradientBytes);
    std::printf(
        "  voxel central differences, trilinear: %7.1f M gradients/s; vs reference mean %.2g deg, 99%% %.2g, max "
        "%.2g (6 bytes per voxel)\n",
        n / tTrilinear / kMega, trilinearAngles.mean(), trilinearAngles.quantile(0.99), trilinearAngles.quantile(1.0));
    std::printf(
        "  voxel central differences, nearest:   %7.1f M gradients/s; vs reference mean %.2g deg, 99%% %.2g, max "
        "%.2g\n",
        n / tNearest / kMega, nearestAngles.mean(), nearestAngles.quantile(0.99), nearestAngles.quantile(1.0));
    CHECK(!centralAngles.degrees.empty());
  });
}

}  // namespace

/// The precomputed normals (EngineOptions::normals) in shaded packets: rate, ratio to unshaded
/// packets and SNR against the reference, each checked against its scalar loop.
void printNormalsVariants(const Setup& s, int size, RenderOptions o, double unshadedRate,
                          const RayCaster::Result& reference) {
  const auto rate = [](const RayCaster::Result& r) { return r.stats.samplesPerSecond() / kMega; };
  for (const char* normals : {"precomputed"}) {
    o.engine.normals = normals;
    o.engine.simd = "auto";
    const RayCaster::Result packets = bestRender(s, size, o);
    o.engine.simd = "off";
    const RayCaster::Result scalar = s.caster.render(s.camera, size, size, o);
    CHECK(sameImage(packets.image, scalar.image));
    std::printf(
        "  shaded packets, %-11s normals: %8.1f M samples/s per core (%.2fx unshaded packets); vs reference %.1f dB\n",
        normals, rate(packets), rate(packets) / unshadedRate, paperSnr(reference.image, packets.image));
  }
}

/// The shaded tooth (tooth_shaded) at 256x256, uniform 1 and 0.5, one thread, best render_seconds:
/// what VTK's shaded fixed-point mapper is compared with (docs/performance.md).
void printShaded256(const Scene& tooth) {
  Scene shaded = tooth;
  shaded.preset = "tooth_shaded";
  const Setup s(shaded);
  std::printf("  %s 256x256, 1 thread, render_seconds (ms) at steps 1 / 0.5:", shaded.preset.c_str());
  for (const char* normals : {"central", "precomputed"}) {
    std::printf(" %s", normals);
    for (const double step : {1.0, 0.5}) {
      RenderOptions o;
      o.step = UniformStep{step};
      o.execution.threads = 1;
      o.engine.normals = normals;
      const RayCaster::Result r = bestRender(s, 256, o);
      CHECK(r.stats.shaded);
      std::printf("%s%.1f", step == 1.0 ? " " : " / ", r.stats.renderSeconds * 1e3);
    }
    std::printf(";");
  }
  std::printf("\n");
}

TEST_CASE("shaded ray packets are timed against the scalar fast loop, the reference and unshaded packets", "[bench]") {
  // Shading in the packet kernels (fast_shade.h): per-core rates at uniform 0.5 without skipping,
  // one thread, and the ratio shaded packets / unshaded packets; then the float normals' cost and
  // angle against the reference's.
  const Setup s(smallConfig() ? hipipScene() : toothScene());
  const int size = smallConfig() ? kSmallImage : kFullImage;
  RenderOptions o = options(UniformStep{kBenchStep}, SamplerKind::Dense, false, 1);
  o.shading.enabled = false;
  const RayCaster::Result unshaded = bestRender(s, size, o);
  o.shading.enabled = true;
  const RayCaster::Result packets = bestRender(s, size, o);
  o.engine.simd = "off";
  const RayCaster::Result scalar = bestRender(s, size, o);
  o.engine.simd = "auto";
  o.engine.integrator = Integrator::Reference;
  const RayCaster::Result reference = bestRender(s, size, o);
  CHECK(packets.stats.shaded);
  CHECK(sameImage(packets.image, scalar.image));
  const auto rate = [](const RayCaster::Result& r) { return r.stats.samplesPerSecond() / kMega; };
  std::printf("\n== shaded ray packets: %s %dx%d, uniform %.2g without skipping, 1 thread ==\n", s.scene.name.c_str(),
              size, size, kBenchStep);
  printTimingNote();
  std::printf("  unshaded packets (%s): %8.1f M samples/s per core\n", unshaded.stats.simd.c_str(), rate(unshaded));
  std::printf("  shaded packets (%s):   %8.1f M samples/s per core (%.2fx unshaded packets)\n",
              packets.stats.simd.c_str(), rate(packets), rate(packets) / rate(unshaded));
  std::printf("  shaded scalar fast:      %8.1f M samples/s per core (packets %.2fx)\n", rate(scalar),
              rate(packets) / rate(scalar));
  std::printf("  shaded reference:        %8.1f M samples/s per core (packets %.2fx); fast vs reference %.1f dB\n",
              rate(reference), rate(packets) / rate(reference), paperSnr(reference.image, packets.image));
  o.engine.integrator = Integrator::Fast;
  printNormalsVariants(s, size, o, rate(unshaded), reference);
  if (s.scene.name == "tooth") printShaded256(s.scene);
  compareFloatNormals(s.scene);
  std::fflush(stdout);
}
