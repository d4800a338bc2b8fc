// The shading term's per-cell rates (src/render/shading/shading_cells.h) against closed forms, and the
// step bound it gives shaded renders.
#include <nyqvol/evaluation/metrics.h>
#include <nyqvol/render/empty_space.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/render/shading.h>

#include "render/shading/shading_cells.h"
#include "support/images.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

using namespace nyqvol;
using nyqvol::test::sameImage;

namespace {

constexpr int kN = 48;
const glm::dvec3 kCentre(23.5);

/// f = |x - c|: level sets are spheres, |grad f| = 1, and the normal turns at 1 / rho radians per
/// voxel across them (H = (I - n n^T) / rho, whose Frobenius norm is sqrt(2) / rho).
DenseGrid distanceGrid() {
  DenseGrid g;
  g.dims = glm::ivec3(kN);
  g.values.resize(std::size_t(kN) * kN * kN);
  for (int z = 0; z < kN; ++z)
    for (int y = 0; y < kN; ++y)
      for (int x = 0; x < kN; ++x)
        g.values[(std::size_t(z) * kN + y) * kN + x] = float(glm::length(glm::dvec3(x, y, z) - kCentre));
  return g;
}

Volume distanceVolume() {
  const DenseGrid g = distanceGrid();
  return makeDenseVolume(g.dims, std::vector<float>(g.values.begin(), g.values.end()), "distance");
}

/// One colour and one extinction over every value: the unshaded integrand is constant, so the
/// composite bound takes every cell as one exact segment and only shading varies.
TransferFunction constantTf() {
  return TransferFunction({{0.0, {0.9, 0.8, 0.6}, 0.02}, {50.0, {0.9, 0.8, 0.6}, 0.02}}, {0.0, 50.0}, "constant");
}

RenderOptions shadedAdaptive(bool stepTerm) {
  RenderOptions o;
  AdaptiveStep a;
  a.oversampling = 2.0;
  o.step = a;
  o.shading.enabled = true;
  o.shading.material = Material{0.25, 0.6, 0.35, 16.0};
  o.shading.gradientThreshold = 0.001;
  o.shading.stepTerm = stepTerm ? ShadingStepTerm::Median : ShadingStepTerm::Off;
  o.earlyExitThreshold = 0.0;
  return o;
}

Camera camera() { return Camera::perspective(kCentre + glm::dvec3(40, 30, 60), kCentre, {0, 1, 0}, 40.0); }

}  // namespace

TEST_CASE("the turn rate of a distance field's normals is sqrt(2) / rho, its fade rate 0", "[shading_cells]") {
  const DenseGrid grid = distanceGrid();
  const auto rates = shadingCellRates(grid, glm::dmat3(1.0), 0.01);
  const glm::ivec3 cells = MacroCells::cellsFor(grid.dims);
  REQUIRE(rates.size() == std::size_t(cells.x) * cells.y * cells.z);
  int checked = 0;
  for (int cz = 0; cz < cells.z; ++cz)
    for (int cy = 0; cy < cells.y; ++cy)
      for (int cx = 0; cx < cells.x; ++cx) {
        const glm::vec2 r = rates[(std::size_t(cz) * cells.y + cy) * cells.x + cx];
        CHECK(r.y == 0.0f);  // |grad f| = 1, far above the fade
        // The nearest voxel of the cell's footprint (its voxels and one around) to the centre.
        double rho = 1e300;
        for (int z = std::max(0, cz * 8 - 1); z <= std::min(kN - 1, (cz + 1) * 8 + 1); ++z)
          for (int y = std::max(0, cy * 8 - 1); y <= std::min(kN - 1, (cy + 1) * 8 + 1); ++y)
            for (int x = std::max(0, cx * 8 - 1); x <= std::min(kN - 1, (cx + 1) * 8 + 1); ++x)
              rho = std::min(rho, glm::length(glm::dvec3(x, y, z) - kCentre));
        if (rho < 8.0) continue;  // central differences of |x| are coarse near the centre
        INFO("cell " << cx << "," << cy << "," << cz << " rho " << rho);
        CHECK(double(r.x) == Approx(std::sqrt(2.0) / rho).epsilon(0.08));
        ++checked;
      }
  CHECK(checked > 100);
}

