// The float integrator (Integrator::Fast) against the slow, obvious versions of its parts and
// against the double reference integrator: the interval iterator against brute-force cell
// lookups, the lattice split against counting, the tables against the transfer function, and
// whole renders of every bundled data set against the reference.
#include "render/integrate/fast/fast_march.h"
#include "render/derived/fast_tables.h"
#include "render/iterate/cell_walk.h"
#include "render/plan/plan.h"

#include "support/bench_scene.h"
#include "support/images.h"

#include <nyqvol/data/max_filter.h>
#include <nyqvol/data/sampler.h>
#include <nyqvol/evaluation/metrics.h>
#include <nyqvol/render/empty_space.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/presets.h>

#include <openvdb/tools/Count.h>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>

using namespace nyqvol;
using nyqvol::test::sameImage;
using nyqvol::test::Scene;

namespace {

RenderOptions optionsFor(StepPolicy policy, Integrator integrator, bool skip = true) {
  RenderOptions o;
  o.step = policy;
  o.engine.integrator = integrator;
  o.engine.skipEmpty = skip;
  return o;
}

}  // namespace

TEST_CASE("the cell walk partitions a ray into the macro-cells it crosses", "[fast_march]") {
  const glm::ivec3 cells(5, 3, 4);
  std::vector<std::uint8_t> empty(std::size_t(cells.x * cells.y * cells.z), 0);
  const EmptySpaceSkipper skipper{empty.data(), cells, glm::dvec3(-3.0, 2.0, 7.0)};
  const glm::dvec3 lo = skipper.lo, hi = lo + glm::dvec3(cells) * double(MacroCells::kCellVoxels) - 1.0;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int rays = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    glm::dvec3 o, d;
    for (int a = 0; a < 3; ++a) {
      o[a] = lo[a] - 10.0 + (hi[a] - lo[a] + 20.0) * unit(rng);
      d[a] = unit(rng) - 0.5;
    }
    if (trial % 7 == 0) d.y = 0.0;  // axis-parallel components
    if (trial % 11 == 0) d = glm::dvec3(0.0, 0.0, 1.0);
    d = glm::normalize(d);
    const auto span = clipRayToBox(o, d, lo, hi);
    if (!span || !(span->first < span->second)) continue;
    ++rays;
    CellWalk walk(skipper, o, d, span->first, span->second);
    double t = span->first;
    for (int steps = 0;; ++steps) {
      REQUIRE(steps < 100);
      CHECK(walk.enter() == t);  // each interval starts where the last ended
      CHECK(walk.exit() >= walk.enter());
      if (walk.exit() > walk.enter() + 1e-9) {
        // The interval's midpoint lies in the cell (brute force: the cell of the point).
        glm::ivec3 cell;
        skipper.emptyAt(o + d * (0.5 * (walk.enter() + walk.exit())), cell);
        const std::size_t flat =
            (std::size_t(cell.z) * std::size_t(cells.y) + std::size_t(cell.y)) * std::size_t(cells.x) +
            std::size_t(cell.x);
        CHECK(flat == walk.index());
      }
      t = walk.exit();
      if (walk.last()) break;
      walk.next();
    }
    CHECK(t == span->second);  // the last interval ends at t1
  }
  CHECK(rays > 500);
}

TEST_CASE("the uniform lattice splits at the segment whose midpoint an interval boundary passes", "[fast_march]") {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int trial = 0; trial < 3000; ++trial) {
    IndexRay ray;
    ray.t0 = 100.0 * unit(rng) - 50.0;
    ray.t1 = ray.t0 + 60.0 * unit(rng) + (trial % 5 == 0 ? 0.0 : 1e-3);
    ray.jitter = trial % 3 == 0 ? 1.0 : std::max(1e-6, unit(rng));
    const double step = std::ldexp(1.0, -int(trial % 5)) * (0.5 + unit(rng));
    const UniformLattice lattice(ray, step);
    // The count is UniformMarch's: segments start before t1.
    std::uint64_t expected = 0;
    if (ray.t0 < ray.t1)
      for (std::uint64_t k = 0; lattice.start(k) < ray.t1; ++k) expected = k + 1;
    REQUIRE(lattice.count == expected);
    for (std::uint64_t k = 1; k < lattice.count; ++k) REQUIRE(lattice.mid(k) > lattice.mid(k - 1));
    for (int probe = 0; probe < 20; ++probe) {
      const double t = ray.t0 - 1.0 + (ray.t1 - ray.t0 + 2.0) * unit(rng);
      std::uint64_t n = 0;
      for (std::uint64_t k = 0; k < lattice.count; ++k) n += lattice.mid(k) < t;
      REQUIRE(lattice.before(t) == n);
    }
  }
}

