// Ray packets (issue 14, item 3): every packet kernel this CPU runs gives the scalar fast loop's
// image and statistics bit for bit, for uniform and adaptive steps, over every voxel storage, with and without
// skipping, jitter and early exit, at several steps and tile sizes, on degenerate boxes and axis-aligned rays; and the
// choice of kernel is validated and reported.
#include <nyqvol/data/sampler.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/presets.h>

#include "support/bench_scene.h"
#include "support/images.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <tuple>
#include <variant>
#include <vector>

using namespace nyqvol;
using nyqvol::test::sameImage;

namespace {

/// A smooth field plus noise, rounded to integers in [lo, hi] (so the dense copy holds it as
/// int8 or int16), with an empty margin for the skipper.
Volume integerVolume(glm::ivec3 dims, float lo, float hi, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> noise(-0.1f, 0.1f);
  std::vector<float> values(std::size_t(dims.x) * dims.y * dims.z);
  std::size_t i = 0;
  for (int z = 0; z < dims.z; ++z)
    for (int y = 0; y < dims.y; ++y)
      for (int x = 0; x < dims.x; ++x, ++i) {
        const glm::vec3 p = (glm::vec3(x, y, z) + 0.5f) / glm::vec3(dims) - 0.5f;
        const float r = glm::length(p);
        const float u = r > 0.45f ? 0.0f : std::cos(9.0f * r) * 0.5f + 0.5f + noise(rng);
        values[i] = std::round(std::clamp(lo + (hi - lo) * u, lo, hi));
      }
  return makeDenseVolume(dims, values, "integers");
}

TransferFunction rampOver(double lo, double hi) {
  const double mid = 0.5 * (lo + hi);
  return TransferFunction({{lo, {0.0f, 0.0f, 0.0f}, 0.0},
                           {mid, {1.0f, 0.6f, 0.2f}, 0.0},
                           {mid + 0.2 * (hi - mid), {0.9f, 0.9f, 1.0f}, 0.6},
                           {hi, {0.2f, 0.4f, 1.0f}, 0.1}},
                          {lo, hi}, "ramp");
}

/// Checks that a packet render equals the scalar render of the same options, image and counts.
void checkSame(const RayCaster& caster, const Camera& camera, int size, RenderOptions o, const std::string& simd) {
  o.engine.simd = "off";
  const auto scalar = caster.render(camera, size, size, o);
  o.engine.simd = simd;
  const auto packets = caster.render(camera, size, size, o);
  CHECK(scalar.stats.simd == "off");
  CHECK(packets.stats.simd == simd);
  CHECK(sameImage(scalar.image, packets.image));
  CHECK(packets.stats.samples == scalar.stats.samples);
  CHECK(packets.stats.samplesNonzero == scalar.stats.samplesNonzero);
  CHECK(packets.stats.samplesSkipped == scalar.stats.samplesSkipped);
  CHECK(packets.stats.raysHit == scalar.stats.raysHit);
  CHECK(packets.stats.raysTerminatedEarly == scalar.stats.raysTerminatedEarly);
  CHECK(packets.stats.marchedLength == scalar.stats.marchedLength);
  CHECK(packets.stats.skippedLength == scalar.stats.skippedLength);
  if (std::holds_alternative<AdaptiveStep>(o.step)) {
    // Runs go through the kernel; the single segments between them do not.
    CHECK((packets.stats.packetLaneSteps > 0 || packets.stats.samples == 0));
  } else {
    // Each interior sample is one lane of one lockstep iteration; only a ray's first and last
    // segments are sampled outside the kernel.
    CHECK(packets.stats.packetLaneSteps + 2 * packets.stats.raysHit >= packets.stats.samples);
  }
}

/// The adaptive policies the packets serve: both bounds on the fast integrator.
std::vector<AdaptiveStep> adaptivePolicies() {
  return {AdaptiveStep{2.0, 4}, AdaptiveStep{2.0, 4, kDefaultMinStepVoxels, AdaptiveBound::Paper},
          AdaptiveStep{8.0, 2}};
}

}  // namespace