TEST_CASE("only voxels that emit count, and anisotropic spacing turns world normals faster", "[shading_cells]") {
  const DenseGrid grid = distanceGrid();
  // tau > 0 only for values in [10, 12]: a shell; cells away from it have no rate.
  const TransferFunction shell({{0.0, {1, 1, 1}, 0.0},
                                {10.0, {1, 1, 1}, 0.0},
                                {11.0, {1, 1, 1}, 1.0},
                                {12.0, {1, 1, 1}, 0.0},
                                {50.0, {1, 1, 1}, 0.0}},
                               {0.0, 50.0}, "shell");
  const auto all = shadingCellRates(grid, glm::dmat3(1.0), 0.01);
  const auto emitting = shadingCellRates(grid, glm::dmat3(1.0), 0.01, &shell);
  int zeroed = 0, kept = 0;
  for (std::size_t i = 0; i < all.size(); ++i) {
    CHECK(emitting[i].x <= all[i].x);
    zeroed += emitting[i].x == 0.0f && all[i].x > 0.0f;
    kept += emitting[i].x > 0.0f;
  }
  CHECK(zeroed > 0);
  CHECK(kept > 0);
  // Spacing (1, 1, 4): the normal matrix diag(1, 1, 1/4) tilts world normals towards the xy
  // plane, and their turn rate along index rays changes with it; a uniform scale leaves it alone.
  const auto scaled = shadingCellRates(grid, glm::dmat3(0.5), 0.01);
  glm::dmat3 stretch(1.0);
  stretch[2][2] = 0.25;
  const auto stretched = shadingCellRates(grid, stretch, 0.01);
  double ratio = 0.0;
  for (std::size_t i = 0; i < all.size(); ++i) {
    CHECK(scaled[i].x == Approx(all[i].x).epsilon(1e-5));
    if (all[i].x > 0.0f) ratio = std::max(ratio, double(stretched[i].x) / double(all[i].x));
  }
  CHECK(ratio > 1.5);
}

TEST_CASE("with the shading term a shaded constant cell is stepped, and converges", "[shading_cells]") {
  const RayCaster caster(distanceVolume(), constantTf());
  const Camera cam = camera();
  RenderOptions truthOptions = shadedAdaptive(true);
  truthOptions.step = UniformStep{1.0 / 64.0};
  const auto truth = caster.render(cam, 32, 32, truthOptions);
  const auto at = [&](ShadingStepTerm term, double q) {
    RenderOptions o = shadedAdaptive(true);
    o.shading.stepTerm = term;
    std::get<AdaptiveStep>(o.step).oversampling = q;
    return caster.render(cam, 32, 32, o);
  };
  const auto without2 = at(ShadingStepTerm::Off, 2.0), without8 = at(ShadingStepTerm::Off, 8.0);
  // Unshaded, every cell is constant: one exact segment each, shaded at its midpoint, whatever q.
  CHECK(without2.stats.shadingFrequency == 0.0);
  CHECK(without2.stats.steppedCells == 0);
  CHECK(without2.stats.samples == without8.stats.samples);
  const double u2 = paperSnr(truth.image, without2.image);
  std::uint64_t medianSamples = 0;
  for (const ShadingStepTerm term : {ShadingStepTerm::Median, ShadingStepTerm::Max}) {
    INFO("term " << shadingStepTermName(term));
    const auto with2 = at(term, 2.0), with8 = at(term, 8.0);
    CHECK(with2.stats.shadingFrequency > 0.0);
    CHECK(with2.stats.constantCells == 0);
    CHECK(with2.stats.samples > 3 * without2.stats.samples / 2);
    const double w2 = paperSnr(truth.image, with2.image), w8 = paperSnr(truth.image, with8.image);
    INFO("SNR with the term: q 2 " << w2 << " dB, q 8 " << w8 << " dB; without " << u2 << " dB");
    CHECK(w2 > u2 + 3.0);
    CHECK(w8 > w2 + 5.0);  // it converges as q grows
    // The largest rate of a cell is at least its median: the worst case never steps longer.
    if (term == ShadingStepTerm::Median)
      medianSamples = with2.stats.samples;
    else
      CHECK(with2.stats.samples >= medianSamples);
  }
}

