// The refinements of the per-cell adaptive steps (AdaptiveStep's cellBand, powerOfTwo, amplitude
// and transmittance; render/plan/cell_bounds.h, render/iterate/adaptive_cursor.h): each fast rule
// against a slow obvious one, packets against the scalar loop bit for bit, images against the
// thread count, and the names.
#include "render/iterate/adaptive_cursor.h"
#include "render/plan/cell_bounds.h"
#include "render/plan/plan.h"

#include "support/bench_scene.h"
#include "support/images.h"

#include <nyqvol/core/numeric.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/local_bandwidth.h>
#include <nyqvol/theory/presets.h>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

using namespace nyqvol;
using nyqvol::test::sameImage;
using nyqvol::test::Scene;

namespace {

/// The composite (or paper's) policy at q = 2, W = 4 with the refinements `list`.
AdaptiveStep policy(const std::string& list, AdaptiveBound bound = AdaptiveBound::Composite, int window = 4) {
  AdaptiveStep p{2.0, window, kDefaultMinStepVoxels, bound};
  parseAdaptiveRefinements(list, p);
  return p;
}

/// The per-cell steps a render of `p` is planned with.
std::vector<double> plannedSteps(const RayCaster& caster, const AdaptiveStep& p) {
  RenderOptions o;
  o.step = p;
  RenderStats stats;
  RenderPlan plan = planRay(caster, o);
  return resolvePolicy(plan, stats).cellSteps;
}

/// The obvious rounding: W, W/2, W/4, ... (exact in binary) until one is at most s; s itself where
/// that one would fall below the minimum step.
double slowPowerOfTwo(double s, double minStep, double window) {
  if (std::isinf(s)) return s;
  for (int k = 0; k < 80; ++k) {
    const double c = std::ldexp(window, -k);
    if (c < minStep) return s;
    if (c <= s) return c;
  }
  return s;
}

struct Case {
  Scene scene;
  std::string family;
};

std::vector<Case> cases() {
  return {{nyqvol::test::toothScene(), ""},
          {nyqvol::test::toothScene(), "_sharp"},
          {nyqvol::test::hipipScene(), ""},
          {nyqvol::test::neghipScene(), "_sharp"}};
}

RayCaster casterFor(const Case& c) {
  return RayCaster(c.scene.volume(), TransferFunction::load(resolveTransferFunction(c.scene.preset + c.family)));
}

}  // namespace

TEST_CASE("power-of-two steps are the unquantised steps rounded down to W over a power of two, cell by cell",
          "[refinements]") {
  for (const Case& c : cases()) {
    const RayCaster caster = casterFor(c);
    for (const AdaptiveBound bound : {AdaptiveBound::Composite, AdaptiveBound::Paper}) {
      for (const int window : {4, 3}) {
        const std::vector<double> plain = plannedSteps(caster, policy("no-pow2", bound, window));
        const std::vector<double> rounded = plannedSteps(caster, policy("pow2", bound, window));
        REQUIRE(plain.size() == rounded.size());
        std::size_t differ = 0, mismatches = 0;
        for (std::size_t i = 0; i < plain.size(); ++i) {
          mismatches += !(rounded[i] == slowPowerOfTwo(plain[i], kDefaultMinStepVoxels, window));
          differ += rounded[i] != plain[i];
        }
        INFO(c.scene.name << c.family << " " << adaptiveBoundName(bound) << " W " << window << ": " << differ << " of "
                          << plain.size() << " cells rounded");
        CHECK(mismatches == 0);
        CHECK(differ > 0);
      }
    }
  }
}

