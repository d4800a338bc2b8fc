/// @file dispatch.h
/// The one dispatch of a render over the resolved march, sampler kind and transfer-function kind,
/// and the fast marches' float shading: render()'s tile loop and traceRay()
/// (render/tiles/ray_caster.cpp) and the error estimate's pilots (render/plan/error_estimate.cpp)
/// all go through it, so the pilots' rays give render()'s pixels.
#pragma once

#include "render/integrate/packets/packet_kernel.h"
#include "render/plan/plan.h"

#include <variant>

namespace nyqvol {

/// Calls f(march, valueSamplerFactory, classifier) once for the resolved march, sampler kind and
/// transfer-function kind.
template <class F>
void dispatchResolved(const ResolvedPolicy& policy, const RayCaster& caster, F&& f) {
  std::visit(
      [&](const auto& march) {
        auto withTf = [&](auto makeSampler) {
          const ShadeSetup* shade = policy.shade.get();
          if (const TransferFunction2D* tf2 = caster.transferFunction2D()) {
            const Classify2D c{tf2, policy.denseGradient.get()};
            if (shade)
              f(march, makeSampler, Shaded<Classify2D>{c, shade});
            else
              f(march, makeSampler, c);
          } else if (shade) {
            f(march, makeSampler, Shaded<TransferFunction>{caster.transferFunction(), shade});
          } else {
            f(march, makeSampler, caster.transferFunction());
          }
        };
        if (policy.dense) {
          const DenseGrid* grid = policy.dense.get();
          withTf([grid] { return DenseSampler(*grid); });
        } else {
          const Volume* volume = &caster.volume();
          withTf([volume] { return VdbSampler(*volume); });
        }
      },
      policy.march);
}

/// The float form of the shading (FastShade) for a fast march, once per render, with the
/// precomputed gradient where the options chose it.
inline void prepareResolvedFastShading(ResolvedPolicy& policy) {
  const ShadingGradient* gradient = policy.shadingGradient.get();
  if (auto* u = std::get_if<FastUniformMarch>(&policy.march)) prepareFastShade(*u, gradient);
  if (auto* a = std::get_if<FastAdaptiveMarch>(&policy.march)) prepareFastShade(*a, gradient);
}

/// A plan resolved for marching: the step policy, the camera's clip, the shading (lit from the
/// camera's light) and its float form.
inline ResolvedPolicy resolveForMarch(RenderPlan& plan, const Camera& camera, RenderStats& stats) {
  ResolvedPolicy policy = resolvePolicy(plan, stats);
  resolveCameraClip(plan, policy, stats);
  resolveShading(plan, worldLight(plan.options->shading.light, camera), policy, stats);
  prepareResolvedFastShading(policy);
  return policy;
}

/// The packet kernel the resolved march runs in, or null for scalar rays. Ray packets serve the
/// fast uniform march (over the chunked copy where 32-bit indices reach its pool, unshaded: the
/// shading's neighbours may lie in another chunk) and the fast adaptive march over the dense
/// copy, shaded or not; everything else is scalar.
inline const packet::Kernel* resolvedPacketKernel(const ResolvedPolicy& policy, const std::string& simd) {
  const auto* uniform = std::get_if<FastUniformMarch>(&policy.march);
  const auto* adaptive = std::get_if<FastAdaptiveMarch>(&policy.march);
  const bool packets = (uniform && (uniform->grid || (!policy.shade && uniform->chunks->packetAddressable()))) ||
                       (adaptive && adaptive->grid);
  return packets ? packetKernel(simd) : nullptr;
}

}  // namespace nyqvol
