#include <nyqvol/evaluation/metrics.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/render/shading.h>
#include <nyqvol/theory/presets.h>

#include "support/bench_scene.h"
#include "support/images.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

using namespace nyqvol;
using nyqvol::test::sameImage;

namespace {

constexpr int kN = 64;
constexpr double kRadius = 20.0;
const glm::dvec3 kCentre(31.5);

/// A sphere as a distance field: f = R - |x - c| (positive inside), |grad f| = 1 per voxel.
Volume sphere() {
  std::vector<float> v(std::size_t(kN) * kN * kN);
  for (int z = 0; z < kN; ++z)
    for (int y = 0; y < kN; ++y)
      for (int x = 0; x < kN; ++x)
        v[(std::size_t(z) * kN + y) * kN + x] = float(kRadius - glm::length(glm::dvec3(x, y, z) - kCentre));
  return makeDenseVolume({kN, kN, kN}, v, "sphere");
}

/// A thin white shell around f = 0 (radius R to R + 0.5 on its outer side), opaque within it: the
/// outer half of the tent alone has optical depth 5 along the normal.
TransferFunction shell() {
  return TransferFunction({{-40.0, {1, 1, 1}, 0.0},
                           {-0.5, {1, 1, 1}, 0.0},
                           {0.0, {1, 1, 1}, 20.0},
                           {0.5, {1, 1, 1}, 0.0},
                           {40.0, {1, 1, 1}, 0.0}},
                          {-40, 40}, "shell");
}
/// Where the shell's opacity gathers: the middle of its outer half.
constexpr double kSurface = kRadius + 0.25;

const Material kMaterial{0.2, 0.6, 0.3, 10.0};

RenderOptions shadedOptions(Light light = {}) {
  RenderOptions o;
  o.step = UniformStep{0.05};
  o.shading.enabled = true;
  o.shading.material = kMaterial;
  o.shading.light = light;
  o.shading.gradientThreshold = 0.001;  // |grad f| = 1 is far above: full shading
  o.earlyExitThreshold = 0.0;
  return o;
}

/// Orthographic view along -z onto the sphere, 2R + 8 voxels across.
Camera frontCamera() {
  return Camera::orthographic(kCentre + glm::dvec3(0, 0, 80), kCentre, {0, 1, 0}, 2.0 * kRadius + 8.0);
}

/// The ray at distance rho from the centre (along +x in the image plane).
Ray rayAt(double rho) { return {kCentre + glm::dvec3(rho, 0.0, 80.0), glm::dvec3(0.0, 0.0, -1.0)}; }

}  // namespace

TEST_CASE("Blinn-Phong is two-sided and fades out where the gradient gives no normal", "[shading]") {
  const glm::dvec3 n = glm::normalize(glm::dvec3(1, 2, 3)), l = glm::normalize(glm::dvec3(-1, 0.5, 2));
  const glm::dvec3 h = glm::normalize(l + glm::dvec3(0, 0, 1));
  CHECK(shadingFactor(kMaterial, n, l, h) == shadingFactor(kMaterial, -n, l, h));
  CHECK(shadingFactor(kMaterial, l, l, l) == Approx(0.2 + 0.6 + 0.3));
  CHECK(normalWeight(0.0, 1.0) == 0.0);
  CHECK(normalWeight(1.0, 1.0) == 0.0);
  CHECK(normalWeight(1.5, 1.0) == Approx(0.5));
  CHECK(normalWeight(2.0, 1.0) == 1.0);
  CHECK(normalWeight(5.0, 1.0) == 1.0);
  for (double g = 1.0; g < 2.0; g += 0.1) CHECK(normalWeight(g + 0.1, 1.0) >= normalWeight(g, 1.0));
  // Below the threshold the colour is unshaded, whatever the light.
  CHECK(shadingScale(kMaterial, glm::dvec3(0.5, 0, 0), glm::dmat3(1.0), 1.0, l, h) == 1.0);
  // A headlight for a camera points back along the view.
  const Camera c = frontCamera();
  const WorldLight w = worldLight(Light{}, c);
  CHECK(w.l.z == Approx(1.0));
  CHECK(w.h.z == Approx(1.0));
  CHECK_THROWS_AS(worldLight(Light{Light::Space::World, glm::dvec3(0.0)}, c), std::invalid_argument);
}