TEST_CASE("simdKernels lists what this CPU runs, and the options name one, off or auto", "[packets]") {
  const std::vector<std::string> kernels = simdKernels();
#if defined(__x86_64__)
  REQUIRE(!kernels.empty());
  CHECK(kernels.back() == "sse2");  // the x86-64 baseline is always there
#endif
  RenderOptions o;
  for (const std::string& name : kernels) {
    o.engine.simd = name;
    CHECK_NOTHROW(validate(o));
  }
  o.engine.simd = "avx1024";
  CHECK_THROWS_WITH(validate(o), Catch::Contains("simd 'avx1024'") && Catch::Contains("auto, off, sse2"));
  o.engine.simd = "";
  CHECK_THROWS_AS(validate(o), std::invalid_argument);

  // auto takes the widest, for uniform and adaptive steps, shaded or not; reference renders
  // report the scalar path.
  const Volume v = makeMarschnerLobb(21);
  const RayCaster caster(v, TransferFunction::load(resolveTransferFunction("marschner_lobb")));
  const Camera camera = Camera::orbit(v, 30, 20, 1.0);
  RenderOptions u;
  u.step = UniformStep{1.0};
  CHECK(caster.render(camera, 8, 8, u).stats.simd == (kernels.empty() ? "off" : kernels.front()));
  u.shading.enabled = true;
  CHECK(caster.render(camera, 8, 8, u).stats.simd == (kernels.empty() ? "off" : kernels.front()));
  u.shading.enabled = false;
  u.engine.integrator = Integrator::Reference;
  CHECK(caster.render(camera, 8, 8, u).stats.simd == "off");
  u.engine.integrator = Integrator::Fast;
  u.step = AdaptiveStep{};
  CHECK(caster.render(camera, 8, 8, u).stats.simd == (kernels.empty() ? "off" : kernels.front()));
  u.shading.enabled = true;
  CHECK(caster.render(camera, 8, 8, u).stats.simd == (kernels.empty() ? "off" : kernels.front()));
}

TEST_CASE("every packet kernel renders the scalar loop's image and statistics bit for bit", "[packets]") {
  struct Case {
    std::string name;
    Volume volume;
    TransferFunction tf;
    Camera camera;
  };
  std::vector<Case> cases;
  for (const auto& scene : {nyqvol::test::toothScene(), nyqvol::test::headsqScene(), nyqvol::test::cloudScene()}) {
    Volume v = scene.volume();
    const Camera camera = nyqvol::test::cameraFor(v, scene);
    cases.push_back({scene.name, std::move(v), TransferFunction::load(resolveTransferFunction(scene.preset)), camera});
  }
  {
    Volume v = makeMarschnerLobb(33);
    const Camera camera = Camera::orbit(v, 30, 20, 1.0);
    cases.push_back(
        {"marschner_lobb_33", std::move(v), TransferFunction::load(resolveTransferFunction("marschner_lobb")), camera});
  }
  for (const auto& [lo, hi, name] : {std::tuple{-120.0f, 120.0f, "int8"}, std::tuple{-3000.0f, 3000.0f, "int16"}}) {
    Volume v = integerVolume({29, 23, 31}, lo, hi, 7);
    const Camera camera = Camera::orbit(v, 40, 25, 1.0);
    cases.push_back({name, std::move(v), rampOver(lo, hi), camera});
  }
  std::vector<std::string> storages;
  for (const Case& c : cases) {
    const RayCaster caster(c.volume, c.tf);
    storages.emplace_back(toString(caster.analysis().denseStorage()));
    for (const std::string& simd : simdKernels())
      for (const double step : {0.5, 0.125, 2.0})
        for (const bool skip : {true, false}) {
          INFO(c.name << " " << simd << " step " << step << (skip ? " skip" : " no skip"));
          RenderOptions o;
          o.step = UniformStep{step};
          o.engine.skipEmpty = skip;
          o.execution.threads = 2;
          checkSame(caster, c.camera, step < 0.25 ? 24 : 40, o, simd);
          o.jitter = true;
          o.earlyExitThreshold = 0.0;
          o.execution.tileSize = 7;
          checkSame(caster, c.camera, step < 0.25 ? 24 : 40, o, simd);
          o.jitter = false;
          o.earlyExitThreshold = 0.3;  // most rays end early, mid-range
          o.execution.tileSize = 1;    // a packet never has more than one ray to take
          checkSame(caster, c.camera, 16, o, simd);
        }
    // The adaptive march: runs of a cell's step through the kernel, a step per lane.
    for (const std::string& simd : simdKernels())
      for (const AdaptiveStep& step : adaptivePolicies())
        for (const bool skip : {true, false}) {
          INFO(c.name << " " << simd << " adaptive q " << step.oversampling << " " << adaptiveBoundName(step.bound)
                      << (skip ? " skip" : " no skip"));
          RenderOptions o;
          o.step = step;
          o.engine.skipEmpty = skip;
          o.execution.threads = 2;
          checkSame(caster, c.camera, 32, o, simd);
          o.jitter = true;
          o.earlyExitThreshold = 0.0;
          o.execution.tileSize = 7;
          checkSame(caster, c.camera, 24, o, simd);
          o.jitter = false;
          o.earlyExitThreshold = 0.3;
          o.execution.tileSize = 1;
          checkSame(caster, c.camera, 16, o, simd);
        }
  }
  // The cases cover every voxel type the dense copy holds.
  for (const char* s : {"uint8", "uint16", "float32", "int8", "int16"})
    CHECK(std::count(storages.begin(), storages.end(), std::string(s)) >= 1);
}

