// The chunked copy (issue 14's bricked storage for domains past the dense limit): the copy's
// per-cell structures and samples against the whole-domain dense copy's, bit for bit, the fast
// marches over both ray by ray, and a sparse .vdb whose box exceeds the dense limit rendered on
// the fast path against the reference integrator on the OpenVDB tree.
#include "render/derived/chunked_grid.h"
#include "render/derived/analysis_internals.h"
#include "render/integrate/fast/fast_march.h"
#include "render/plan/plan.h"

#include "support/images.h"
#include "support/sample_compare.h"

#include <nyqvol/data/sampler.h>
#include <nyqvol/data/vdb_grid.h>
#include <nyqvol/evaluation/metrics.h>
#include <nyqvol/render/empty_space.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/render/shading.h>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <random>

using namespace nyqvol;

namespace {

using test::sameBits;

struct Blob {
  glm::ivec3 c;
  int r;
};

/// A sparse grid: smooth noisy balls (integer values in [1, 250] when `integral`, else with
/// fractions), plus thin shells, over a domain box whose corner is not a multiple of 8.
openvdb::FloatGrid::Ptr blobGrid(const std::vector<Blob>& blobs, bool integral, float background, unsigned seed) {
  auto grid = openvdb::FloatGrid::create(background);
  auto acc = grid->getAccessor();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> noise(-6.0f, 6.0f);
  for (const Blob& b : blobs)
    for (int z = -b.r; z <= b.r; ++z)
      for (int y = -b.r; y <= b.r; ++y)
        for (int x = -b.r; x <= b.r; ++x) {
          const float d = std::sqrt(float(x * x + y * y + z * z)) / float(b.r);
          if (d > 1.0f) continue;
          float v = 200.0f * (1.0f - d * d) + noise(rng) + 20.0f;
          if (std::abs(d - 0.6f) < 0.05f) v = 250.0f;  // a thin high-contrast shell
          v = std::clamp(v, 1.0f, 250.0f);
          if (integral)
            v = std::round(v);
          else
            v = v / 256.0f;
          acc.setValue(openvdb::Coord(b.c.x + x, b.c.y + y, b.c.z + z), v);
        }
  return grid;
}

}  // namespace

