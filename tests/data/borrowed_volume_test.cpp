// Volumes over lent memory (borrowVolume, the numpy path): the same volume and the same images bit
// for bit as the same bytes read from a raw file (mapped and loaded), the owner's lifetime, and
// the refusals.
#include "support/files.h"
#include "support/images.h"

#include <nyqvol/core/memory.h>
#include <nyqvol/data/borrowed_volume.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/presets.h>
#include <nyqvol/theory/transfer_function.h>

#include <catch2/catch.hpp>

#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <memory>
#include <string>
#include <vector>

using namespace nyqvol;
using namespace nyqvol::test;

namespace {

/// `bytes` in memory of allocateLarge() (aligned, with the kernels' slack), shared.
std::shared_ptr<void> buffer(const std::string& bytes) {
  std::shared_ptr<void> p(allocateLarge(bytes.size(), 64), [](void* q) { freeLarge(q); });
  std::memcpy(p.get(), bytes.data(), bytes.size());
  return p;
}

RenderOptions withStep(StepPolicy step) {
  RenderOptions o;
  o.step = step;
  return o;
}

/// The fast path on the voxels where they lie, the policies that need the tree built from them.
std::vector<std::pair<std::string, RenderOptions>> policies() {
  std::vector<std::pair<std::string, RenderOptions>> list;
  list.emplace_back("uniform 0.5", withStep(UniformStep{0.5}));
  list.emplace_back("global", withStep(GlobalNyquistStep{}));
  list.emplace_back("adaptive, composite bound", withStep(AdaptiveStep{}));
  RenderOptions precise = withStep(UniformStep{0.7});
  precise.engine.integrator = Integrator::Reference;
  list.emplace_back("reference integrator", precise);
  RenderOptions tree = withStep(UniformStep{1.0});
  tree.engine.sampler = SamplerKind::OpenVdb;
  list.emplace_back("openvdb sampler", tree);
  return list;
}

void requireSameRenders(const Volume& file, const Volume& borrowed, const TransferFunction& tf) {
  const RayCaster a(file, tf), b(borrowed, tf);
  const Camera camera = Camera::orbit(file, 60.0, 20.0, 1.0);
  for (const auto& [name, options] : policies()) {
    INFO(name);
    const auto ra = a.render(camera, 40, 40, options);
    const auto rb = b.render(camera, 40, 40, options);
    CHECK(sameImage(ra.image, rb.image));
    CHECK(ra.stats.samples == rb.stats.samples);
    CHECK(rb.stats.mapped);  // read in place, as a mapped file
  }
}

LoadOptions mapMode(MapMode m) {
  LoadOptions o;
  o.map = m;
  return o;
}

const glm::ivec3 kTooth(103, 94, 161);

}  // namespace

TEST_CASE("the tooth's bytes borrowed are the raw file's volume and render the same images bit for bit", "[borrowed]") {
  const std::string path = dataFile("tooth_103x94x161_uint8.raw");
  const std::shared_ptr<void> bytes = buffer(slurp(path));
  const Volume borrowed = borrowVolume(ScalarType::UInt8, bytes.get(), kTooth, glm::dvec3(1.0), glm::dvec3(0.0), bytes,
                                       "tooth_103x94x161_uint8");
  CHECK(isBorrowed(borrowed));
  CHECK(borrowed.mapped());
  CHECK(borrowed.memoryBytes() == 0);  // no tree yet
  CHECK(borrowed.mappedBytes() == 103u * 94u * 161u);
  CHECK(borrowed.mappedResidentBytes() == 0);  // no file
  CHECK(borrowed.sourcePath().empty());
  for (MapMode mode : {MapMode::Always, MapMode::Never}) {
    const Volume file = loadVolume(path, mapMode(mode));
    CHECK_FALSE(isBorrowed(file));
    CHECK(borrowed.dims() == file.dims());
    CHECK(borrowed.indexMin() == file.indexMin());
    CHECK(borrowed.minValue() == file.minValue());
    CHECK(borrowed.maxValue() == file.maxValue());
    CHECK(borrowed.background() == file.background());
    CHECK(borrowed.activeVoxelCount() == file.activeVoxelCount());
    CHECK(borrowed.name() == file.name());
    CHECK(borrowed.indexToWorld() == file.indexToWorld());
    requireSameRenders(file, borrowed, TransferFunction::load(resolveTransferFunction("tooth")));
  }
  CHECK(borrowed.memoryBytes() > 0);  // the composite bound and the tree sampler built it
}