TEST_CASE("packets agree with the scalar loop on one-voxel axes, a single voxel and rays along cell faces",
          "[packets]") {
  const TransferFunction tf = rampOver(0.0, 1.0);
  std::vector<Volume> volumes;
  volumes.push_back(makeRamp({1, 9, 11}, {0.0f, 0.1f, 0.05f}, 0.2f));
  volumes.push_back(makeRamp({12, 1, 1}, {0.08f, 0.0f, 0.0f}, 0.1f));
  volumes.push_back(makeConstant({1, 1, 1}, 0.8f));
  volumes.push_back(makeRamp({16, 16, 16}, {0.03f, 0.02f, 0.01f}, 0.1f));
  for (const Volume& v : volumes) {
    const RayCaster caster(v, tf);
    // Axis-aligned orthographic views (directions with zero components, rays on voxel and cell
    // faces) and an oblique perspective one.
    const glm::dvec3 c =
        glm::dvec3(v.indexToWorld() * glm::dvec4(glm::dvec3(v.indexMin()) + 0.5 * glm::dvec3(v.dims() - 1), 1.0));
    const double h = double(std::max({v.dims().x, v.dims().y, v.dims().z})) + 2.0;
    std::vector<Camera> cameras{Camera::orthographic(c + glm::dvec3(0, 0, -40), c, {0, 1, 0}, h),
                                Camera::orthographic(c + glm::dvec3(40, 0, 0), c, {0, 0, 1}, h),
                                Camera::orthographic(c + glm::dvec3(0, 40, 0), c, {1, 0, 0}, h),
                                Camera::perspective(c + glm::dvec3(14, 9, -17), c, {0, 1, 0}, 40.0)};
    for (const Camera& camera : cameras)
      for (const std::string& simd : simdKernels())
        for (const bool skip : {true, false}) {
          INFO(v.dims().x << "x" << v.dims().y << "x" << v.dims().z << " " << simd << (skip ? " skip" : ""));
          RenderOptions o;
          o.step = UniformStep{0.5};
          o.engine.skipEmpty = skip;
          checkSame(caster, camera, 16, o, simd);
          for (const AdaptiveStep& step : adaptivePolicies()) {
            o.step = step;
            checkSame(caster, camera, 16, o, simd);
          }
        }
  }
}