TEST_CASE("the chunked copy's cells and samples are the dense copy's, bit for bit", "[chunked]") {
  const std::vector<Blob> blobs{{{10, 12, 9}, 9}, {{70, 40, 20}, 14}, {{30, 85, 60}, 6}, {{95, 95, 70}, 11}};
  const glm::ivec3 lo(-13, -3, 5), dims(131, 117, 83);
  for (const bool integral : {true, false})
    for (const float background : {0.0f, integral ? 3.0f : 0.25f}) {
      const auto grid = blobGrid(blobs, integral, background, 5);
      const VoxelStorage storage = nativeStorage(*grid);
      CHECK(storage == (integral ? VoxelStorage::UInt8 : VoxelStorage::Float32));
      const DenseGrid dense = denseCopy(*grid, lo, dims, storage);
      // A chunk limit far below the domain's bytes: the split must cut several times.
      for (const std::uint64_t limit : {std::uint64_t(1) << 30, std::uint64_t(200000)}) {
        const ChunkedGrid chunked = chunkedCopy(*grid, lo, dims, storage, limit);
        INFO("integral " << integral << ", background " << background << ", limit " << limit << ": "
                         << chunked.chunks.size() << " chunks, " << chunked.touchedCells << " touched cells");
        REQUIRE(chunked.cells == MacroCells::cellsFor(dims));
        CHECK(chunked.chunks.size() >= (limit < 1000000 ? 4u : 1u));
        std::size_t chunkBytes = 0;
        for (const DenseGrid& c : chunked.chunks) {
          const std::size_t bytes =
              std::size_t(c.dims.x) * std::size_t(c.dims.y) * std::size_t(c.dims.z) * voxelBytes(storage);
          CHECK(bytes <= limit);
          chunkBytes += bytes;
        }
        // Sparse: the chunks hold well under the box, and the pool holds the chunks.
        CHECK(chunkBytes < dense.memoryBytes());
        CHECK(chunked.pool.memoryBytes() >= chunkBytes);
        CHECK(chunked.pool.memoryBytes() <= chunkBytes + (chunked.chunks.size() + 1) * 16 * voxelBytes(storage));

        const MacroCells want(dense);
        const MacroCells got = chunkedMacroCells(chunked);
        REQUIRE(got.ranges().size() == want.ranges().size());
        const std::vector<glm::vec2> wantGradient = gradientCellRanges(dense);
        const std::vector<glm::vec2> gotGradient = chunkedGradientRanges(chunked);
        std::size_t mismatches = 0, owned = 0;
        for (std::size_t i = 0; i < want.ranges().size(); ++i) {
          mismatches +=
              !sameBits(got.ranges()[i].x, want.ranges()[i].x) || !sameBits(got.ranges()[i].y, want.ranges()[i].y);
          mismatches +=
              !sameBits(gotGradient[i].y, wantGradient[i].y) || !sameBits(gotGradient[i].x, wantGradient[i].x);
          owned += chunked.owner[i] != 0;
          // A cell without a chunk holds nothing but the background.
          if (chunked.owner[i] == 0) {
            CHECK(want.ranges()[i] == glm::vec2(background));
            CHECK(wantGradient[i].y == 0.0f);
          }
        }
        CHECK(mismatches == 0);
        CHECK(owned >= chunked.touchedCells);
        CHECK(owned < want.ranges().size());  // sparse: some cells have no chunk

        // Samples: everywhere in and around the box, in double and in float.
        withFastVolume(dense, [&](const auto& fast) {
          using T = std::remove_const_t<std::remove_pointer_t<decltype(fast.values())>>;
          CHECK(test::differingSamples(ChunkedVolume<T>(chunked), fast, lo, dims, 200000, 11) == 0);
        });
      }
    }
}

TEST_CASE("scattered voxels cost the chunked copy a bounded multiple of their cells", "[chunked]") {
  // 300 single voxels at random in a 400^3 box: the split goes on until each chunk is half
  // occupied or two cells long, so no chunk spans much empty space between far-apart voxels.
  auto grid = openvdb::FloatGrid::create(0.0f);
  std::mt19937 rng(21);
  std::uniform_int_distribution<int> at(0, 399);
  for (int n = 0; n < 300; ++n) grid->tree().setValue(openvdb::Coord(at(rng), at(rng), at(rng)), 7.0f);
  const glm::ivec3 dims(400);
  const ChunkedGrid chunked = chunkedCopy(*grid, glm::ivec3(0), dims, VoxelStorage::UInt8, std::uint64_t(1) << 30);
  const std::size_t cellVoxels = 9 * 9 * 9;  // a cell's voxels with its far faces
  INFO(chunked.chunks.size() << " chunks, " << chunked.touchedCells << " touched cells, pool "
                             << chunked.pool.memoryBytes() << " bytes");
  CHECK(chunked.touchedCells >= 300);
  // A chunk of 1 or 2 cells per axis with its apron: at most 4^3 cells per touched cell.
  CHECK(chunked.pool.memoryBytes() <= 64 * cellVoxels * chunked.touchedCells);
  // Isolated voxels are its worst case (a voxel touches the 2^3 cells whose gradient footprint
  // reaches it, each chunk a cell of apron): 26 MB here, still under the 64 MB box.
  CHECK(chunked.pool.memoryBytes() < std::size_t(dims.x) * dims.y * dims.z);
}

