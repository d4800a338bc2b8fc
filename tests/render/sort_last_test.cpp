// Sort-last rendering in one process (issue 19, part 2's foundation): the k-d split of the
// macro-cells, renders restricted to a box of cells (SortLastOptions::cells) on the whole
// domain's lattices, and their composite in visibility order against the whole render.
#include "support/files.h"
#include "support/images.h"
#include "support/synthetic_ct.h"

#include <nyqvol/evaluation/metrics.h>
#include <nyqvol/render/empty_space.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/render/sort_last.h>
#include <nyqvol/theory/presets.h>
#include <nyqvol/theory/transfer_function.h>
#include <nyqvol/theory/transfer_function_2d.h>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>

using namespace nyqvol;

namespace {

std::string dataFile(const std::string& name) { return std::string(NYQVOL_TEST_DATA_DIR) + "/" + name; }

RenderOptions withStep(StepPolicy step) {
  RenderOptions o;
  o.step = step;
  return o;
}

/// The composite of the renders of `n` boxes of the caster's cells.
Image sortLast(const RayCaster& caster, const Camera& camera, int size, RenderOptions options, int n) {
  const std::vector<CellRegion> boxes = splitCells(domainCells(caster.volume()), n);
  std::vector<Image> parts;
  for (const CellRegion& b : boxes) {
    options.sortLast.cells = b;
    parts.push_back(caster.render(camera, size, size, options).image);
  }
  return compositeSortLast(parts, boxes, caster.volume(), camera);
}

}  // namespace

TEST_CASE("the k-d split partitions the cells into n boxes of about equal size", "[sort_last]") {
  for (const glm::ivec3 cells : {glm::ivec3(13, 12, 21), glm::ivec3(1, 1, 9), glm::ivec3(64, 3, 5)})
    for (int n : {1, 2, 3, 4, 5, 7, 8, 9}) {
      INFO(cells.x << "x" << cells.y << "x" << cells.z << " into " << n);
      const std::vector<CellRegion> boxes = splitCells(cells, n);
      REQUIRE(boxes.size() == std::size_t(n));
      std::vector<int> owner(std::size_t(cells.x) * cells.y * cells.z, -1);
      long long smallest = 1LL << 62, largest = 0;
      for (std::size_t i = 0; i < boxes.size(); ++i) {
        const CellRegion& b = boxes[i];
        REQUIRE(glm::all(glm::lessThan(b.lo, b.hi)));
        REQUIRE(glm::all(glm::greaterThanEqual(b.lo, glm::ivec3(0))));
        REQUIRE(glm::all(glm::lessThanEqual(b.hi, cells)));
        const glm::ivec3 e = b.hi - b.lo;
        smallest = std::min(smallest, (long long)e.x * e.y * e.z);
        largest = std::max(largest, (long long)e.x * e.y * e.z);
        for (int z = b.lo.z; z < b.hi.z; ++z)
          for (int y = b.lo.y; y < b.hi.y; ++y)
            for (int x = b.lo.x; x < b.hi.x; ++x) {
              int& o = owner[(std::size_t(z) * cells.y + std::size_t(y)) * cells.x + std::size_t(x)];
              CHECK(o == -1);  // disjoint
              o = int(i);
            }
      }
      for (int o : owner) CHECK(o >= 0);  // covering
      if (n <= 4 && cells == glm::ivec3(13, 12, 21)) CHECK(double(largest) <= 1.5 * double(smallest));
      // Deterministic.
      const std::vector<CellRegion> again = splitCells(cells, n);
      for (std::size_t i = 0; i < boxes.size(); ++i) CHECK((again[i].lo == boxes[i].lo && again[i].hi == boxes[i].hi));
    }
  CHECK_THROWS_AS(splitCells({2, 2, 2}, 9), std::invalid_argument);
  CHECK_THROWS_AS(splitCells({2, 2, 2}, 0), std::invalid_argument);
}