TEST_CASE("the per-cell gradient maxima from the dense copy equal a brute-force pass over the gradient grid",
          "[fast_march]") {
  for (const Scene& scene : {nyqvol::test::toothScene(), nyqvol::test::cloudScene(),
                             nyqvol::test::marschnerLobbScene(37), nyqvol::test::headsqScene()}) {
    const Volume volume = scene.volume();
    const RayCaster caster(volume, TransferFunction::load(resolveTransferFunction(scene.preset)));
    const auto cells = caster.analysis().gradientCells();  // gradientCellRanges(): no gradient grid
    const MacroCells dense(
        *caster.analysis().denseGradient());  // (min, max) of gradientMagnitudeGrid() over every footprint voxel
    REQUIRE(cells->cells() == dense.cells());
    REQUIRE(cells->lo() == dense.lo());
    std::size_t mismatches = 0;
    for (std::size_t i = 0; i < dense.ranges().size(); ++i) {
      mismatches += cells->ranges()[i].y != dense.ranges()[i].y;
      mismatches += cells->ranges()[i].x > dense.ranges()[i].x;  // 0: a valid lower bound of |grad f|
    }
    INFO(scene.name << ": " << dense.ranges().size() << " cells, " << toString(caster.analysis().denseStorage()));
    CHECK(mismatches == 0);
    // max|f'| from the cells is the gradient grid's maximum.
    CHECK(caster.analysis().maxGradient() ==
          double(openvdb::tools::minMax(gradientMagnitudeGrid(volume)->tree()).max()));
  }
}

TEST_CASE("the fast tables reproduce the transfer function and classify only true zeros as empty", "[fast_march]") {
  const TransferFunction tf = TransferFunction::load(resolveTransferFunction("tooth"));
  const double step = 0.5;
  const FastTables tables(tf, step);
  const double lo = tf.points().front().value, hi = tf.points().back().value;
  double worst = 0.0;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int i = 0; i < 20000; ++i) {
    const float v = float(lo - 10.0 + (hi - lo + 20.0) * unit(rng));
    const TfSample exact = tf(v);
    const glm::vec4 ct = tables.colourTau(v);
    const glm::vec4 e = tables.stepEntry(v);
    // Off by at most the function's change across one table interval (kinks and steps smear).
    worst = std::max(worst, double(std::abs(ct.w - exact.extinction)));
    // The step entry is (c alpha, alpha) of the interpolated entries.
    const double alpha = -std::expm1(-double(exact.extinction) * step);
    CHECK(e.w == Approx(alpha).margin(0.05));
    if (tables.zeroOver(v, v)) {
      CHECK(ct.w == 0.0f);
      CHECK(e.w == 0.0f);
      CHECK(e.x == 0.0f);
    }
  }
  INFO("largest tau difference " << worst);
  CHECK(worst < 0.05 * tf.maxExtinction());
  // Beyond the points the function is constant.
  CHECK(tables.colourTau(float(hi + 1e6)).w == Approx(tf(float(hi)).extinction));
  CHECK(tables.colourTau(float(lo - 1e6)).w == Approx(tf(float(lo)).extinction));
}

namespace {

std::vector<Scene> bundledScenes() {
  return {nyqvol::test::toothScene(),  nyqvol::test::hipipScene(), nyqvol::test::neghipScene(),
          nyqvol::test::headsqScene(), nyqvol::test::cloudScene(), nyqvol::test::marschnerLobbScene(41)};
}

/// Brute force: the largest |grad f| over the 8 voxels of every trilinear cell that points of
/// [a, e], 0.02 voxels apart, fall in.
double gradientOverSegment(const DenseGrid& g, const IndexRay& ray, double a, double e) {
  double m = 0.0;
  const int n = int(std::ceil((e - a) / 0.02)) + 1;
  for (int i = 0; i <= n; ++i) {
    const glm::dvec3 p = ray.origin + ray.direction * (a + (e - a) * double(i) / double(n)) - glm::dvec3(g.lo);
    glm::ivec3 c;
    for (int k = 0; k < 3; ++k)
      c[k] = std::clamp(int(std::floor(std::clamp(p[k], 0.0, double(g.dims[k] - 1)))), 0, std::max(g.dims[k] - 2, 0));
    for (int corner = 0; corner < 8; ++corner)
      m = std::max(
          m, double(g.at(std::min(c.x + (corner & 1), g.dims.x - 1), std::min(c.y + ((corner >> 1) & 1), g.dims.y - 1),
                         std::min(c.z + ((corner >> 2) & 1), g.dims.z - 1))));
  }
  return m;
}

}  // namespace