TEST_CASE("the fast marches over the chunked copy give the dense copy's rays bit for bit", "[chunked]") {
  const std::vector<Blob> blobs{{{12, 14, 10}, 10}, {{60, 50, 30}, 13}, {{25, 70, 55}, 7}};
  const auto grid = blobGrid(blobs, true, 0.0f, 9);
  const openvdb::CoordBBox box(openvdb::Coord(-5, -1, 2), openvdb::Coord(90, 95, 74));
  const Volume volume = volumeFromGrid(grid, "blobs", box);
  const TransferFunction tf({{0.0, {1.0f, 1.0f, 1.0f}, 0.0},
                             {60.0, {0.9f, 0.7f, 0.4f}, 0.0},
                             {120.0, {1.0f, 0.5f, 0.2f}, 0.08},
                             {250.0, {0.3f, 0.6f, 1.0f}, 0.4}},
                            {0.0, 255.0}, "blobs");
  const RayCaster caster(volume, tf);
  const ChunkedGrid chunked =
      chunkedCopy(*grid, volume.indexMin(), volume.dims(), caster.analysis().denseStorage(), std::uint64_t(60000));
  REQUIRE(chunked.chunks.size() >= 3);
  const Camera camera = Camera::perspective({-60.0, 150.0, 160.0}, {40.0, 45.0, 38.0}, {0, 0, 1}, 40.0);
  for (const bool shaded : {false, true})
    for (const StepPolicy policy :
         {StepPolicy(UniformStep{0.7}), StepPolicy(AdaptiveStep{1.0, 4, 0.05, AdaptiveBound::Paper})}) {
      RenderOptions o;
      o.step = policy;
      o.engine.integrator = Integrator::Fast;
      o.shading.enabled = shaded;
      RenderStats stats;
      RenderPlan plan = planRay(caster, o);
      ResolvedPolicy resolved = resolvePolicy(plan, stats);
      resolveShading(plan, worldLight(o.shading.light, camera), resolved, stats);
      REQUIRE(stats.integrator == "fast");
      REQUIRE(resolved.skip);
      std::uint64_t rays = 0, samples = 0, skipped = 0, differ = 0;
      const auto compare = [&](const auto& dense) {
        auto chunkedMarch = dense;
        chunkedMarch.grid = nullptr;
        chunkedMarch.chunks = &chunked;
        constexpr int kSize = 48;
        for (int y = 0; y < kSize; ++y)
          for (int x = 0; x < kSize; ++x) {
            auto ray = toIndexRay(volume, camera.ray(x + 0.5, y + 0.5, kSize, kSize));
            if (!ray) continue;
            ray->jitter = jitterFraction({x, y});
            RayResult ra, rb;
            FastCompositor ca, cb;
            dense.run(*ray, float(kDefaultEarlyExit), &resolved.skipper, ca, ra);
            chunkedMarch.run(*ray, float(kDefaultEarlyExit), &resolved.skipper, cb, rb);
            ++rays;
            samples += ra.samples;
            skipped += ra.samplesSkipped;
            const glm::vec4 a = ca.rgba(), b = cb.rgba();
            for (int c = 0; c < 4; ++c) differ += !sameBits(a[c], b[c]);
            differ += ra.samples != rb.samples;
            differ += ra.samplesSkipped != rb.samplesSkipped;
          }
      };
      if (const auto* u = std::get_if<FastUniformMarch>(&resolved.march))
        compare(*u);
      else if (const auto* a = std::get_if<FastAdaptiveMarch>(&resolved.march))
        compare(*a);
      else
        FAIL("not a fast march");
      INFO("shaded " << shaded << ", " << stepPolicyName(policy) << ": " << rays << " rays, " << samples << " samples, "
                     << skipped << " skipped");
      CHECK(rays > 1000);
      CHECK(samples > 5000);
      CHECK(differ == 0);
    }
}