TEST_CASE("float32 voxels borrowed keep their placement and render as the same bytes mapped from a raw file",
          "[borrowed]") {
  const glm::ivec3 dims(19, 17, 23);
  std::vector<float> values(std::size_t(dims.x) * dims.y * dims.z);
  for (std::size_t n = 0; n < values.size(); ++n) values[n] = float((n * 2654435761u) % 1000u) / 999.0f;
  const std::string bytes(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float));
  const fs::path path = freshFolder("borrowed_volume_test", "float32") / "noise_19x17x23_float32.raw";
  writeText(path, bytes);
  LoadOptions o = mapMode(MapMode::Always);
  o.spacing = glm::dvec3(0.5, 2.0, 1.25);
  o.origin = glm::dvec3(-3.0, 1.0, 7.5);
  const Volume file = loadVolume(path, o);
  const std::shared_ptr<void> memory = buffer(bytes);
  const Volume borrowed =
      borrowVolume(ScalarType::Float32, memory.get(), dims, *o.spacing, *o.origin, memory, "noise_19x17x23_float32");
  CHECK(borrowed.spacing() == file.spacing());
  CHECK(borrowed.origin() == file.origin());
  CHECK(borrowed.minValue() == file.minValue());
  CHECK(borrowed.maxValue() == file.maxValue());
  const TransferFunction tf(
      {{0.2, {0.2f, 0.4f, 1.0f}, 0.0}, {0.6, {1.0f, 0.8f, 0.3f}, 0.8}, {1.0, {1.0f, 1.0f, 1.0f}, 0.3}}, {0.0, 1.0},
      "ramp");
  requireSameRenders(file, borrowed, tf);
}

TEST_CASE("the owner is released with the last copy of a borrowed volume and of the renderers of it", "[borrowed]") {
  std::shared_ptr<void> memory = buffer(std::string(8 * 8 * 8, '\x07'));
  const std::weak_ptr<void> watch = memory;
  const void* voxels = memory.get();
  auto volume = std::make_unique<Volume>(
      borrowVolume(ScalarType::UInt8, voxels, glm::ivec3(8), glm::dvec3(1.0), glm::dvec3(0.0), std::move(memory), "c"));
  CHECK(volume->minValue() == 7.0f);
  CHECK(volume->activeVoxelCount() == 512u);
  auto caster = std::make_unique<RayCaster>(*volume, TransferFunction::load(resolveTransferFunction("tooth")));
  caster->render(Camera::orbit(*volume, 30.0, 10.0, 1.0), 8, 8, withStep(UniformStep{0.5}));
  volume.reset();
  CHECK_FALSE(watch.expired());  // the renderer's copy holds it
  caster.reset();
  CHECK(watch.expired());
}

TEST_CASE("borrowVolume refuses memory it cannot read in place, naming the volume and the problem", "[borrowed]") {
  const std::shared_ptr<void> memory = buffer(std::string(4096, '\0'));
  const auto* bytes = static_cast<const unsigned char*>(memory.get());
  const auto borrow = [&](ScalarType type, const void* voxels, glm::ivec3 dims, std::shared_ptr<const void> owner,
                          glm::dvec3 spacing = glm::dvec3(1.0)) {
    borrowVolume(type, voxels, dims, spacing, glm::dvec3(0.0), std::move(owner), "lent");
  };
  REQUIRE_THROWS_WITH(borrow(ScalarType::Float64, bytes, glm::ivec3(2), memory),
                      "borrowVolume 'lent': float64 voxels cannot be read as they are (uint8, int8, uint16, int16 or "
                      "float32 can)");
  REQUIRE_THROWS_WITH(borrow(ScalarType::UInt8, nullptr, glm::ivec3(2), memory),
                      "borrowVolume 'lent': the voxels and their owner must not be null");
  REQUIRE_THROWS_WITH(borrow(ScalarType::UInt8, bytes, glm::ivec3(2), nullptr),
                      "borrowVolume 'lent': the voxels and their owner must not be null");
  REQUIRE_THROWS_WITH(borrow(ScalarType::UInt16, bytes + 1, glm::ivec3(2), memory),
                      "borrowVolume 'lent': the voxels are not aligned for uint16");
  REQUIRE_THROWS_WITH(borrow(ScalarType::UInt8, bytes, glm::ivec3(4, 0, 4), memory),
                      "borrowVolume 'lent': dims must be at least 1 along each axis (got 4x0x4)");
  // Refused before a voxel is read: the 4 KiB buffer stands for 2 GiB.
  REQUIRE_THROWS_WITH(borrow(ScalarType::Int16, bytes, glm::ivec3(1024, 1024, 1024), memory),
                      "borrowVolume 'lent': 2.00 GiB of voxels, more than the 1.00 GiB a volume may borrow");
  REQUIRE_THROWS_WITH(borrow(ScalarType::UInt8, bytes, glm::ivec3(2), memory, glm::dvec3(1.0, 0.0, 1.0)),
                      Catch::Contains("spacing must be finite and > 0 (axis 1"));
  std::vector<float> values(4 * 3 * 2, 0.5f);
  values[2 + 4 * (1 + 3 * 1)] = std::numeric_limits<float>::quiet_NaN();  // voxel (2,1,1)
  const std::shared_ptr<void> floats =
      buffer(std::string(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float)));
  REQUIRE_THROWS_WITH(borrow(ScalarType::Float32, floats.get(), glm::ivec3(4, 3, 2), floats),
                      "borrowVolume 'lent': voxel (2,1,1) is nan (volumes must hold finite values)");
}
