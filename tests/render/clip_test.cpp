#include <nyqvol/render/ray_caster.h>

#include "support/images.h"

#include <catch2/catch.hpp>

#include <cmath>

using namespace nyqvol;
using nyqvol::test::sameImage;

namespace {

constexpr double kTau = 0.05;

/// A constant slab: 33^3 voxels of value 100 (spacing s), tau constant, white.
RayCaster slab(glm::dvec3 spacing = glm::dvec3(1.0)) {
  std::vector<float> v(33u * 33u * 33u, 100.0f);
  return RayCaster(makeDenseVolume({33, 33, 33}, v, "slab", spacing),
                   TransferFunction({{0.0, {1, 1, 1}, kTau}, {255.0, {1, 1, 1}, kTau}}, {0, 255}, "flat"));
}

RenderOptions options(ClipOptions clip, Integrator integrator = Integrator::Fast) {
  RenderOptions o;
  o.step = UniformStep{0.5};
  o.clip = std::move(clip);
  o.engine.integrator = integrator;
  o.earlyExitThreshold = 0.0;
  return o;
}

/// Along +x through the middle of the slab (world units = voxels for unit spacing).
Ray alongX(double spacing = 1.0) { return {glm::dvec3(-5.0, 16.0, 16.0) * spacing, glm::dvec3(1.0, 0.0, 0.0)}; }

double alphaOver(double length) { return 1.0 - std::exp(-kTau * length); }

}  // namespace

TEST_CASE("a clip plane through a constant slab leaves the closed form of the remaining length", "[clip]") {
  const RayCaster caster = slab();
  for (Integrator integrator : {Integrator::Fast, Integrator::Reference}) {
    // Unclipped: 32 voxels.
    const RayResult full = caster.traceRay(alongX(), options({}, integrator));
    CHECK(full.rgba.a == Approx(alphaOver(32.0)).epsilon(1e-5));
    // Keep x >= 10: 22 voxels, and only their samples are taken.
    ClipOptions plane;
    plane.planes = {glm::dvec4(1.0, 0.0, 0.0, -10.0)};
    const RayResult cut = caster.traceRay(alongX(), options(plane, integrator));
    CHECK(cut.rgba.a == Approx(alphaOver(22.0)).epsilon(1e-5));
    CHECK(cut.samples == 44);
    // Two planes: 10 <= x <= 25.5.
    plane.planes.push_back(glm::dvec4(-1.0, 0.0, 0.0, 25.5));
    CHECK(caster.traceRay(alongX(), options(plane, integrator)).rgba.a == Approx(alphaOver(15.5)).epsilon(1e-5));
    // A plane the ray runs parallel to, on the cut-away side: nothing.
    ClipOptions away;
    away.planes = {glm::dvec4(0.0, 1.0, 0.0, -20.0)};  // keeps y >= 20; the ray is at y = 16
    CHECK(caster.traceRay(alongX(), options(away, integrator)).samples == 0);
    // An index-space box.
    ClipOptions box;
    box.box = ClipOptions::Box{glm::dvec3(4.0, 0.0, 0.0), glm::dvec3(12.0, 32.0, 32.0), false};
    CHECK(caster.traceRay(alongX(), options(box, integrator)).rgba.a == Approx(alphaOver(8.0)).epsilon(1e-5));
  }
}

TEST_CASE("clip boxes and planes are in world space where the spacing is not one", "[clip]") {
  // Spacing 2: the slab spans 64 world units; tau is per voxel (index) length.
  const RayCaster caster = slab(glm::dvec3(2.0));
  ClipOptions world;
  world.box = ClipOptions::Box{glm::dvec3(20.0, -100.0, -100.0), glm::dvec3(100.0, 100.0, 100.0), true};
  // World x >= 20 is index x >= 10: 22 voxels remain.
  CHECK(caster.traceRay(alongX(2.0), options(world)).rgba.a == Approx(alphaOver(22.0)).epsilon(1e-5));
  ClipOptions plane;
  plane.planes = {glm::dvec4(1.0, 0.0, 0.0, -20.0)};
  CHECK(caster.traceRay(alongX(2.0), options(plane)).rgba.a == Approx(alphaOver(22.0)).epsilon(1e-5));
}

TEST_CASE("clipped images are bit for bit the same at any thread count and with or without skipping", "[clip]") {
  const RayCaster caster = slab();
  const Camera camera = Camera::perspective({60, 50, 70}, {16, 16, 16}, {0, 1, 0}, 40.0);
  ClipOptions clip;
  clip.planes = {glm::dvec4(1.0, 1.0, 0.0, -30.0)};
  clip.box = ClipOptions::Box{glm::dvec3(2.0), glm::dvec3(28.0), false};
  RenderOptions o = options(clip);
  const auto all = caster.render(camera, 32, 32, o);
  CHECK(all.stats.clipped);
  o.execution.threads = 1;
  const auto one = caster.render(camera, 32, 32, o);
  o.engine.skipEmpty = false;
  const auto unskipped = caster.render(camera, 32, 32, o);
  CHECK(sameImage(all.image, one.image));
  CHECK(sameImage(all.image, unskipped.image));
  // The clip took samples away.
  CHECK(all.stats.samples < caster.render(camera, 32, 32, options({})).stats.samples);
}