TEST_CASE("the median term leaves out the few voxels whose normals turn fastest, the max takes them",
          "[shading_cells]") {
  // A linear ramp (normals do not turn) with one spike: the spike's neighbours' normals turn fast.
  const int n = 24;
  DenseGrid grid;
  grid.dims = glm::ivec3(n);
  grid.values.resize(std::size_t(n) * n * n);
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) grid.values[(std::size_t(z) * n + y) * n + x] = float(x + 0.5 * y);
  grid.values[(std::size_t(12) * n + 12) * n + 12] += 20.0f;
  const glm::dmat3 identity(1.0);
  const std::vector<glm::vec2> largest = shadingCellRates(grid, identity, 0.1, nullptr, 1.0);
  const std::vector<glm::vec2> median = shadingCellRates(grid, identity, 0.1, nullptr, 0.5);
  REQUIRE(largest.size() == median.size());
  float spikeLargest = 0.0f, spikeMedian = 0.0f;
  for (std::size_t i = 0; i < largest.size(); ++i) {
    CHECK(median[i].x <= largest[i].x);
    spikeLargest = std::max(spikeLargest, largest[i].x);
    spikeMedian = std::max(spikeMedian, median[i].x);
  }
  CHECK(spikeLargest > 0.5f);                       // the spike's neighbourhood turns the normal by radians per voxel
  CHECK(spikeMedian == Approx(0.0f).margin(1e-6));  // the cell's other voxels lie on a plane
}

TEST_CASE("shading step terms have names, and a misspelt one is refused", "[shading_cells]") {
  for (const ShadingStepTerm t : {ShadingStepTerm::Off, ShadingStepTerm::Median, ShadingStepTerm::Max})
    CHECK(parseShadingStepTerm(shadingStepTermName(t)) == t);
  CHECK(parseShadingStepTerm("on") == ShadingStepTerm::Median);
  CHECK(RenderOptions().shading.stepTerm == ShadingStepTerm::Off);
  CHECK_THROWS_WITH(parseShadingStepTerm("maybe"), Catch::Contains("must be off, median (on) or max"));
}

TEST_CASE("shaded steps with the term: bounds hold, images do not depend on threads", "[shading_cells]") {
  const RayCaster caster(distanceVolume(), constantTf());
  const Camera cam = camera();
  for (bool global : {false, true}) {
    RenderOptions o = shadedAdaptive(true);
    if (global) o.step = GlobalNyquistStep{2.0};
    for (Integrator integrator : {Integrator::Fast, Integrator::Reference}) {
      o.engine.integrator = integrator;
      o.execution.threads = 0;
      const auto all = caster.render(cam, 24, 24, o);
      o.execution.threads = 1;
      const auto one = caster.render(cam, 24, 24, o);
      CHECK(sameImage(all.image, one.image));
      const double tight = caster.sampleBound(cam, 24, 24, o, RayCaster::Bound::Tight);
      const double quick = caster.sampleBound(cam, 24, 24, o, RayCaster::Bound::Quick);
      INFO((global ? "global" : "adaptive") << ": samples " << all.stats.samples << ", tight " << tight);
      CHECK(double(all.stats.samples) <= tight);
      CHECK(tight <= quick);
      CHECK(all.stats.shadingFrequency > 0.0);
    }
  }
}
