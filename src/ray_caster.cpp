#include <nyqvol/ray_caster.h>
#include <nyqvol/sampler.h>

#include <nlohmann/json.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>

namespace nyqvol {

namespace {

using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

/// Per-ray accumulation shared by all step policies: one segment of length len represented by
/// its midpoint sample, composited exactly for a constant (k, tau) segment.
struct Compositor {
  glm::dvec3 color{0.0};
  double transmittance = 1.0;

  void add(const TfSample& s, double len) {
    const double opticalDepth = double(s.extinction) * len;
    const double alpha = -std::expm1(-opticalDepth);
    color += transmittance * alpha * glm::dvec3(s.color);
    transmittance *= std::exp(-opticalDepth);
  }
};

/// Marches [t0, t1] of the index-space ray o + t d with uniform steps; samples at
/// t0 + (i + 1/2) step, the last segment shortened to end at t1. Positions are computed from i,
/// not accumulated, so long rays do not drift.
template <class Sampler>
RayResult marchUniform(const Sampler& sampler, const TransferFunction& tf, const glm::dvec3& o,
                       const glm::dvec3& d, double t0, double t1, const UniformStep& policy,
                       double earlyExit) {
  RayResult r;
  r.hit = true;
  r.marchedLength = t1 - t0;
  Compositor comp;
  const double step = policy.stepVoxels;
  for (std::uint64_t i = 0;; ++i) {
    const double a = t0 + double(i) * step;
    if (!(a < t1)) break;
    const double b = std::min(t0 + double(i + 1) * step, t1);
    const double len = b - a;
    if (!(len > 0.0)) break;  // step below the resolution of t: nothing more to integrate
    const glm::dvec3 p = o + d * (0.5 * (a + b));
    const TfSample s = tf(sampler.value(p));
    ++r.samples;
    if (s.extinction > 0.0f) {
      ++r.samplesNonzero;
      comp.add(s, len);
      if (comp.transmittance < earlyExit) {
        r.terminatedEarly = true;
        break;
      }
    }
  }
  r.rgba = glm::vec4(glm::vec3(comp.color), float(1.0 - comp.transmittance));
  return r;
}

/// World ray -> index-space origin and unit direction; t then counts voxel lengths.
struct IndexRay {
  glm::dvec3 origin;
  glm::dvec3 direction;
};

IndexRay toIndexSpace(const Volume& volume, const Ray& ray) {
  const glm::dmat4& m = volume.worldToIndex();
  const glm::dvec3 o = glm::dvec3(m * glm::dvec4(ray.origin, 1.0));
  const glm::dvec3 d = glm::dmat3(m) * ray.direction;
  return {o, glm::normalize(d)};
}

template <class Sampler>
RayResult traceIndexRay(const Sampler& sampler, const Volume& volume, const TransferFunction& tf,
                        const IndexRay& ray, const StepPolicy& policy, double earlyExit) {
  const glm::dvec3 lo = glm::dvec3(volume.indexMin());
  const glm::dvec3 hi = glm::dvec3(volume.indexMin() + volume.dims() - 1);
  const auto span = clipRayToBox(ray.origin, ray.direction, lo, hi);
  if (!span) return {};
  return std::visit(
      [&](const auto& p) {
        return marchUniform(sampler, tf, ray.origin, ray.direction, span->first, span->second, p,
                            earlyExit);
      },
      policy);
}

struct TileStats {
  std::uint64_t raysHit = 0, raysTerminatedEarly = 0, samples = 0, samplesNonzero = 0;
  double marchedLength = 0.0;
};

}  // namespace

std::string stepPolicyName(const StepPolicy& policy) {
  return std::visit([](const auto& p) -> std::string {
    using P = std::decay_t<decltype(p)>;
    if constexpr (std::is_same_v<P, UniformStep>) return "uniform";
  }, policy);
}

void validate(const RenderOptions& options) {
  std::visit([](const auto& p) {
    using P = std::decay_t<decltype(p)>;
    if constexpr (std::is_same_v<P, UniformStep>) {
      if (!(p.stepVoxels > 0.0) || !std::isfinite(p.stepVoxels))
        throw std::invalid_argument("step " + std::to_string(p.stepVoxels) +
                                    ": must be a positive, finite number of voxels");
    }
  }, options.step);
  if (!(options.earlyExitThreshold >= 0.0 && options.earlyExitThreshold < 1.0))
    throw std::invalid_argument("early-exit threshold " + std::to_string(options.earlyExitThreshold) +
                                ": must be in [0, 1) (0 turns early termination off)");
  if (options.threads < 0)
    throw std::invalid_argument("threads " + std::to_string(options.threads) +
                                ": must be >= 0 (0 = all hardware threads)");
  if (options.tileSize < 1)
    throw std::invalid_argument("tile size " + std::to_string(options.tileSize) + ": must be >= 1");
}

std::optional<std::pair<double, double>> clipRayToBox(const glm::dvec3& origin, const glm::dvec3& dir,
                                                      const glm::dvec3& lo, const glm::dvec3& hi) {
  double tEnter = 0.0;
  double tExit = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (dir[a] == 0.0) {
      // Parallel to this slab: inside it for every t, or never (faces count as inside).
      if (origin[a] < lo[a] || origin[a] > hi[a]) return std::nullopt;
      continue;
    }
    const double inv = 1.0 / dir[a];
    double tNear = (lo[a] - origin[a]) * inv;
    double tFar = (hi[a] - origin[a]) * inv;
    if (tNear > tFar) std::swap(tNear, tFar);
    tEnter = std::max(tEnter, tNear);
    tExit = std::min(tExit, tFar);
    if (tEnter > tExit) return std::nullopt;
  }
  if (!std::isfinite(tExit)) return std::nullopt;  // zero direction
  return std::make_pair(tEnter, tExit);
}

