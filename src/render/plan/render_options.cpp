// RenderOptions: policy names, validation, the work-limit check and the thread count.
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/preintegration.h>

#include "render/integrate/packets/packet_kernel.h"

#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace nyqvol {

std::string stepPolicyName(const StepPolicy& policy) {
  return std::visit(
      [](const auto& p) -> std::string {
        using P = std::decay_t<decltype(p)>;
        if constexpr (std::is_same_v<P, UniformStep>)
          return "uniform";
        else if constexpr (std::is_same_v<P, GlobalNyquistStep>)
          return "global";
        else if constexpr (std::is_same_v<P, KrausStep>)
          return "kraus";
        else if constexpr (std::is_same_v<P, PreintegratedStep>)
          return "preintegrated";
        else
          return "adaptive";
      },
      policy);
}

std::string adaptiveBoundName(AdaptiveBound bound) { return bound == AdaptiveBound::Paper ? "paper" : "composite"; }

SamplerKind parseSamplerKind(const std::string& name) {
  if (name == "dense") return SamplerKind::Dense;
  if (name == "openvdb") return SamplerKind::OpenVdb;
  throw std::invalid_argument("sampler '" + name + "': must be dense or openvdb");
}

std::string shadingStepTermName(ShadingStepTerm term) {
  switch (term) {
    case ShadingStepTerm::Off: return "off";
    case ShadingStepTerm::Max: return "max";
    default: return "median";
  }
}

ShadingStepTerm parseShadingStepTerm(const std::string& name) {
  if (name == "on") return ShadingStepTerm::Median;
  for (ShadingStepTerm t : {ShadingStepTerm::Off, ShadingStepTerm::Median, ShadingStepTerm::Max})
    if (name == shadingStepTermName(t)) return t;
  throw std::invalid_argument("shading step '" + name + "': must be off, median (on) or max");
}

AdaptiveBound parseAdaptiveBound(const std::string& name) {
  if (name == adaptiveBoundName(AdaptiveBound::Composite)) return AdaptiveBound::Composite;
  if (name == adaptiveBoundName(AdaptiveBound::Paper)) return AdaptiveBound::Paper;
  throw std::invalid_argument("adaptive bound '" + name + "': must be composite or paper");
}

StepPolicy parseStepPolicy(const StepPolicyRequest& r) {
  const AdaptiveBound bound = parseAdaptiveBound(r.adaptiveBound);  // a misspelt bound is an error for any policy
  AdaptiveStep adaptive{r.oversampling, r.windowVoxels, r.minStepVoxels, bound};
  parseAdaptiveRefinements(r.adaptiveRefinements, adaptive);  // and so is a misspelt refinement
  if (r.sampling == "uniform") return UniformStep{r.stepVoxels};
  if (r.sampling == "preintegrated") return PreintegratedStep{r.stepVoxels, r.tableResolution, r.tableOversampling};
  if (r.sampling == "global") return GlobalNyquistStep{r.oversampling, r.minStepVoxels};
  if (r.sampling == "kraus") return KrausStep{r.oversampling, r.minStepVoxels};
  if (r.sampling == "adaptive") return adaptive;
  throw std::invalid_argument("sampling '" + r.sampling + "': must be " + kStepPolicyNames);
}

namespace {

void requirePositiveOption(double x, const std::string& what) {
  if (!(x > 0.0) || !std::isfinite(x))
    throw std::invalid_argument(what + " " + std::to_string(x) + ": must be a positive, finite number");
}

}  // namespace

