// VolumeAnalysis (nyqvol/render/volume_analysis.h): the derived data of a volume and transfer
// function, built once and shared by its copies and by the casters made from it.
#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/render/volume_analysis.h>
#include <nyqvol/theory/transfer_function_2d.h>

#include <catch2/catch.hpp>

#include <memory>

using namespace nyqvol;

TEST_CASE("a volume analysis builds each derived piece once and its copies share it", "[volume_analysis]") {
  const Volume ml = makeMarschnerLobb(17);
  const TransferFunction tf({{0.2, {0.1f, 0.3f, 1.0f}, 0.0}, {0.5, {1.0f, 0.8f, 0.3f}, 0.4}}, {0.0, 1.0}, "ml");
  const VolumeAnalysis analysis(ml, tf);
  CHECK(analysis.transferFunction2D() == nullptr);
  CHECK(analysis.volume().dims() == ml.dims());
  const auto dense = analysis.denseVolume();
  CHECK(analysis.denseVolume() == dense);  // kept, not rebuilt
  const VolumeAnalysis copy = analysis;
  CHECK(copy.denseVolume() == dense);  // copies share what was built
  CHECK(copy.macroCells() == analysis.macroCells());
  CHECK(analysis.maxGradient() > 0.0);
  CHECK(copy.maxGradient() == analysis.maxGradient());
  // A fresh analysis builds its own, with the same figures.
  const VolumeAnalysis fresh(ml, tf);
  CHECK(fresh.denseVolume() != dense);
  CHECK(fresh.maxGradient() == analysis.maxGradient());
  CHECK(fresh.tfBandwidth() == analysis.tfBandwidth());
}

TEST_CASE("casters made from one volume analysis share its derived data and render as a caster of their own does",
          "[volume_analysis]") {
  const Volume ml = makeMarschnerLobb(33);
  const TransferFunction tf({{0.2, {0.1f, 0.3f, 1.0f}, 0.0}, {0.5, {1.0f, 0.8f, 0.3f}, 0.4}}, {0.0, 1.0}, "ml");
  const Camera camera = Camera::orbit({0, 0, 0}, {32, 32, 32}, 30.0, 20.0, 1.0);
  RenderOptions o;
  o.step = AdaptiveStep{};
  const auto analysis = std::make_shared<const VolumeAnalysis>(ml, tf);
  const RayCaster first(analysis), second(analysis), alone(ml, tf);
  CHECK(&first.analysis() == analysis.get());
  CHECK(second.analysisPtr() == analysis);
  CHECK(&first.volume() == &analysis->volume());
  const auto a = first.render(camera, 24, 20, o);
  // What the first render built is the second's: it has only its image left to allocate.
  CHECK(second.memoryEstimate(24, 20, o) == 24.0 * 20.0 * sizeof(glm::vec4));
  CHECK(second.analysis().denseVolume() == first.analysis().denseVolume());
  CHECK(alone.memoryEstimate(24, 20, o) > second.memoryEstimate(24, 20, o));
  const auto b = second.render(camera, 24, 20, o);
  const auto c = alone.render(camera, 24, 20, o);
  for (const RayCaster::Result* r : {&b, &c}) {
    CHECK(r->image.pixels() == a.image.pixels());
    CHECK(r->stats.samples == a.stats.samples);
    CHECK(r->stats.maxGradient == a.stats.maxGradient);
  }
  CHECK(alone.analysis().maxGradient() == analysis->maxGradient());
  REQUIRE_THROWS_WITH(RayCaster(std::shared_ptr<const VolumeAnalysis>()),
                      Catch::Contains("the volume analysis is null"));
}
