#include <nyqvol/data/sampler.h>
#include <nyqvol/render/empty_space.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/presets.h>

#include <catch2/catch.hpp>

#include <filesystem>
#include <random>

using namespace nyqvol;
namespace fs = std::filesystem;

namespace {

RenderOptions opts(StepPolicy p, bool skip, SamplerKind sampler = SamplerKind::Dense) {
  RenderOptions o;
  o.step = p;
  o.engine.skipEmpty = skip;
  o.engine.sampler = sampler;
  return o;
}

Camera frame(const Volume& v, double az, double el, glm::dvec3 up = {0, 1, 0}) {
  const glm::dvec3 a = glm::dvec3(v.indexToWorld() * glm::dvec4(glm::dvec3(v.indexMin()), 1.0));
  const glm::dvec3 b = glm::dvec3(v.indexToWorld() * glm::dvec4(glm::dvec3(v.indexMin() + v.dims() - 1), 1.0));
  return Camera::orbit(glm::min(a, b), glm::max(a, b), az, el, 1.0, Projection::Perspective, 30.0, up);
}

}  // namespace

TEST_CASE("every point of an empty macro-cell has zero extinction", "[empty_space]") {
  std::mt19937 rng(9);
  std::vector<float> values(30 * 21 * 17);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  // sparse spikes in the low-x half, emptiness elsewhere
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = (i % 30) < 14 && u(rng) > 0.97f ? u(rng) * 100.0f : 0.0f;
  const Volume volume = makeDenseVolume({30, 21, 17}, values, "spikes");
  const TransferFunction tf({{10.0, {1, 1, 1}, 0.0}, {11.0, {1, 1, 1}, 0.5}, {12.0, {1, 1, 1}, 0.0}}, {0, 100},
                            "spike");
  const DenseGrid dense = denseCopy(volume);
  const MacroCells cells(dense);
  const auto empty = cells.classify(tf);
  const EmptySpaceSkipper skip{empty.data(), cells.cells(), glm::dvec3(0.0)};
  const DenseSampler sampler(dense);
  std::size_t emptyCount = 0;
  std::uniform_real_distribution<double> x(0, 29), y(0, 20), z(0, 16);
  for (int i = 0; i < 200000; ++i) {
    const glm::dvec3 p(x(rng), y(rng), z(rng));
    glm::ivec3 cell;
    if (skip.emptyAt(p, cell)) {
      ++emptyCount;
      REQUIRE(tf.extinction(sampler.value(p)) == 0.0f);
    }
  }
  CHECK(emptyCount > 0);
}

TEST_CASE("skipping leaves uniform renders of every bundled data set identical bit for bit", "[empty_space]") {
  for (const char* name : {"tooth_103x94x161_uint8.raw", "hipip_64x64x64_uint8.raw", "neghip_64x64x64_uint8.raw",
                           "nucleon_41x41x41_uint8.raw", "headsq.nhdr", "wdas_cloud_sixteenth.vdb"}) {
    const Volume v = loadVolume(fs::path(NYQVOL_TEST_DATA_DIR) / name);
    const RayCaster caster(v, TransferFunction::load(resolveTransferFunction(presetForVolumeName(v.name()))));
    const Camera camera = frame(v, 30.0, 20.0);
    for (const StepPolicy& p : std::vector<StepPolicy>{UniformStep{0.5}, UniformStep{1.7}, GlobalNyquistStep{1.0}}) {
      const auto a = caster.render(camera, 40, 40, opts(p, false));
      const auto b = caster.render(camera, 40, 40, opts(p, true));
      INFO(name << " " << stepPolicyName(p));
      CHECK(a.image == b.image);
      CHECK(b.stats.samples + b.stats.samplesSkipped == a.stats.samples);
      CHECK(b.stats.samplesNonzero == a.stats.samplesNonzero);
    }
  }
}

