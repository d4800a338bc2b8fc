// The render's error estimate (error_estimate.h): pilot renders at half and twice the step and the
// norms of their differences from the image.
#include "render/plan/error_estimate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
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

}  // namespace

void addErrorEstimate(const RayCaster& caster, const Camera& camera, const Image& image, const RenderOptions& options,
                      RenderStats& stats) {
  if (!options.estimateError || options.sortLast.cells) return;
  const auto start = std::chrono::steady_clock::now();
  RenderOptions pilot = options;
  pilot.estimateError = false;
  pilot.execution.progress = nullptr;
  pilot.step = coarsenedPolicy(options.step, 2.0);
  const Image coarse = caster.render(camera, image.width(), image.height(), pilot).image;
  std::optional<Image> fine;
  if (finePilotKeepsIntegrator(options)) {
    pilot.step = coarsenedPolicy(options.step, 0.5);
    try {
      fine = caster.render(camera, image.width(), image.height(), pilot).image;
    } catch (const std::invalid_argument&) {
      // Over the work limit (checked before anything is rendered): the coarse pair's estimate.
    }
  }
  stats.estimatedSnrDb = fine ? ladderSnrDb(ladderNorms(*fine, image, coarse)) : estimatedSnrDb(image, coarse);
  stats.estimateSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace nyqvol
