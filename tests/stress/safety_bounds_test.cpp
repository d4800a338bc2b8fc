// Issue 12, the bounds side: no request runs without end or fails late for memory. Every work
// and memory bound is checked before anything is built, by the library (REQUIRE_THROWS_AS) and
// the program (exit 2, one line naming the option, nothing written). Each run has a `timeout`: a
// regression that starts the work (hours, for these requests) exits 124, not 2, and fails the test
// instead of hanging the suite. No wall-clock assertion: on a loaded 2-core machine even a refusal
// that loads the volume took 8 s.
#include "support/cli_run.h"

#include <nyqvol/core/image.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/evaluation/evaluation.h>
#include <nyqvol/output/image_io.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/preintegration.h>
#include <nyqvol/theory/presets.h>
#include <nyqvol/theory/spectrum.h>
#include <nyqvol/theory/transfer_function_2d.h>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>
#include <thread>

#include "support/sanitizers.h"

using namespace nyqvol;
using namespace nyqvol::test;

namespace {

const std::string kTooth = dataFile("tooth_103x94x161_uint8.raw");
const std::string kNucleon = dataFile("nucleon_41x41x41_uint8.raw");

/// Every CLI run is wrapped in this, so that a regression fails the test instead of hanging it.
const std::string kTimeout = "timeout 60 ";

struct TimedRun {
  CliRun run;
  double seconds = 0.0;
};

TimedRun timedCli(const std::string& args, const fs::path& dir, const std::string& prefix = "") {
  const auto start = std::chrono::steady_clock::now();
  TimedRun t;
  t.run = runCli(args, dir, prefix + kTimeout);
  t.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return t;
}

/// Refused within the timeout, with exit 2 and one line naming each of `mentions`, and nothing left
/// in `dir`. The seconds are printed on failure.
void requireRefusedQuickly(const TimedRun& t, const std::vector<std::string>& mentions, const fs::path& dir) {
  INFO("stderr: " << t.run.err << " (" << t.seconds << " s)");
  for (const std::string& m : mentions) requireRefused(t.run, m);
  CHECK(listFolder(dir).empty());
}

TransferFunction mlTf() {
  return TransferFunction(
      {{0.2, {0.1f, 0.3f, 1.0f}, 0.0}, {0.5, {1.0f, 0.8f, 0.3f}, 0.4}, {0.8, {1.0f, 1.0f, 1.0f}, 0.05}}, {0.0, 1.0},
      "ml");
}

std::string what(const std::exception& e) { return e.what(); }

}  // namespace

// ---- The work bound of a render -------------------------------------------------------------

