#include <nyqvol/data/max_filter.h>

#include <openvdb/tools/Morphology.h>

#include <catch2/catch.hpp>

#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <iostream>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

using namespace nyqvol;
using openvdb::Coord;
using openvdb::CoordBBox;

namespace {

// The fast and the reference gradient evaluate the same double expression and round once to
// float; only a compiler's choice to contract a multiply-add could move the last bit.
constexpr double kSameFormulaEpsilon = 1e-6;
// |g| of a float-stored linear ramp with values up to ~60: differences of floats carry their
// rounding (float eps 6e-8 * 60 per value, halved by the central difference), with headroom.
constexpr double kRampMargin = 2e-5;

// Random values in [-1, 1] over the box, a fraction of them exactly the background so that the
// grid has inactive voxels; written through an accessor so nothing is shared with the code under test.
openvdb::FloatGrid::Ptr randomGrid(const CoordBBox& box, std::uint32_t seed, float background = 0.0f,
                                   double backgroundFraction = 0.3) {
  initializeOpenVdb();
  auto grid = openvdb::FloatGrid::create(background);
  auto acc = grid->getAccessor();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> value(-1.0f, 1.0f);
  std::bernoulli_distribution isBackground(backgroundFraction);
  for (auto it = box.begin(); it; ++it) {
    const float v = value(rng);
    if (!isBackground(rng)) acc.setValue(*it, v);
  }
  return grid;
}

// The first voxel where two grids differ over a box (values, active or not), or nothing.
std::optional<Coord> firstDifference(const openvdb::FloatGrid& a, const openvdb::FloatGrid& b, const CoordBBox& box) {
  const auto accA = a.getConstAccessor();
  const auto accB = b.getConstAccessor();
  for (auto it = box.begin(); it; ++it)
    if (!(accA.getValue(*it) == accB.getValue(*it))) return *it;
  return std::nullopt;
}

std::string describe(const std::optional<Coord>& c, const openvdb::FloatGrid& a, const openvdb::FloatGrid& b) {
  if (!c) return "no difference";
  std::ostringstream s;
  s << "voxel " << *c << ": " << a.getConstAccessor().getValue(*c) << " vs " << b.getConstAccessor().getValue(*c);
  return s.str();
}

CoordBBox domainOf(const Volume& v) {
  const glm::ivec3 lo = v.indexMin(), hi = v.indexMin() + v.dims() - 1;
  return CoordBBox(Coord(lo.x, lo.y, lo.z), Coord(hi.x, hi.y, hi.z));
}

// |grad f| at a voxel by the rule of the header, read through an accessor voxel by voxel.
double referenceGradientMagnitude(const openvdb::FloatGrid::ConstAccessor& acc, const CoordBBox& domain,
                                  const Coord& c) {
  double g2 = 0.0;
  for (int a = 0; a < 3; ++a) {
    Coord lo = c, hi = c;
    if (c[a] > domain.min()[a]) lo[a] -= 1;
    if (c[a] < domain.max()[a]) hi[a] += 1;
    const int h = hi[a] - lo[a];
    if (h == 0) continue;
    const double d = (double(acc.getValue(hi)) - double(acc.getValue(lo))) / h;
    g2 += d * d;
  }
  return std::sqrt(g2);
}

void requireGradientMatchesReference(const Volume& volume) {
  const openvdb::FloatGrid::Ptr g = gradientMagnitudeGrid(volume);
  const openvdb::FloatGrid& f = *volume.data().grid;
  const CoordBBox domain = domainOf(volume);
  const auto acc = g->getConstAccessor();
  const auto accF = f.getConstAccessor();
  for (auto it = domain.begin(); it; ++it) {
    // Rounded to float as the result is stored: a difference of tiny values can underflow.
    const double expected = float(referenceGradientMagnitude(accF, domain, *it));
    const double got = acc.getValue(*it);
    INFO("voxel " << *it);
    REQUIRE(got == Approx(expected).epsilon(kSameFormulaEpsilon).margin(0.0));
    // Zero and only zero is inactive: the result's topology says where |grad f| > 0.
    REQUIRE(acc.isValueOn(*it) == (got != 0.0));
  }
  CHECK(g->background() == 0.0f);
  CHECK(g->transform() == f.transform());
}

// A cloud-like grid: a few small blobs in leaves far apart, an active tile, and background 0
// elsewhere; the domain reaches well beyond them.
struct SparseFixture {
  openvdb::FloatGrid::Ptr grid;
  CoordBBox domain;
};

SparseFixture sparseFixture(bool withTileAndInactiveValue) {
  initializeOpenVdb();
  auto grid = openvdb::FloatGrid::create(0.0f);
  auto acc = grid->getAccessor();
  const Coord centres[] = {Coord(3, 4, 5), Coord(70, 10, 40), Coord(20, 55, 75), Coord(-30, -20, 10)};
  for (const Coord& c : centres)
    for (int z = -2; z <= 2; ++z)
      for (int y = -2; y <= 2; ++y)
        for (int x = -2; x <= 2; ++x) {
          const double r2 = x * x + y * y + z * z;
          if (r2 <= 4.0) acc.setValue(c.offsetBy(x, y, z), float(std::exp(-r2 / 2.0)));
        }
  if (withTileAndInactiveValue) {
    // An aligned 16^3 fill becomes 8^3 tiles, not leaves.
    grid->fill(CoordBBox(Coord(32, 32, 0), Coord(47, 47, 15)), 0.5f, true);
    // Inactive voxels still hold a value, and the filters must use it.
    acc.setValueOff(Coord(60, 60, 60), 2.0f);
  }
  grid->setTransform(openvdb::math::Transform::createLinearTransform(0.5));
  return {grid, CoordBBox(Coord(-40, -30, -5), Coord(85, 70, 90))};
}

}  // namespace