TEST_CASE("a ray of more than 2^24 segments takes the double-position loop, with packets or without", "[packets]") {
  const Volume v = makeRamp({4, 4, 40}, {0.0f, 0.0f, 0.02f}, 0.1f);
  const RayCaster caster(v, rampOver(0.0, 1.0));
  // Down the long axis: 39 voxels at 2^-19 per segment is about 2.04e7 segments for the centre ray.
  const Camera camera = Camera::orthographic({1.5, 1.5, -10.0}, {1.5, 1.5, 0.0}, {0, 1, 0}, 0.5);
  RenderOptions o;
  o.step = UniformStep{std::ldexp(1.0, -19)};
  o.earlyExitThreshold = 0.0;
  o.engine.skipEmpty = false;
  const std::vector<std::string> kernels = simdKernels();
  if (kernels.empty()) return;
  o.engine.simd = "off";
  const auto scalar = caster.render(camera, 1, 1, o);
  REQUIRE(scalar.stats.samples > (std::uint64_t(1) << 24));
  o.engine.simd = kernels.front();
  const auto packets = caster.render(camera, 1, 1, o);
  CHECK(sameImage(scalar.image, packets.image));
  CHECK(packets.stats.samples == scalar.stats.samples);
  CHECK(packets.stats.packetLaneSteps == 0);  // the one ray went through the scalar loop
  CHECK(scalar.image.at(0, 0).w > 0.1f);
}

TEST_CASE(
    "shaded packets render the scalar loop's image bit for bit with and without cut planes at 1 and 2 threads with "
    "central and precomputed normals",
    "[packets][shading]") {
  struct Case {
    std::string name;
    Volume volume;
    TransferFunction tf;
    Camera camera;
  };
  std::vector<Case> cases;
  {
    const auto scene = nyqvol::test::toothScene();
    Volume v = scene.volume();
    const Camera camera = nyqvol::test::cameraFor(v, scene);
    cases.push_back(
        {"tooth_shaded", std::move(v), TransferFunction::load(resolveTransferFunction("tooth_shaded")), camera});
  }
  {
    Volume v = makeMarschnerLobb(33);  // float32 voxels
    const Camera camera = Camera::orbit(v, 30, 20, 1.0);
    cases.push_back(
        {"marschner_lobb_33", std::move(v), TransferFunction::load(resolveTransferFunction("marschner_lobb")), camera});
  }
  {
    // Exactly flat margins: lanes there have a zero gradient (no normal) beside lanes with one.
    Volume v = integerVolume({29, 23, 31}, -3000.0f, 3000.0f, 7);
    const Camera camera = Camera::orbit(v, 40, 25, 1.0);
    cases.push_back({"int16", std::move(v), rampOver(-3000.0, 3000.0), camera});
  }
  for (const Case& c : cases) {
    const RayCaster caster(c.volume, c.tf);
    const Volume& v = c.volume;
    // A world plane through the middle and an index box inside the domain: rays enter through cuts.
    const glm::dvec3 centre =
        glm::dvec3(v.indexToWorld() * glm::dvec4(glm::dvec3(v.indexMin()) + 0.5 * glm::dvec3(v.dims() - 1), 1.0));
    const glm::dvec3 n(1.0, 0.5, 0.25);
    ClipOptions cut;
    cut.planes = {glm::dvec4(n, -glm::dot(n, centre))};
    cut.box = ClipOptions::Box{glm::dvec3(v.indexMin()) + 3.0, glm::dvec3(v.indexMin() + v.dims()) - 5.0, false};
    for (const std::string& simd : simdKernels())
      for (const bool clipped : {false, true})
        for (const int threads : {1, 2})
          for (const char* normals : {"central", "precomputed"}) {
            INFO(c.name << " " << simd << (clipped ? " clipped" : "") << " threads " << threads << " " << normals);
            RenderOptions o;
            o.engine.normals = normals;
            o.shading.enabled = true;
            o.shading.material = Material{0.2, 0.6, 0.4, 12.0};
            if (clipped) o.clip = cut;
            o.execution.threads = threads;
            for (const double step : {0.5, 0.125}) {
              o.step = UniformStep{step};
              checkSame(caster, c.camera, 24, o, simd);
            }
            o.jitter = true;
            o.earlyExitThreshold = 0.0;
            o.execution.tileSize = 7;
            checkSame(caster, c.camera, 24, o, simd);
            o.step = AdaptiveStep{2.0, 4};
            checkSame(caster, c.camera, 24, o, simd);
            o.jitter = false;
            o.earlyExitThreshold = 0.3;
            checkSame(caster, c.camera, 16, o, simd);
            o.engine.simd = simd;
            const auto shaded = caster.render(c.camera, 8, 8, o);
            CHECK(shaded.stats.shaded);
            CHECK(shaded.stats.clipped == clipped);
          }
  }
}
