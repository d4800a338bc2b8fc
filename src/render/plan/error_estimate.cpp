// The render's error estimate (error_estimate.h): pilots at half and twice the step over a strided
// subset of the image's pixels, traced through render()'s own plan, and the norms of their
// differences from the image there.
#include "render/plan/error_estimate.h"

#include "render/tiles/dispatch.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

namespace nyqvol {

StepPolicy coarsenedPolicy(const StepPolicy& policy, double factor) {
  return std::visit(
      [factor](auto p) -> StepPolicy {
        using P = std::decay_t<decltype(p)>;
        if constexpr (std::is_same_v<P, UniformStep> || std::is_same_v<P, PreintegratedStep>)
          p.stepVoxels *= factor;
        else
          p.oversampling /= factor;
        return p;
      },
      policy);
}

namespace {

void checkSameSize(const Image& a, const Image& b) {
  if (a.width() != b.width() || a.height() != b.height())
    throw std::invalid_argument("error estimate: the pilot's size differs from the image's");
}

double snrFrom(double image2, double error2) {
  if (error2 == 0.0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(std::sqrt(image2 / error2));
}

}  // namespace

double estimatedSnrDb(const Image& atStep, const Image& atTwiceStep) {
  checkSameSize(atStep, atTwiceStep);
  double norm2 = 0.0, d2 = 0.0;
  for (int y = 0; y < atStep.height(); ++y)
    for (int x = 0; x < atStep.width(); ++x) {
      const glm::dvec4 a(atStep.at(x, y)), d = glm::dvec4(atTwiceStep.at(x, y)) - a;
      norm2 += glm::dot(a, a);
      d2 += glm::dot(d, d);
    }
  return snrFrom(norm2, d2 / (1.0 + std::exp2(2.0 * kEstimateOrder)));
}

LadderNorms ladderNorms(const Image& atHalfStep, const Image& atStep, const Image& atTwiceStep) {
  checkSameSize(atStep, atHalfStep);
  checkSameSize(atStep, atTwiceStep);
  LadderNorms n;
  for (int y = 0; y < atStep.height(); ++y)
    for (int x = 0; x < atStep.width(); ++x) {
      const glm::dvec4 a(atStep.at(x, y));
      const glm::dvec4 d0 = a - glm::dvec4(atHalfStep.at(x, y)), d1 = glm::dvec4(atTwiceStep.at(x, y)) - a;
      n.image2 += glm::dot(a, a);
      n.fine2 += glm::dot(d0, d0);
      n.coarse2 += glm::dot(d1, d1);
    }
  return n;
}

double ladderRatio(const LadderNorms& n) {
  if (n.fine2 == 0.0) return 1.0;
  return std::clamp(std::sqrt(n.coarse2 / n.fine2), 1.0, kMaxLadderRatio);
}

double ladderErrorNorm(const LadderNorms& n) {
  const double k = ladderRatio(n);
  return std::sqrt(n.fine2 / (1.0 + 1.0 / (k * k)));
}

double ladderSnrDb(const LadderNorms& n) {
  const double e = ladderErrorNorm(n);
  return snrFrom(n.image2, e * e);
}

namespace {

/// Whether the pilot at half the step can be rendered as the image was: the fast integrator
/// keeps uniform steps of kFastMinStepVoxels and more (finer ones would take the reference).
bool finePilotKeepsIntegrator(const RenderOptions& options) {
  if (options.engine.integrator != Integrator::Fast) return true;
  if (const auto* u = std::get_if<UniformStep>(&options.step)) return u->stepVoxels / 2.0 >= kFastMinStepVoxels;
  return true;
}

/// The subset's pixels of the image.
Image subsetOf(const Image& image, const EstimateSubset& subset) {
  Image out(subset.columns, subset.rows);
  for (int r = 0; r < subset.rows; ++r)
    for (int c = 0; c < subset.columns; ++c) out.at(c, r) = image.at(subset.column(c), subset.row(r));
  return out;
}

/// Whether the finer pilot over the subset fits the work limit: render()'s bound for the whole
/// image at s/2 (quick, then tight where the quick one exceeds), scaled to the subset's pixels.
bool finePilotFitsWorkLimit(const RayCaster& caster, const Camera& camera, int width, int height,
                            const RenderOptions& fine, const EstimateSubset& subset) {
  const double limit = fine.execution.maxSamples;
  if (limit <= 0.0) return true;
  const double share = double(subset.columns) * subset.rows / (double(width) * height);
  if (share * caster.sampleBound(camera, width, height, fine, RayCaster::Bound::Quick) <= limit) return true;
  return share * caster.sampleBound(camera, width, height, fine, RayCaster::Bound::Tight) <= limit;
}

}  // namespace

EstimateSubset estimateSubset(int width, int height, int minPixels) {
  const auto count = [&](int m) { return double((width + m - 1) / m) * ((height + m - 1) / m); };
  int m = std::max(1, int(std::sqrt(double(width) * height / std::max(1, minPixels))));
  while (m > 1 && count(m) < minPixels) --m;
  EstimateSubset s;
  s.stride = m;
  s.columns = (width + m - 1) / m;
  s.rows = (height + m - 1) / m;
  // Centred in each m x m cell where the cell is whole (the last, partial one takes its first pixel).
  s.offset = std::min(m / 2, std::min(width - 1 - (s.columns - 1) * m, height - 1 - (s.rows - 1) * m));
  return s;
}

namespace {

/// What every row of a subset's render reads.
struct SubsetJob {
  const RayCaster& caster;
  const Camera& camera;
  int width, height;
  const RenderOptions& options;
  const EstimateSubset& subset;
  const ResolvedPolicy& policy;
  const packet::Kernel* kernel;  ///< null: scalar rays
};

/// Row r of the subset into out: the row's rays as one batch of packets where render() takes
/// packets (the same results as scalar rays, bit for bit), else one scalar ray at a time.
template <class March, class Samplers, class TF>
void traceSubsetRow(int r, const SubsetJob& job, const March& march, const Samplers& samplers, const TF& tf, Image& out,
                    std::vector<IndexRay>& rays, std::vector<int>& columns, std::vector<RayResult>& results) {
  const EmptySpaceSkipper* skip = job.policy.skip ? &job.policy.skipper : nullptr;
  const int row = job.subset.row(r);
  rays.clear();
  columns.clear();
  for (int c = 0; c < job.subset.columns; ++c) {
    const int col = job.subset.column(c);
    auto ray =
        toIndexRay(job.caster.volume(), job.camera.ray(col + 0.5, row + 0.5, job.width, job.height), &job.policy.clip);
    if (!ray) continue;  // the pixel stays 0, as render() leaves it
    if (!kIsFastMarch<March> || !job.kernel) {
      out.at(c, r) = traceAny(march, samplers, tf, *ray, job.options, skip, {col, row}).rgba;
      continue;
    }
    if (job.options.jitter) ray->jitter = jitterFraction({col, row});
    rays.push_back(*ray);
    columns.push_back(c);
  }
  if constexpr (kIsFastMarch<March>) {
    if (rays.empty()) return;
    results.resize(rays.size());
    march.runPackets(*job.kernel, rays.data(), rays.size(), float(job.options.earlyExitThreshold), skip,
                     results.data());
    for (std::size_t i = 0; i < rays.size(); ++i) out.at(columns[i], r) = results[i].rgba;
  }
}

}  // namespace

Image renderSubset(const RayCaster& caster, const Camera& camera, int width, int height, const RenderOptions& options,
                   const EstimateSubset& subset) {
  // render()'s plan and resolution (renderImage in render/tiles/ray_caster.cpp), once per pilot.
  RenderPlan plan = planRender(caster, camera, width, height, options);
  RenderStats stats;
  const ResolvedPolicy policy = resolveForMarch(plan, camera, stats);
  const SubsetJob job{caster,  camera, width,  height,
                      options, subset, policy, resolvedPacketKernel(policy, options.engine.simd)};
  Image out(subset.columns, subset.rows);
  tbb::task_arena arena(effectiveThreads(options.execution.threads));
  dispatchResolved(policy, caster, [&](const auto& march, auto makeSampler, const auto& tf) {
    using M = std::decay_t<decltype(march)>;
    using S = decltype(makeSampler());
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<int>(0, subset.rows), [&](const tbb::blocked_range<int>& rows) {
        const TaskSamplers<M, S> samplers(makeSampler(), march);  // accessors are per task, not shared
        std::vector<IndexRay> rays;
        std::vector<int> columns;
        std::vector<RayResult> results;
        for (int r = rows.begin(); r != rows.end(); ++r)
          traceSubsetRow(r, job, march, samplers, tf, out, rays, columns, results);
      });
    });
  });
  return out;
}