TEST_CASE("window extent centres odd windows and reaches further down for even ones", "[max_filter]") {
  struct Case {
    int w, before, after;
  };
  for (const Case c :
       {Case{1, 0, 0}, Case{2, 1, 0}, Case{3, 1, 1}, Case{4, 2, 1}, Case{5, 2, 2}, Case{8, 4, 3}, Case{17, 8, 8}}) {
    INFO("W = " << c.w);
    const WindowExtent e = windowExtent(c.w);
    CHECK(e.before == c.before);
    CHECK(e.after == c.after);
    CHECK(e.before + e.after + 1 == c.w);
  }
}

TEST_CASE("window sizes below one voxel are rejected", "[max_filter]") {
  const auto grid = randomGrid(CoordBBox(Coord(0), Coord(3)), 1);
  const CoordBBox domain(Coord(0), Coord(3));
  for (const int w : {0, -1, -8}) {
    INFO("W = " << w);
    REQUIRE_THROWS_AS(windowExtent(w), std::invalid_argument);
    REQUIRE_THROWS_AS(maxFilter(*grid, domain, w), std::invalid_argument);
    REQUIRE_THROWS_AS(maxFilterBruteForce(*grid, domain, w), std::invalid_argument);
  }
}

TEST_CASE("an empty domain box is rejected", "[max_filter]") {
  const auto grid = randomGrid(CoordBBox(Coord(0), Coord(3)), 2);
  const CoordBBox empty;  // default-constructed: min > max
  REQUIRE_THROWS_AS(maxFilter(*grid, empty, 3), std::invalid_argument);
  REQUIRE_THROWS_AS(maxFilterBruteForce(*grid, empty, 3), std::invalid_argument);
  REQUIRE_THROWS_AS(maxFilter(*grid, CoordBBox(Coord(2, 0, 0), Coord(1, 3, 3)), 3), std::invalid_argument);
}

TEST_CASE("running max matches a naive loop for every window up to the line length plus three", "[max_filter]") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> value(-10.0f, 10.0f);
  std::vector<float> scratch;
  for (const int n : {1, 2, 3, 5, 8, 13, 32, 47}) {
    std::vector<float> in(static_cast<std::size_t>(n));
    for (float& v : in) v = value(rng);
    std::vector<float> out(in.size()), expected(in.size());
    // Every (before, after) pair, which includes windowExtent(W) for every W up to n + 3.
    for (int before = 0; before <= n + 2; ++before)
      for (int after = 0; after <= n + 2; ++after) {
        for (int i = 0; i < n; ++i) {
          float m = in[std::size_t(std::max(0, i - before))];
          for (int j = std::max(0, i - before); j <= std::min(n - 1, i + after); ++j)
            m = std::max(m, in[std::size_t(j)]);
          expected[std::size_t(i)] = m;
        }
        runningMax(in.data(), out.data(), n, WindowExtent{before, after}, scratch);
        INFO("n = " << n << ", before = " << before << ", after = " << after);
        REQUIRE(out == expected);
        // In place: the block maxima are complete before the first output is written.
        std::vector<float> inPlace = in;
        runningMax(inPlace.data(), inPlace.data(), n, WindowExtent{before, after}, scratch);
        REQUIRE(inPlace == expected);
      }
  }
}

