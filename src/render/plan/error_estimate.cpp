// The render's error estimate (error_estimate.h): a pilot render at twice the step and the
// norm of its difference from the image.
#include "render/plan/error_estimate.h"

#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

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

double estimatedSnrDb(const Image& atStep, const Image& atTwiceStep) {
  if (atStep.width() != atTwiceStep.width() || atStep.height() != atTwiceStep.height())
    throw std::invalid_argument("error estimate: the pilot's size differs from the image's");
  double norm2 = 0.0, d2 = 0.0;
  for (int y = 0; y < atStep.height(); ++y)
    for (int x = 0; x < atStep.width(); ++x) {
      const glm::dvec4 a(atStep.at(x, y)), d = glm::dvec4(atTwiceStep.at(x, y)) - a;
      norm2 += glm::dot(a, a);
      d2 += glm::dot(d, d);
    }
  if (d2 == 0.0) return std::numeric_limits<double>::infinity();
  const double error = std::sqrt(d2 / (1.0 + std::exp2(2.0 * kEstimateOrder)));
  return 10.0 * std::log10(std::sqrt(norm2) / error);
}

void addErrorEstimate(const RayCaster& caster, const Camera& camera, const Image& image, const RenderOptions& options,
                      RenderStats& stats) {
  if (!options.estimateError || options.sortLast.cells) return;
  const auto start = std::chrono::steady_clock::now();
  RenderOptions pilot = options;
  pilot.estimateError = false;
  pilot.execution.progress = nullptr;
  pilot.step = coarsenedPolicy(options.step, 2.0);
  const Image coarse = caster.render(camera, image.width(), image.height(), pilot).image;
  stats.estimatedSnrDb = estimatedSnrDb(image, coarse);
  stats.estimateSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace nyqvol