TEST_CASE("skipping leaves pre-integrated renders identical bit for bit and samples less", "[empty_space]") {
  for (const char* name : {"tooth_103x94x161_uint8.raw", "hipip_64x64x64_uint8.raw", "nucleon_41x41x41_uint8.raw",
                           "headsq.nhdr", "wdas_cloud_sixteenth.vdb"}) {
    const Volume v = loadVolume(fs::path(NYQVOL_TEST_DATA_DIR) / name);
    const RayCaster caster(v, TransferFunction::load(resolveTransferFunction(presetForVolumeName(v.name()))));
    const Camera camera = frame(v, 30.0, 20.0);
    for (double step : {1.0, 0.37}) {
      PreintegratedStep p;
      p.stepVoxels = step;
      const auto a = caster.render(camera, 40, 40, opts(p, false));
      const auto b = caster.render(camera, 40, 40, opts(p, true));
      INFO(name << " step " << step);
      CHECK(!a.stats.skipping);
      CHECK(b.stats.skipping);
      CHECK(a.image == b.image);
      CHECK(b.stats.samplesNonzero == a.stats.samplesNonzero);
      CHECK(b.stats.samplesSkipped > 0);
      CHECK(b.stats.samples < a.stats.samples);
    }
  }
  // One opaque voxel on macro-cell corners, rays along cell faces: the segments that reach it
  // from an empty cell are sampled.
  std::vector<float> values(33 * 33 * 33, 0.0f);
  values[(16 * 33 + 16) * 33 + 16] = 1.0f;
  const Volume v = makeDenseVolume({33, 33, 33}, values, "one");
  const RayCaster caster(v, TransferFunction({{0.0, {1, 1, 1}, 0.0}, {1.0, {1, 0.5, 0.2}, 5.0}}, {0, 1}, "lin"));
  for (const glm::dvec3 eye : {glm::dvec3(16, 16, -10), glm::dvec3(15.5, 16.0, -10.0), glm::dvec3(8, 8, -10)}) {
    const Camera cam = Camera::orthographic(eye, eye + glm::dvec3(0, 0, 1), {0, 1, 0}, 8.0);
    for (double step : {0.5, 1.0, 0.3}) {
      PreintegratedStep p;
      p.stepVoxels = step;
      const auto a = caster.render(cam, 17, 17, opts(p, false));
      const auto b = caster.render(cam, 17, 17, opts(p, true));
      CHECK(a.image == b.image);
      if (eye.x > 12.0) CHECK(a.stats.samplesNonzero > 0);  // these views hold the voxel
    }
  }
}

TEST_CASE("skipping is exact on adversarial scenes: one voxel, a narrow spike, rays along cell faces",
          "[empty_space]") {
  SECTION("a single non-empty voxel and rays along the faces and edges of its cells") {
    std::vector<float> values(33 * 33 * 33, 0.0f);
    values[(16 * 33 + 16) * 33 + 16] = 1.0f;  // voxel (16,16,16): on macro-cell corners
    const Volume v = makeDenseVolume({33, 33, 33}, values, "one");
    const RayCaster caster(v, TransferFunction({{0.0, {1, 1, 1}, 0.0}, {1.0, {1, 0.5, 0.2}, 5.0}}, {0, 1}, "lin"));
    for (const glm::dvec3 eye : {glm::dvec3(16, 16, -10), glm::dvec3(16.0, 8.0, -10.0), glm::dvec3(8, 8, -10),
                                 glm::dvec3(15.5, 16.0, -10.0), glm::dvec3(24.0, 16.0, -10.0)}) {
      // orthographic rays along +z through cell faces/edges, a 1-pixel-per-voxel grid around them
      const Camera cam = Camera::orthographic(eye, eye + glm::dvec3(0, 0, 1), {0, 1, 0}, 8.0);
      for (double step : {0.5, 1.0, 0.3}) {
        const auto a = caster.render(cam, 17, 17, opts(UniformStep{step}, false));
        const auto b = caster.render(cam, 17, 17, opts(UniformStep{step}, true));
        CHECK(a.image == b.image);
      }
    }
    // grazing: rays almost parallel to the z = 16 plane
    const Camera graze = Camera::orthographic({-10, 16, 16.0001}, {40, 16.3, 16.0}, {0, 0, 1}, 4.0);
    CHECK(caster.render(graze, 9, 9, opts(UniformStep{0.5}, false)).image ==
          caster.render(graze, 9, 9, opts(UniformStep{0.5}, true)).image);
  }
  SECTION("a transfer function with one narrow spike") {
    const Volume v = makeMarschnerLobb(41);
    const RayCaster caster(
        v, TransferFunction({{0.499, {1, 1, 1}, 0.0}, {0.5, {1, 0.3, 0.1}, 2.0}, {0.501, {1, 1, 1}, 0.0}}, {0, 1},
                            "spike"));
    const Camera cam = frame(v, 20.0, 35.0);
    const auto a = caster.render(cam, 32, 32, opts(UniformStep{0.25}, false));
    const auto b = caster.render(cam, 32, 32, opts(UniformStep{0.25}, true));
    CHECK(a.image == b.image);
    CHECK(a.stats.samplesNonzero > 0);
  }
}

