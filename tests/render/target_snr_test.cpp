// Rendering to a target SNR (nyqvol/render/target_snr.h) and the error estimate's accuracy over
// every bundled data set and preset family (render/plan/error_estimate.h).
#include "render/plan/error_estimate.h"

#include "support/bench_scene.h"
#include "support/cli_run.h"
#include "support/target_bench.h"

#include <nyqvol/evaluation/metrics.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/render/target_snr.h>
#include <nyqvol/theory/presets.h>

#include <nlohmann/json.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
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

Scene nucleonScene() { return bundledScene("nucleon", "nucleon_41x41x41_uint8.raw", "nucleon", 30, 20, {0, 1, 0}); }

double xOfPlan(const StepPolicy& p) {
  if (const auto* u = std::get_if<UniformStep>(&p)) return u->stepVoxels;
  return std::visit(
      [](const auto& q) {
        if constexpr (std::is_same_v<std::decay_t<decltype(q)>, GlobalNyquistStep> ||
                      std::is_same_v<std::decay_t<decltype(q)>, AdaptiveStep>)
          return 1.0 / q.oversampling;
        else
          return 0.0;
      },
      p);
}

std::vector<Scene> everyBundledScene() {
  return {toothScene(), hipipScene(), neghipScene(), headsqScene(), cloudScene(), nucleonScene()};
}

std::vector<std::pair<std::string, StepPolicy>> estimateCases() {
  return {{"uniform 1", UniformStep{1.0}},     {"uniform 0.7", UniformStep{0.7}},   {"uniform 0.5", UniformStep{0.5}},
          {"uniform 0.35", UniformStep{0.35}}, {"uniform 0.25", UniformStep{0.25}}, {"adaptive q1", AdaptiveStep{1.0}}};
}

}  // namespace

namespace {

/// The estimate's table at px x px: per case the true SNR and, against it, the coarse pair's,
/// the ladder over every pixel's and the render's own (over estimateSubset(px, px)) estimates,
/// and the ladder over a subset of at least `fewPixels`; the largest errors at the end.
void printEstimateTable(int px, int fewPixels) {
  std::printf("subset at %dx%d: stride %d; the small one: stride %d\n", px, px, estimateSubset(px, px).stride,
              estimateSubset(px, px, fewPixels).stride);
  double worstFull = 0.0, worst = 0.0, worstFew = 0.0;
  for (const Scene& scene : everyBundledScene())
    for (const std::string family : {"", "_banded", "_sharp"})
      for (const bool shaded : {false, true}) {
        const Fixture f(scene, scene.preset + family, shaded, px);
        for (const auto& [label, step] : estimateCases()) {
          RenderOptions o = f.options(step);
          o.estimateError = true;
          const auto r = f.caster.render(f.camera, f.size, f.size, o);
          RenderStats full, few;
          addErrorEstimate(f.caster, f.camera, r.image, o, full, px * px);
          addErrorEstimate(f.caster, f.camera, r.image, o, few, fewPixels);
          const double truth = paperSnr(f.truth, r.image),
                       old = estimatedSnrDb(r.image, f.render(coarsenedPolicy(step, 2.0)));
          worstFull = std::max(worstFull, std::abs(*full.estimatedSnrDb - truth));
          worst = std::max(worst, std::abs(*r.stats.estimatedSnrDb - truth));
          worstFew = std::max(worstFew, std::abs(*few.estimatedSnrDb - truth));
          std::printf("| %s%s | %s | %s | %.2f | %+.2f | %+.2f | %+.2f | %+.2f |\n", scene.name.c_str(), family.c_str(),
                      shaded ? "shaded" : "unshaded", label.c_str(), truth, old - truth, *full.estimatedSnrDb - truth,
                      *r.stats.estimatedSnrDb - truth, *few.estimatedSnrDb - truth);
        }
      }
  std::printf(
      "largest |estimate - truth|: every pixel %.2f dB, the render's subset %.2f dB, the small subset %.2f dB\n",
      worstFull, worst, worstFew);
}

}  // namespace

TEST_CASE("The error estimate's table over every bundled scene and preset family", "[.estimate_table]") {
  printEstimateTable(64, 256);
}

TEST_CASE("The error estimate's table at 192x192, where the render's subset has a stride of 3",
          "[.estimate_subset_table]") {
  printEstimateTable(192, 1024);
}

