#include <nyqvol/data/sampler.h>

#include <openvdb/tools/Dense.h>

#include <catch2/catch.hpp>

#include <algorithm>
#include <random>
#include <utility>
#include <vector>

using namespace nyqvol;

namespace {
// Trilinear interpolation of a linear field is exact; what is left is float rounding of values
// of magnitude ~100 (float eps 6e-8 * 100, with headroom).
constexpr double kLinearFieldMargin = 2e-5;
}  // namespace

TEST_CASE("trilinear sampling reproduces a linear field exactly", "[sampler]") {
  const glm::vec3 g(0.5f, -1.25f, 2.0f);
  const Volume ramp = makeRamp({9, 7, 11}, g, 3.0f);
  const VdbSampler sampler(ramp);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ux(0.0, 8.0), uy(0.0, 6.0), uz(0.0, 10.0);
  for (int i = 0; i < 1000; ++i) {
    const glm::dvec3 p(ux(rng), uy(rng), uz(rng));
    const double expected = 3.0 + g.x * p.x + g.y * p.y + g.z * p.z;
    REQUIRE(sampler.value(p) == Approx(expected).margin(kLinearFieldMargin));
  }
}

TEST_CASE("central-difference gradient of a linear field is its slope, also at the border", "[sampler]") {
  const glm::vec3 g(0.5f, -1.25f, 2.0f);
  const Volume ramp = makeRamp({9, 7, 11}, g, 3.0f);
  const VdbSampler sampler(ramp);
  for (const glm::dvec3 p :
       {glm::dvec3(4.0, 3.0, 5.0), glm::dvec3(0.0, 0.0, 0.0), glm::dvec3(8.0, 6.0, 10.0), glm::dvec3(0.3, 5.9, 9.5)}) {
    const glm::dvec3 grad = sampler.gradient(p);
    CHECK(grad.x == Approx(g.x).margin(kLinearFieldMargin));
    CHECK(grad.y == Approx(g.y).margin(kLinearFieldMargin));
    CHECK(grad.z == Approx(g.z).margin(kLinearFieldMargin));
  }
}

TEST_CASE("Marschner-Lobb samples match the analytic function at voxel centres", "[sampler]") {
  constexpr int kN = 41;
  constexpr double kFloatStorage = 1e-6;  // values in [0,1] stored as float
  const Volume ml = makeMarschnerLobb(kN);
  const VdbSampler sampler(ml);
  for (int k = 0; k < kN; k += 5)
    for (int j = 0; j < kN; j += 3)
      for (int i = 0; i < kN; i += 2) {
        const glm::dvec3 x = -1.0 + 2.0 * glm::dvec3(i, j, k) / double(kN - 1);
        REQUIRE(sampler.value(glm::dvec3(i, j, k)) == Approx(marschnerLobb(x)).margin(kFloatStorage));
      }
}

TEST_CASE("samples outside the active voxels read as the background", "[sampler]") {
  std::vector<float> values(4 * 4 * 4, 0.0f);
  values[1 + 4 * (1 + 4 * 1)] = 8.0f;  // one active voxel at (1,1,1)
  const Volume v = makeDenseVolume({4, 4, 4}, values, "spike");
  const VdbSampler sampler(v);
  CHECK(sampler.value({1.0, 1.0, 1.0}) == Approx(8.0).margin(1e-6));
  CHECK(sampler.value({1.5, 1.0, 1.0}) == Approx(4.0).margin(1e-6));
  CHECK(sampler.value({3.0, 3.0, 3.0}) == Approx(0.0).margin(1e-6));
}

TEST_CASE("the dense sampler equals the OpenVDB sampler at random positions", "[sampler]") {
  // Float rounding of two trilinear evaluations in different orders, values up to ~1.
  constexpr double kRounding = 1e-6;
  for (const Volume& v : {makeMarschnerLobb(23), makeGaussianBlobs({17, 9, 30}, {{{8, 4, 12}, 3.0, 1.0}})}) {
    const DenseGrid dense = denseCopy(v);
    const DenseSampler fast(dense);
    const VdbSampler reference(v);
    std::mt19937 rng(3);
    const glm::dvec3 hi = glm::dvec3(v.dims() - 1);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int i = 0; i < 5000; ++i) {
      const glm::dvec3 p(u(rng) * hi.x, u(rng) * hi.y, u(rng) * hi.z);
      REQUIRE(fast.value(p) == Approx(reference.value(p)).margin(kRounding));
      const glm::dvec3 gf = fast.gradient(p), gr = reference.gradient(p);
      for (int a = 0; a < 3; ++a) REQUIRE(gf[a] == Approx(gr[a]).margin(10 * kRounding));
    }
    // the corners of the domain
    CHECK(fast.value(hi) == Approx(reference.value(hi)).margin(kRounding));
    CHECK(fast.value(glm::dvec3(0.0)) == Approx(reference.value(glm::dvec3(0.0))).margin(kRounding));
  }
}

TEST_CASE("denseCopy equals OpenVDB's copyToDense: leaves, tiles, inactive voxels, background, any box", "[sampler]") {
  openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(-0.5f);
  auto& tree = grid->tree();
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> coord(-40, 40);
  std::uniform_real_distribution<float> value(-3.0f, 3.0f);
  for (int n = 0; n < 3000; ++n) tree.setValue(openvdb::Coord(coord(rng), coord(rng), coord(rng)), value(rng));
  for (int n = 0; n < 300; ++n) tree.setValueOff(openvdb::Coord(coord(rng), coord(rng), coord(rng)), value(rng));
  tree.addTile(1, openvdb::Coord(16, -24, 8), 2.5f, true);     // a leaf-sized active tile
  tree.addTile(1, openvdb::Coord(-32, 0, -16), 1.25f, false);  // and an inactive one
  for (const auto& [lo, dims] :
       {std::pair{glm::ivec3(-41, -37, -45), glm::ivec3(83, 90, 87)},
        std::pair{glm::ivec3(3, -5, 7), glm::ivec3(1, 13, 2)}, std::pair{glm::ivec3(-7, 9, -9), glm::ivec3(17, 1, 31)},
        std::pair{glm::ivec3(100, 100, 100), glm::ivec3(5, 6, 7)}}) {
    INFO("box from " << lo.x << "," << lo.y << "," << lo.z << ", dims " << dims.x << "x" << dims.y << "x" << dims.z);
    const DenseGrid fast = denseCopy(*grid, lo, dims);
    std::vector<float> expected(std::size_t(dims.x) * dims.y * dims.z);
    openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(
        openvdb::CoordBBox(openvdb::Coord(lo.x, lo.y, lo.z),
                           openvdb::Coord(lo.x + dims.x - 1, lo.y + dims.y - 1, lo.z + dims.z - 1)),
        expected.data());
    openvdb::tools::copyToDense(*grid, dense);
    REQUIRE(fast.values.size() == expected.size());
    CHECK(std::equal(fast.values.begin(), fast.values.end(), expected.begin()));
    CHECK(fast.lo == lo);
    CHECK(fast.dims == dims);
  }
}