TEST_CASE("sampleBound never falls below the samples a render takes, and the quick bound is above the tight one",
          "[safety][bounds]") {
  const Volume ml = makeMarschnerLobb(33);
  const RayCaster caster(ml, mlTf());
  const std::string json = R"({"kind": "2d", "value_domain": [0, 1], "gradient_domain": [0, 0.2],
      "primitives": [{"type": "gaussian", "center": [0.5, 0.08], "sigma": [0.08, 0.04],
                      "color": [1.0, 0.6, 0.2], "extinction": 0.6}]})";
  const RayCaster caster2d(ml, TransferFunction2D::parse(json, "ml boundary"));
  // Outside the box, and inside it (rays start within the volume, some along an axis).
  const Camera outside = Camera::orbit({0, 0, 0}, {32, 32, 32}, 30.0, 20.0, 1.0);
  const Camera inside = Camera::perspective({16.0, 16.0, 16.0}, {16.0, 16.0, 40.0}, {0, 1, 0}, 90.0);
  const std::vector<std::pair<std::string, StepPolicy>> policies = {{"uniform", UniformStep{0.37}},
                                                                    {"uniform coarse", UniformStep{7.0}},
                                                                    {"preintegrated", PreintegratedStep{0.5}},
                                                                    {"global", GlobalNyquistStep{2.0, 0.01}},
                                                                    {"kraus", KrausStep{1.0, 0.01}},
                                                                    {"adaptive", AdaptiveStep{2.0, 4, 0.01}},
                                                                    {"adaptive q8 W1", AdaptiveStep{8.0, 1, 0.05}}};
  for (const auto& [name, policy] : policies)
    for (const Camera* camera : {&outside, &inside})
      for (const bool jitter : {false, true})
        for (const bool skip : {false, true}) {
          RenderOptions o;
          o.step = policy;
          o.jitter = jitter;
          o.engine.skipEmpty = skip;
          o.earlyExitThreshold = 0.0;  // every ray marches to its end: the bound's worst case
          INFO(name << (camera == &inside ? ", inside" : ", outside") << ", jitter " << jitter << ", skip " << skip);
          const double tight = caster.sampleBound(*camera, 20, 16, o);
          const double quick = caster.sampleBound(*camera, 20, 16, o, RayCaster::Bound::Quick);
          const auto r = caster.render(*camera, 20, 16, o);
          CHECK(double(r.stats.samples) <= tight);
          CHECK(tight <= quick);
          // Tight, not just safe: within the first and last segments' slack of the uniform count.
          if (name == "uniform" && !skip) CHECK(tight <= double(r.stats.samples) + 2.0 * double(r.stats.raysHit) + 1.0);
        }
  for (const StepPolicy& policy : {StepPolicy(UniformStep{0.5}), StepPolicy(GlobalNyquistStep{2.0}),
                                   StepPolicy(AdaptiveStep{2.0, 4}), StepPolicy(AdaptiveStep{8.0, 2, 0.02})}) {
    RenderOptions o;
    o.step = policy;
    o.earlyExitThreshold = 0.0;
    INFO("2D, " << stepPolicyName(policy));
    const double tight = caster2d.sampleBound(outside, 20, 16, o);
    CHECK(double(caster2d.render(outside, 20, 16, o).stats.samples) <= tight);
    CHECK(tight <= caster2d.sampleBound(outside, 20, 16, o, RayCaster::Bound::Quick));
  }
}

TEST_CASE("sampleBounds gives sampleBound's figures for each of several renders, from one pass over the pixels",
          "[safety][bounds]") {
  const Volume ml = makeMarschnerLobb(33);
  const RayCaster caster(ml, mlTf());
  const Camera camera = Camera::orbit({0, 0, 0}, {32, 32, 32}, 30.0, 20.0, 1.0);
  std::vector<RenderOptions> options;
  for (const StepPolicy& policy : {StepPolicy(UniformStep{0.37}), StepPolicy(GlobalNyquistStep{2.0, 0.01}),
                                   StepPolicy(AdaptiveStep{2.0, 4, 0.01}), StepPolicy(PreintegratedStep{0.5})}) {
    RenderOptions o;
    o.step = policy;
    options.push_back(o);
  }
  for (const RayCaster::Bound precision : {RayCaster::Bound::Quick, RayCaster::Bound::Tight}) {
    const std::vector<double> bounds = caster.sampleBounds(camera, 20, 16, options, precision);
    REQUIRE(bounds.size() == options.size());
    for (std::size_t i = 0; i < options.size(); ++i)
      CHECK(bounds[i] == caster.sampleBound(camera, 20, 16, options[i], precision));
  }
  CHECK(caster.sampleBounds(camera, 20, 16, {}).empty());
  REQUIRE_THROWS_AS(caster.sampleBounds(camera, 0, 16, options), std::invalid_argument);
}