TEST_CASE(
    "fast adaptive (paper's bound): each step respects the bound of the voxels its segment crosses, and the float "
    "integrator is within 55 dB of double precision over the same segments",
    "[fast_march]") {
  for (const Scene& scene : bundledScenes()) {
    const Volume volume = scene.volume();
    const RayCaster caster(volume, TransferFunction::load(resolveTransferFunction(scene.preset)));
    const Camera camera = nyqvol::test::cameraFor(volume, scene);
    const AdaptiveStep policy{2.0, 4, 0.01, AdaptiveBound::Paper};
    RenderStats stats;
    const RenderOptions options = optionsFor(policy, Integrator::Fast);
    RenderPlan plan = planRay(caster, options);
    const ResolvedPolicy resolved = resolvePolicy(plan, stats);
    const auto* march = std::get_if<FastAdaptiveMarch>(&resolved.march);
    REQUIRE(march);
    const auto gradient = caster.analysis().denseGradient();
    const DenseSampler exactVolume(*march->grid);
    constexpr int kSize = 40;
    Image fast(kSize, kSize), exact(kSize, kSize);
    std::uint64_t segments = 0, checked = 0, violations = 0;
    for (int y = 0; y < kSize; ++y)
      for (int x = 0; x < kSize; ++x) {
        const auto ray = toIndexRay(volume, camera.ray(x + 0.5, y + 0.5, kSize, kSize));
        if (!ray) continue;
        RayResult rf;
        FastCompositor fc;
        march->run(*ray, float(kDefaultEarlyExit), nullptr, fc, rf);
        fast.at(x, y) = fc.rgba();
        RayResult re;
        Compositor dc;
        const bool check = (x + y) % 5 == 0;
        march->steps.segments(*ray, re, [&](double a, double e, double s) {
          ++segments;
          if (check) {
            ++checked;
            const double bound = adaptiveStep(stats.tfBandwidth, gradientOverSegment(*gradient, *ray, a, e),
                                              policy.oversampling, policy.minStepVoxels, double(policy.windowVoxels));
            violations += s > bound * (1.0 + 1e-12);
          }
          dc.add(caster.transferFunction()(exactVolume.value(ray->origin + ray->direction * (0.5 * (a + e)))), e - a);
          return !(dc.transmittance < kDefaultEarlyExit);
        });
        exact.at(x, y) = glm::vec4(glm::vec3(dc.color), float(dc.alpha()));
      }
    const double snr = paperSnr(exact, fast);
    INFO(scene.name << ": " << segments << " segments, " << checked << " checked against brute force; float vs double "
                    << snr << " dB");
    CHECK(checked > 1000);
    CHECK(violations == 0);
    CHECK(snr >= 55.0);
  }
}

TEST_CASE("the fast path renders within 55 dB of the reference on every bundled data set and uniform policy",
          "[fast_march]") {
  const std::vector<Scene> scenes = bundledScenes();
  // Adaptive's reference follows the paper's two-lookup rule, another discretisation than the
  // fast path's per-cell one: its float error is measured over the same segments above.
  const std::vector<StepPolicy> policies = {UniformStep{0.125}, UniformStep{0.5}, UniformStep{2.0},
                                            GlobalNyquistStep{2.0}, KrausStep{2.0}};
  constexpr int kSize = 48;
  for (const Scene& scene : scenes) {
    const Volume volume = scene.volume();
    const RayCaster caster(volume, TransferFunction::load(resolveTransferFunction(scene.preset)));
    const Camera camera = nyqvol::test::cameraFor(volume, scene);
    for (const StepPolicy& policy : policies) {
      const auto fast = caster.render(camera, kSize, kSize, optionsFor(policy, Integrator::Fast));
      const auto reference = caster.render(camera, kSize, kSize, optionsFor(policy, Integrator::Reference));
      REQUIRE(fast.stats.integrator == "fast");
      REQUIRE(reference.stats.integrator == "reference");
      const double snr = paperSnr(reference.image, fast.image);
      INFO(scene.name << ", " << stepPolicyName(policy) << " step " << fast.stats.stepVoxels << ": fast vs reference "
                      << snr << " dB");
      CHECK(snr >= 55.0);
      // The same lattice; the float path may classify a few more cells non-empty (a table
      // entry beside a zero range) and end a ray a sample apart at early exit.
      CHECK(std::abs(double(fast.stats.samples) - double(reference.stats.samples)) <=
            0.02 * double(reference.stats.samples));
    }
  }
}

