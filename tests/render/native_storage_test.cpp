// Native-precision dense copies (VoxelStorage, issue 14): the storage chosen from the values, the
// copy against the float copy, whole renders against the same volume held as floats, and the
// dense limit counted in bytes of the native copy.
#include <nyqvol/data/sampler.h>
#include <nyqvol/data/vdb_grid.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/render/empty_space.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/nyquist.h>
#include <nyqvol/theory/presets.h>

#include "support/bench_scene.h"
#include "support/images.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <random>

using namespace nyqvol;
using nyqvol::test::sameImage;

namespace {

openvdb::CoordBBox domainOf(const Volume& v) {
  const glm::ivec3 lo = v.indexMin(), hi = v.indexMin() + v.dims() - 1;
  return openvdb::CoordBBox(openvdb::Coord(lo.x, lo.y, lo.z), openvdb::Coord(hi.x, hi.y, hi.z));
}

/// The same volume whose dense copy has to be float: its grid with one inactive voxel outside
/// the domain box holding 0.5 (nativeStorage() scans every leaf, in the box or not).
Volume floatTwin(const Volume& v) {
  openvdb::FloatGrid::Ptr grid = v.data().grid->deepCopy();
  const glm::ivec3 far = v.indexMin() + v.dims() + 20;
  grid->tree().setValueOff(openvdb::Coord(far.x, far.y, far.z), 0.5f);
  return volumeFromGrid(grid, v.name(), domainOf(v), {}, {}, v.indexToWorld());
}

VoxelStorage storageOf(const std::vector<float>& values) {
  return nativeStorage(*makeDenseVolume({int(values.size()), 1, 1}, values, "v").data().grid);
}

bool sameBits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }

}  // namespace

TEST_CASE("nativeStorage picks the narrowest integer type that holds every value, float otherwise", "[storage]") {
  CHECK(storageOf({0, 17, 255}) == VoxelStorage::UInt8);
  CHECK(storageOf({-128, 0, 127}) == VoxelStorage::Int8);
  CHECK(storageOf({0, 256}) == VoxelStorage::UInt16);
  CHECK(storageOf({0, 65535}) == VoxelStorage::UInt16);
  CHECK(storageOf({-1, 300}) == VoxelStorage::Int16);
  CHECK(storageOf({-32768, 32767}) == VoxelStorage::Int16);
  CHECK(storageOf({-32769, 0}) == VoxelStorage::Float32);
  CHECK(storageOf({0, 70000}) == VoxelStorage::Float32);
  CHECK(storageOf({0, 1.5f}) == VoxelStorage::Float32);
  CHECK(storageOf({0, 1e-30f}) == VoxelStorage::Float32);
  // Leaf values the vectorised scan clamps before truncating, or tells apart by their bits.
  CHECK(storageOf({0, 65536}) == VoxelStorage::Float32);
  CHECK(storageOf({-65537, 0}) == VoxelStorage::Float32);
  CHECK(storageOf({0, 3e9f}) == VoxelStorage::Float32);
  CHECK(storageOf({-3e9f, 0}) == VoxelStorage::Float32);
  CHECK(storageOf({0, 1e38f}) == VoxelStorage::Float32);
  CHECK(storageOf({0, 255, 1e-45f}) == VoxelStorage::Float32);
  CHECK(storageOf({0, 255, 254.99998f}) == VoxelStorage::Float32);
  CHECK(storageOf({32767, -32768, -0.5f}) == VoxelStorage::Float32);
  // The background, tiles and inactive voxels count too: they are what the copy reads.
  auto grid = openvdb::FloatGrid::create(-0.0f);
  grid->tree().setValue(openvdb::Coord(1, 2, 3), 7.0f);
  CHECK(nativeStorage(*grid) == VoxelStorage::Float32);  // -0 would come back as +0
  grid = openvdb::FloatGrid::create(3.0f);
  grid->tree().setValue(openvdb::Coord(1, 2, 3), 7.0f);
  CHECK(nativeStorage(*grid) == VoxelStorage::UInt8);
  grid->tree().setValue(openvdb::Coord(1, 2, 5), -0.0f);  // a leaf value this time
  CHECK(nativeStorage(*grid) == VoxelStorage::Float32);
  grid->tree().setValue(openvdb::Coord(1, 2, 5), 0.0f);
  CHECK(nativeStorage(*grid) == VoxelStorage::UInt8);
  grid->tree().addTile(1, openvdb::Coord(64, 0, 0), 0.25f, false);
  CHECK(nativeStorage(*grid) == VoxelStorage::Float32);
  grid = openvdb::FloatGrid::create(3.0f);
  grid->tree().setValue(openvdb::Coord(1, 2, 3), 7.0f);
  grid->tree().setValueOff(openvdb::Coord(1, 2, 4), 300.0f);
  CHECK(nativeStorage(*grid) == VoxelStorage::UInt16);
  CHECK(toString(VoxelStorage::Int16) == "int16");
  CHECK(voxelBytes(VoxelStorage::UInt8) == 1);
  CHECK(voxelBytes(VoxelStorage::Float32) == 4);

  // The bundled data: 8-bit CT and potentials as they came, headsq's 16-bit CT, float fields.
  CHECK(nativeStorage(*nyqvol::test::toothScene().volume().data().grid) == VoxelStorage::UInt8);
  CHECK(nativeStorage(*nyqvol::test::hipipScene().volume().data().grid) == VoxelStorage::UInt8);
  CHECK(voxelBytes(nativeStorage(*nyqvol::test::headsqScene().volume().data().grid)) == 2);
  CHECK(nativeStorage(*makeMarschnerLobb(17).data().grid) == VoxelStorage::Float32);
  CHECK(nativeStorage(*floatTwin(nyqvol::test::hipipScene().volume()).data().grid) == VoxelStorage::Float32);
}

