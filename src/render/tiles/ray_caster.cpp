// RayCaster: construction, the render() and traceRay() entry points with their up-front checks,
// and the tile loop; the one dispatch per render is render/tiles/dispatch.h's. The marches live in
// integrate/, the plan in plan/plan.h, the derived data (VolumeAnalysis) in
// derived/derived_data.cpp.
#include <nyqvol/render/ray_caster.h>

#include "render/derived/analysis_internals.h"
#include "render/integrate/reference/reference_march.h"
#include "render/plan/error_estimate.h"
#include "render/plan/plan.h"
#include "render/plan/work_bound.h"
#include "render/tiles/dispatch.h"

#include <nyqvol/core/memory.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <vector>

namespace nyqvol {

namespace {

using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

struct TileStats {
  std::uint64_t raysHit = 0, raysTerminatedEarly = 0, samples = 0, samplesNonzero = 0, samplesSkipped = 0;
  double marchedLength = 0.0, skippedLength = 0.0;
  double smallestStep = kInf;
  std::uint64_t packetLaneSteps = 0;  ///< lanes x lockstep iterations of the packet kernels
};

/// Adds the sample counts and lengths a ray's, a tile's and a render's statistics all carry.
template <class To, class From>
void addCounts(To& to, const From& from) {
  to.samples += from.samples;
  to.samplesNonzero += from.samplesNonzero;
  to.samplesSkipped += from.samplesSkipped;
  to.marchedLength += from.marchedLength;
  to.skippedLength += from.skippedLength;
}

/// Pixels [x0, x1) x [y0, y1) of tile t (tiles of `tile` pixels, row-major).
std::array<int, 4> tileBox(std::size_t t, int tilesX, int tile, int width, int height) {
  const int x0 = int(t % std::size_t(tilesX)) * tile;
  const int y0 = int(t / std::size_t(tilesX)) * tile;
  return {x0, y0, std::min(x0 + tile, width), std::min(y0 + tile, height)};
}

/// Counts a ray that hit the volume into its tile's statistics.
void addRay(TileStats& ts, const RayResult& rr) {
  ++ts.raysHit;
  ts.raysTerminatedEarly += rr.terminatedEarly;
  addCounts(ts, rr);
  if (rr.samples > 0) ts.smallestStep = std::min(ts.smallestStep, rr.smallestStep);
}

/// Traces the pixels of tile t (tiles of options.tileSize, row-major) into the image.
template <class March, class Samplers, class TF>
void renderTile(std::size_t t, int tilesX, const March& march, const Samplers& samplers, const TF& tf,
                const RenderPlan& plan, const EmptySpaceSkipper* skip, const IndexClip* clip, Image& image,
                TileStats& ts) {
  const RayCaster& caster = *plan.caster;
  const Camera& camera = *plan.camera;
  const RenderOptions& options = *plan.options;
  const int width = image.width(), height = image.height();
  const auto [x0, y0, x1, y1] = tileBox(t, tilesX, options.execution.tileSize, width, height);
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) {
      const auto ray = toIndexRay(caster.volume(), camera.ray(x + 0.5, y + 0.5, width, height), clip);
      if (!ray) {
        image.at(x, y) = glm::vec4(0.0f);
        continue;
      }
      const RayResult rr = traceAny(march, samplers, tf, *ray, options, skip, {x, y});
      image.at(x, y) = rr.rgba;
      addRay(ts, rr);
    }
  }
}

/// Tile t of a fast uniform or adaptive march through ray packets: the tile's rays in pixel
/// order, marched by runPackets, then written and counted in pixel order as renderTile does, so
/// the image and the statistics are renderTile's bit for bit.
template <class March>
void renderPacketTile(std::size_t t, int tilesX, const March& march, const packet::Kernel& kernel,
                      const RenderPlan& plan, const EmptySpaceSkipper* skip, const IndexClip* clip, Image& image,
                      TileStats& ts, std::vector<IndexRay>& rays, std::vector<glm::ivec2>& pixels,
                      std::vector<RayResult>& results) {
  const RayCaster& caster = *plan.caster;
  const Camera& camera = *plan.camera;
  const RenderOptions& options = *plan.options;
  const int width = image.width(), height = image.height();
  const auto [x0, y0, x1, y1] = tileBox(t, tilesX, options.execution.tileSize, width, height);
  rays.clear();
  pixels.clear();
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) {
      auto ray = toIndexRay(caster.volume(), camera.ray(x + 0.5, y + 0.5, width, height), clip);
      if (!ray) {
        image.at(x, y) = glm::vec4(0.0f);
        continue;
      }
      if (options.jitter) ray->jitter = jitterFraction({x, y});
      rays.push_back(*ray);
      pixels.push_back({x, y});
    }
  }
  results.resize(rays.size());
  ts.packetLaneSteps +=
      march.runPackets(kernel, rays.data(), rays.size(), float(options.earlyExitThreshold), skip, results.data());
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const RayResult& rr = results[i];
    image.at(pixels[i].x, pixels[i].y) = rr.rgba;
    addRay(ts, rr);
  }
}