TEST_CASE("bad clip options are refused", "[clip]") {
  const RayCaster caster = slab();
  ClipOptions zero;
  zero.planes = {glm::dvec4(0.0, 0.0, 0.0, 1.0)};
  CHECK_THROWS_AS(caster.traceRay(alongX(), options(zero)), std::invalid_argument);
  ClipOptions many;
  many.planes.assign(kMaxClipPlanes + 1, glm::dvec4(1.0, 0.0, 0.0, 0.0));
  CHECK_THROWS_AS(caster.traceRay(alongX(), options(many)), std::invalid_argument);
  ClipOptions nan;
  nan.box = ClipOptions::Box{glm::dvec3(std::nan("")), glm::dvec3(1.0), false};
  CHECK_THROWS_AS(caster.traceRay(alongX(), options(nan)), std::invalid_argument);
}

TEST_CASE("a cut face is shaded by its plane's normal, fading into the data's shading behind it", "[clip]") {
  // An opaque constant slab (no gradient: unshaded inside) cut by a tilted plane through its
  // centre, seen along -z with a headlight: the face has n.l = 0.8.
  std::vector<float> v(33u * 33u * 33u, 100.0f);
  const double tau = 5.0;
  const RayCaster caster(makeDenseVolume({33, 33, 33}, v, "slab"),
                         TransferFunction({{0.0, {1, 1, 1}, tau}, {255.0, {1, 1, 1}, tau}}, {0, 255}, "opaque"));
  const Material m{0.2, 0.6, 0.3, 10.0};
  const double face = m.ambient + m.diffuse * 0.8 + m.specular * std::pow(0.8, 10.0);
  // Behind the face the colour fades from the face's shading to unshaded (1) over one voxel:
  // C = S + (1 - S) E[min(X, 1)] with X ~ Exp(tau), E[min(X, 1)] = (1 - e^-tau) / tau.
  const double expected = face + (1.0 - face) * (1.0 - std::exp(-tau)) / tau;
  ClipOptions clip;
  clip.planes = {glm::dvec4(0.0, -0.6, -0.8, 0.6 * 16.0 + 0.8 * 16.0)};  // keeps 0.6 y + 0.8 z <= 22.4
  for (Integrator integrator : {Integrator::Fast, Integrator::Reference}) {
    RenderOptions o = options(clip, integrator);
    o.step = UniformStep{0.01};
    o.shading.enabled = true;
    o.shading.material = m;
    const RayResult r = caster.traceRay({glm::dvec3(16.0, 16.0, 80.0), glm::dvec3(0.0, 0.0, -1.0)}, o);
    REQUIRE(r.rgba.a > 0.99f);
    INFO("integrator " << int(integrator) << ": " << r.rgba.r / r.rgba.a << " expected " << expected);
    CHECK(r.rgba.r / r.rgba.a == Approx(expected).epsilon(0.01));
    // Unclipped, the ray enters through the domain's face: no cut, unshaded (no gradient).
    RenderOptions plain = o;
    plain.clip = {};
    const RayResult u = caster.traceRay({glm::dvec3(16.0, 16.0, 80.0), glm::dvec3(0.0, 0.0, -1.0)}, plain);
    CHECK(u.rgba.r / u.rgba.a == Approx(1.0).epsilon(1e-4));
  }
}

TEST_CASE("a camera's own clip region renders like the same region in the options", "[clip]") {
  const RayCaster caster = slab();
  const Camera camera = Camera::perspective({60, 50, 70}, {16, 16, 16}, {0, 1, 0}, 40.0);
  ClipOptions clip;
  clip.planes = {glm::dvec4(1.0, 1.0, 0.0, -30.0)};
  clip.box = ClipOptions::Box{glm::dvec3(2.0), glm::dvec3(28.0), false};
  const auto viaOptions = caster.render(camera, 24, 24, options(clip));
  const auto viaCamera = caster.render(camera.withClip(clip), 24, 24, options({}));
  CHECK(viaCamera.stats.clipped);
  CHECK(sameImage(viaOptions.image, viaCamera.image));
  CHECK(viaOptions.stats.samples == viaCamera.stats.samples);
  // Both together: the intersection (here the camera's plane cuts further).
  ClipOptions more;
  more.planes = {glm::dvec4(-1.0, 0.0, 0.0, 12.0)};  // x <= 12
  const auto both = caster.render(camera.withClip(more), 24, 24, options(clip));
  CHECK(both.stats.samples < viaOptions.stats.samples);
}