TEST_CASE("running max handles windows far larger than the line", "[max_filter]") {
  const std::vector<float> in = {3.0f, -1.0f, 7.0f, 2.0f};
  std::vector<float> out(in.size());
  std::vector<float> scratch;
  runningMax(in.data(), out.data(), int(in.size()), windowExtent(1 << 30), scratch);
  CHECK(out == std::vector<float>(in.size(), 7.0f));
  runningMax(in.data(), out.data(), int(in.size()), WindowExtent{0, 1 << 30}, scratch);
  CHECK(out == std::vector<float>{7.0f, 7.0f, 7.0f, 2.0f});
  runningMax(in.data(), out.data(), int(in.size()), WindowExtent{1 << 30, 0}, scratch);
  CHECK(out == std::vector<float>{3.0f, 3.0f, 7.0f, 7.0f});
}

TEST_CASE("max filter matches brute force exactly on random grids, serial and parallel", "[max_filter]") {
  struct Case {
    CoordBBox domain;
    float background;
  };
  const Case cases[] = {
      {CoordBBox(Coord(0), Coord(0)), 0.0f},                      // 1x1x1
      {CoordBBox(Coord(0, 0, 0), Coord(0, 8, 8)), 0.0f},          // 1x9x9
      {CoordBBox(Coord(0, 0, 0), Coord(11, 0, 6)), 0.0f},         // 12x1x7
      {CoordBBox(Coord(0, 0, 0), Coord(6, 4, 2)), 0.0f},          // 7x5x3
      {CoordBBox(Coord(0), Coord(15)), 0.0f},                     // 16^3, leaf aligned
      {CoordBBox(Coord(-5, 3, 100), Coord(13, 13, 122)), 0.25f},  // 19x11x23, offset, background inside the range
      {CoordBBox(Coord(-70, 0, 0), Coord(69, 2, 2)), 0.0f},       // 140 x lines: several lanes, several blocks
  };
  std::uint32_t seed = 100;
  for (const Case& c : cases) {
    const auto grid = randomGrid(c.domain, seed++, c.background);
    const int largest = std::max({c.domain.dim()[0], c.domain.dim()[1], c.domain.dim()[2]});
    for (const int w : {1, 2, 3, 4, 5, 8, 17, largest + 5}) {
      INFO("domain " << c.domain << ", W = " << w);
      const auto brute = maxFilterBruteForce(*grid, c.domain, w);
      const auto parallel = maxFilter(*grid, c.domain, w);
      openvdb::FloatGrid::Ptr serial;
      {
        const tbb::global_control oneThread(tbb::global_control::max_allowed_parallelism, 1);
        serial = maxFilter(*grid, c.domain, w);
      }
      const auto vsBrute = firstDifference(*parallel, *brute, c.domain);
      INFO("fast vs brute force: " << describe(vsBrute, *parallel, *brute));
      REQUIRE_FALSE(vsBrute);
      const auto vsSerial = firstDifference(*parallel, *serial, c.domain);
      INFO("parallel vs serial: " << describe(vsSerial, *parallel, *serial));
      REQUIRE_FALSE(vsSerial);
      CHECK(parallel->background() == c.background);
      CHECK(parallel->transform() == grid->transform());
    }
  }
}

TEST_CASE("a window larger than the domain gives the domain maximum everywhere", "[max_filter]") {
  const CoordBBox domain(Coord(0), Coord(9, 6, 4));
  const auto grid = randomGrid(domain, 7);
  float domainMax = -1e30f;
  for (auto it = domain.begin(); it; ++it) domainMax = std::max(domainMax, grid->tree().getValue(*it));
  const auto filtered = maxFilter(*grid, domain, 1000);
  for (auto it = domain.begin(); it; ++it) REQUIRE(filtered->tree().getValue(*it) == domainMax);
}