RayCaster::RayCaster(Volume volume, TransferFunction transferFunction)
    : mVolume(std::move(volume)), mTransferFunction(std::move(transferFunction)) {}

RayResult RayCaster::traceRay(const Ray& worldRay, const RenderOptions& options) const {
  validate(options);
  const VdbSampler sampler(mVolume);
  return traceIndexRay(sampler, mVolume, mTransferFunction, toIndexSpace(mVolume, worldRay),
                       options.step, options.earlyExitThreshold);
}

RayCaster::Result RayCaster::render(const Camera& camera, int width, int height,
                                    const RenderOptions& options) const {
  validate(options);
  const auto setupStart = Clock::now();
  Result result{Image(width, height), RenderStats{}};
  RenderStats& stats = result.stats;
  stats.mode = stepPolicyName(options.step);
  if (const auto* u = std::get_if<UniformStep>(&options.step)) stats.stepVoxels = u->stepVoxels;
  stats.width = width;
  stats.height = height;
  stats.rays = std::uint64_t(width) * std::uint64_t(height);
  stats.earlyExitThreshold = options.earlyExitThreshold;

  const int tile = options.tileSize;
  const int tilesX = (width + tile - 1) / tile;
  const int tilesY = (height + tile - 1) / tile;
  const std::size_t tileCount = std::size_t(tilesX) * std::size_t(tilesY);
  std::vector<TileStats> tileStats(tileCount);
  std::atomic<std::size_t> tilesDone{0};
  tbb::task_arena arena(options.threads > 0 ? options.threads : tbb::task_arena::automatic);
  stats.threads = arena.max_concurrency();
  stats.setupSeconds = secondsSince(setupStart);

  const auto renderStart = Clock::now();
  Image& image = result.image;
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, tileCount, 1),
                      [&](const tbb::blocked_range<std::size_t>& range) {
      const VdbSampler sampler(mVolume);  // accessors are per task, not shared
      for (std::size_t t = range.begin(); t != range.end(); ++t) {
        const int x0 = int(t % std::size_t(tilesX)) * tile;
        const int y0 = int(t / std::size_t(tilesX)) * tile;
        const int x1 = std::min(x0 + tile, width);
        const int y1 = std::min(y0 + tile, height);
        TileStats& ts = tileStats[t];
        for (int y = y0; y < y1; ++y) {
          for (int x = x0; x < x1; ++x) {
            const Ray ray = camera.ray(x + 0.5, y + 0.5, width, height);
            const RayResult r = traceIndexRay(sampler, mVolume, mTransferFunction,
                                              toIndexSpace(mVolume, ray), options.step,
                                              options.earlyExitThreshold);
            image.at(x, y) = r.rgba;
            ts.raysHit += r.hit;
            ts.raysTerminatedEarly += r.terminatedEarly;
            ts.samples += r.samples;
            ts.samplesNonzero += r.samplesNonzero;
            ts.marchedLength += r.marchedLength;
          }
        }
        const std::size_t done = ++tilesDone;
        if (options.progress) options.progress(done, tileCount);
      }
    }, tbb::simple_partitioner());
  });
  stats.renderSeconds = secondsSince(renderStart);

  // Summed in tile order, so the totals (marchedLength included) do not depend on scheduling.
  for (const TileStats& ts : tileStats) {
    stats.raysHit += ts.raysHit;
    stats.raysTerminatedEarly += ts.raysTerminatedEarly;
    stats.samples += ts.samples;
    stats.samplesNonzero += ts.samplesNonzero;
    stats.marchedLength += ts.marchedLength;
  }
  return result;
}

std::string RenderStats::toJson() const {
  nlohmann::ordered_json j;
  j["mode"] = mode;
  j["step_voxels"] = stepVoxels;
  j["oversampling"] = oversampling;
  j["window_voxels"] = windowVoxels;
  j["width"] = width;
  j["height"] = height;
  j["rays"] = rays;
  j["rays_hit"] = raysHit;
  j["rays_terminated_early"] = raysTerminatedEarly;
  j["samples"] = samples;
  j["samples_nonzero"] = samplesNonzero;
  j["samples_skipped"] = samplesSkipped;
  j["marched_length_voxels"] = marchedLength;
  j["skipped_length_voxels"] = skippedLength;
  j["early_exit_threshold"] = earlyExitThreshold;
  j["threads"] = threads;
  j["setup_seconds"] = setupSeconds;
  j["render_seconds"] = renderSeconds;
  j["samples_per_second"] = samplesPerSecond();
  return j.dump(2);
}

}  // namespace nyqvol