TEST_CASE("the renders of a partition of the cells composite into the whole render", "[sort_last]") {
  const Volume tooth = loadVolume(dataFile("tooth_103x94x161_uint8.raw"));
  const RayCaster caster(tooth, TransferFunction::load(resolveTransferFunction("tooth")));
  const int size = 64;
  RenderOptions reference = withStep(UniformStep{0.5});
  reference.engine.integrator = Integrator::Reference;
  RenderOptions shaded = withStep(UniformStep{0.5});
  shaded.shading.enabled = true;
  const std::vector<std::pair<std::string, RenderOptions>> policies = {
      {"uniform 0.5 (packets)", withStep(UniformStep{0.5})},
      {"uniform 0.5, reference integrator", reference},
      {"uniform 0.5, shaded", shaded},
      {"global", withStep(GlobalNyquistStep{})},
      {"kraus", withStep(KrausStep{})},
      {"adaptive, paper's bound",
       withStep(AdaptiveStep{kDefaultOversampling, kDefaultWindowVoxels, kDefaultMinStepVoxels, AdaptiveBound::Paper})},
      {"adaptive, composite bound", withStep(AdaptiveStep{})},
      {"pre-integrated 0.5", withStep(PreintegratedStep{})},
      {"pre-integrated 0.5, no skipping",
       [] {
         RenderOptions o = withStep(PreintegratedStep{});
         o.engine.skipEmpty = false;
         return o;
       }()},
      {"adaptive, composite bound, reference integrator",
       [] {
         RenderOptions o = withStep(AdaptiveStep{});
         o.engine.integrator = Integrator::Reference;
         return o;
       }()},
  };
  for (const auto& camera : {Camera::orbit(tooth, 60.0, 20.0, 1.0), Camera::orbit(tooth, 200.0, -35.0, 1.0),
                             Camera::orbit(tooth, 90.0, 0.0, 1.0, Projection::Orthographic)})
    for (const auto& [name, options] : policies) {
      INFO(name);
      const Image whole = caster.render(camera, size, size, options).image;
      // One box is the whole render, bit for bit.
      CHECK(test::sameImage(sortLast(caster, camera, size, options, 1), whole));
      // More boxes: the same samples, each box's sums regrouped, so equal to float rounding. (The
      // paper's SNR, 10 log10 of a ratio of norms, reads a relative error of 1e-7, float's own,
      // as 70 dB: 90 dB is out of reach of any float image that is not bit for bit the same.)
      for (int n : {2, 3, 4, 7}) {
        INFO(n << " boxes");
        const Image composite = sortLast(caster, camera, size, options, n);
        float worst = 0.0f;
        for (int y = 0; y < size; ++y)
          for (int x = 0; x < size; ++x)
            for (int c = 0; c < 4; ++c) worst = std::max(worst, std::abs(composite.at(x, y)[c] - whole.at(x, y)[c]));
        INFO("largest difference " << worst << ", paper SNR " << paperSnr(whole, composite) << " dB");
        CHECK(worst <= 4e-6f);  // ~32 float ulps at 1
        CHECK(paperSnr(whole, composite) >= 60.0);
      }
    }
}