TEST_CASE("adaptive sampling with skipping stays within the adaptive error and samples less", "[empty_space]") {
  const Volume v = loadVolume(fs::path(NYQVOL_TEST_DATA_DIR) / "hipip_64x64x64_uint8.raw");
  const RayCaster caster(v, TransferFunction::load(resolveTransferFunction("hipip")));
  const Camera camera = frame(v, 30.0, 20.0);
  const auto truth = caster.render(camera, 40, 40, opts(UniformStep{1.0 / 16.0}, false));
  const auto a = caster.render(camera, 40, 40, opts(AdaptiveStep{2.0, 4}, false));
  const auto b = caster.render(camera, 40, 40, opts(AdaptiveStep{2.0, 4}, true));
  CHECK(b.stats.samples < a.stats.samples);
  CHECK(b.stats.skippedLength > 0.0);
  // Both are adaptive discretisations; their difference is bounded by their errors against the truth.
  double diff = 0.0, errA = 0.0, errB = 0.0;
  for (std::size_t i = 0; i < truth.image.pixels().size(); ++i)
    for (int c = 0; c < 4; ++c) {
      diff = std::max(diff, double(std::abs(a.image.pixels()[i][c] - b.image.pixels()[i][c])));
      errA = std::max(errA, double(std::abs(a.image.pixels()[i][c] - truth.image.pixels()[i][c])));
      errB = std::max(errB, double(std::abs(b.image.pixels()[i][c] - truth.image.pixels()[i][c])));
    }
  INFO("max |skip - noskip| " << diff << ", errors " << errA << " and " << errB);
  CHECK(diff <= errA + errB);
}

TEST_CASE("the OpenVDB and dense sampling paths render the same image to float rounding", "[empty_space]") {
  const Volume v = makeMarschnerLobb(33);
  const RayCaster caster(v, TransferFunction::load(resolveTransferFunction("marschner_lobb")));
  const Camera camera = frame(v, 30.0, 20.0);
  for (const StepPolicy& p : std::vector<StepPolicy>{UniformStep{0.5}, AdaptiveStep{2.0, 4}}) {
    // The reference integrator on both paths (the tree has no fast path).
    RenderOptions dense = opts(p, false, SamplerKind::Dense);
    dense.engine.integrator = Integrator::Reference;
    const auto a = caster.render(camera, 24, 24, opts(p, false, SamplerKind::OpenVdb));
    const auto b = caster.render(camera, 24, 24, dense);
    double diff = 0.0;
    for (std::size_t i = 0; i < a.image.pixels().size(); ++i)
      for (int c = 0; c < 4; ++c)
        diff = std::max(diff, double(std::abs(a.image.pixels()[i][c] - b.image.pixels()[i][c])));
    CHECK(diff < 1e-4);  // per-sample differences of ~1e-7 through a few hundred segments
  }
}

