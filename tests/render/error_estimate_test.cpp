// The render's estimate of its own error (RenderOptions::estimateError, RenderStats::estimatedSnrDb;
// render/plan/error_estimate.h): checked against the paper's SNR to a precise truth (the reference
// integrator at 1/64 voxel) on the bundled tooth, hipip and headsq with their presets.
#include "render/plan/error_estimate.h"

#include "support/bench_scene.h"

#include <nyqvol/evaluation/metrics.h>
#include <nyqvol/output/stats_json.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/presets.h>

#include <catch2/catch.hpp>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

using namespace nyqvol;
using namespace nyqvol::test;

namespace {

constexpr int kSize = 48;

struct Case {
  std::string label;
  StepPolicy step;
};

std::vector<Case> cases() {
  return {{"uniform 1", UniformStep{1.0}},
          {"uniform 0.5", UniformStep{0.5}},
          {"uniform 0.25", UniformStep{0.25}},
          {"global q1", GlobalNyquistStep{1.0}},
          {"adaptive q1", AdaptiveStep{1.0}}};
}

/// A bundled scene at kSize x kSize with a preset (the scene's own unless `preset` names another).
struct Fixture {
  Scene scene;
  RayCaster caster;
  Camera camera;
  Image truth;
  Fixture(const Scene& s, const std::string& preset)
      : scene(s),
        caster(s.volume(), TransferFunction::load(resolveTransferFunction(preset))),
        camera(cameraFor(caster.volume(), s)),
        truth(1, 1) {
    RenderOptions o;
    o.step = UniformStep{1.0 / 64.0};
    o.engine.integrator = Integrator::Reference;
    o.estimateError = false;
    truth = caster.render(camera, kSize, kSize, o).image;
  }
};

RenderOptions withStep(const StepPolicy& step) {
  RenderOptions o;
  o.step = step;
  return o;
}

}  // namespace

TEST_CASE("The error estimate's table against the truth", "[.error_estimate_table]") {
  const std::vector<std::pair<Scene, std::string>> scenes = {
      {toothScene(), "tooth"}, {hipipScene(), "hipip"}, {headsqScene(), "headsq"}, {toothScene(), "tooth_shaded"}};
  for (const auto& [scene, preset] : scenes) {
    const Fixture f(scene, preset);
    for (const Case& c : cases()) {
      const auto r = f.caster.render(f.camera, kSize, kSize, withStep(c.step));
      const double snr = paperSnr(f.truth, r.image);
      std::printf("%-13s %-13s true %6.2f est %6.2f err %+5.2f cost %4.2f\n", preset.c_str(), c.label.c_str(), snr,
                  *r.stats.estimatedSnrDb, *r.stats.estimatedSnrDb - snr,
                  r.stats.estimateSeconds / (r.stats.setupSeconds + r.stats.renderSeconds));
    }
  }
}

TEST_CASE("Every render estimates its own SNR within 2 dB of the truth on the bundled data", "[error_estimate]") {
  const std::vector<std::pair<Scene, std::string>> scenes = {
      {toothScene(), "tooth"}, {hipipScene(), "hipip"}, {headsqScene(), "headsq"}, {toothScene(), "tooth_shaded"}};
  for (const auto& [scene, preset] : scenes) {
    const Fixture f(scene, preset);
    for (const Case& c : cases()) {
      const auto r = f.caster.render(f.camera, kSize, kSize, withStep(c.step));
      INFO(preset << ", " << c.label);
      CHECK(r.stats.shaded == (preset == "tooth_shaded"));
      REQUIRE(r.stats.estimatedSnrDb);
      CHECK(r.stats.estimateSeconds > 0.0);
      CHECK(std::abs(*r.stats.estimatedSnrDb - paperSnr(f.truth, r.image)) <= 2.0);
    }
  }
}

