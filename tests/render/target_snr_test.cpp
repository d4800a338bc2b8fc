// Rendering to a target SNR (nyqvol/render/target_snr.h) and the error estimate's accuracy over
// every bundled data set and preset family (render/plan/error_estimate.h).
#include "render/plan/error_estimate.h"

#include "support/bench_scene.h"

#include <nyqvol/evaluation/metrics.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/presets.h>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

using namespace nyqvol;
using namespace nyqvol::test;

namespace {

/// A bundled scene with one preset and shading on or off, its camera and its precise truth.
struct Fixture {
  RayCaster caster;
  Camera camera;
  int size;
  bool shaded;
  Image truth;
  Fixture(const Scene& s, const std::string& preset, bool shade, int px)
      : caster(s.volume(), TransferFunction::load(resolveTransferFunction(preset))),
        camera(cameraFor(caster.volume(), s)),
        size(px),
        shaded(shade),
        truth(render(UniformStep{1.0 / 64.0}, Integrator::Reference)) {}
  RenderOptions options(const StepPolicy& step) const {
    RenderOptions o;
    o.step = step;
    o.shading.enabled = shaded;
    o.estimateError = false;
    return o;
  }
  Image render(const StepPolicy& step, Integrator integrator = Integrator::Fast) const {
    RenderOptions o = options(step);
    o.engine.integrator = integrator;
    return caster.render(camera, size, size, o).image;
  }
};

double dot4(const Image& a, const Image& b, const Image& c, const Image& d) {
  double s = 0.0;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x)
      s += glm::dot(glm::dvec4(a.at(x, y)) - glm::dvec4(b.at(x, y)), glm::dvec4(c.at(x, y)) - glm::dvec4(d.at(x, y)));
  return s;
}

}  // namespace

TEST_CASE("The error estimate's diagnostics over every bundled scene", "[.estimate_diagnostics]") {
  const std::vector<Scene> scenes = {
      toothScene(),  hipipScene(), neghipScene(),
      headsqScene(), cloudScene(), bundledScene("nucleon", "nucleon_41x41x41_uint8.raw", "nucleon", 30, 20, {0, 1, 0})};
  const std::vector<std::pair<std::string, StepPolicy>> cases = {
      {"u1", UniformStep{1.0}},     {"u0.7", UniformStep{0.7}},   {"u0.5", UniformStep{0.5}},
      {"u0.35", UniformStep{0.35}}, {"u0.25", UniformStep{0.25}}, {"a1", AdaptiveStep{1.0}},
      {"a2", AdaptiveStep{2.0}}};
  for (const Scene& scene : scenes)
    for (const std::string family : {"", "_banded", "_sharp"})
      for (const bool shaded : {false, true})
        for (const int px : {64, 32, 16}) {
          const Fixture f(scene, scene.preset + family, shaded, px);
          const Image& t = f.truth;
          for (const auto& [label, step] : cases) {
            const Image ih = f.render(coarsenedPolicy(step, 0.5)), i1 = f.render(step),
                        i2 = f.render(coarsenedPolicy(step, 2.0));
            std::printf(
                "%s %s %d %d %s n2 %.6e e2 %.6e d0 %.6e d1 %.6e x %.6e\n", scene.name.c_str(),
                family.empty() ? "-" : family.c_str(), int(shaded), px, label.c_str(),
                dot4(i1, ih, i1, ih) * 0 +
                    [&] {
                      double n = 0;
                      for (int y = 0; y < i1.height(); ++y)
                        for (int x = 0; x < i1.width(); ++x)
                          n += glm::dot(glm::dvec4(i1.at(x, y)), glm::dvec4(i1.at(x, y)));
                      return n;
                    }(),
                dot4(i1, t, i1, t), dot4(i1, ih, i1, ih), dot4(i2, i1, i2, i1), dot4(i1, ih, i2, i1));
            std::fflush(stdout);
          }
        }
}