TEST_CASE("the balance refinement steps each cell for v^(2/3) v_r^(1/3), cell by cell", "[refinements]") {
  for (double v : {1e-6, 0.01, 0.1, 0.25, 0.3, 2.0, 40.0}) {
    INFO("v = " << v);
    CHECK(balancedFrequency(v) == Approx(std::pow(v, 2.0 / 3.0) * std::pow(kBalanceFrequency, 1.0 / 3.0)));
  }
  CHECK(balancedFrequency(0.0) == 0.0);
  CHECK(balancedFrequency(kInf) == kInf);
  for (const Case& c : cases()) {
    const RayCaster caster = casterFor(c);
    // The plain rule's frequency of every cell, as the plan computes it (plan.cpp's inputs).
    CellBoundRule plain = cellBoundRule(policy("none"));
    const auto table = caster.analysis().rangeBandwidth();
    plain.dataBandwidth = caster.analysis().dataBandwidth();
    plain.rangeBandwidth = table.get();
    const auto& values = caster.analysis().macroCells()->ranges();
    const auto& gradients = caster.analysis().gradientCells()->ranges();
    const std::vector<double> balanced = plannedSteps(caster, policy("balance"));
    REQUIRE(balanced.size() == values.size());
    std::size_t mismatches = 0, stepped = 0;
    for (std::size_t i = 0; i < values.size(); ++i) {
      const CellBound b = cellBound(plain, values[i], double(gradients[i].y));
      if (std::isinf(b.step)) {
        mismatches += !std::isinf(balanced[i]);
        continue;
      }
      ++stepped;
      const double v = std::pow(b.frequency, 2.0 / 3.0) * std::pow(kBalanceFrequency, 1.0 / 3.0);
      const double expected = v > 0.0 ? std::clamp(1.0 / (2.0 * 2.0 * v), kDefaultMinStepVoxels, 4.0) : 4.0;
      mismatches += !(std::abs(balanced[i] - expected) <= 1e-12 * expected);
    }
    INFO(c.scene.name << c.family << ": " << stepped << " stepped cells");
    CHECK(stepped > 0);
    CHECK(mismatches == 0);
  }
}

TEST_CASE("the transmittance widening is the largest power of two at most T to the -1/3", "[refinements]") {
  std::vector<double> ts = {1.0, 0.5, 0.2, 0.125, 0.124, 1.0 / 64.0, 1.0 / 64.0 + 1e-12, 1e-3, 1e-6, 1e-9, 0.0};
  for (int i = 1; i <= 400; ++i) ts.push_back(std::pow(10.0, -0.02 * i));
  for (const double t : ts) {
    double slow = 1.0;
    for (int j = 0; j <= 20; ++j) {
      const double f = std::ldexp(1.0, j);
      if (f * f * f * t <= 1.0) slow = f;  // f <= t^(-1/3), exactly in binary
    }
    INFO("T = " << t);
    CHECK(transmittanceFactor(t) == slow);
  }
  CHECK(transmittanceFactor(0.2) == 1.0);
  CHECK(transmittanceFactor(0.125) == 2.0);
  CHECK(transmittanceFactor(0.0) == std::ldexp(1.0, 20));
}

TEST_CASE("the integrand's variation over a value range is the largest channel's max - min of a dense sampling",
          "[refinements]") {
  for (const char* preset : {"tooth", "tooth_sharp", "hipip_banded", "neghip"}) {
    const TransferFunction tf = TransferFunction::load(resolveTransferFunction(preset));
    const RangeBandwidth table(tf);
    const double lo = table.lo(), hi = table.hi();
    for (int q = 0; q < 40; ++q) {
      const double a = lo + (hi - lo) * std::fmod(0.137 * q, 1.0);
      const double b = std::min(hi, a + (hi - lo) * 0.03 * (q % 7 + 1));
      double slow = 0.0;
      for (int ch = 0; ch < 4; ++ch) {
        double mn = kInf, mx = -kInf;
        for (int k = 0; k <= 20000; ++k) {
          const TfSampleD s = tf.evaluateDouble(a + (b - a) * k / 20000.0);
          const double v = ch == 0 ? s.extinction : s.color[ch - 1] * s.extinction;
          mn = std::min(mn, v);
          mx = std::max(mx, v);
        }
        slow = std::max(slow, mx - mn);
      }
      INFO(preset << " [" << a << ", " << b << "]");
      // Never below the dense sampling's (it is the exact extremes), and no further above it than
      // the sampling's own resolution allows.
      CHECK(table.variationOver(a, b) >= slow - 1e-12);
      CHECK(table.variationOver(a, b) <= slow + 1e-3 * table.variation() + 1e-12);
      CHECK(table.variationOver(b, a) == table.variationOver(a, b));
    }
    CHECK(table.variation() == table.variationOver(lo, hi));
    CHECK(table.variationOver(std::nan(""), hi) == 0.0);
  }
}