/// The tile loop: TBB over image tiles in `arena`, one instantiation per march and sampler kind
/// (no dispatch inside the loop); per-tile statistics in tile order.
std::vector<TileStats> renderTiles(const RenderPlan& plan, const ResolvedPolicy& policy, tbb::task_arena& arena,
                                   Image& image, const packet::Kernel* kernel) {
  const RenderOptions& options = *plan.options;
  const int tile = options.execution.tileSize;
  const int tilesX = (image.width() + tile - 1) / tile;
  const int tilesY = (image.height() + tile - 1) / tile;
  const std::size_t tileCount = std::size_t(tilesX) * std::size_t(tilesY);
  std::vector<TileStats> tileStats(tileCount);
  std::atomic<std::size_t> tilesDone{0};
  const EmptySpaceSkipper* skip = policy.skip ? &policy.skipper : nullptr;
  dispatchResolved(policy, *plan.caster, [&](const auto& march, auto makeSampler, const auto& tf) {
    using M = std::decay_t<decltype(march)>;
    using S = decltype(makeSampler());
    arena.execute([&] {
      tbb::parallel_for(
          tbb::blocked_range<std::size_t>(0, tileCount, 1),
          [&](const tbb::blocked_range<std::size_t>& range) {
            const TaskSamplers<M, S> samplers(makeSampler(), march);  // accessors are per task, not shared
            std::vector<IndexRay> rays;
            std::vector<glm::ivec2> pixels;
            std::vector<RayResult> results;
            for (std::size_t t = range.begin(); t != range.end(); ++t) {
              if constexpr (kIsFastMarch<M>) {
                if (kernel)
                  renderPacketTile(t, tilesX, march, *kernel, plan, skip, &policy.clip, image, tileStats[t], rays,
                                   pixels, results);
                else
                  renderTile(t, tilesX, march, samplers, tf, plan, skip, &policy.clip, image, tileStats[t]);
              } else {
                renderTile(t, tilesX, march, samplers, tf, plan, skip, &policy.clip, image, tileStats[t]);
              }
              const std::size_t done = ++tilesDone;
              if (options.execution.progress) options.execution.progress(done, tileCount);
            }
          },
          tbb::simple_partitioner());
    });
  });
  return tileStats;
}

/// Sums per-tile statistics in tile order, so the totals (marchedLength included) do not depend
/// on scheduling.
void addTileStats(const std::vector<TileStats>& tileStats, RenderStats& stats) {
  double smallest = kInf;
  for (const TileStats& ts : tileStats) {
    stats.raysHit += ts.raysHit;
    stats.raysTerminatedEarly += ts.raysTerminatedEarly;
    addCounts(stats, ts);
    smallest = std::min(smallest, ts.smallestStep);
    stats.packetLaneSteps += ts.packetLaneSteps;
  }
  stats.meanStepVoxels = stats.samples > 0 ? stats.marchedLength / double(stats.samples) : 0.0;
  stats.smallestStepVoxels = std::isfinite(smallest) ? smallest : 0.0;
}

}  // namespace

RayCaster::RayCaster(Volume volume, TransferFunction transferFunction)
    : mAnalysis(std::make_shared<const VolumeAnalysis>(std::move(volume), std::move(transferFunction))) {}

RayCaster::RayCaster(Volume volume, TransferFunction2D transferFunction)
    : mAnalysis(std::make_shared<const VolumeAnalysis>(std::move(volume), std::move(transferFunction))) {}

RayCaster::RayCaster(std::shared_ptr<const VolumeAnalysis> analysis) : mAnalysis(std::move(analysis)) {
  if (!mAnalysis) throw std::invalid_argument("RayCaster: the volume analysis is null");
}