TEST_CASE("a sample region needs skipping and is refused where a render does not skip", "[sort_last]") {
  const Volume tooth = loadVolume(dataFile("tooth_103x94x161_uint8.raw"));
  const RayCaster caster(tooth, TransferFunction::load(resolveTransferFunction("tooth")));
  const Camera camera = Camera::orbit(tooth, 60.0, 20.0, 1.0);
  RenderOptions o = withStep(UniformStep{0.5});
  o.sortLast.cells = splitCells(domainCells(tooth), 2)[0];
  o.engine.skipEmpty = false;
  CHECK_THROWS_WITH(caster.render(camera, 8, 8, o), Catch::Contains("needs empty-space skipping"));
  o.engine.skipEmpty = true;
  o.step = AdaptiveStep{kDefaultOversampling, kDefaultWindowVoxels, kDefaultMinStepVoxels, AdaptiveBound::Paper};
  o.engine.integrator = Integrator::Reference;
  const double unbuilt = caster.memoryEstimate(8, 8, o);  // counts only what is not built yet
  CHECK_THROWS_WITH(caster.render(camera, 8, 8, o), Catch::Contains("walks the max-filtered grid"));
  // The plan refuses it before anything is built: the max-filtered grids are still to build.
  CHECK(caster.memoryEstimate(8, 8, o) == unbuilt);
  // Without a region: both render.
  o.sortLast.cells.reset();
  CHECK(caster.render(camera, 8, 8, o).stats.samples > 0);
  CHECK_THROWS_AS(compositeSortLast({}, {}, tooth, camera), std::invalid_argument);
}

TEST_CASE("the swap schedule deals every split's image to its ranks and moves each pixel once a side", "[sort_last]") {
  const glm::ivec3 cells(13, 12, 21);
  for (int n : {1, 2, 3, 4, 5, 6, 7, 8, 16, 33})
    for (std::size_t pixels : {std::size_t(64 * 64), std::size_t(1000), std::size_t(5)}) {
      INFO(n << " ranks, " << pixels << " pixels");
      const SwapSchedule schedule(cells, n, pixels);
      REQUIRE(schedule.steps().size() == std::size_t(n - 1));
      const std::vector<SplitNode> tree = splitTree(cells, n);
      std::vector<PixelSpan> held(std::size_t(n), PixelSpan{0, pixels});
      for (std::size_t i = 0; i < schedule.steps().size(); ++i) {
        const SwapSchedule::Step& st = schedule.steps()[i];
        CHECK((st.split.lo == tree[i].lo && st.split.mid == tree[i].mid && st.split.hi == tree[i].hi));
        // The new spans tile the image, in some order of the ranks.
        std::vector<PixelSpan> spans = st.spans;
        std::sort(spans.begin(), spans.end(),
                  [](PixelSpan a, PixelSpan b) { return std::pair(a.begin, a.end) < std::pair(b.begin, b.end); });
        CHECK(spans.front().begin == 0);
        CHECK(spans.back().end == pixels);
        for (std::size_t k = 1; k < spans.size(); ++k) CHECK(spans[k].begin == spans[k - 1].end);
        // Each rank's new span arrives whole from each side, from pixels its senders held.
        for (int to = st.split.lo; to < st.split.hi; ++to) {
          std::size_t fromLower = 0, fromUpper = 0;
          for (const SwapSchedule::Transfer& t : st.transfers) {
            if (t.to != to) continue;
            CHECK(held[std::size_t(t.from)].begin <= t.pixels.begin);
            CHECK(t.pixels.end <= held[std::size_t(t.from)].end);
            (t.from < st.split.mid ? fromLower : fromUpper) += t.pixels.size();
          }
          CHECK(fromLower == st.spans[std::size_t(to - st.split.lo)].size());
          CHECK(fromUpper == st.spans[std::size_t(to - st.split.lo)].size());
        }
        for (int r = st.split.lo; r < st.split.hi; ++r) held[std::size_t(r)] = st.spans[std::size_t(r - st.split.lo)];
      }
      for (int r = 0; r < n; ++r) CHECK((schedule.finalSpan(r).begin == held[std::size_t(r)].begin));
      // A power of two is binary swap: one partner a step, half of what a rank holds sent, so each
      // rank sends pixels (1 - 1/n) over the steps and 1/n to rank 0: the image's size in all.
      if ((n & (n - 1)) == 0 && pixels % std::size_t(n) == 0)
        for (int r = 0; r < n; ++r) {
          CHECK(schedule.pixelsSent(r) == (r == 0 ? pixels - pixels / std::size_t(n) : pixels));
          for (const SwapSchedule::Step& st : schedule.steps()) {
            int peers = 0;
            for (const SwapSchedule::Transfer& t : st.transfers) peers += t.from == r && t.to != r;
            CHECK(peers == (st.split.lo <= r && r < st.split.hi ? 1 : 0));
          }
        }
      // Otherwise no rank sends much more than the image.
      for (int r = 0; r < n; ++r) CHECK(schedule.pixelsSent(r) <= pixels + pixels / 2 + std::size_t(n));
    }
  CHECK_THROWS_AS(SwapSchedule(cells, 2, 0), std::invalid_argument);
  CHECK_THROWS_AS(SwapSchedule({1, 1, 1}, 2, 16), std::invalid_argument);
}