TEST_CASE("a lit sphere matches the Lambert closed form from its centre to near its silhouette", "[shading]") {
  const RayCaster caster(sphere(), shell());
  for (Integrator integrator : {Integrator::Fast, Integrator::Reference}) {
    RenderOptions o = shadedOptions();
    o.engine.integrator = integrator;
    for (double rho : {0.0, 0.5 * kRadius, 0.8 * kRadius, 0.9 * kRadius}) {
      // Headlight: l = h = v, and the surface met has n.v = sqrt(1 - (rho/r)^2), r = kSurface.
      const RayResult r = caster.traceRay(rayAt(rho), o);
      REQUIRE(r.rgba.a > 0.9f);
      const double c = std::sqrt(1.0 - (rho / kSurface) * (rho / kSurface));
      const double expected = kMaterial.ambient + kMaterial.diffuse * c + kMaterial.specular * std::pow(c, 10.0);
      INFO("integrator " << int(integrator) << " rho " << rho << ": colour/alpha " << r.rgba.r / r.rgba.a
                         << " expected " << expected);
      // The opacity gathers within a quarter voxel or so of kSurface.
      CHECK(r.rgba.r / r.rgba.a == Approx(expected).epsilon(0.02));
    }
    // A light from +x (world) at the centre pixel: n.l = 0, n.h = cos 45.
    o.shading.light = Light{Light::Space::World, glm::dvec3(1.0, 0.0, 0.0)};
    const RayResult r = caster.traceRay(rayAt(0.0), o);
    const double expected = kMaterial.ambient + kMaterial.specular * std::pow(std::sqrt(0.5), 10.0);
    CHECK(r.rgba.r / r.rgba.a == Approx(expected).epsilon(0.02));
  }
}

TEST_CASE("two-sided lighting: a light behind the viewer and one behind the volume give one image", "[shading]") {
  const RayCaster caster(sphere(), shell());
  const Camera camera = frontCamera();
  const auto front = caster.render(camera, 32, 32, shadedOptions(Light{Light::Space::Camera, {0.3, 0.2, 1.0}}));
  const auto back = caster.render(camera, 32, 32, shadedOptions(Light{Light::Space::Camera, {-0.3, -0.2, -1.0}}));
  CHECK(front.stats.shaded);
  CHECK(sameImage(front.image, back.image) == false);  // the specular halfway vectors differ
  // Diffuse and ambient alone are two-sided exactly.
  RenderOptions a = shadedOptions(Light{Light::Space::Camera, {0.3, 0.2, 1.0}});
  RenderOptions b = shadedOptions(Light{Light::Space::Camera, {-0.3, -0.2, -1.0}});
  a.shading.material = b.shading.material = Material{0.2, 0.8, 0.0, 10.0};
  CHECK(sameImage(caster.render(camera, 32, 32, a).image, caster.render(camera, 32, 32, b).image));
}

TEST_CASE("shaded images are bit for bit the same at any thread count and with or without skipping", "[shading]") {
  const RayCaster caster(sphere(), shell());
  const Camera camera = Camera::perspective(kCentre + glm::dvec3(50, 40, 70), kCentre, {0, 1, 0}, 40.0);
  for (Integrator integrator : {Integrator::Fast, Integrator::Reference}) {
    RenderOptions o = shadedOptions();
    o.step = UniformStep{0.5};
    o.engine.integrator = integrator;
    const auto all = caster.render(camera, 40, 40, o);
    o.execution.threads = 1;
    const auto one = caster.render(camera, 40, 40, o);
    o.engine.skipEmpty = false;
    const auto unskipped = caster.render(camera, 40, 40, o);
    CHECK(all.stats.skipping);
    CHECK(sameImage(all.image, one.image));
    CHECK(sameImage(all.image, unskipped.image));
  }
}

TEST_CASE("shading follows the transfer function's material unless the options say otherwise", "[shading]") {
  const TransferFunction plain = shell();
  CHECK_FALSE(plain.material());
  const TransferFunction lit = plain.withMaterial(kMaterial);
  REQUIRE(lit.material());
  CHECK(*lit.material() == kMaterial);
  CHECK(TransferFunction::parse(lit.toJson(), "round trip").material() == lit.material());
  CHECK_THROWS_AS(plain.withMaterial(Material{0.1, -1.0, 0.0, 10.0}), std::invalid_argument);
  CHECK_THROWS_AS(TransferFunction::parse(R"({"points": [{"value": 0, "color": [1,1,1], "extinction": 1}],
                                              "shading": {"ambient": 0.1, "gloss": 3}})",
                                          "bad.json"),
                  InputError);
  const Camera camera = frontCamera();
  RenderOptions o;
  o.step = UniformStep{0.5};
  CHECK(RayCaster(sphere(), lit).render(camera, 8, 8, o).stats.shaded);
  CHECK_FALSE(RayCaster(sphere(), plain).render(camera, 8, 8, o).stats.shaded);
  o.shading.enabled = false;
  CHECK_FALSE(RayCaster(sphere(), lit).render(camera, 8, 8, o).stats.shaded);
  o.shading.enabled = true;
  o.step = PreintegratedStep{};
  CHECK_THROWS_AS(RayCaster(sphere(), plain).render(camera, 8, 8, o), std::invalid_argument);
}