TEST_CASE("the fast path's own error stays 10 dB below the step's discretisation error", "[fast_march]") {
  // Discretisation error of step d: the reference at d against a fine reference truth; the fast
  // path's error: the fast render at d against the reference at d.
  for (const Scene& scene : {nyqvol::test::toothScene(), nyqvol::test::neghipScene()}) {
    const Volume volume = scene.volume();
    const RayCaster caster(volume, TransferFunction::load(resolveTransferFunction(scene.preset)));
    const Camera camera = nyqvol::test::cameraFor(volume, scene);
    constexpr int kSize = 40;
    const auto truth = caster.render(camera, kSize, kSize, optionsFor(UniformStep{1.0 / 64.0}, Integrator::Reference));
    for (const double step : {0.125, 0.5, 1.0, 2.0}) {
      const auto reference = caster.render(camera, kSize, kSize, optionsFor(UniformStep{step}, Integrator::Reference));
      const auto fast = caster.render(camera, kSize, kSize, optionsFor(UniformStep{step}, Integrator::Fast));
      const double discretisation = paperSnr(truth.image, reference.image);
      const double own = paperSnr(reference.image, fast.image);
      INFO(scene.name << " step " << step << ": discretisation " << discretisation << " dB, fast path " << own
                      << " dB");
      CHECK(own >= discretisation + 10.0);
    }
  }
}

TEST_CASE("fast uniform images are bit for bit the same with and without skipping and at any thread count",
          "[fast_march]") {
  const Scene scene = nyqvol::test::toothScene();
  const Volume volume = scene.volume();
  const RayCaster caster(volume, TransferFunction::load(resolveTransferFunction(scene.preset)));
  const Camera camera = nyqvol::test::cameraFor(volume, scene);
  for (const StepPolicy& policy : std::vector<StepPolicy>{UniformStep{0.5}, GlobalNyquistStep{1.0}, KrausStep{1.0}})
    for (const bool jitter : {false, true}) {
      INFO(stepPolicyName(policy) << (jitter ? " jittered" : ""));
      RenderOptions o = optionsFor(policy, Integrator::Fast, false);
      o.jitter = jitter;
      o.execution.threads = 1;
      const auto plain = caster.render(camera, 64, 64, o);
      o.engine.skipEmpty = true;
      const auto skipped = caster.render(camera, 64, 64, o);
      CHECK(skipped.stats.samplesSkipped > 0);
      CHECK(sameImage(plain.image, skipped.image));
      // Every lattice segment is either sampled or skipped (early exit only lowers both).
      CHECK(skipped.stats.samples + skipped.stats.samplesSkipped <= plain.stats.samples);
      CHECK(skipped.stats.samplesNonzero == plain.stats.samplesNonzero);
      for (const int threads : {2, 8}) {
        o.execution.threads = threads;
        const auto parallel = caster.render(camera, 64, 64, o);
        CHECK(sameImage(parallel.image, skipped.image));
        CHECK(parallel.stats.samples == skipped.stats.samples);
      }
    }
  // Adaptive: the same image at any thread count.
  RenderOptions a = optionsFor(AdaptiveStep{2.0, 4}, Integrator::Fast);
  a.execution.threads = 1;
  const auto one = caster.render(camera, 64, 64, a);
  a.execution.threads = 2;
  CHECK(sameImage(one.image, caster.render(camera, 64, 64, a).image));
}