TEST_CASE("a native copy holds exactly the float copy's values: leaves, tiles, inactive voxels, background",
          "[storage]") {
  for (const auto& [storage, lo, hi] :
       {std::tuple{VoxelStorage::Int8, -100, 100}, std::tuple{VoxelStorage::UInt16, 0, 60000},
        std::tuple{VoxelStorage::Int16, -3000, 3000}, std::tuple{VoxelStorage::UInt8, 0, 255}}) {
    INFO(toString(storage));
    auto grid = openvdb::FloatGrid::create(float(hi));
    std::mt19937 rng(5);
    std::uniform_int_distribution<int> coord(-30, 30), value(lo, hi);
    for (int n = 0; n < 2000; ++n)
      grid->tree().setValue(openvdb::Coord(coord(rng), coord(rng), coord(rng)), float(value(rng)));
    for (int n = 0; n < 200; ++n)
      grid->tree().setValueOff(openvdb::Coord(coord(rng), coord(rng), coord(rng)), float(value(rng)));
    grid->tree().addTile(1, openvdb::Coord(8, -16, 0), float(lo), true);
    REQUIRE(nativeStorage(*grid) == storage);
    const glm::ivec3 boxLo(-33, -29, -31), dims(67, 61, 64);
    const DenseGrid native = denseCopy(*grid, boxLo, dims, storage);
    const DenseGrid floats = denseCopy(*grid, boxLo, dims);
    CHECK(native.storage == storage);
    CHECK(native.values.empty());
    CHECK(native.memoryBytes() == std::size_t(dims.x) * dims.y * dims.z * voxelBytes(storage));
    CHECK(floats.memoryBytes() == std::size_t(dims.x) * dims.y * dims.z * 4);
    bool same = true;
    for (int k = 0; k < dims.z; ++k)
      for (int j = 0; j < dims.y; ++j)
        for (int i = 0; i < dims.x; ++i) same = same && sameBits(native.at(i, j, k), floats.at(i, j, k));
    CHECK(same);
  }
}

TEST_CASE("reconstruction, value ranges and v_f from a native copy are the float copy's bit for bit", "[storage]") {
  for (const auto& scene : {nyqvol::test::toothScene(), nyqvol::test::headsqScene()}) {
    INFO(scene.name);
    const Volume v = scene.volume();
    const DenseGrid native = denseCopy(v);
    const DenseGrid floats = denseCopy(*v.data().grid, v.indexMin(), v.dims());
    REQUIRE(native.storage != VoxelStorage::Float32);
    CHECK(native.memoryBytes() * 2 <= floats.memoryBytes());
    const DenseSampler a(native), b(floats);
    std::mt19937 rng(9);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const glm::dvec3 lo(v.indexMin()), span(v.dims());
    bool values = true, gradients = true;
    for (int n = 0; n < 20000; ++n) {
      const glm::dvec3 p = lo + glm::dvec3(u(rng), u(rng), u(rng)) * 0.55 * span + 0.5 * span;  // some outside
      values = values && sameBits(a.value(p), b.value(p));
      gradients = gradients && a.gradient(p) == b.gradient(p);
    }
    CHECK(values);
    CHECK(gradients);
    const MacroCells ca(native), cb(floats);
    REQUIRE(ca.ranges().size() == cb.ranges().size());
    CHECK(ca.ranges() == cb.ranges());
    const double vfNative = native.visit([&](const auto* p) { return dataBandwidth(p, native.dims); });
    CHECK(vfNative == dataBandwidth(floats.values.data(), floats.dims));
    CHECK(vfNative == dataBandwidth(v));
  }
}