TEST_CASE("render refuses work over maxSamples before building anything, naming the step and the limit",
          "[safety][bounds]") {
  const Volume ml = makeMarschnerLobb(33);
  const RayCaster caster(ml, mlTf());
  const Camera camera = Camera::orbit({0, 0, 0}, {32, 32, 32}, 30.0, 20.0, 1.0);
  RenderOptions o;
  o.step = UniformStep{1e-12};
  REQUIRE_THROWS_AS(caster.render(camera, 16, 16, o), std::invalid_argument);
  try {
    caster.render(camera, 16, 16, o);
  } catch (const std::invalid_argument& e) {
    CHECK(what(e).find("step 1e-12 voxels") != std::string::npos);
    CHECK(what(e).find("maxSamples") != std::string::npos);
    CHECK(what(e).find("--max-samples") != std::string::npos);
  }
  // The denormal-small step that used to produce an empty image (t + step == t) is refused too.
  o.step = UniformStep{1e-300};
  REQUIRE_THROWS_AS(caster.render(camera, 16, 16, o), std::invalid_argument);
  o.step = PreintegratedStep{1e-9};
  REQUIRE_THROWS_AS(caster.render(camera, 16, 16, o), std::invalid_argument);
  // The Nyquist policies: refused by the step they resolve to, not only by their minimum.
  for (const StepPolicy& p : {StepPolicy(GlobalNyquistStep{1e300, 1e-300}), StepPolicy(KrausStep{1e300, 1e-300}),
                              StepPolicy(AdaptiveStep{1e300, 4, 1e-300})}) {
    o.step = p;
    INFO(stepPolicyName(p));
    REQUIRE_THROWS_AS(caster.render(camera, 16, 16, o), std::invalid_argument);
  }
  // A minimum step far below what the policy resolves to is fine: the bound uses the resolved step.
  o.step = GlobalNyquistStep{2.0, 1e-300};
  CHECK_NOTHROW(caster.render(camera, 16, 16, o));
  // The limit is the caller's: tight limits refuse ordinary renders, 0 turns the check off.
  o.step = UniformStep{0.5};
  o.execution.maxSamples = 100.0;
  REQUIRE_THROWS_AS(caster.render(camera, 16, 16, o), std::invalid_argument);
  o.execution.maxSamples = 0.0;
  CHECK_NOTHROW(caster.render(camera, 16, 16, o));
  o.execution.maxSamples = -1.0;
  REQUIRE_THROWS_AS(validate(o), std::invalid_argument);
  o.execution.maxSamples = std::nan("");
  REQUIRE_THROWS_AS(caster.render(camera, 16, 16, o), std::invalid_argument);
  // One ray: traceRay keeps the same bound.
  RenderOptions one;
  one.step = UniformStep{1e-12};
  REQUIRE_THROWS_AS(caster.traceRay(camera.ray(8.0, 8.0, 16, 16), one), std::invalid_argument);
  REQUIRE_THROWS_AS(checkSamples(2e11, 1e11, "x"), std::invalid_argument);
  CHECK_NOTHROW(checkSamples(2e11, 0.0, "x"));
}

TEST_CASE("a pre-integration table's build counts against maxSamples until it is cached", "[safety][bounds]") {
  const Volume ml = makeMarschnerLobb(33);
  const Camera camera = Camera::orbit({0, 0, 0}, {32, 32, 32}, 30.0, 20.0, 1.0);
  RenderOptions o;
  o.step = PreintegratedStep{1.0, 64, 64.0};
  const double steps = double(
      RayCaster(ml, mlTf()).analysis().preintegrationTable(std::get<PreintegratedStep>(o.step))->integrationSteps());
  REQUIRE(steps > 1e5);  // far above the march's samples for a 2x2 image
  {
    // Just under the table's own count: refused before the table is built, naming its options.
    const RayCaster caster(ml, mlTf());
    o.execution.maxSamples = steps - 1.0;
    REQUIRE_THROWS_AS(caster.render(camera, 2, 2, o), std::invalid_argument);
    try {
      caster.render(camera, 2, 2, o);
    } catch (const std::invalid_argument& e) {
      CHECK(what(e).find("--table-resolution") != std::string::npos);
    }
    // The bound is the count, up to the rounding of the value spacing.
    o.execution.maxSamples = steps * 1.001;
    CHECK_NOTHROW(caster.render(camera, 2, 2, o));
    // Cached now: the next render does not pay for it again.
    o.execution.maxSamples = 1000.0;
    CHECK_NOTHROW(caster.render(camera, 2, 2, o));
  }
  o.step = PreintegratedStep{1.0, kMaxPreintegrationResolution + 1, 16.0};
  REQUIRE_THROWS_AS(validate(o), std::invalid_argument);
}