TEST_CASE("the per-cell data band follows the local frequency of a sinusoid and is the box's where it is uniform",
          "[refinements]") {
  // Two halves along x: 0.1 and 0.3 cycles per voxel along z.
  const glm::ivec3 dims(33, 17, 65);
  std::vector<float> values;
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i) values.push_back(float(std::sin(2.0 * kPi * (i < 16 ? 0.1 : 0.3) * k)));
  const Volume v = makeDenseVolume(dims, values, "two_sinusoids");
  const RayCaster caster(v, TransferFunction::load(resolveTransferFunction("marschner_lobb")));
  const auto grid = caster.analysis().denseVolume();
  const glm::ivec3 cells = MacroCells::cellsFor(dims);
  const std::vector<double> bands = cellDataBandwidths(*grid, cells, 0.4);
  REQUIRE(bands.size() == std::size_t(cells.x * cells.y * cells.z));
  const auto at = [&](int x, int y, int z) { return bands[(std::size_t(z) * cells.y + y) * cells.x + x]; };
  // Cells wholly inside one half: the bands' ratio is the frequencies' (3), up to the footprint's
  // finite length (10 voxels: measured 2.71).
  const double low = at(0, 1, 4), high = at(3, 1, 4);
  CHECK(high / low == Approx(3.0).epsilon(0.12));
  CHECK(high > 2.0 * low);
  CHECK(high <= 0.5);
  const std::vector<float> flat(dims.x * dims.y * dims.z, 1.0f);
  const RayCaster constant(makeDenseVolume(dims, flat, "flat"),
                           TransferFunction::load(resolveTransferFunction("marschner_lobb")));
  for (double b : cellDataBandwidths(*constant.analysis().denseVolume(), cells, 0.4)) CHECK(b == 0.0);
}

TEST_CASE("each refinement: packets equal the scalar loop bit for bit and images do not depend on the thread count",
          "[refinements]") {
  const std::vector<std::string> kernels = simdKernels();
  for (const Case& c : cases()) {
    const RayCaster caster = casterFor(c);
    const Camera camera = nyqvol::test::cameraFor(caster.volume(), c.scene);
    for (const std::string list :
         {"auto", "transmittance", "balance,transmittance", "pow2", "pow2,transmittance", "cell-band", "amplitude"}) {
      RenderOptions o;
      o.step = policy(list);
      o.estimateError = false;
      o.engine.simd = "off";
      o.execution.threads = 1;
      const auto scalar = caster.render(camera, 32, 32, o);
      INFO(c.scene.name << c.family << " " << list << " (" << scalar.stats.adaptiveRefinements << ")");
      CHECK(scalar.stats.adaptiveRefinements == refinementsName(resolveRefinements(std::get<AdaptiveStep>(o.step))));
      o.execution.threads = 0;
      const auto threaded = caster.render(camera, 32, 32, o);
      CHECK(sameImage(scalar.image, threaded.image));
      CHECK(scalar.stats.samples == threaded.stats.samples);
      for (const std::string& kernel : kernels) {
        o.engine.simd = kernel;
        const auto packets = caster.render(camera, 32, 32, o);
        CHECK(packets.stats.simd == kernel);
        CHECK(sameImage(scalar.image, packets.image));
        CHECK(scalar.stats.samples == packets.stats.samples);
        CHECK(scalar.stats.samplesNonzero == packets.stats.samplesNonzero);
      }
    }
  }
}

