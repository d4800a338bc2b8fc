// A render's plan (plan.h, RenderPlan): the options validated and the combination accepted once,
// the needs, and the memory and work the render would take checked before anything is built.
#include "render/derived/analysis_internals.h"
#include "render/plan/plan.h"
#include "render/plan/work_bound.h"

#include <nyqvol/core/image.h>
#include <nyqvol/core/memory.h>

#include <string>

namespace nyqvol {

namespace {

/// Refuses a render whose work has no end in sight. The quick bound costs nothing; the tight one
/// (a pass over the pixels, and max|f'| or v_f, which the render would build anyway) only when
/// the quick one exceeds the limit.
void checkWork(RenderPlan& plan) {
  const RayCaster& caster = *plan.caster;
  const RenderOptions& options = *plan.options;
  const double limit = options.execution.maxSamples;
  if (!(limit > 0.0)) return;
  const SmallestStep quick = smallestStep(caster, options, false);
  if (samplesFor(quickRayLengths(caster.volume(), plan.width, plan.height), quick) > limit) {
    const SmallestStep step = smallestStep(caster, options, true, &planShading(plan));
    checkSamples(
        samplesFor(tightRayLengths(caster.volume(), *plan.camera, plan.width, plan.height, options.execution.threads),
                   step),
        limit, step.what + " for " + plan.what);
  }
  // A pre-integration table not built yet is work of its own: its transfer-function samples.
  const auto* p = std::get_if<PreintegratedStep>(&options.step);
  if (!p || caster.transferFunction2D() || holds(caster.analysis(), Need{Need::Table, 0, tableKey(*p)})) return;
  checkSamples(tableSubSteps(caster.transferFunction(), *p, caster.analysis().tfBandwidth()), limit,
               "pre-integration table of " + std::to_string(p->tableResolution) + "x" +
                   std::to_string(p->tableResolution) + " entries (--table-resolution) at table oversampling " +
                   number(p->tableOversampling) + " (--table-oversample) for " + plan.what);
}

}  // namespace

RenderPlan planRay(const RayCaster& caster, const RenderOptions& options) {
  validate(options);
  RenderPlan plan;
  plan.caster = &caster;
  plan.options = &options;
  plan.what = stepPolicyName(options.step) + " rendering of '" + caster.volume().name() + "'";
  plan.needs = policyNeeds(caster, options);
  acceptPlan(caster, options, plan.needs);
  return plan;
}

RenderPlan planRender(const RayCaster& caster, const Camera& camera, int width, int height,
                      const RenderOptions& options) {
  validate(options);
  checkImageSize(width, height);
  RenderPlan plan;
  plan.caster = &caster;
  plan.options = &options;
  plan.camera = &camera;
  plan.width = width;
  plan.height = height;
  plan.what = stepPolicyName(options.step) + " rendering of '" + caster.volume().name() + "' at " +
              std::to_string(width) + "x" + std::to_string(height);
  plan.needs = policyNeeds(caster, options);
  acceptPlan(caster, options, plan.needs);
  // Fail up front, before building anything, when the image and derived data cannot fit ...
  checkMemory(planBytes(caster, width, height, plan.needs), plan.what);
  // ... or when the work has no end in sight.
  checkWork(plan);
  return plan;
}

double planBytes(const RayCaster& caster, int width, int height, const PolicyNeeds& needs) {
  double bytes = double(width) * double(height) * sizeof(glm::vec4);
  const VoxelStorage storage = caster.analysis().denseStorage();
  for (const Need& need : needs.derived)
    if (!holds(caster.analysis(), need)) bytes += needBytes(need, caster.volume(), storage);
  return bytes;
}

const ShadingTerm& planShading(RenderPlan& plan) {
  if (!plan.shading) plan.shading = shadingTerm(*plan.caster, *plan.options);
  return *plan.shading;
}

}  // namespace nyqvol