TEST_CASE("the swap composite equals the per-pixel composite of the same parts", "[sort_last]") {
  const Volume tooth = loadVolume(dataFile("tooth_103x94x161_uint8.raw"));
  const RayCaster caster(tooth, TransferFunction::load(resolveTransferFunction("tooth")));
  const int size = 48;
  for (const auto& camera : {Camera::orbit(tooth, 60.0, 20.0, 1.0), Camera::orbit(tooth, 200.0, -35.0, 1.0),
                             Camera::orbit(tooth, 90.0, 0.0, 1.0, Projection::Orthographic),
                             Camera::orbit(tooth, 30.0, 10.0, 0.3)}) {  // close: the eye inside the volume's box
    const std::vector<std::uint8_t> front = frontBits(tooth, camera, size, size);
    // The bits are the signs of each ray's index-space direction.
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x) {
        const glm::dvec3 d = glm::dmat3(tooth.worldToIndex()) * camera.ray(x + 0.5, y + 0.5, size, size).direction;
        for (int a = 0; a < 3; ++a)
          if (std::abs(d[a]) > 1e-12) CHECK(((front[std::size_t(y * size + x)] >> a) & 1) == (d[a] > 0.0 ? 1 : 0));
      }
    // Computed over a span only: the same bits there, none elsewhere.
    const std::vector<std::uint8_t> part = frontBits(tooth, camera, size, size, {100, 1000});
    for (std::size_t i = 0; i < part.size(); ++i) CHECK(int(part[i]) == (i >= 100 && i < 1000 ? int(front[i]) : 0));
    const Image whole = caster.render(camera, size, size, withStep(UniformStep{0.5})).image;
    for (int n : {1, 2, 3, 4, 5, 8}) {
      INFO(n << " ranks");
      const std::vector<CellRegion> boxes = splitCells(domainCells(tooth), n);
      std::vector<Image> parts;
      for (const CellRegion& b : boxes) {
        RenderOptions o = withStep(UniformStep{0.5});
        o.sortLast.cells = b;
        parts.push_back(caster.render(camera, size, size, o).image);
      }
      const Image direct = compositeSortLast(parts, boxes, tooth, camera);
      const Image swapped =
          compositeSwapped(parts, SwapSchedule(domainCells(tooth), n, std::size_t(size) * size), front.data());
      float worst = 0.0f, worstWhole = 0.0f;
      for (int y = 0; y < size; ++y)
        for (int x = 0; x < size; ++x)
          for (int c = 0; c < 4; ++c) {
            worst = std::max(worst, std::abs(swapped.at(x, y)[c] - direct.at(x, y)[c]));
            worstWhole = std::max(worstWhole, std::abs(swapped.at(x, y)[c] - whole.at(x, y)[c]));
          }
      INFO("largest difference from the per-pixel composite " << worst << ", from the whole render " << worstWhole);
      if (n <= 2) CHECK(test::sameImage(swapped, direct));  // one over, the same operands
      CHECK(worst <= 2e-6f);
      CHECK(worstWhole <= 4e-6f);
    }
  }
  // A wrong order shows: swapping the front bits' meaning breaks the composite.
  const Camera camera = Camera::orbit(tooth, 60.0, 20.0, 1.0);
  std::vector<std::uint8_t> wrong = frontBits(tooth, camera, size, size);
  for (std::uint8_t& b : wrong) b = std::uint8_t(b ^ 7u);
  std::vector<Image> parts;
  for (const CellRegion& b : splitCells(domainCells(tooth), 4)) {
    RenderOptions o = withStep(UniformStep{0.5});
    o.sortLast.cells = b;
    parts.push_back(caster.render(camera, size, size, o).image);
  }
  const Image whole = caster.render(camera, size, size, withStep(UniformStep{0.5})).image;
  CHECK(paperSnr(whole, compositeSwapped(parts, SwapSchedule(domainCells(tooth), 4, std::size_t(size) * size),
                                         wrong.data())) < 40.0);
}