TEST_CASE(
    "the transmittance widening changes nothing where every ray stays above T = 1/8, and saves samples behind "
    "opaque material",
    "[refinements]") {
  const Scene scene = nyqvol::test::hipipScene();
  const Volume volume = scene.volume();
  const Camera camera = nyqvol::test::cameraFor(volume, scene);
  // Faint: the hipip preset's extinction scaled down until no ray's optical depth reaches ln 8.
  const TransferFunction preset = TransferFunction::load(resolveTransferFunction("hipip"));
  std::vector<TfPoint> faint = preset.points();
  for (TfPoint& p : faint) p.extinction *= 0.002;
  const RayCaster faintCaster(volume, TransferFunction(faint, preset.domain(), "faint"));
  const RayCaster opaqueCaster(volume, preset);
  for (const Integrator integrator : {Integrator::Fast, Integrator::Reference}) {
    RenderOptions on, off;
    on.step = policy("transmittance");
    off.step = policy("no-transmittance");
    on.estimateError = off.estimateError = false;
    on.engine.integrator = off.engine.integrator = integrator;
    const auto faintOn = faintCaster.render(camera, 32, 32, on), faintOff = faintCaster.render(camera, 32, 32, off);
    REQUIRE(faintOff.image.pixels().size() > 0);
    float largestAlpha = 0.0f;
    for (const glm::vec4& p : faintOff.image.pixels()) largestAlpha = std::max(largestAlpha, p.a);
    INFO("integrator " << faintOn.stats.integrator << ", faint largest alpha " << largestAlpha);
    REQUIRE(largestAlpha < 7.0f / 8.0f);
    CHECK(sameImage(faintOn.image, faintOff.image));
    CHECK(faintOn.stats.samples == faintOff.stats.samples);
    const auto opaqueOn = opaqueCaster.render(camera, 32, 32, on), opaqueOff = opaqueCaster.render(camera, 32, 32, off);
    CHECK(opaqueOn.stats.samples < opaqueOff.stats.samples);
    CHECK(!sameImage(opaqueOn.image, opaqueOff.image));
  }
}

TEST_CASE("adaptive refinements by name: auto, none, lists, no- and the errors", "[refinements]") {
  AdaptiveStep p;
  parseAdaptiveRefinements("pow2,no-transmittance", p);
  CHECK(p.powerOfTwo == AdaptiveRefinement::On);
  CHECK(p.transmittance == AdaptiveRefinement::Off);
  CHECK(p.cellBand == AdaptiveRefinement::Auto);
  CHECK(adaptiveRefinementsName(p) == "pow2,no-transmittance");
  parseAdaptiveRefinements("none", p);
  CHECK(adaptiveRefinementsName(p) == "no-cell-band,no-pow2,no-amplitude,no-balance,no-transmittance");
  CHECK(refinementsName(resolveRefinements(p)) == "none");
  parseAdaptiveRefinements("auto", p);
  CHECK(adaptiveRefinementsName(p) == "auto");
  CHECK(refinementsName(resolveRefinements(p)) == refinementsName(defaultRefinements(AdaptiveBound::Composite)));
  // The paper's rule stays the paper's unless a refinement is named.
  CHECK(refinementsName(resolveRefinements(policy("auto", AdaptiveBound::Paper))) == "none");
  CHECK(refinementsName(resolveRefinements(policy("pow2", AdaptiveBound::Paper))) == "pow2");
  REQUIRE_THROWS_WITH(parseAdaptiveRefinements("pow2,pow3", p),
                      "adaptive refinement 'pow3': must be auto, none, or a list of cell-band, pow2, amplitude, "
                      "balance, transmittance (each optionally no-)");
  REQUIRE_THROWS_WITH(parseAdaptiveRefinements("", p),
                      "adaptive refinement '': must be auto, none, or a list of cell-band, pow2, amplitude, "
                      "balance, transmittance (each optionally no-)");
  StepPolicyRequest request;
  request.sampling = "adaptive";
  request.adaptiveRefinements = "amplitude";
  CHECK(std::get<AdaptiveStep>(parseStepPolicy(request)).amplitude == AdaptiveRefinement::On);
  request.adaptiveRefinements = "sharp";
  REQUIRE_THROWS_AS(parseStepPolicy(request), std::invalid_argument);
  request.sampling = "uniform";  // a misspelt refinement is an error for any policy, as a bound is
  REQUIRE_THROWS_AS(parseStepPolicy(request), std::invalid_argument);
}