TEST_CASE("The error estimate is the same at any thread count", "[error_estimate]") {
  const Fixture f(hipipScene(), "hipip");
  for (const Case& c : cases()) {
    RenderOptions o = withStep(c.step);
    o.execution.threads = 1;
    const auto one = f.caster.render(f.camera, kSize, kSize, o);
    o.execution.threads = 3;
    o.execution.tileSize = 5;
    const auto three = f.caster.render(f.camera, kSize, kSize, o);
    INFO(c.label);
    REQUIRE(one.stats.estimatedSnrDb);
    REQUIRE(three.stats.estimatedSnrDb);
    CHECK(*one.stats.estimatedSnrDb == *three.stats.estimatedSnrDb);
  }
}

TEST_CASE("A render with the estimate off renders no pilot and reports no estimate", "[error_estimate]") {
  const Fixture f(hipipScene(), "hipip");
  RenderOptions o = withStep(UniformStep{0.5});
  o.estimateError = false;
  const auto off = f.caster.render(f.camera, kSize, kSize, o);
  CHECK_FALSE(off.stats.estimatedSnrDb);
  CHECK(off.stats.estimateSeconds == 0.0);
  CHECK_FALSE(statsJson(off.stats).contains("estimated_snr_db"));
  CHECK_FALSE(statsJson(off.stats).contains("estimate_seconds"));
  // On, the image is the same and the statistics carry the estimate.
  o.estimateError = true;
  const auto on = f.caster.render(f.camera, kSize, kSize, o);
  CHECK(paperSnr(off.image, on.image) == std::numeric_limits<double>::infinity());
  CHECK(statsJson(on.stats).at("estimated_snr_db").get<double>() == *on.stats.estimatedSnrDb);
  CHECK(statsJson(on.stats).at("estimate_seconds").get<double>() == on.stats.estimateSeconds);
}

TEST_CASE("The pilot render does not call the progress callback", "[error_estimate]") {
  const Fixture f(toothScene(), "tooth");
  RenderOptions o = withStep(UniformStep{0.5});
  o.execution.tileSize = 16;
  std::atomic<std::size_t> calls{0}, total{0};
  o.execution.progress = [&](std::size_t, std::size_t all) {
    ++calls;
    total = all;
  };
  const auto r = f.caster.render(f.camera, kSize, kSize, o);
  REQUIRE(r.stats.estimatedSnrDb);
  CHECK(total == 9);  // 3 x 3 tiles of 16 pixels
  CHECK(calls == 9);
}

TEST_CASE("A sort-last part estimates nothing", "[error_estimate]") {
  const Fixture f(hipipScene(), "hipip");
  RenderOptions o = withStep(UniformStep{0.5});
  o.sortLast.cells = CellRegion{glm::ivec3(0), glm::ivec3(2)};
  CHECK_FALSE(f.caster.render(f.camera, kSize, kSize, o).stats.estimatedSnrDb);
}

TEST_CASE("The estimate reads the difference to the image at twice the step as two uncorrelated errors",
          "[error_estimate]") {
  Image a(2, 1), b(2, 1);
  a.at(0, 0) = glm::vec4(1.0f, 0.0f, 0.0f, 0.0f);
  a.at(1, 0) = glm::vec4(0.0f);
  b = a;
  // Equal images: no error seen, as paperSnr says of equal images.
  CHECK(estimatedSnrDb(a, b) == std::numeric_limits<double>::infinity());
  b.at(1, 0) = glm::vec4(0.0f, 0.0f, 0.0f, 0.5f);
  // ||I|| = 1, ||D1|| = 0.5, e = 0.5 / sqrt(1 + 4^2).
  CHECK(estimatedSnrDb(a, b) == Approx(10.0 * std::log10(std::sqrt(17.0) / 0.5)));
  REQUIRE_THROWS_WITH(estimatedSnrDb(a, Image(1, 2)), Catch::Contains("the pilot's size differs from the image's"));
}