TEST_CASE("macro-cell value ranges and gradient maxima equal brute-force passes over every footprint, any dims",
          "[empty_space]") {
  // The separable passes against the definition: per cell, every voxel of the box
  // [c 8 - 1, (c + 1) 8 + 1] (the last cell per axis to the end of the box), clamped.
  // Every storage type: each has its own arithmetic (integers for the gradients of integer
  // voxels, double for float ones), full-range values included.
  struct Kind {
    VoxelStorage storage;
    int lo, hi;
  };
  const Kind kinds[] = {{VoxelStorage::UInt8, 0, 255},
                        {VoxelStorage::Int8, -128, 127},
                        {VoxelStorage::UInt16, 0, 65535},
                        {VoxelStorage::Int16, -32768, 32767},
                        {VoxelStorage::Float32, 0, 255}};
  std::mt19937 rng(21);
  for (const glm::ivec3 dims : {glm::ivec3(1, 1, 1), glm::ivec3(1, 9, 17), glm::ivec3(2, 3, 2), glm::ivec3(8, 8, 8),
                                glm::ivec3(9, 10, 11), glm::ivec3(33, 17, 25), glm::ivec3(40, 1, 26)}) {
    std::vector<float> values(std::size_t(dims.x) * dims.y * dims.z);
    for (const Kind& kind : kinds) {
      std::uniform_int_distribution<int> value(kind.lo, kind.hi);
      for (float& v : values) v = float(value(rng));
      // Both ends of the type's range, so that the largest differences occur.
      values.front() = float(kind.lo);
      values.back() = float(kind.hi);
      if (values.size() > 2) values[1] = float(kind.hi);
      // Float storage: one value that no integer type holds (the rest stay integers).
      if (kind.storage == VoxelStorage::Float32) values[values.size() / 2] += 0.5f;
      INFO(dims.x << "x" << dims.y << "x" << dims.z << " storage " << int(kind.storage));
      const Volume volume = makeDenseVolume(dims, values, "random");
      const DenseGrid grid = denseCopy(volume);
      if (values.size() > 2) REQUIRE(grid.storage == kind.storage);
      const MacroCells cells(grid);
      const std::vector<glm::vec2> gradients = gradientCellRanges(grid);
      const glm::ivec3 c = cells.cells();
      REQUIRE(gradients.size() == cells.ranges().size());
      const auto at = [&](int i, int j, int k) {
        return double(values[(std::size_t(k) * dims.y + std::size_t(j)) * dims.x + std::size_t(i)]);
      };
      const auto magnitude = [&](int i, int j, int k) {
        double s = 0.0;
        const int p[3] = {i, j, k};
        for (int a = 0; a < 3; ++a) {
          int lo[3] = {i, j, k}, hi[3] = {i, j, k};
          lo[a] = std::max(p[a] - 1, 0);
          hi[a] = std::min(p[a] + 1, dims[a] - 1);
          const int span = hi[a] - lo[a];
          const double g = span == 0 ? 0.0 : (at(hi[0], hi[1], hi[2]) - at(lo[0], lo[1], lo[2])) / double(span);
          s += g * g;
        }
        return float(std::sqrt(s));
      };
      std::size_t mismatches = 0;
      for (int cz = 0; cz < c.z; ++cz)
        for (int cy = 0; cy < c.y; ++cy)
          for (int cx = 0; cx < c.x; ++cx) {
            const glm::ivec3 cell(cx, cy, cz);
            glm::ivec3 v0, v1;
            for (int a = 0; a < 3; ++a) {
              v0[a] = std::max(0, cell[a] * 8 - 1);
              v1[a] = cell[a] == c[a] - 1 ? dims[a] - 1 : std::min(dims[a] - 1, (cell[a] + 1) * 8 + 1);
            }
            float lo = std::numeric_limits<float>::infinity(), hi = -lo, g = 0.0f;
            for (int k = v0.z; k <= v1.z; ++k)
              for (int j = v0.y; j <= v1.y; ++j)
                for (int i = v0.x; i <= v1.x; ++i) {
                  lo = std::min(lo, float(at(i, j, k)));
                  hi = std::max(hi, float(at(i, j, k)));
                  g = std::max(g, magnitude(i, j, k));
                }
            const std::size_t index = (std::size_t(cz) * c.y + std::size_t(cy)) * c.x + std::size_t(cx);
            mismatches += cells.ranges()[index] != glm::vec2(lo, hi);
            mismatches += gradients[index] != glm::vec2(0.0f, g);
          }
      CHECK(mismatches == 0);
    }
  }
}