void validate(const RenderOptions& options) {
  std::visit(
      [](const auto& p) {
        using P = std::decay_t<decltype(p)>;
        if constexpr (std::is_same_v<P, UniformStep>) {
          requirePositiveOption(p.stepVoxels, "step (voxels)");
        } else if constexpr (std::is_same_v<P, PreintegratedStep>) {
          requirePositiveOption(p.stepVoxels, "step (voxels)");
          requirePositiveOption(p.tableOversampling, "table oversampling");
          if (p.tableResolution < 2 || p.tableResolution > kMaxPreintegrationResolution)
            throw std::invalid_argument("table resolution " + std::to_string(p.tableResolution) +
                                        ": must be from 2 to " + std::to_string(kMaxPreintegrationResolution));
        } else {
          requirePositiveOption(p.oversampling, "oversampling");
          requirePositiveOption(p.minStepVoxels, "min step (voxels)");
          if constexpr (std::is_same_v<P, AdaptiveStep>) {
            if (p.windowVoxels < 1 || p.windowVoxels > kMaxWindowVoxels)
              throw std::invalid_argument("window " + std::to_string(p.windowVoxels) + ": must be from 1 to " +
                                          std::to_string(kMaxWindowVoxels) + " voxels");
            if (p.minStepVoxels > p.windowVoxels)
              throw std::invalid_argument("min step " + std::to_string(p.minStepVoxels) +
                                          ": must not exceed the window (" + std::to_string(p.windowVoxels) +
                                          " voxels)");
          }
        }
      },
      options.step);
  if (options.tfBandwidth && !(*options.tfBandwidth >= 0.0 && std::isfinite(*options.tfBandwidth)))
    throw std::invalid_argument("transfer-function bandwidth " + std::to_string(*options.tfBandwidth) +
                                ": must be finite and >= 0 (cycles per data unit)");
  checkClip(options.clip);
  if (options.shading.material) checkMaterial(*options.shading.material);
  if (const std::optional<double>& t = options.shading.gradientThreshold; t && !(*t >= 0.0 && std::isfinite(*t)))
    throw std::invalid_argument("shading gradient threshold " + std::to_string(*t) +
                                ": must be finite and >= 0 (a fraction of the data range per voxel)");
  const glm::dvec3& light = options.shading.light.direction;
  if (!(glm::length(light) > 0.0) || !std::isfinite(light.x + light.y + light.z))
    throw std::invalid_argument("light direction: must be a finite, non-zero vector");
  if (!(options.earlyExitThreshold >= 0.0 && options.earlyExitThreshold < 1.0))
    throw std::invalid_argument("early-exit threshold " + std::to_string(options.earlyExitThreshold) +
                                ": must be in [0, 1) (0 turns early termination off)");
  if (options.execution.threads < 0)
    throw std::invalid_argument("threads " + std::to_string(options.execution.threads) +
                                ": must be >= 0 (0 = all hardware threads)");
  packetKernel(options.engine.simd);  // throws for a name this CPU or build cannot run
  if (const std::string& n = options.engine.normals; n != "central" && n != "precomputed" && n != "auto")
    throw std::invalid_argument("shading normals '" + n + "': must be auto, central or precomputed");
  if (options.execution.tileSize < 1)
    throw std::invalid_argument("tile size " + std::to_string(options.execution.tileSize) + ": must be >= 1");
  if (!(options.execution.maxSamples >= 0.0))
    throw std::invalid_argument("max samples " + std::to_string(options.execution.maxSamples) +
                                ": must be >= 0 (0 = no limit)");
}

void checkSamples(double samples, double limit, const std::string& what) {
  if (!(limit > 0.0) || std::isinf(limit) || samples <= limit) return;
  char buf[200];
  std::snprintf(buf, sizeof buf,
                ": about %.3g samples, more than the limit %.3g (ExecutionOptions::maxSamples; raise it with "
                "--max-samples, 0 = no limit)",
                samples, limit);
  throw std::invalid_argument(what + buf);
}

int effectiveThreads(int requested) {
  // TBB runs at most max_allowed_parallelism threads (the hardware's unless a global_control
  // lowers it), whatever an arena asks for: report that, not the request.
  const int allowed = int(
      std::min<std::size_t>(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism), 1u << 30));
  const int automatic = std::min(tbb::info::default_concurrency(), allowed);
  if (requested <= 0) return std::max(1, automatic);
  return std::max(1, std::min(requested, allowed));
}

}  // namespace nyqvol