TEST_CASE("the bundled tooth at 512x512 and compare's default truth chain stay well under the default limit",
          "[safety][bounds]") {
  const Volume tooth = loadVolume(kTooth);
  const RayCaster caster(tooth, TransferFunction::load(resolveTransferFunction("tooth")));
  glm::dvec3 lo(tooth.indexMin()), hi(tooth.indexMin() + tooth.dims() - 1);
  const Camera camera = Camera::orbit(lo, hi, 30.0, 20.0, 1.0);
  RenderOptions o;
  // compare's truth chain at 512x512: the truth at 1/16, its convergence at 1/32, and four
  // refinements (1/64 .. 1/1024): 63 times the first truth's work.
  double chain = 0.0;
  for (int k = 0; k < 6; ++k) {
    o.step = UniformStep{std::ldexp(1.0 / 16.0, -k)};
    chain += caster.sampleBound(camera, 512, 512, o);
  }
  INFO("truth chain bound " << chain);
  CHECK(chain < kDefaultMaxSamples / 10.0);
  for (const StepPolicy& p : {StepPolicy(UniformStep{0.125}), StepPolicy(GlobalNyquistStep{4.0}),
                              StepPolicy(KrausStep{4.0}), StepPolicy(AdaptiveStep{4.0, 2})}) {
    o.step = p;
    INFO(stepPolicyName(p));
    CHECK(caster.sampleBound(camera, 512, 512, o) < kDefaultMaxSamples / 100.0);
  }
}

TEST_CASE("render refuses steps whose work has no end: exit 2 naming the option, at once, no file",
          "[safety][bounds][cli]") {
  const fs::path dir = freshFolder("safety_bounds", "render-steps");
  const std::string out = " --out '" + (dir / "x.png").string() + "'";
  struct Case {
    std::string args, mention;
  };
  for (const Case& c :
       {Case{"--step 1e-7", "--step"}, Case{"--step 1e-12", "--step"}, Case{"--step 1e-300", "--step"},
        Case{"--sampling preintegrated --step 1e-9", "--step"},
        Case{"--sampling global --min-step 1e-300 --oversample 1e300", "--min-step"},
        Case{"--sampling kraus --min-step 1e-300 --oversample 1e300", "--oversample"},
        Case{"--sampling adaptive --min-step 1e-300 --oversample 1e300", "--min-step"},
        Case{"--sampling preintegrated --table-resolution 8192 --table-oversample 1e9", "--table-oversample"}}) {
    INFO(c.args);
    const TimedRun t = timedCli("render '" + kTooth + "' " + c.args + out, dir);
    requireRefusedQuickly(t, {c.mention, "--max-samples", "samples"}, dir);
  }
}

TEST_CASE("render --max-samples sets the limit: a low one refuses, 0 removes it, a negative one is refused",
          "[safety][bounds][cli]") {
  const fs::path dir = freshFolder("safety_bounds", "max-samples");
  const std::string common = "render '" + kNucleon + "' --size 16x16 --quiet --out '" + (dir / "x.png").string() + "'";
  requireRefusedQuickly(timedCli(common + " --max-samples 1000", dir), {"--max-samples", "1e+03"}, dir);
  requireRefusedQuickly(timedCli(common + " --max-samples -1", dir), {"max samples"}, dir);
  const CliRun ok = runCli(common + " --max-samples 0", dir, kTimeout);
  INFO("stderr: " << ok.err);
  CHECK(ok.status == 0);
  CHECK(listFolder(dir) == "x.png");
  const CliRun help = runCli("render --help", dir, kTimeout);
  CHECK(help.out.find("--max-samples") != std::string::npos);
}

TEST_CASE("render --threads above the hardware's is clamped, and the statistics report the threads used",
          "[safety][bounds][cli]") {
  const fs::path dir = freshFolder("safety_bounds", "threads");
  const CliRun r = runCli("render '" + kNucleon + "' --size 16x16 --threads 100000 --out '" + (dir / "x.png").string() +
                              "' --stats '" + (dir / "s.json").string() + "'",
                          dir, kTimeout);
  INFO("stderr: " << r.err);
  REQUIRE(r.status == 0);
  const int threads = nlohmann::json::parse(slurp(dir / "s.json"))["stats"]["threads"].get<int>();
  const int hardware = int(std::max(1u, std::thread::hardware_concurrency()));
  CHECK(threads >= 1);
  CHECK(threads <= hardware);
  CHECK(r.out.find("on " + std::to_string(threads) + " threads") != std::string::npos);
  CHECK(effectiveThreads(100000) <= hardware);
  CHECK(effectiveThreads(1) == 1);
  CHECK(effectiveThreads(0) >= 1);
  const CliRun negative =
      runCli("render '" + kNucleon + "' --threads -1 --out '" + (dir / "y.png").string() + "'", dir, kTimeout);
  requireRefused(negative, "threads");
}