TEST_CASE("ray packets over the chunked copy give the scalar loop's rays over the dense copy bit for bit",
          "[chunked]") {
  const std::vector<Blob> blobs{{{12, 14, 10}, 10}, {{60, 50, 30}, 13}, {{25, 70, 55}, 7}};
  for (const bool integral : {true, false}) {
    const auto grid = blobGrid(blobs, integral, 0.0f, 4);
    const openvdb::CoordBBox box(openvdb::Coord(-5, -1, 2), openvdb::Coord(90, 95, 74));
    const Volume volume = volumeFromGrid(grid, "blobs", box);
    const double top = integral ? 255.0 : 1.0;
    const TransferFunction tf({{0.0, {1.0f, 1.0f, 1.0f}, 0.0},
                               {0.25 * top, {0.9f, 0.7f, 0.4f}, 0.0},
                               {0.5 * top, {1.0f, 0.5f, 0.2f}, 0.08},
                               {top, {0.3f, 0.6f, 1.0f}, 0.4}},
                              {0.0, top}, "blobs");
    const RayCaster caster(volume, tf);
    const ChunkedGrid chunked =
        chunkedCopy(*grid, volume.indexMin(), volume.dims(), caster.analysis().denseStorage(), std::uint64_t(60000));
    REQUIRE(chunked.chunks.size() >= 3);
    REQUIRE(chunked.packetAddressable());
    const std::vector<std::uint8_t> noneEmpty(chunked.owner.size(), 0);
    const Camera camera = Camera::perspective({-60.0, 150.0, 160.0}, {40.0, 45.0, 38.0}, {0, 0, 1}, 40.0);
    constexpr int kSize = 40;
    std::vector<IndexRay> rays;
    for (int y = 0; y < kSize; ++y)
      for (int x = 0; x < kSize; ++x)
        if (auto ray = toIndexRay(volume, camera.ray(x + 0.5, y + 0.5, kSize, kSize))) {
          ray->jitter = jitterFraction({x, y});
          rays.push_back(*ray);
        }
    for (const bool skip : {true, false}) {
      RenderOptions o;
      o.step = UniformStep{0.6};
      o.engine.skipEmpty = skip;
      RenderStats stats;
      RenderPlan plan = planRay(caster, o);
      const ResolvedPolicy resolved = resolvePolicy(plan, stats);
      const auto* dense = std::get_if<FastUniformMarch>(&resolved.march);
      REQUIRE(dense);
      REQUIRE(dense->grid);
      FastUniformMarch m = *dense;
      m.grid = nullptr;
      m.chunks = &chunked;
      m.chunkCells = {noneEmpty.data(), chunked.cells, glm::dvec3(chunked.lo)};
      const EmptySpaceSkipper* skipper = resolved.skip ? &resolved.skipper : nullptr;
      std::vector<RayResult> want(rays.size());
      for (std::size_t i = 0; i < rays.size(); ++i) {
        FastCompositor comp;
        dense->run(rays[i], float(kDefaultEarlyExit), skipper, comp, want[i]);
        want[i].rgba = comp.rgba();
      }
      for (const std::string& name : simdKernels()) {
        std::vector<RayResult> got(rays.size());
        m.runPackets(*packetKernel(name), rays.data(), rays.size(), float(kDefaultEarlyExit), skipper, got.data());
        std::size_t differ = 0;
        std::uint64_t samples = 0;
        for (std::size_t i = 0; i < rays.size(); ++i) {
          for (int c = 0; c < 4; ++c) differ += !sameBits(got[i].rgba[c], want[i].rgba[c]);
          differ += got[i].samples != want[i].samples;
          differ += got[i].samplesSkipped != want[i].samplesSkipped;
          differ += got[i].samplesNonzero != want[i].samplesNonzero;
          samples += got[i].samples;
        }
        INFO(name << (integral ? " uint8" : " float") << (skip ? ", skipping" : "") << ": " << rays.size() << " rays, "
                  << samples << " samples");
        CHECK(samples > 5000);
        CHECK(differ == 0);
      }
    }
  }
}