TEST_CASE("The error estimate is within 1.5 dB of a precise truth on the tooth at a small size", "[target_snr]") {
  for (const std::string preset : {"tooth", "tooth_sharp"})
    for (const bool shaded : {false, true}) {
      const Fixture f(toothScene(), preset, shaded, 40);
      for (const auto& [label, step] : estimateCases()) {
        RenderOptions o = f.options(step);
        o.estimateError = true;
        const auto r = f.caster.render(f.camera, f.size, f.size, o);
        INFO(preset << (shaded ? " shaded, " : ", ") << label);
        REQUIRE(r.stats.estimatedSnrDb);
        CHECK(std::abs(*r.stats.estimatedSnrDb - paperSnr(f.truth, r.image)) <= 1.5);
      }
    }
}

TEST_CASE(
    "The estimate over a subset of every fourth pixel is within 1.5 dB of the truth on the tooth and the same "
    "at 1 and 2 threads",
    "[target_snr]") {
  constexpr int kPx = 96, kFew = 576;  // a stride of 4: 24 x 24 pixels
  REQUIRE(estimateSubset(kPx, kPx, kFew).stride == 4);
  for (const bool shaded : {false, true}) {
    const Fixture f(toothScene(), "tooth", shaded, kPx);
    for (const StepPolicy& step : {StepPolicy(UniformStep{0.5}), StepPolicy(AdaptiveStep{2.0})}) {
      RenderOptions o = f.options(step);
      o.estimateError = true;
      o.execution.threads = 1;
      const Image image = f.render(step);
      RenderStats one, two, every;
      addErrorEstimate(f.caster, f.camera, image, o, one, kFew);
      o.execution.threads = 2;
      addErrorEstimate(f.caster, f.camera, image, o, two, kFew);
      addErrorEstimate(f.caster, f.camera, image, o, every, kPx * kPx);
      INFO((shaded ? "shaded, " : "") << stepPolicyName(step) << " x " << xOfPlan(step) << ": every pixel "
                                      << *every.estimatedSnrDb << ", the subset " << *one.estimatedSnrDb);
      REQUIRE(one.estimatedSnrDb);
      CHECK(*one.estimatedSnrDb == *two.estimatedSnrDb);
      CHECK(*one.estimatedSnrDb != *every.estimatedSnrDb);  // a subset, not every pixel
      CHECK(std::abs(*one.estimatedSnrDb - paperSnr(f.truth, image)) <= 1.5);
    }
  }
}

TEST_CASE("Rendering to a target SNR meets it on the tooth within 1 dB", "[target_snr]") {
  const Fixture f(toothScene(), "tooth", false, 64);
  for (const double target : {35.0, 45.0}) {
    const TargetResult r = renderToTarget(f.caster, f.camera, f.size, f.size, f.options(UniformStep{}), target);
    const double truth = paperSnr(f.truth, r.result.image);
    INFO("target " << target << ": " << targetPlanName(r.plan) << ", estimate " << r.estimatedSnrDb << ", true "
                   << truth);
    CHECK(truth >= target - 1.0);
    CHECK(std::abs(r.estimatedSnrDb - truth) <= 1.5);
    CHECK(r.result.stats.estimatedSnrDb == r.estimatedSnrDb);
    CHECK(r.candidates.size() == 3);
    CHECK((r.passes == 1 || r.passes == 2));
    CHECK(r.pilotRenders >= 7);  // a ladder of three per family explored and the global step
    CHECK(r.pilotWidth == 32);
  }
}

TEST_CASE("Rendering to a target SNR chooses the same plan twice and the same image at any thread count",
          "[target_snr]") {
  const Fixture f(hipipScene(), "hipip", true, 48);
  RenderOptions o = f.options(UniformStep{});
  o.execution.threads = 1;
  const TargetResult one = renderToTarget(f.caster, f.camera, f.size, f.size, o, 30.0);
  o.execution.threads = 2;
  o.execution.tileSize = 7;
  const TargetResult two = renderToTarget(f.caster, f.camera, f.size, f.size, o, 30.0);
  const TargetResult again = renderToTarget(f.caster, f.camera, f.size, f.size, o, 30.0);
  CHECK(targetPlanName(one.plan) == targetPlanName(two.plan));
  CHECK(one.plan.index() == again.plan.index());
  CHECK(xOfPlan(one.plan) == xOfPlan(again.plan));
  CHECK(one.estimatedSnrDb == two.estimatedSnrDb);
  CHECK(one.pilotSamples == two.pilotSamples);
  CHECK(paperSnr(one.result.image, two.result.image) == std::numeric_limits<double>::infinity());
}