TEST_CASE("max filter is exact on a sparse grid, inactive voxels and tiles included", "[max_filter]") {
  const SparseFixture s = sparseFixture(true);
  for (const int w : {1, 2, 3, 6}) {
    INFO("W = " << w);
    const auto brute = maxFilterBruteForce(*s.grid, s.domain, w);
    const auto fast = maxFilter(*s.grid, s.domain, w);
    const auto diff = firstDifference(*fast, *brute, s.domain);
    INFO(describe(diff, *fast, *brute));
    REQUIRE_FALSE(diff);
    // The inactive voxel's 2.0 spreads over its window.
    CHECK(fast->tree().getValue(Coord(60 + windowExtent(w).before, 60, 60)) == 2.0f);
  }
}

TEST_CASE("gradient magnitude of a linear ramp is its slope everywhere, border included", "[max_filter]") {
  const glm::vec3 g(0.5f, -1.25f, 2.0f);
  const Volume ramp = makeRamp({9, 7, 11}, g, 3.0f);
  const auto grad = gradientMagnitudeGrid(ramp);
  const double expected = glm::length(glm::dvec3(g));
  const CoordBBox domain = domainOf(ramp);
  for (auto it = domain.begin(); it; ++it) {
    INFO("voxel " << *it);
    REQUIRE(grad->tree().getValue(*it) == Approx(expected).margin(kRampMargin));
  }
  // Only the domain box is populated.
  CHECK(grad->tree().getValue(Coord(9, 0, 0)) == 0.0f);
  CHECK(grad->tree().getValue(Coord(-1, 3, 3)) == 0.0f);
  CHECK(grad->evalActiveVoxelBoundingBox() == domain);
}

TEST_CASE("gradient magnitude along an axis of one voxel is zero", "[max_filter]") {
  const Volume slab = makeRamp({1, 6, 5}, {4.0f, 1.0f, 0.0f}, 0.0f);  // x slope invisible: one voxel
  const auto grad = gradientMagnitudeGrid(slab);
  for (auto it = domainOf(slab).begin(); it; ++it)
    REQUIRE(grad->tree().getValue(*it) == Approx(1.0).margin(kRampMargin));
  const Volume single = makeConstant({1, 1, 1}, 3.0f);
  CHECK(gradientMagnitudeGrid(single)->activeVoxelCount() == 0);
}

TEST_CASE("gradient magnitude matches central differences on random dense volumes", "[max_filter]") {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> value(0.0f, 100.0f);
  for (const glm::ivec3 dims :
       {glm::ivec3(17, 9, 12), glm::ivec3(2, 3, 1), glm::ivec3(1, 1, 20), glm::ivec3(8, 8, 8)}) {
    INFO("dims " << dims.x << "x" << dims.y << "x" << dims.z);
    std::vector<float> values(std::size_t(dims.x) * dims.y * dims.z);
    for (float& v : values) v = value(rng);
    requireGradientMatchesReference(makeDenseVolume(dims, values, "random"));
  }
}

TEST_CASE("gradient magnitude matches central differences on Gaussian blobs", "[max_filter]") {
  const Volume blobs = makeGaussianBlobs(
      {40, 33, 28}, {GaussianBlob{{10.0, 12.0, 9.0}, 2.0, 1.0}, GaussianBlob{{30.0, 20.0, 20.0}, 1.5, 0.7}});
  requireGradientMatchesReference(blobs);
}

TEST_CASE("gradient magnitude matches central differences on a sparse grid with tiles", "[max_filter]") {
  const SparseFixture s = sparseFixture(true);
  requireGradientMatchesReference(volumeFromGrid(s.grid, "sparse", s.domain));
}

TEST_CASE("gradient magnitude touches only active voxels and their face neighbours", "[max_filter]") {
  const SparseFixture s = sparseFixture(false);
  const Volume volume = volumeFromGrid(s.grid, "sparse", s.domain);
  const auto grad = gradientMagnitudeGrid(volume);

  auto dilated = s.grid->deepCopy();
  openvdb::tools::dilateActiveValues(dilated->tree(), 1, openvdb::tools::NN_FACE);
  CHECK(grad->activeVoxelCount() <= dilated->activeVoxelCount());
  for (auto it = grad->cbeginValueOn(); it; ++it) {
    INFO("voxel " << it.getCoord());
    REQUIRE(dilated->tree().isValueOn(it.getCoord()));
  }
  // Bounded storage too: each input leaf can spill into at most its six face neighbours.
  CHECK(grad->tree().leafCount() <= 7 * s.grid->tree().leafCount());
}