TEST_CASE(
    "the fast shaded tooth stays at least 10 dB above each step's own error against the reference integrator with "
    "central and precomputed normals",
    "[shading]") {
  // The shaded packets' float shading (fast_shade.h: float central differences, the specular table) against the
  // reference integrator's double central differences and std::pow, at the same step; the step's
  // own error is its reference render against a fine-step reference truth.
  const auto scene = nyqvol::test::toothScene();
  const Volume v = scene.volume();
  const Camera camera = nyqvol::test::cameraFor(v, scene);
  const RayCaster caster(v, TransferFunction::load(resolveTransferFunction("tooth_shaded")));
  constexpr int kSize = 64;
  RenderOptions o;
  o.shading.enabled = true;
  o.engine.integrator = Integrator::Reference;
  o.step = UniformStep{1.0 / 32.0};
  const auto truth = caster.render(camera, kSize, kSize, o);
  REQUIRE(truth.stats.shaded);
  for (const double step : {1.0, 0.5, 0.125}) {
    o.step = UniformStep{step};
    o.engine.integrator = Integrator::Reference;
    const auto reference = caster.render(camera, kSize, kSize, o);
    const double stepError = paperSnr(truth.image, reference.image);
    o.engine.integrator = Integrator::Fast;
    for (const char* normals : {"central", "precomputed"}) {
      o.engine.normals = normals;
      const auto fast = caster.render(camera, kSize, kSize, o);
      CHECK(fast.stats.shaded);
      CHECK(fast.stats.integrator == "fast");
      CHECK(fast.stats.simd == (simdKernels().empty() ? "off" : simdKernels().front()));  // the shaded packets
      const double fastError = paperSnr(reference.image, fast.image);
      INFO("step " << step << " " << normals << ": reference vs truth " << stepError << " dB, fast vs reference "
                   << fastError << " dB");
      CHECK(fastError >= stepError + 10.0);
    }
    o.engine.normals = "central";
  }
}

TEST_CASE("shading normals other than auto, central or precomputed are refused by name", "[shading]") {
  const auto scene = nyqvol::test::toothScene();
  const Volume v = scene.volume();
  const RayCaster caster(v, TransferFunction::load(resolveTransferFunction("tooth_shaded")));
  RenderOptions o;
  o.engine.normals = "nearest";
  REQUIRE_THROWS_WITH(caster.render(nyqvol::test::cameraFor(v, scene), 8, 8, o),
                      Catch::Contains("shading normals 'nearest': must be auto, central or precomputed"));
  REQUIRE_THROWS_WITH(caster.memoryEstimate(8, 8, o), Catch::Contains("shading normals 'nearest'"));
}

TEST_CASE("precomputed normals count 6 bytes a voxel until built and render a mapped volume as a loaded one",
          "[shading]") {
  // The precomputed gradient is a new allocation even where the dense copy is a view of a mapped
  // file; the reference integrator and unshaded renders do not build it.
  const auto scene = nyqvol::test::toothScene();
  const std::string file = nyqvol::test::dataFile("tooth_103x94x161_uint8.raw");
  LoadOptions mapped;
  mapped.map = MapMode::Always;
  const Volume loaded = loadVolume(file), view = loadVolume(file, mapped);
  REQUIRE(view.mapped());
  const Camera camera = nyqvol::test::cameraFor(loaded, scene);
  const double voxels = double(loaded.dims().x) * loaded.dims().y * loaded.dims().z;
  std::vector<Image> images;
  for (const Volume* v : {&loaded, &view}) {
    const RayCaster caster(*v, TransferFunction::load(resolveTransferFunction("tooth_shaded")));
    RenderOptions central, precomputed, automatic;
    central.engine.normals = "central";
    precomputed.engine.normals = "precomputed";
    // The default, auto, precomputes them for a domain as small as the tooth's.
    CHECK(caster.memoryEstimate(32, 32, automatic) == caster.memoryEstimate(32, 32, precomputed));
    CHECK(caster.memoryEstimate(32, 32, precomputed) - caster.memoryEstimate(32, 32, central) == Approx(6.0 * voxels));
    RenderOptions reference = precomputed, unshaded = precomputed;
    reference.engine.integrator = Integrator::Reference;
    unshaded.shading.enabled = false;
    CHECK(caster.memoryEstimate(32, 32, reference) == caster.memoryEstimate(32, 32, [] {
      RenderOptions o;
      o.engine.integrator = Integrator::Reference;
      return o;
    }()));
    CHECK(caster.memoryEstimate(32, 32, unshaded) == caster.memoryEstimate(32, 32, [] {
      RenderOptions o;
      o.shading.enabled = false;
      return o;
    }()));
    const auto r = caster.render(camera, 32, 32, precomputed);
    CHECK(r.stats.shaded);
    CHECK(caster.memoryEstimate(32, 32, precomputed) == caster.memoryEstimate(32, 32, central));  // built and kept
    images.push_back(r.image);
  }
  CHECK(sameImage(images[0], images[1]));
}