TEST_CASE("a sparse .vdb whose box exceeds the dense limit renders on the fast path over the chunked copy",
          "[chunked]") {
  // Two noisy balls 680 voxels apart as floats: a 707^3 box, 1.41 GB as a dense float copy.
  const std::vector<Blob> blobs{{{0, 0, 0}, 14}, {{680, 680, 680}, 12}};
  const auto grid = blobGrid(blobs, false, 0.0f, 3);
  const Volume volume = volumeFromGrid(grid, "far");
  const TransferFunction tf({{0.0, {1.0f, 1.0f, 1.0f}, 0.0},
                             {0.3, {0.9f, 0.7f, 0.4f}, 0.05},
                             {0.7, {1.0f, 0.5f, 0.2f}, 0.3},
                             {1.0, {0.3f, 0.6f, 1.0f}, 0.6}},
                            {0.0, 1.0}, "far");
  const RayCaster caster(volume, tf);
  REQUIRE(caster.analysis().denseStorage() == VoxelStorage::Float32);
  REQUIRE(caster.analysis().denseBytes() > kMaxDenseBytes);
  // Looking along z at the first ball: every ray crosses the whole box.
  const Camera camera = Camera::orthographic({2.0, -1.0, -50.0}, {2.0, -1.0, 0.0}, {0, 1, 0}, 36.0);
  constexpr int kSize = 32;
  RenderOptions o;
  o.step = UniformStep{0.5};
  o.execution.threads = 2;
  const auto fast = caster.render(camera, kSize, kSize, o);
  CHECK(fast.stats.sampler == "chunked");
  CHECK(fast.stats.simd == (simdKernels().empty() ? "off" : simdKernels().front()));
  o.engine.simd = "off";
  CHECK(nyqvol::test::sameImage(caster.render(camera, kSize, kSize, o).image, fast.image));
  o.engine.simd = "auto";
  CHECK(fast.stats.integrator == "fast");
  CHECK(fast.stats.skipping);
  CHECK(fast.stats.samplesSkipped > 10 * fast.stats.samples);  // the empty box between the balls
  // Bit for bit whatever the thread count, and with skipping off.
  o.execution.threads = 1;
  CHECK(nyqvol::test::sameImage(caster.render(camera, kSize, kSize, o).image, fast.image));
  o.engine.skipEmpty = false;
  const auto unskipped = caster.render(camera, kSize, kSize, o);
  CHECK(nyqvol::test::sameImage(unskipped.image, fast.image));
  CHECK(unskipped.stats.samples == fast.stats.samples + fast.stats.samplesSkipped);
  // The chunked copy is a small part of the box.
  CHECK(chunkedVolume(caster.analysis())->memoryBytes() * 20 < caster.analysis().denseBytes());
  // Against the reference integrator on the OpenVDB tree.
  o.engine.skipEmpty = true;
  o.execution.threads = 2;
  o.engine.integrator = Integrator::Reference;
  const auto reference = caster.render(camera, kSize, kSize, o);
  CHECK(reference.stats.sampler == "openvdb");
  const double snr = paperSnr(reference.image, fast.image);
  INFO("fast over the chunked copy vs reference on the tree: " << snr << " dB");
  CHECK(snr >= 55.0);

  // Global and the paper's adaptive bound run there too; max|f'| from the chunks is the dense rule's.
  o.engine.integrator = Integrator::Fast;
  o.step = GlobalNyquistStep{};
  const auto global = caster.render(camera, kSize, kSize, o);
  CHECK(global.stats.sampler == "chunked");
  o.step = AdaptiveStep{2.0, 4, kDefaultMinStepVoxels, AdaptiveBound::Paper};
  const auto adaptive = caster.render(camera, kSize, kSize, o);
  CHECK(adaptive.stats.sampler == "chunked");
  CHECK(adaptive.stats.maxGradient == global.stats.maxGradient);
  CHECK(adaptive.stats.maxGradient > 0.0);
  const double adaptiveSnr = paperSnr(reference.image, adaptive.image);
  INFO("adaptive " << adaptiveSnr << " dB against uniform 0.5 on the reference");
  CHECK(adaptive.stats.samples > 0);
  CHECK(adaptiveSnr >= 20.0);  // a sanity check: the march is tested bit for bit above
  // Kraus and the composite bound need v_f from the dense copy: refused, naming the volume.
  for (const StepPolicy p : {StepPolicy(KrausStep{1.0}), StepPolicy(AdaptiveStep{})}) {
    o.step = p;
    try {
      caster.render(camera, kSize, kSize, o);
      FAIL(stepPolicyName(p) + " beyond the dense limit was not refused");
    } catch (const std::invalid_argument& e) {
      CHECK(std::string(e.what()).find("'far'") != std::string::npos);
    }
  }
}