TEST_CASE("a mapped volume's sort-last boxes read their slab of cells: the same composite", "[sort_last]") {
  // A CT-like raw file read through a memory map; z slabs (splitCells with z preferred) as an
  // MPI run over a raw file cuts it.
  const std::filesystem::path dir = test::freshFolder("sort_last", "mapped");
  const glm::ivec3 dims(40, 36, 90);
  const std::filesystem::path raw = dir / "ct_40x36x90_uint8.raw";
  test::writeSyntheticCtRaw(raw, dims);
  LoadOptions lo;
  lo.map = MapMode::Always;
  const Volume volume = loadVolume(raw, lo);
  REQUIRE(volume.mapped());
  const RayCaster caster(volume, TransferFunction::load(resolveTransferFunction("tooth")));
  const glm::ivec3 cells = domainCells(volume);
  // The slab's ranges are the whole volume's, cell for cell, and (0, 0) outside it.
  const auto whole = caster.analysis().macroCells();
  for (const auto& [zLo, zHi] : {std::pair(0, 4), std::pair(3, 7), std::pair(5, cells.z), std::pair(0, cells.z)}) {
    const auto slab = caster.analysis().macroCellsOfSlab(zLo, zHi);
    REQUIRE(slab->ranges().size() == whole->ranges().size());
    const std::size_t sheet = std::size_t(cells.x) * std::size_t(cells.y);
    for (std::size_t i = 0; i < slab->ranges().size(); ++i) {
      const int z = int(i / sheet);
      if (z >= zLo && z < zHi)
        CHECK(slab->ranges()[i] == whole->ranges()[i]);
      else
        CHECK(slab->ranges()[i] == glm::vec2(0.0f));
    }
  }
  CHECK_THROWS_AS(caster.analysis().macroCellsOfSlab(3, 2), std::invalid_argument);
  const Camera camera = Camera::orbit(volume, 60.0, 25.0, 1.0);
  const int size = 48;
  for (const StepPolicy step : {StepPolicy{UniformStep{0.5}}, StepPolicy{PreintegratedStep{}}}) {
    const Image single = caster.render(camera, size, size, withStep(step)).image;
    for (int n : {2, 3, 5}) {
      INFO(stepPolicyName(step) << ", " << n << " slabs");
      const std::vector<CellRegion> boxes = splitCells(cells, n, 2);
      std::vector<Image> parts;
      for (const CellRegion& b : boxes) {
        CHECK((b.lo.x == 0 && b.lo.y == 0 && b.hi.x == cells.x && b.hi.y == cells.y));  // slabs
        RenderOptions o = withStep(step);
        o.sortLast.cells = b;
        parts.push_back(caster.render(camera, size, size, o).image);
      }
      const Image composite = compositeSwapped(parts, SwapSchedule(cells, n, std::size_t(size) * size, 2),
                                               frontBits(volume, camera, size, size).data());
      float worst = 0.0f;
      for (int y = 0; y < size; ++y)
        for (int x = 0; x < size; ++x)
          for (int c = 0; c < 4; ++c) worst = std::max(worst, std::abs(composite.at(x, y)[c] - single.at(x, y)[c]));
      CHECK(worst <= 4e-6f);
    }
  }
}