RayResult RayCaster::traceRay(const Ray& worldRay, const RenderOptions& options, glm::ivec2 pixel) const {
  RenderPlan plan = planRay(*this, options);
  const Volume& volume = this->volume();
  auto ray = toIndexRay(volume, worldRay);
  if (ray && options.execution.maxSamples > 0.0) {
    // The work bound of render() for this one ray.
    const RayLengths one{1.0, ray->t1 - ray->t0};
    if (samplesFor(one, smallestStep(*this, options, false)) > options.execution.maxSamples) {
      const SmallestStep step = smallestStep(*this, options, true, &planShading(plan));
      checkSamples(samplesFor(one, step), options.execution.maxSamples,
                   step.what + " for a ray through '" + volume.name() + "'");
    }
  }
  RenderStats stats;
  ResolvedPolicy policy = resolvePolicy(plan, stats);
  resolveShading(plan, worldLight(options.shading.light, worldRay.direction), policy, stats);
  prepareResolvedFastShading(policy);
  const auto clipped = toIndexRay(volume, worldRay, &policy.clip);
  if (!clipped) return {};
  ray = clipped;
  RayResult result;
  dispatchResolved(policy, *this, [&](const auto& march, auto makeSampler, const auto& tf) {
    using M = std::decay_t<decltype(march)>;
    using S = decltype(makeSampler());
    const TaskSamplers<M, S> samplers(makeSampler(), march);
    result = traceAny(march, samplers, tf, *ray, options, policy.skip ? &policy.skipper : nullptr, pixel);
  });
  return result;
}

double RayCaster::memoryEstimate(int width, int height, const RenderOptions& options) const {
  validate(options);
  checkImageSize(width, height);
  return planBytes(*this, width, height, policyNeeds(*this, options));
}

double RayCaster::sampleBound(const Camera& camera, int width, int height, const RenderOptions& options,
                              Bound precision) const {
  return sampleBounds(camera, width, height, {options}, precision).front();
}

std::vector<double> RayCaster::sampleBounds(const Camera& camera, int width, int height,
                                            const std::vector<RenderOptions>& options, Bound precision) const {
  if (width < 1 || height < 1)
    throw std::invalid_argument("image size " + std::to_string(width) + "x" + std::to_string(height) +
                                ": width and height must be at least 1");
  const bool tight = precision == Bound::Tight;
  std::vector<double> bounds;
  bounds.reserve(options.size());
  std::optional<RayLengths> rays;
  for (const RenderOptions& o : options) {
    validate(o);
    const SmallestStep step = smallestStep(*this, o, tight);
    if (!rays)  // the rays do not depend on the options (threads only split the pass)
      rays = tight ? tightRayLengths(volume(), camera, width, height, o.execution.threads)
                   : quickRayLengths(volume(), width, height);
    bounds.push_back(samplesFor(*rays, step));
  }
  return bounds;
}

namespace {

/// One render of the plan (no estimate): its derived data and tiles are released on return.
RayCaster::Result renderImage(const RayCaster& caster, const Camera& camera, int width, int height,
                              const RenderOptions& options) {
  // The plan, once: options validated, the combination accepted, memory and work checked.
  RenderPlan plan = planRender(caster, camera, width, height, options);
  const auto setupStart = Clock::now();
  RayCaster::Result result{Image(width, height), RenderStats{}};
  RenderStats& stats = result.stats;
  stats.mode = stepPolicyName(options.step);
  stats.width = width;
  stats.height = height;
  stats.rays = std::uint64_t(width) * std::uint64_t(height);
  stats.earlyExitThreshold = options.earlyExitThreshold;
  stats.jitter = options.jitter;

  ResolvedPolicy policy = resolveForMarch(plan, camera, stats);
  tbb::task_arena arena(effectiveThreads(options.execution.threads));
  stats.threads = arena.max_concurrency();
  stats.setupSeconds = secondsSince(setupStart);

  const auto renderStart = Clock::now();
  const packet::Kernel* kernel = resolvedPacketKernel(policy, options.engine.simd);
  stats.simd = kernel ? kernel->name : "off";
  const std::vector<TileStats> tileStats = renderTiles(plan, policy, arena, result.image, kernel);
  stats.renderSeconds = secondsSince(renderStart);
  addTileStats(tileStats, stats);
  return result;
}

}  // namespace

RayCaster::Result RayCaster::render(const Camera& camera, int width, int height, const RenderOptions& options) const {
  Result result = renderImage(*this, camera, width, height, options);
  // After the render's own plan and tiles are gone: the pilot reuses the analysis, not them.
  addErrorEstimate(*this, camera, result.image, options, result.stats);
  return result;
}

}  // namespace nyqvol