// ---- compare ---------------------------------------------------------------------------------

TEST_CASE("runComparison refuses too many refinements or too much truth work before it renders anything",
          "[safety][bounds]") {
  const Volume ml = makeMarschnerLobb(33);
  const RayCaster caster(ml, mlTf());
  const Camera camera = Camera::orbit({0, 0, 0}, {32, 32, 32}, 30.0, 20.0, 1.0);
  SweepConfig config;
  config.uniformSteps = {1.0};
  config.oversampling = {};
  config.preintegratedSteps = {};
  std::size_t renders = 0;
  const SweepProgress count = [&](std::size_t, std::size_t, const std::string&) { ++renders; };
  config.maxTruthRefinements = kMaxTruthRefinements + 1;
  REQUIRE_THROWS_AS(runComparison(caster, camera, 8, 8, config, count), std::invalid_argument);
  config.maxTruthRefinements = 4;
  config.truthStepVoxels = 1e-9;
  REQUIRE_THROWS_AS(runComparison(caster, camera, 8, 8, config, count), std::invalid_argument);
  try {
    runComparison(caster, camera, 8, 8, config, count);
  } catch (const std::invalid_argument& e) {
    CHECK(what(e).find("--truth-step") != std::string::npos);
    CHECK(what(e).find("--max-samples") != std::string::npos);
  }
  // Each refinement doubles the truth's work: the chain's whole cost counts, not its first render.
  config.truthStepVoxels = 1.0 / 16.0;
  config.maxTruthRefinements = 10;
  config.maxSamples = 2e7;  // the first truth (~3e4 samples here) fits 600 times; 4095 times does not
  REQUIRE_THROWS_AS(runComparison(caster, camera, 8, 8, config, count), std::invalid_argument);
  config.maxTruthRefinements = 4;
  config.uniformSteps = {1e-9};  // a sweep run over the limit is named by its label
  try {
    runComparison(caster, camera, 8, 8, config, count);
    FAIL("not refused");
  } catch (const std::invalid_argument& e) {
    CHECK(what(e).find("uniform-1e-09") != std::string::npos);
  }
  CHECK(renders == 0);
}

TEST_CASE("compare refuses a truth step or refinements whose work has no end: exit 2, at once, no report",
          "[safety][bounds][cli]") {
  const fs::path dir = freshFolder("safety_bounds", "compare");
  const std::string common = "compare '" + kTooth + "' --quiet --report '" + (dir / "report").string() + "' ";
  requireRefusedQuickly(timedCli(common + "--truth-step 1e-9", dir), {"--truth-step", "--max-samples"}, dir);
  requireRefusedQuickly(timedCli(common + "--truth-refinements 1000", dir), {"--truth-refinements"}, dir);
  requireRefusedQuickly(timedCli(common + "--truth-refinements 11", dir), {"--truth-refinements"}, dir);
  requireRefusedQuickly(timedCli(common + "--steps 1e-9", dir), {"uniform-1e-09", "--max-samples"}, dir);
  requireRefusedQuickly(timedCli(common + "--size 512x512 --truth-refinements 10", dir),
                        {"--truth-refinements", "--max-samples"}, dir);
  const CliRun help = runCli("compare --help", dir, kTimeout);
  CHECK(help.out.find("--max-samples") != std::string::npos);
}

// ---- spectrum --------------------------------------------------------------------------------

TEST_CASE("sampleRayProfile and frequencyMap refuse sizes over their limits before allocating", "[safety][bounds]") {
  const Volume ramp = makeRamp({16, 16, 16}, {1.0f, 0.0f, 0.0f}, 0.0f);
  REQUIRE_THROWS_AS(sampleRayProfile(ramp, {-1, 8, 8}, {1, 0, 0}, 1e-6), std::invalid_argument);
  REQUIRE_THROWS_AS(sampleRayProfile(ramp, {-1, 8, 8}, {1, 0, 0}, 1e-300), std::invalid_argument);
  REQUIRE_THROWS_AS(sampleRayProfile(ramp, {-1, 8, 8}, {1, 0, 0}, 0.01, 100), std::invalid_argument);
  CHECK(sampleRayProfile(ramp, {-1, 8, 8}, {1, 0, 0}, 0.25, 61).signal.values.size() == 61);
  AnalyticSignal f;
  f.sinusoids = {{1.0, 1.0, 0.0}};
  const SampledSignal s = sampleSignal(f, 0.0, 4.0, 1 << 20, Boundary::Periodic);
  REQUIRE_THROWS_AS(frequencyMap(s, 1.0, 1024), std::invalid_argument);
}

