// The composite adaptive bound in the renderer (render/iterate/adaptive_cursor.h,
// render/plan/plan.cpp): exact constant cells, the float integrator against the reference over
// the same segments, determinism, and each step against the bound of the cells it crosses.
#include "render/iterate/adaptive_cursor.h"
#include "render/plan/plan.h"

#include "support/bench_scene.h"
#include "support/images.h"

#include <nyqvol/evaluation/metrics.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/local_bandwidth.h>
#include <nyqvol/theory/presets.h>

#include <catch2/catch.hpp>

#include <cmath>
#include <string>
#include <vector>

using namespace nyqvol;
using nyqvol::test::sameImage;
using nyqvol::test::Scene;

namespace {

RenderOptions compositeOptions(Integrator integrator, bool skip = true, int threads = 0) {
  RenderOptions o;
  // The composite bound itself, without the refinements (adaptive_refinements_test checks them
  // against it cell by cell).
  AdaptiveStep p{2.0, 4, kDefaultMinStepVoxels, AdaptiveBound::Composite};
  parseAdaptiveRefinements("none", p);
  o.step = p;
  o.engine.integrator = integrator;
  o.engine.skipEmpty = skip;
  o.execution.threads = threads;
  return o;
}

std::vector<Scene> scenes() {
  return {nyqvol::test::toothScene(), nyqvol::test::hipipScene(), nyqvol::test::neghipScene(),
          nyqvol::test::headsqScene(), nyqvol::test::cloudScene()};
}

}  // namespace

TEST_CASE("a constant volume under the composite bound is one exact segment per macro-cell", "[cell_steps]") {
  const Volume v = makeConstant({33, 33, 33}, 100.0f);
  const double tau = 0.05;
  const TransferFunction tf({{0.0, {1, 0.5, 0.25}, tau}, {255.0, {1, 0.5, 0.25}, tau}}, {0, 255}, "flat");
  const RayCaster caster(v, tf);
  for (Integrator integrator : {Integrator::Fast, Integrator::Reference}) {
    RenderOptions o = compositeOptions(integrator);
    o.earlyExitThreshold = 0.0;
    RenderStats stats;
    RenderPlan plan = planRay(caster, o);
    const ResolvedPolicy resolved = resolvePolicy(plan, stats);
    CHECK(stats.adaptiveBound == "composite");
    CHECK(stats.constantCells == 64);  // 4^3 cells, all constant
    CHECK(stats.steppedCells == 0);
    // A ray along x through the middle: 4 cells, 4 segments, alpha = 1 - exp(-tau L) exactly.
    const Ray ray{glm::dvec3(v.indexToWorld() * glm::dvec4(-5.0, 16.5, 16.5, 1.0)), glm::dvec3(1.0, 0.0, 0.0)};
    const RayResult r = caster.traceRay(ray, o);
    CHECK(r.samples == 4);
    const double alpha = 1.0 - std::exp(-tau * 32.0);
    CHECK(r.rgba.a == Approx(alpha).epsilon(1e-6));
    CHECK(r.rgba.r == Approx(alpha).epsilon(1e-6));
    CHECK(r.rgba.g == Approx(0.5 * alpha).epsilon(1e-6));
  }
}

TEST_CASE(
    "the composite bound: the float integrator is within 55 dB of the reference over the same segments, "
    "and images do not depend on the thread count",
    "[cell_steps]") {
  for (const Scene& scene : scenes()) {
    const Volume volume = scene.volume();
    const RayCaster caster(volume, TransferFunction::load(resolveTransferFunction(scene.preset)));
    const Camera camera = nyqvol::test::cameraFor(volume, scene);
    const auto fast = caster.render(camera, 48, 48, compositeOptions(Integrator::Fast));
    const auto reference = caster.render(camera, 48, 48, compositeOptions(Integrator::Reference));
    CHECK(fast.stats.integrator == "fast");
    CHECK(reference.stats.integrator == "reference");
    // The same cells, steps and midpoints: the same sample counts.
    CHECK(fast.stats.samples == reference.stats.samples);
    const double snr = paperSnr(reference.image, fast.image);
    INFO(scene.name << ": fast vs reference " << snr << " dB, " << fast.stats.constantCells << " constant and "
                    << fast.stats.steppedCells << " stepped cells");
    CHECK(snr >= 55.0);
    CHECK(sameImage(fast.image, caster.render(camera, 48, 48, compositeOptions(Integrator::Fast, true, 1)).image));
    CHECK(sameImage(reference.image,
                    caster.render(camera, 48, 48, compositeOptions(Integrator::Reference, true, 1)).image));
  }
}

TEST_CASE("each composite step is at most the composite bound of every cell its segment overlaps", "[cell_steps]") {
  for (const Scene& scene : scenes()) {
    const Volume volume = scene.volume();
    for (const std::string& family : {std::string(), std::string("_sharp")}) {
      const RayCaster caster(volume, TransferFunction::load(resolveTransferFunction(scene.preset + family)));
      const RenderOptions o = compositeOptions(Integrator::Reference, /*skip=*/false);
      RenderStats stats;
      RenderPlan plan = planRay(caster, o);
      const ResolvedPolicy resolved = resolvePolicy(plan, stats);
      const auto* march = std::get_if<CellAdaptiveMarch>(&resolved.march);
      REQUIRE(march);
      // Brute force per cell: the bound from the cell's value range and gradient maximum.
      const auto table = caster.analysis().rangeBandwidth();
      const auto& values = caster.analysis().macroCells()->ranges();
      const auto& gradients = caster.analysis().gradientCells()->ranges();
      const AdaptiveStep& p = std::get<AdaptiveStep>(o.step);
      std::vector<double> bound(values.size());
      for (std::size_t i = 0; i < values.size(); ++i) {
        const bool constant = table->constantOver(values[i].x, values[i].y);
        bound[i] =
            compositeStep(caster.analysis().dataBandwidth(), constant ? 0.0 : table->over(values[i].x, values[i].y),
                          gradients[i].y, constant, p.oversampling, p.minStepVoxels, p.windowVoxels);
      }
      const Camera camera = nyqvol::test::cameraFor(volume, scene);
      const EmptySpaceSkipper& cells = march->steps.cells;
      std::uint64_t checked = 0, violations = 0, constantSegments = 0;
      for (int y = 0; y < 24; ++y)
        for (int x = 0; x < 24; ++x) {
          const auto ray = toIndexRay(volume, camera.ray(x + 0.5, y + 0.5, 24, 24));
          if (!ray) continue;
          RayResult r;
          march->steps.segments(*ray, r, [&](double a, double e, double s) {
            // Every cell the segment overlaps (sampled finely inside it).
            double smallest = kInf;
            for (int k = 0; k < 64; ++k) {
              glm::ivec3 cell;
              cells.emptyAt(ray->origin + ray->direction * (a + (e - a) * ((k + 0.5) / 64.0)), cell);
              const std::size_t i = (std::size_t(cell.z) * cells.cells.y + cell.y) * cells.cells.x + cell.x;
              smallest = std::min(smallest, bound[i]);
            }
            ++checked;
            if (std::isinf(s)) ++constantSegments;
            violations += (e - a) > smallest * (1.0 + 1e-9);
            return true;
          });
        }
      INFO(scene.name << family << ": " << checked << " segments, " << constantSegments << " constant");
      CHECK(checked > 100);
      CHECK(violations == 0);
    }
  }
}