TEST_CASE("A target SNR that is not a number above 0 and at most 80 dB is refused", "[target_snr]") {
  const Fixture f(nucleonScene(), "nucleon", false, 8);
  const RenderOptions o = f.options(UniformStep{});
  for (const double bad : {-5.0, 0.0, 81.0, std::nan(""), std::numeric_limits<double>::infinity()})
    REQUIRE_THROWS_WITH(checkTargetSnr(bad), Catch::Contains("must be a number above 0 and at most 80"));
  REQUIRE_THROWS_WITH(renderToTarget(f.caster, f.camera, 8, 8, o, -5.0),
                      "target SNR -5 dB: must be a number above 0 and at most 80");
  REQUIRE_THROWS_WITH(checkTargetSnr(std::nan("")), "target SNR nan dB: must be a number above 0 and at most 80");
  RenderOptions badThreads = o;
  badThreads.execution.threads = -1;
  REQUIRE_THROWS_AS(renderToTarget(f.caster, f.camera, 8, 8, badThreads, 30.0), std::invalid_argument);
}

TEST_CASE("The target's statistics name the plan, the estimate and the passes", "[target_snr]") {
  const Fixture f(nucleonScene(), "nucleon", false, 32);
  const TargetResult r = renderToTarget(f.caster, f.camera, 32, 32, f.options(UniformStep{}), 30.0);
  const auto j = targetJson(r);
  CHECK(j.at("target_db").get<double>() == 30.0);
  CHECK(j.at("plan").get<std::string>() == targetPlanName(r.plan));
  CHECK(j.at("mode").get<std::string>() == stepPolicyName(r.plan));
  CHECK(j.at("estimated_snr_db").get<double>() == r.estimatedSnrDb);
  CHECK(j.at("passes").get<int>() == r.passes);
  CHECK(j.at("pilot_renders").get<int>() == r.pilotRenders);
  CHECK(j.at("candidates").size() == 3);
  CHECK(j.at("seconds").get<double>() >= j.at("pilot_seconds").get<double>());
}

TEST_CASE("The target benchmark's table", "[.target_bench]") {
  const char* sizeText = std::getenv("NYQVOL_TARGET_SIZE");
  const int size = sizeText ? std::atoi(sizeText) : 128;
  for (const auto& [scene, shaded] :
       std::vector<std::pair<Scene, bool>>{{toothScene(), false}, {hipipScene(), false}, {toothScene(), true}}) {
    const TargetBench bench(scene, shaded, size);
    const auto plans = bench.sweep(3);
    for (const double db : {35.0, 45.0})
      printTargetRow(scene.name + (shaded ? " shaded" : ""), bench.target(db, plans, 3));
  }
}

TEST_CASE("Pilot render overheads", "[.pilot_overhead]") {
  for (const bool shaded : {false, true}) {
    const Fixture f(toothScene(), "tooth", shaded, 8);
    for (const int px : {1, 32, 64})
      for (const double s : {0.2, 0.4, 0.2}) {
        const auto t0 = std::chrono::steady_clock::now();
        const auto r = f.caster.render(f.camera, px, px, f.options(UniformStep{s}));
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::printf("shaded %d px %d step %.1f setup %.5f render %.5f wall %.5f samples %llu\n", int(shaded), px, s,
                    r.stats.setupSeconds, r.stats.renderSeconds, wall, (unsigned long long)r.stats.samples);
      }
  }
}