TEST_CASE("renders of a volume held in native storage are bit for bit those of its float twin", "[storage]") {
  for (const auto& scene : {nyqvol::test::toothScene(), nyqvol::test::headsqScene()}) {
    INFO(scene.name);
    const Volume volume = scene.volume(), twin = floatTwin(volume);
    const TransferFunction tf = TransferFunction::load(resolveTransferFunction(scene.preset));
    const RayCaster native(volume, tf), floats(twin, tf);
    REQUIRE(native.analysis().denseStorage() != VoxelStorage::Float32);
    REQUIRE(floats.analysis().denseStorage() == VoxelStorage::Float32);
    const Camera camera = nyqvol::test::cameraFor(volume, scene);
    for (const StepPolicy& policy :
         std::vector<StepPolicy>{UniformStep{0.5}, GlobalNyquistStep{1.0}, KrausStep{1.0}, AdaptiveStep{},
                                 AdaptiveStep{2.0, 4, kDefaultMinStepVoxels, AdaptiveBound::Paper}})
      for (const Integrator integrator : {Integrator::Fast, Integrator::Reference})
        for (const bool shade : {false, true}) {
          INFO(stepPolicyName(policy) << (integrator == Integrator::Fast ? " fast" : " reference")
                                      << (shade ? " shaded" : ""));
          RenderOptions o;
          o.step = policy;
          o.engine.integrator = integrator;
          o.shading.enabled = shade;
          const auto a = native.render(camera, 40, 40, o), b = floats.render(camera, 40, 40, o);
          CHECK(a.stats.sampler == "dense");
          CHECK(a.stats.denseStorage == std::string(toString(native.analysis().denseStorage())));
          CHECK(b.stats.denseStorage == "float32");
          CHECK(a.stats.samples == b.stats.samples);
          CHECK(a.stats.samplesSkipped == b.stats.samplesSkipped);
          CHECK(sameImage(a.image, b.image));
        }
    CHECK(native.analysis().denseVolume()->memoryBytes() * 2 <= floats.analysis().denseVolume()->memoryBytes());
  }
}

TEST_CASE("the dense limit counts the native copy's bytes: an 8-bit box of 2^28.4 voxels keeps the dense path",
          "[storage]") {
  // Two voxels 700 apart: a 701^3 box (3.4e8 voxels), over kMaxDenseVoxels, 0.34 GB as uint8.
  auto grid = openvdb::FloatGrid::create(0.0f);
  grid->tree().setValue(openvdb::Coord(0, 0, 0), 200.0f);
  grid->tree().setValue(openvdb::Coord(700, 700, 700), 100.0f);
  const Volume v = volumeFromGrid(grid, "wide");
  const std::uint64_t voxels = std::uint64_t(v.dims().x) * v.dims().y * v.dims().z;
  REQUIRE(voxels > kMaxDenseVoxels);
  REQUIRE(voxels <= kMaxDenseBytes);
  const TransferFunction tf({{0.0, {1.0f, 1.0f, 1.0f}, 0.0}, {255.0, {1.0f, 0.5f, 0.2f}, 0.05}}, {0.0, 255.0}, "ramp");
  const RayCaster caster(v, tf);
  CHECK(caster.analysis().denseStorage() == VoxelStorage::UInt8);
  CHECK(caster.analysis().denseBytes() == voxels);
  const Camera camera = Camera::orthographic({0.0, 0.0, -10.0}, {0.0, 0.0, 0.0}, {0, 1, 0}, 4.0);
  RenderOptions o;
  o.step = UniformStep{0.5};
  o.execution.threads = 2;
  const auto r = caster.render(camera, 4, 4, o);
  CHECK(r.stats.sampler == "dense");
  CHECK(r.stats.skipping);
  CHECK(r.stats.samplesSkipped > 0);
  CHECK(r.stats.integrator == "fast");
  o.step = KrausStep{1.0};
  CHECK(caster.render(camera, 4, 4, o).stats.sampler == "dense");
  // The composite bound and the fast path read per-cell maxima from the dense copy: no float
  // per voxel anywhere.
  o.step = AdaptiveStep{};
  const auto a = caster.render(camera, 4, 4, o);
  CHECK(a.stats.sampler == "dense");
  CHECK(a.stats.integrator == "fast");
  // max|f'|: at the corner voxel of 200, one-sided differences of -200 along each axis.
  CHECK(a.stats.maxGradient == Approx(200.0 * std::sqrt(3.0)));
  // The paper's rule on the reference integrator needs the max-filtered gradient grid: refused.
  o.step = AdaptiveStep{2.0, 4, kDefaultMinStepVoxels, AdaptiveBound::Paper};
  o.engine.integrator = Integrator::Reference;
  try {
    caster.render(camera, 4, 4, o);
    FAIL("the paper's adaptive rule beyond kMaxDenseVoxels was not refused");
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    CHECK(what.find("'wide'") != std::string::npos);
    CHECK(what.find("composite bound") != std::string::npos);
  }
}