TEST_CASE("spectrum refuses a --step over --samples' limit, --samples 0, and a map too large: exit 2, at once",
          "[safety][bounds][cli]") {
  const fs::path dir = freshFolder("safety_bounds", "spectrum");
  const std::string ray = "spectrum --volume '" + kTooth + "' --ray -1,47,110,1,0,0 --tf tooth ";
  requireRefusedQuickly(timedCli(ray + "--step 1e-6", dir), {"--step", "4194304"}, dir);
  requireRefusedQuickly(timedCli(ray + "--step 1e-9", dir), {"--step"}, dir);
  requireRefusedQuickly(timedCli(ray + "--step 1e-300", dir), {"--step"}, dir);
  requireRefusedQuickly(timedCli(ray + "--samples 100", dir), {"--samples"}, dir);
  requireRefusedQuickly(timedCli("spectrum --samples 0", dir), {"--samples"}, dir);
  requireRefusedQuickly(timedCli("spectrum --samples 8", dir), {"--samples"}, dir);
  requireRefusedQuickly(timedCli("spectrum --samples 4194304 --map '" + (dir / "m.png").string() + "'", dir),
                        {"--l-rows"}, dir);
  const CliRun ok = runCli(ray + "--step 0.0625 --json", dir, kTimeout);
  CHECK(ok.status == 0);
}

// ---- memory ----------------------------------------------------------------------------------

TEST_CASE("imageWriteBytes counts the writer's 8-bit copy and the encoded file it holds in memory",
          "[safety][bounds]") {
  CHECK(imageWriteBytes(100, 10, "x.png") == 8000.0);
  CHECK(imageWriteBytes(100, 10, "x.JPG") == 6000.0);
  CHECK(imageWriteBytes(100, 10, "x.exr") == 0.0);
  CHECK(imageWriteBytes(100, 10, "x.tif") == 0.0);
}

TEST_CASE("an image whose PNG copy or background composite does not fit fails before rendering, exit 2",
          "[safety][bounds][cli]") {
#if defined(__SANITIZE_ADDRESS__) || NYQVOL_HAS_FEATURE(address_sanitizer)
  WARN(
      "skipped under AddressSanitizer: its shadow memory reserves ~15 TB of address space, so no "
      "sanitized program starts under ulimit -v; the normal build runs this case");
  return;
#endif
  // 14500^2 float RGBA is 3.13 GiB, under the 3.8 GiB of address space allowed; its 8-bit PNG copy
  // (0.78 GiB, and as much again for the encoded file) and the program's own mappings are not. It
  // used to render for 23 s, then fail with std::bad_alloc (exit 1).
  const fs::path dir = freshFolder("safety_bounds", "memory");
  const std::string limit = "ulimit -v 4000000; ";
  requireRefusedQuickly(
      timedCli("render '" + kNucleon + "' --size 14500x14500 --out '" + (dir / "x.png").string() + "'", dir, limit),
      {"GiB", "memory"}, dir);
  // 11500^2 is 1.97 GiB: the image fits, the --background copy beside it does not (3.94 GiB, more
  // than the limit whatever the program's own mappings take; at 11000^2 it was the 260 libraries
  // OpenImageIO mapped that tipped it over, and they are no longer loaded).
  requireRefusedQuickly(timedCli("render '" + kNucleon + "' --size 11500x11500 --background 1,1,1 --out '" +
                                     (dir / "x.exr").string() + "'",
                                 dir, limit),
                        {"GiB", "memory"}, dir);
  // compare keeps every run's image for the report: the default 30 runs of 4000^2 (256 MB each) do not fit.
  requireRefusedQuickly(
      timedCli("compare '" + kNucleon + "' --size 4000x4000 --quiet --report '" + (dir / "report").string() + "'", dir,
               limit),
      {"GiB", "images kept"}, dir);
}
