// What `nyqvol view` relies on to cancel a refinement (apps/nyqvol/view/view_session.cpp): an
// exception thrown from ExecutionOptions::progress, after a tile on a worker thread, stops the
// tile loop, reaches the caller of render() as itself, and leaves the caster as it was.
#include <nyqvol/render/ray_caster.h>

#include <catch2/catch.hpp>

#include <atomic>
#include <cmath>

using namespace nyqvol;

namespace {

/// Not a std::exception: what the viewer throws, so that no handler in between takes it.
struct Cancelled {};

/// A smooth shaded blob, large enough for many tiles.
RayCaster blob() {
  const Volume volume = makeGaussianBlobs({48, 48, 48}, {{{24.0, 24.0, 24.0}, 9.0, 200.0}});
  const TransferFunction tf({{0.0, {0.2f, 0.4f, 1.0f}, 0.0}, {60.0, {1.0f, 0.8f, 0.3f}, 0.2}, {200.0, {1, 1, 1}, 0.6}},
                            {0, 200}, "blob");
  return RayCaster(volume, tf.withMaterial(Material{}));
}

RenderOptions options(int threads, StepPolicy step = UniformStep{0.5}) {
  RenderOptions o;
  o.step = step;
  o.execution.threads = threads;
  o.execution.tileSize = 8;  // 64 tiles at 64x64
  return o;
}

}  // namespace

TEST_CASE("a progress callback that throws stops the render and reaches the caller as itself", "[view]") {
  const RayCaster caster = blob();
  const Camera camera = Camera::orbit(caster.volume(), 30.0, 20.0, 1.0);
  for (const int threads : {1, 2, 4}) {
    for (const bool estimate : {false, true}) {
      RenderOptions o = options(threads);
      o.estimateError = estimate;
      std::atomic<int> calls{0}, after{0};
      std::atomic<bool> thrown{false};
      o.execution.progress = [&](std::size_t, std::size_t) {
        if (thrown) ++after;
        if (++calls == 3 && !thrown.exchange(true)) throw Cancelled{};
      };
      CHECK_THROWS_AS(caster.render(camera, 64, 64, o), Cancelled);
      CHECK(thrown);
      // Each other worker finishes at most the tile it is on: the remaining tiles are not run.
      CHECK(after <= threads);
      CHECK(calls < 64);
    }
  }
}

TEST_CASE("a caster renders the same image after a cancelled render as a fresh one", "[view]") {
  const RayCaster caster = blob();
  const Camera camera = Camera::orbit(caster.volume(), 40.0, 10.0, 1.0);
  for (const StepPolicy step : {StepPolicy(UniformStep{0.5}), StepPolicy(AdaptiveStep{})}) {
    RenderOptions cancelled = options(2, step);
    cancelled.execution.progress = [](std::size_t done, std::size_t) {
      if (done == 5) throw Cancelled{};
    };
    // Cancel the first render, when its derived data is being used for the first time.
    CHECK_THROWS_AS(caster.render(camera, 64, 64, cancelled), Cancelled);
    const RayCaster::Result again = caster.render(camera, 64, 64, options(2, step));
    const RayCaster::Result fresh = blob().render(camera, 64, 64, options(2, step));
    CHECK(again.image == fresh.image);
    CHECK(again.stats.samples == fresh.stats.samples);
    REQUIRE(again.stats.estimatedSnrDb.has_value());
    CHECK(*again.stats.estimatedSnrDb == *fresh.stats.estimatedSnrDb);
  }
}