TEST_CASE("The pilot's policy doubles every step", "[error_estimate]") {
  CHECK(std::get<UniformStep>(coarsenedPolicy(UniformStep{0.25}, 2.0)).stepVoxels == 0.5);
  CHECK(std::get<PreintegratedStep>(coarsenedPolicy(PreintegratedStep{1.0, 64, 4.0}, 2.0)).stepVoxels == 2.0);
  const auto g = std::get<GlobalNyquistStep>(coarsenedPolicy(GlobalNyquistStep{2.0, 0.125}, 2.0));
  CHECK(g.oversampling == 1.0);
  CHECK(g.minStepVoxels == 0.125);
  CHECK(std::get<KrausStep>(coarsenedPolicy(KrausStep{4.0}, 2.0)).oversampling == 2.0);
  const auto a = std::get<AdaptiveStep>(coarsenedPolicy(AdaptiveStep{1.0, 8, 0.01, AdaptiveBound::Paper}, 2.0));
  CHECK(a.oversampling == 0.5);
  CHECK(a.windowVoxels == 8);
  CHECK(a.bound == AdaptiveBound::Paper);
}

namespace {

/// Whether the subset's traced pixels are the render's own pixels, bit for bit.
bool subsetIsImage(const Fixture& f, const RenderOptions& o, const EstimateSubset& s) {
  const Image image = f.caster.render(f.camera, kSize, kSize, o).image;
  const Image traced = renderSubset(f.caster, f.camera, kSize, kSize, o, s);
  for (int r = 0; r < s.rows; ++r)
    for (int c = 0; c < s.columns; ++c)
      if (traced.at(c, r) != image.at(s.column(c), s.row(r))) return false;
  return true;
}

}  // namespace

TEST_CASE("The pilots' pixels are the unshaded render's pixels bit for bit on every policy", "[error_estimate]") {
  const Fixture f(toothScene(), "tooth");
  std::vector<Case> all = cases();
  all.push_back({"adaptive q2", AdaptiveStep{2.0}});
  all.push_back({"kraus q2", KrausStep{2.0}});
  all.push_back({"preintegrated 1", PreintegratedStep{1.0, 64, 4.0}});
  for (const bool jitter : {false, true})
    for (const Case& c : all) {
      RenderOptions o = withStep(c.step);
      o.estimateError = false;
      o.shading.enabled = false;
      o.jitter = jitter;
      INFO(c.label << (jitter ? ", jittered" : ""));
      CHECK(subsetIsImage(f, o, estimateSubset(kSize, kSize, kSize * kSize)));
      CHECK(subsetIsImage(f, o, estimateSubset(kSize, kSize, 100)));
      o.engine.integrator = Integrator::Reference;
      CHECK(subsetIsImage(f, o, estimateSubset(kSize, kSize, 100)));
    }
}

TEST_CASE("The pilots' pixels are the shaded and the clipped render's pixels bit for bit", "[error_estimate]") {
  Fixture f(toothScene(), "tooth");
  ClipOptions clip;
  clip.box = ClipOptions::Box{glm::dvec3(0.0), glm::dvec3(50.0, 94.0, 161.0), false};  // the tooth's left half
  for (const Case& c : cases())
    for (const bool clipped : {false, true}) {
      const Camera camera = f.camera;
      if (clipped) f.camera = camera.withClip(clip);
      RenderOptions o = withStep(c.step);
      o.estimateError = false;
      o.shading.enabled = true;
      INFO(c.label << (clipped ? ", clipped" : ""));
      CHECK(subsetIsImage(f, o, estimateSubset(kSize, kSize, 100)));
      f.camera = camera;
    }
  // The box cuts the tooth: the clipped image is not the whole one.
  RenderOptions o = withStep(UniformStep{0.5});
  o.estimateError = false;
  const Image whole = f.caster.render(f.camera, kSize, kSize, o).image;
  CHECK(paperSnr(whole, f.caster.render(f.camera.withClip(clip), kSize, kSize, o).image) < 20.0);
}
