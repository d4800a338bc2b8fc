// Work bounds of a render (work_bound.h): what ExecutionOptions::maxSamples is checked against.
#include "render/plan/work_bound.h"

#include "render/plan/cell_bounds.h"
#include "render/plan/plan.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

namespace nyqvol {

std::string number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

SmallestStep smallestStep(const RayCaster& caster, const RenderOptions& options, bool tight, const ShadingTerm* term) {
  SmallestStep out;
  std::visit(
      [&](const auto& p) {
        using P = std::decay_t<decltype(p)>;
        if constexpr (std::is_same_v<P, UniformStep>) {
          out.stepVoxels = p.stepVoxels;
          out.what = "step " + number(p.stepVoxels) + " voxels (UniformStep::stepVoxels, --step)";
        } else if constexpr (std::is_same_v<P, PreintegratedStep>) {
          out.stepVoxels = p.stepVoxels;
          out.perRay = 3.0;  // f at the front of the first segment too
          out.what = "pre-integrated step " + number(p.stepVoxels) + " voxels (PreintegratedStep::stepVoxels, --step)";
        } else {
          const std::string q = "oversampling " + number(p.oversampling) + " (--oversample)";
          const std::string minStep = "min step " + number(p.minStepVoxels) + " voxels (--min-step)";
          out.stepVoxels = p.minStepVoxels;
          out.what = stepPolicyName(options.step) + " steps down to the " + minStep;
          if (!tight) return;
          const double shading = term ? term->largest : shadingTerm(caster, options).largest;
          if constexpr (std::is_same_v<P, GlobalNyquistStep>) {
            out.stepVoxels = globalStepVoxels(caster, p, renderTfBandwidth(caster, options), shading);
            out.what = "global step " + number(out.stepVoxels) + " voxels from " + q + ", at least the " + minStep;
          } else if constexpr (std::is_same_v<P, KrausStep>) {
            out.stepVoxels = krausStepVoxels(caster, p, renderTfBandwidth(caster, options));
            out.what = "kraus step " + number(out.stepVoxels) + " voxels from " + q + ", at least the " + minStep;
          } else {
            // Every adaptive segment bounds max|f'| over it by at most the largest gradient (the
            // max-filtered grid's values are the gradient grid's), so no step is below the step for it.
            const double window = double(p.windowVoxels);
            if (const TransferFunction2D* tf2 = caster.transferFunction2D()) {
              const VolumeAnalysis& analysis = caster.analysis();
              const double v = analysis.maxGradient() * tf2->eq21FrequencyBound(1.0, 0.0) +
                               analysis.maxGradientGradient() * tf2->eq21FrequencyBound(0.0, 1.0) + shading;
              out.stepVoxels = v > 0.0 ? std::clamp(1.0 / (2.0 * p.oversampling * v), p.minStepVoxels, window) : window;
            } else {
              const double vh = renderTfBandwidth(caster, options) * caster.analysis().maxGradient();
              // The balance and power-of-two refinements map the frequency and round steps down
              // (cell_bounds.h), both monotonically.
              const CellRefinements refine = resolveRefinements(p);
              const double v = vh + shading;
              out.stepVoxels =
                  stepForFrequency(refine.balance ? balancedFrequency(v) : v, p.oversampling, p.minStepVoxels, window);
              if (refine.powerOfTwo) out.stepVoxels = powerOfTwoStep(out.stepVoxels, p.minStepVoxels, window);
            }
            out.what =
                "adaptive steps down to " + number(out.stepVoxels) + " voxels from " + q + ", at least the " + minStep;
          }
        }
      },
      options.step);
  return out;
}

RayLengths quickRayLengths(const Volume& volume, int width, int height) {
  const double rays = double(width) * double(height);
  return {rays, rays * domainDiagonal(volume)};
}

/// Each pixel's ray clipped to the box; rows summed in order, so the sum does not depend on threads.
RayLengths tightRayLengths(const Volume& volume, const Camera& camera, int width, int height, int threads) {
  std::vector<RayLengths> rows(static_cast<std::size_t>(height));
  tbb::task_arena arena(effectiveThreads(threads));
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, height), [&](const tbb::blocked_range<int>& range) {
      for (int y = range.begin(); y != range.end(); ++y) {
        RayLengths& row = rows[std::size_t(y)];
        for (int x = 0; x < width; ++x)
          if (const auto ray = toIndexRay(volume, camera.ray(x + 0.5, y + 0.5, width, height))) {
            row.rays += 1.0;
            row.lengthVoxels += ray->t1 - ray->t0;
          }
      }
    });
  });
  RayLengths all;
  for (const RayLengths& row : rows) {
    all.rays += row.rays;
    all.lengthVoxels += row.lengthVoxels;
  }
  return all;
}

double samplesFor(const RayLengths& rays, const SmallestStep& step) {
  return rays.lengthVoxels / step.stepVoxels * (1.0 + 1e-9) + step.perRay * rays.rays;
}

double tableSubSteps(const TransferFunction& tf, const PreintegratedStep& p, double tfBandwidth) {
  const std::vector<TfPoint>& points = tf.points();
  const double lo = std::min(tf.domain()[0], points.front().value);
  const double hi = std::max(tf.domain()[1], points.back().value);
  const double spacing = (hi > lo ? hi - lo : 1.0) / double(p.tableResolution - 1);
  const double valueStep = tfBandwidth > 0.0 ? 1.0 / (2.0 * p.tableOversampling * tfBandwidth) : kInf;
  const double res = double(p.tableResolution);
  double total = res;  // the diagonal: one sub-step each
  for (int d = 1; d < p.tableResolution; ++d) {
    const double n = std::isfinite(valueStep) ? std::ceil(double(d) * spacing / valueStep * (1.0 + 1e-12)) : 1.0;
    total += 2.0 * (res - double(d)) * std::clamp(n, 1.0, double(kMaxPreintegrationSubSteps));
  }
  return total;
}

}  // namespace nyqvol