void addErrorEstimate(const RayCaster& caster, const Camera& camera, const Image& image, const RenderOptions& options,
                      RenderStats& stats, int minPixels) {
  if (!options.estimateError || options.sortLast.cells) return;
  const auto start = std::chrono::steady_clock::now();
  const int width = image.width(), height = image.height();
  const EstimateSubset subset = estimateSubset(width, height, minPixels);
  RenderOptions pilot = options;
  pilot.estimateError = false;
  pilot.execution.progress = nullptr;
  pilot.execution.maxSamples = 0.0;  // planRender() would bound the whole image: the subset's bound is below
  const Image atStep = subsetOf(image, subset);
  pilot.step = coarsenedPolicy(options.step, 2.0);
  const Image coarse = renderSubset(caster, camera, width, height, pilot, subset);
  std::optional<Image> fine;
  pilot.step = coarsenedPolicy(options.step, 0.5);
  pilot.execution.maxSamples = options.execution.maxSamples;
  if (finePilotKeepsIntegrator(options) && finePilotFitsWorkLimit(caster, camera, width, height, pilot, subset)) {
    pilot.execution.maxSamples = 0.0;
    fine = renderSubset(caster, camera, width, height, pilot, subset);
  }
  stats.estimatedSnrDb = fine ? ladderSnrDb(ladderNorms(*fine, atStep, coarse)) : estimatedSnrDb(atStep, coarse);
  stats.estimateSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace nyqvol