TEST_CASE("gradient magnitude of a few leaves in a huge domain costs only those leaves", "[max_filter]") {
  initializeOpenVdb();
  auto grid = openvdb::FloatGrid::create(0.0f);
  grid->tree().setValue(Coord(5, 5, 5), 1.0f);
  grid->tree().setValue(Coord(3000, 100, 2000), 2.0f);
  // 4096^3 = 69 G voxels: densifying it would not fit in memory, so finishing proves sparsity.
  const CoordBBox domain(Coord(0), Coord(4095));
  const Volume volume = volumeFromGrid(grid, "two voxels", domain);
  const auto grad = gradientMagnitudeGrid(volume);
  // Each spike gives |g| = 1/2 * value at its six face neighbours (central differences).
  CHECK(grad->activeVoxelCount() == 12);
  CHECK(grad->tree().getValue(Coord(6, 5, 5)) == Approx(0.5).margin(1e-7));
  CHECK(grad->tree().getValue(Coord(3000, 99, 2000)) == Approx(1.0).margin(1e-7));
  CHECK(grad->tree().getValue(Coord(5, 5, 5)) == 0.0f);
}

TEST_CASE("gradient magnitude does not depend on the thread count", "[max_filter]") {
  const Volume ml = makeMarschnerLobb(41);
  const auto parallel = gradientMagnitudeGrid(ml);
  openvdb::FloatGrid::Ptr serial;
  {
    const tbb::global_control oneThread(tbb::global_control::max_allowed_parallelism, 1);
    serial = gradientMagnitudeGrid(ml);
  }
  const auto diff = firstDifference(*parallel, *serial, domainOf(ml));
  INFO(describe(diff, *parallel, *serial));
  REQUIRE_FALSE(diff);
  CHECK(parallel->activeVoxelCount() == serial->activeVoxelCount());
}

TEST_CASE("timing: max filter per voxel against brute force", "[max_filter][timing]") {
  using Clock = std::chrono::steady_clock;
  constexpr int kW = 8;
  constexpr int kRepeats = 3;  // best of three: the machine is shared, the first run pays page faults
  auto bestMs = [](auto&& work) {
    double best = 1e300;
    for (int r = 0; r < kRepeats; ++r) {
      const auto t0 = Clock::now();
      work();
      best = std::min(best, std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    }
    return best;
  };

  const Volume ml = makeMarschnerLobb(128);
  const CoordBBox domain = domainOf(ml);
  openvdb::FloatGrid::Ptr grad, fast, brute;
  const double gradMs = bestMs([&] { grad = gradientMagnitudeGrid(ml); });
  const double fastMs = bestMs([&] { fast = maxFilter(*grad, domain, kW); });
  const CoordBBox small(Coord(0), Coord(31));
  const double bruteMs = bestMs([&] { brute = maxFilterBruteForce(*grad, small, kW); });
  const double voxels = double(domain.volume()), smallVoxels = double(small.volume());

  std::cout << "max_filter timing, best of " << kRepeats << " ("
            << tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism) << " threads):\n"
            << "  gradientMagnitudeGrid, ML 128^3:             " << gradMs << " ms, " << gradMs / voxels * 1e6
            << " ns/voxel\n"
            << "  maxFilter W=8 of |grad f|, ML 128^3:         " << fastMs << " ms, " << fastMs / voxels * 1e6
            << " ns/voxel\n"
            << "  maxFilterBruteForce W=8 of |grad f|, 32^3:   " << bruteMs << " ms, " << bruteMs / smallVoxels * 1e6
            << " ns/voxel\n";
  // The small box is a corner of the large one, but its windows are clipped at 31, so only voxels
  // whose window stays inside it agree.
  CHECK(fast->tree().getValue(Coord(5, 6, 7)) == brute->tree().getValue(Coord(5, 6, 7)));
}