TEST_CASE("fast adaptive steps never exceed the bound of the cells a segment crosses", "[fast_march]") {
  // A steep slab across z = 20 in a smooth volume: segments in the smooth part are long, the ones
  // reaching into the slab's cells take the slab's step, and the sample count stays far below a
  // uniform march at the slab's step.
  const glm::ivec3 dims(24, 24, 48);
  std::vector<float> values(std::size_t(dims.x) * dims.y * dims.z);
  std::size_t i = 0;
  for (int z = 0; z < dims.z; ++z)
    for (int y = 0; y < dims.y; ++y)
      for (int x = 0; x < dims.x; ++x) values[i++] = float(0.3 + 0.002 * z + 0.4 * (z >= 20 && z < 22 ? 1.0 : 0.0));
  const Volume volume = makeDenseVolume(dims, values, "slab");
  const TransferFunction tf({{0.0, {1.0f, 1.0f, 1.0f}, 0.05}, {1.0, {1.0f, 0.5f, 0.2f}, 0.2}}, {0.0, 1.0}, "ramp");
  const RayCaster caster(volume, tf);
  const AdaptiveStep policy{2.0, 8, 0.01, AdaptiveBound::Paper};
  const auto cells = caster.analysis().gradientCells();
  double steepest = 0.0, smooth = kInf;
  for (const glm::vec2& r : cells->ranges()) {
    steepest = std::max(steepest, double(r.y));
    smooth = std::min(smooth, double(r.y));
  }
  const double slabStep = adaptiveStep(caster.analysis().tfBandwidth(), steepest, 2.0, 0.01, 8.0);
  const double smoothStep = adaptiveStep(caster.analysis().tfBandwidth(), smooth, 2.0, 0.01, 8.0);
  REQUIRE(slabStep < smoothStep / 4.0);
  const Ray along{{11.5, 11.5, -5.0}, {0.0, 0.0, 1.0}};
  const RayResult r = caster.traceRay(along, optionsFor(policy, Integrator::Fast));
  CHECK(r.smallestStep == Approx(slabStep));
  // The slab's gradient voxels (z 19 to 22) lie in the footprint of the cell z in [16, 24) only:
  // that cell is marched at the slab's step, and so is at most one window (8 voxels) before it,
  // where segments reach into it; the rest (at most 40 voxels) at the smooth step.
  CHECK(double(r.samples) >= 8.0 / slabStep);
  CHECK(double(r.samples) <= 16.0 / slabStep + 40.0 / smoothStep + 4.0);
}

TEST_CASE("expNegative is within 2 ulp of exp(-x), and oneMinusExp as close to 1 - exp(-x) as with std::exp",
          "[fast]") {
  // Every float in [1/16, 87] at a stride of 97 ulp (about 10^7 arguments), against the double
  // exp rounded to float.
  std::uint64_t checked = 0;
  double worstUlp = 0.0, worstOneMinus = 0.0, worstStd = 0.0;
  for (float x = 0.0625f; x <= 87.0f; x = std::nextafter(x, 100.0f)) {
    const double exact = std::exp(-double(x));
    const float got = expNegative(x);
    const double ulp = double(std::nextafter(float(exact), 1.0f) - float(exact));
    worstUlp = std::max(worstUlp, std::abs(double(got) - exact) / ulp);
    const double oneMinus = -std::expm1(-double(x));
    worstOneMinus = std::max(worstOneMinus, std::abs(double(oneMinusExp(x)) - oneMinus) / oneMinus);
    // The same float formula with the C library's exp: 1 - exp(-x) cancels a few bits near 1/16.
    worstStd = std::max(worstStd, std::abs(double(1.0f - std::exp(-x)) - oneMinus) / oneMinus);
    ++checked;
    for (int skip = 0; skip < 96 && x < 87.0f; ++skip) x = std::nextafter(x, 100.0f);
  }
  // Below 1/16 the Taylor branch, down to optical depths far below epsilon.
  for (float x = 1e-30f; x < 0.0625f; x *= 1.01f) {
    const double oneMinus = -std::expm1(-double(x));
    worstOneMinus = std::max(worstOneMinus, std::abs(double(oneMinusExp(x)) - oneMinus) / oneMinus);
    ++checked;
  }
  INFO(checked << " arguments; worst " << worstUlp << " ulp, worst 1 - exp relative error " << worstOneMinus
               << " (with std::exp: " << worstStd << ")");
  CHECK(checked > 100000);
  CHECK(worstUlp <= 2.0);
  CHECK(worstOneMinus <= 1e-6);
  CHECK(worstOneMinus <= 1.5 * worstStd);
  // Past 87 (and for NaN) the argument is clamped: exp(-87), a normal float, and alpha 1.
  CHECK(expNegative(1e30f) == expNegative(87.0f));
  CHECK(expNegative(std::numeric_limits<float>::infinity()) > 0.0f);
  CHECK(oneMinusExp(1e30f) == 1.0f);
  CHECK(oneMinusExp(std::numeric_limits<float>::quiet_NaN()) == 1.0f);
  CHECK(oneMinusExp(0.0f) == 0.0f);
}