TEST_CASE("Per-sample costs of the policies", "[.sample_costs]") {
  for (const bool shaded : {false, true})
    for (const Scene& scene : {toothScene(), hipipScene()}) {
      const Fixture f(scene, scene.preset, shaded, 8);
      for (const auto& [label, step] : std::vector<std::pair<std::string, StepPolicy>>{{"u4", UniformStep{4.0}},
                                                                                       {"u1", UniformStep{1.0}},
                                                                                       {"u0.25", UniformStep{0.25}},
                                                                                       {"u0.1", UniformStep{0.1}},
                                                                                       {"a1", AdaptiveStep{1.0}},
                                                                                       {"a4", AdaptiveStep{4.0}},
                                                                                       {"a8", AdaptiveStep{8.0}}}) {
        RenderOptions o = f.options(step);
        o.execution.threads = 1;
        double best = 1e9;
        RenderStats st;
        for (int i = 0; i < 5; ++i) {
          st = f.caster.render(f.camera, 256, 256, o).stats;
          best = std::min(best, st.setupSeconds + st.renderSeconds);
        }
        std::printf("%s %d %-6s setup %.4f samples %9llu rays %llu s %.4f ns/sample %.2f\n", scene.name.c_str(),
                    int(shaded), label.c_str(), st.setupSeconds, (unsigned long long)st.samples,
                    (unsigned long long)st.raysHit, best, best / double(st.samples) * 1e9);
      }
    }
}

TEST_CASE("nyqvol render --target-snr writes the plan, the estimate and the passes and refuses bad targets",
          "[target_snr]") {
  const fs::path dir = freshFolder("target_snr_test", "cli");
  const std::string volume = "'" + dataFile("nucleon_41x41x41_uint8.raw") + "' --tf nucleon --size 40x40";
  const std::string out = " --out '" + (dir / "n.png").string() + "'";
  const CliRun ok =
      runCli("render " + volume + " --target-snr 30" + out + " --stats '" + (dir / "n.json").string() + "'", dir);
  INFO(ok.err);
  REQUIRE(ok.status == 0);
  CHECK(ok.out.find("target 30 dB: ") != std::string::npos);
  const auto stats = nlohmann::json::parse(slurp(dir / "n.json")).at("stats");
  CHECK(stats.at("target").at("target_db").get<double>() == 30.0);
  CHECK(stats.at("target").at("estimated_snr_db").get<double>() == stats.at("estimated_snr_db").get<double>());
  CHECK(stats.at("target").at("passes").get<int>() >= 1);
  CHECK(stats.at("target").at("mode").get<std::string>() == stats.at("mode").get<std::string>());
  fs::remove(dir / "n.png");
  fs::remove(dir / "n.json");
  requireRefused(runCli("render " + volume + " --target-snr -5" + out, dir),
                 "--target-snr -5: must be a number of dB above 0 and at most 80");
  requireRefused(runCli("render " + volume + " --target-snr nan" + out, dir),
                 "--target-snr nan: must be a number of dB above 0 and at most 80");
  requireRefused(runCli("render " + volume + " --target-snr 40 --step 0.5" + out, dir), "--step excludes --target-snr");
  requireRefused(runCli("render " + volume + " --target-snr 40 --sampling adaptive" + out, dir),
                 "--sampling excludes --target-snr");
  CHECK(listFolder(dir).empty());
}

TEST_CASE("Where the finer pilot cannot be rendered the estimate reads the coarse pair", "[target_snr]") {
  const Fixture f(nucleonScene(), "nucleon", false, 24);
  // Below 1/32 voxel the finer pilot would leave the fast integrator.
  RenderOptions fine = f.options(UniformStep{1.0 / 64.0});
  fine.estimateError = true;
  const auto r = f.caster.render(f.camera, f.size, f.size, fine);
  REQUIRE(r.stats.estimatedSnrDb);
  CHECK(*r.stats.estimatedSnrDb == estimatedSnrDb(r.image, f.render(UniformStep{1.0 / 32.0})));
  // Over the work limit: the render fits it, the pilot at half the step does not.
  RenderOptions limited = f.options(UniformStep{0.5});
  limited.estimateError = true;
  limited.execution.maxSamples = 1.01 * f.caster.sampleBound(f.camera, f.size, f.size, limited);
  const auto l = f.caster.render(f.camera, f.size, f.size, limited);
  REQUIRE(l.stats.estimatedSnrDb);
  CHECK(*l.stats.estimatedSnrDb == estimatedSnrDb(l.image, f.render(UniformStep{1.0})));
  limited.execution.maxSamples = 0.0;  // no limit: the ladder, a different figure
  CHECK(*f.caster.render(f.camera, f.size, f.size, limited).stats.estimatedSnrDb != *l.stats.estimatedSnrDb);
}
