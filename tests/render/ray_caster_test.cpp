#include <nyqvol/data/vdb_grid.h>
#include <nyqvol/output/stats_json.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/presets.h>
#include <nyqvol/theory/transfer_function_2d.h>
#include "render/derived/analysis_internals.h"
#include "render/derived/chunked_grid.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <functional>

using namespace nyqvol;

namespace {

// The slab composites exactly for any step (constant segments), so only float storage of the
// image is left: 1e-6 relative is the issue's bound and ~10 float ulps.
constexpr double kClosedFormRelative = 1e-6;
/// The float integrator's tolerance: float compositing over up to ~2,300 segments (n eps).
constexpr double kFastClosedFormRelative = 2e-4;

TransferFunction constantTf(glm::vec3 color, double tau) {
  return TransferFunction({{0.0, color, tau}}, {0.0, 1.0}, "constant");
}

/// An orthographic camera looking along +z at (x, y), one pixel.
Camera lookAlongZ(double x, double y) { return Camera::orthographic({x, y, -5.0}, {x, y, 0.0}, {0.0, 1.0, 0.0}, 1.0); }

RenderOptions uniform(double step) {
  RenderOptions o;
  o.step = UniformStep{step};
  return o;
}

}  // namespace

TEST_CASE("an orthographic ray through a constant slab matches the closed form at any step", "[ray_caster]") {
  constexpr int kDepth = 24;  // slab length L = kDepth - 1 voxels
  const Volume slab = makeConstant({5, 5, kDepth}, 1.0f);
  const glm::vec3 k(0.9f, 0.5f, 0.2f);
  const double tau = 0.07;
  const RayCaster caster(slab, constantTf(k, tau));
  const double L = kDepth - 1;
  const double alpha = 1.0 - std::exp(-tau * L);
  for (const Integrator integrator : {Integrator::Reference, Integrator::Fast})
    for (const double step : {0.01, 0.02, 0.37, 1.0, 7.0}) {
      // Below kFastMinStepVoxels the fast path hands the render to the reference.
      const bool fast = integrator == Integrator::Fast && step >= kFastMinStepVoxels;
      INFO((integrator == Integrator::Fast ? "fast" : "reference") << " integrator requested, step " << step);
      RenderOptions o = uniform(step);
      o.engine.integrator = integrator;
      const auto result = caster.render(lookAlongZ(2.0, 2.0), 1, 1, o);
      CHECK(result.stats.integrator == (fast ? "fast" : "reference"));
      const glm::vec4 px = result.image.at(0, 0);
      const double tolerance = fast ? kFastClosedFormRelative : kClosedFormRelative;
      CHECK(px.w == Approx(alpha).epsilon(tolerance));
      CHECK(px.x == Approx(k.x * alpha).epsilon(tolerance));
      CHECK(px.y == Approx(k.y * alpha).epsilon(tolerance));
      CHECK(px.z == Approx(k.z * alpha).epsilon(tolerance));
      CHECK(result.stats.samples == std::uint64_t(std::ceil(L / step - 1e-9)));
      CHECK(result.stats.samplesNonzero == result.stats.samples);
    }
}

namespace {

/// Reference for a ray along z through a ramp f(z) = slope * z on [0, L]: the emission-absorption
/// integral by composite Simpson on a fine grid of the analytic integrand.
glm::dvec4 rampReference(const TransferFunction& tf, double slope, double L) {
  constexpr int kIntervals = 200000;
  const double h = L / kIntervals;
  double opticalDepth = 0.0;
  glm::dvec3 color(0.0);
  auto integrand = [&](double z, double depth) {
    const TfSample s = tf(float(slope * z));
    return glm::dvec4(glm::dvec3(s.color) * double(s.extinction) * std::exp(-depth), s.extinction);
  };
  // March interval by interval; depth at the interval's points by Simpson of tau as well.
  for (int i = 0; i < kIntervals; ++i) {
    const double z0 = i * h, zm = z0 + 0.5 * h, z1 = z0 + h;
    const double t0 = tf.extinction(float(slope * z0)), tm = tf.extinction(float(slope * zm)),
                 t1 = tf.extinction(float(slope * z1));
    const double depthM = opticalDepth + 0.5 * h * (t0 + tm) / 2.0;
    const double depth1 = opticalDepth + h * (t0 + 4.0 * tm + t1) / 6.0;
    const glm::dvec4 a = integrand(z0, opticalDepth), b = integrand(zm, depthM), c = integrand(z1, depth1);
    color += h * (glm::dvec3(a) + 4.0 * glm::dvec3(b) + glm::dvec3(c)) / 6.0;
    opticalDepth = depth1;
  }
  return glm::dvec4(color, 1.0 - std::exp(-opticalDepth));
}

}  // namespace

TEST_CASE("a ray through a linear ramp matches a numerically integrated reference", "[ray_caster]") {
  constexpr int kDepth = 41;
  // data units per voxel: f runs 0..92 along the ray; the kinks of the transfer function fall
  // between segment boundaries of the steps used below
  const double slope = 2.3;
  const Volume ramp = makeRamp({3, 3, kDepth}, {0.0f, 0.0f, float(slope)}, 0.0f);
  const TransferFunction tf({{10.0, {0.2f, 0.4f, 1.0f}, 0.0},
                             {40.0, {1.0f, 0.6f, 0.2f}, 0.15},
                             {70.0, {1.0f, 1.0f, 1.0f}, 0.02},
                             {90.0, {0.5f, 0.5f, 0.5f}, 0.3}},
                            {0.0, 100.0}, "ramp");
  const RayCaster caster(ramp, tf);
  const glm::dvec4 ref = rampReference(tf, slope, kDepth - 1);
  // Midpoint segments are second order: at step 0.02 the error is ~1e-6 of the values here.
  constexpr double kFineStepRelative = 1e-4;
  const glm::vec4 fine = caster.render(lookAlongZ(1.0, 1.0), 1, 1, uniform(0.02)).image.at(0, 0);
  for (int c = 0; c < 4; ++c) CHECK(fine[c] == Approx(ref[c]).epsilon(kFineStepRelative));

  // Second order overall: an eighth of the step cuts the colour error by far more than eight.
  // (Between single halvings the ratio wanders, because the transfer function's kinks fall at
  // different places within the segments.)
  const auto error = [&](double step) {
    const glm::vec4 px = caster.render(lookAlongZ(1.0, 1.0), 1, 1, uniform(step)).image.at(0, 0);
    return std::abs(double(px.x) - ref.x);
  };
  const double coarse = error(0.4), fine8 = error(0.05);
  INFO("error at step 0.4: " << coarse << ", at 0.05: " << fine8);
  CHECK(coarse > 16.0 * fine8);
}

TEST_CASE("renders on 1, 2 and many threads are identical bit for bit", "[ray_caster]") {
  const Volume ml = makeMarschnerLobb(41);
  const TransferFunction tf(
      {{0.2, {0.1f, 0.3f, 1.0f}, 0.0}, {0.5, {1.0f, 0.8f, 0.3f}, 0.4}, {0.8, {1.0f, 1.0f, 1.0f}, 0.05}}, {0.0, 1.0},
      "ml");
  const RayCaster caster(ml, tf);
  const Camera camera = Camera::orbit({0, 0, 0}, {40, 40, 40}, 30.0, 25.0, 1.0);
  RenderOptions options = uniform(0.37);
  options.execution.tileSize = 8;
  options.execution.threads = 1;
  const auto serial = caster.render(camera, 64, 48, options);
  REQUIRE(serial.stats.samplesNonzero > 0);
  for (const int threads : {2, 8}) {
    options.execution.threads = threads;
    const auto parallel = caster.render(camera, 64, 48, options);
    CHECK(parallel.image == serial.image);
    CHECK(parallel.stats.samples == serial.stats.samples);
    CHECK(parallel.stats.samplesNonzero == serial.stats.samplesNonzero);
    CHECK(parallel.stats.marchedLength == serial.stats.marchedLength);
  }
  // and again: repeated runs do not change
  options.execution.threads = 0;
  CHECK(caster.render(camera, 64, 48, options).image == serial.image);
}

TEST_CASE("early termination stops rays below the threshold and errs by at most T times the colour", "[ray_caster]") {
  const Volume slab = makeConstant({5, 5, 64}, 1.0f);
  const RayCaster caster(slab, constantTf({1.0f, 1.0f, 1.0f}, 0.5));
  RenderOptions exact = uniform(0.25);
  exact.earlyExitThreshold = 0.0;
  RenderOptions early = exact;
  early.earlyExitThreshold = 0.01;
  const auto a = caster.render(lookAlongZ(2.0, 2.0), 1, 1, exact);
  const auto b = caster.render(lookAlongZ(2.0, 2.0), 1, 1, early);
  CHECK(b.stats.raysTerminatedEarly == 1);
  CHECK(a.stats.raysTerminatedEarly == 0);
  CHECK(b.stats.samples < a.stats.samples);
  CHECK(b.image.at(0, 0).w >= 1.0f - 0.01f);
  CHECK(std::abs(a.image.at(0, 0).x - b.image.at(0, 0).x) <= 0.01);
}

TEST_CASE("the ray is clipped to the domain box, robustly for axis-parallel and grazing rays", "[ray_caster]") {
  const glm::dvec3 lo(0.0), hi(10.0, 5.0, 3.0);
  auto span = clipRayToBox({-1.0, 2.0, 1.0}, {1.0, 0.0, 0.0}, lo, hi);
  REQUIRE(span);
  CHECK(span->first == Approx(1.0).margin(1e-12));
  CHECK(span->second == Approx(11.0).margin(1e-12));
  // inside: starts at 0
  span = clipRayToBox({5.0, 2.0, 1.0}, {0.0, 0.0, 1.0}, lo, hi);
  REQUIRE(span);
  CHECK(span->first == 0.0);
  CHECK(span->second == Approx(2.0).margin(1e-12));
  // along a face and along an edge: inside (faces belong to the domain)
  CHECK(clipRayToBox({-1.0, 5.0, 1.0}, {1.0, 0.0, 0.0}, lo, hi));
  CHECK(clipRayToBox({-1.0, 5.0, 3.0}, {1.0, 0.0, 0.0}, lo, hi));
  // just outside a face, parallel: a miss
  CHECK_FALSE(clipRayToBox({-1.0, 5.0 + 1e-9, 1.0}, {1.0, 0.0, 0.0}, lo, hi));
  // pointing away, behind the box
  CHECK_FALSE(clipRayToBox({-1.0, 2.0, 1.0}, {-1.0, 0.0, 0.0}, lo, hi));
  // a diagonal miss
  CHECK_FALSE(clipRayToBox({-1.0, 6.0, 1.0}, glm::normalize(glm::dvec3(1.0, 0.2, 0.0)), lo, hi));
}

TEST_CASE("steps count index-space voxels, whatever the voxel spacing", "[ray_caster]") {
  const std::vector<float> values(6 * 6 * 12, 1.0f);
  const Volume unit = makeDenseVolume({6, 6, 12}, values, "unit");
  const Volume stretched = makeDenseVolume({6, 6, 12}, values, "stretched", {3.0, 3.0, 0.5}, {100.0, -7.0, 2.0});
  const TransferFunction tf = constantTf({1.0f, 0.5f, 0.5f}, 0.05);
  const auto a = RayCaster(unit, tf).render(lookAlongZ(2.5, 2.5), 1, 1, uniform(0.5));
  const auto b =
      RayCaster(stretched, tf)
          .render(Camera::orthographic({107.5, 0.5, -10.0}, {107.5, 0.5, 0.0}, {0, 1, 0}, 1.0), 1, 1, uniform(0.5));
  CHECK(b.stats.samples == a.stats.samples);
  CHECK(b.image.at(0, 0).w == Approx(a.image.at(0, 0).w).epsilon(kClosedFormRelative));
}

TEST_CASE("invalid render requests are refused", "[ray_caster]") {
  const RayCaster caster(makeConstant({2, 2, 2}, 0.0f), constantTf({1, 1, 1}, 0.1));
  const Camera camera = lookAlongZ(0.5, 0.5);
  CHECK_THROWS_AS(caster.render(camera, 0, 10, uniform(0.5)), std::invalid_argument);
  CHECK_THROWS_AS(caster.render(camera, 10, 10, uniform(0.0)), std::invalid_argument);
  CHECK_THROWS_AS(caster.render(camera, 10, 10, uniform(-1.0)), std::invalid_argument);
  CHECK_THROWS_AS(caster.render(camera, 10, 10, uniform(std::nan(""))), std::invalid_argument);
  RenderOptions bad = uniform(0.5);
  bad.earlyExitThreshold = 1.5;
  CHECK_THROWS_AS(caster.render(camera, 10, 10, bad), std::invalid_argument);
  bad = uniform(0.5);
  bad.execution.threads = -2;
  CHECK_THROWS_AS(caster.render(camera, 10, 10, bad), std::invalid_argument);
}

TEST_CASE("render statistics are serialised with the conventions' fields", "[ray_caster]") {
  const RayCaster caster(makeConstant({4, 4, 4}, 1.0f), constantTf({1, 1, 1}, 0.1));
  const auto r = caster.render(lookAlongZ(1.5, 1.5), 3, 2, uniform(0.5));
  const nlohmann::ordered_json json = statsJson(r.stats);
  for (const char* key : {"mode", "step_voxels", "rays", "samples", "samples_nonzero", "samples_skipped",
                          "render_seconds", "setup_seconds", "threads", "early_exit_threshold", "samples_per_second"})
    CHECK(json.contains(key));
  CHECK(json.at("rays") == 6);
  CHECK(r.stats.rays == 6);
  CHECK(r.stats.mode == "uniform");
}

TEST_CASE("pre-integrated rendering matches the closed form for a constant slab at any step", "[ray_caster]") {
  constexpr int kDepth = 24;
  const Volume slab = makeConstant({5, 5, kDepth}, 1.0f);
  const glm::vec3 k(0.9f, 0.5f, 0.2f);
  const double tau = 0.07;
  const RayCaster caster(slab, constantTf(k, tau));
  const double alpha = 1.0 - std::exp(-tau * (kDepth - 1));
  // The table stores float entries, composited over up to 70 segments.
  constexpr double kTableRelative = 1e-5;
  for (const double step : {0.37, 1.0, 7.0}) {
    RenderOptions o;
    o.step = PreintegratedStep{step};
    const glm::vec4 px = caster.render(lookAlongZ(2.0, 2.0), 1, 1, o).image.at(0, 0);
    INFO("step " << step);
    CHECK(px.w == Approx(alpha).epsilon(kTableRelative));
    CHECK(px.x == Approx(k.x * alpha).epsilon(kTableRelative));
  }
}

TEST_CASE("pre-integration beats post-classified sampling at a coarse step on a ramp", "[ray_caster]") {
  const Volume ramp = makeRamp({3, 3, 41}, {0.0f, 0.0f, 2.3f}, 0.0f);
  const TransferFunction tf({{10.0, {0.2f, 0.4f, 1.0f}, 0.0},
                             {40.0, {1.0f, 0.6f, 0.2f}, 0.15},
                             {70.0, {1.0f, 1.0f, 1.0f}, 0.02},
                             {90.0, {0.5f, 0.5f, 0.5f}, 0.3}},
                            {0.0, 100.0}, "ramp");
  const RayCaster caster(ramp, tf);
  RenderOptions fine = uniform(0.005);
  // The table's value-domain step 1/(2 q v_g) must resolve the kinks the ray crosses; at the
  // default q = 4 it leaves ~6e-4 here (at any step), at 16 far less.
  constexpr double kTableQ = 16.0;
  const glm::vec4 ref = caster.render(lookAlongZ(1.0, 1.0), 1, 1, fine).image.at(0, 0);
  for (const double step : {2.0, 4.0}) {
    RenderOptions pre;
    pre.step = PreintegratedStep{step, 512, kTableQ};
    const glm::vec4 p = caster.render(lookAlongZ(1.0, 1.0), 1, 1, pre).image.at(0, 0);
    const glm::vec4 u = caster.render(lookAlongZ(1.0, 1.0), 1, 1, uniform(step)).image.at(0, 0);
    double ep = 0.0, eu = 0.0;
    for (int c = 0; c < 4; ++c) {
      ep = std::max(ep, double(std::abs(p[c] - ref[c])));
      eu = std::max(eu, double(std::abs(u[c] - ref[c])));
    }
    INFO("step " << step << ": pre-integrated error " << ep << ", post-classified " << eu);
    CHECK(ep < eu / 4.0);
  }
}

namespace {

double snrOf(const Image& truth, const Image& test) {
  double s = 0.0, n = 0.0;
  for (std::size_t i = 0; i < truth.pixels().size(); ++i)
    for (int c = 0; c < 4; ++c) {
      const double x = truth.pixels()[i][c], d = x - test.pixels()[i][c];
      s += x * x;
      n += d * d;
    }
  return 10.0 * std::log10(std::sqrt(s) / std::sqrt(n));
}

}  // namespace

TEST_CASE("a 2D transfer function that varies only with the value renders and steps like the 1D one", "[ray_caster]") {
  const Volume ml = makeMarschnerLobb(33);
  const TransferFunction tf(
      {{0.2, {0.1f, 0.3f, 1.0f}, 0.0}, {0.5, {1.0f, 0.8f, 0.3f}, 0.4}, {0.8, {1.0f, 1.0f, 1.0f}, 0.05}}, {0.0, 1.0},
      "ml");
  const RayCaster one(ml, tf);
  const RayCaster two(ml, TransferFunction2D(tf, {0.0, 8.0}));
  const Camera camera = Camera::orbit({0, 0, 0}, {32, 32, 32}, 30.0, 20.0, 1.0);
  const auto a = one.render(camera, 24, 24, uniform(0.5));
  const auto b = two.render(camera, 24, 24, uniform(0.5));
  CHECK(snrOf(a.image, b.image) > 60.0);  // the same function, evaluated through another path
  RenderOptions g;
  g.step = GlobalNyquistStep{2.0};
  // v along the value axis from the 2D raster spectrum vs the 1D spectrum: ~0.1% apart.
  constexpr double kRasterBandwidth = 0.02;
  CHECK(two.render(camera, 4, 4, g).stats.stepVoxels ==
        Approx(one.render(camera, 4, 4, g).stats.stepVoxels).epsilon(kRasterBandwidth));
  RenderOptions bad;
  bad.step = KrausStep{};
  CHECK_THROWS_AS(two.render(camera, 4, 4, bad), std::invalid_argument);
}

TEST_CASE("adaptive rendering with a 2D transfer function converges to its fine-step truth", "[ray_caster]") {
  const Volume ml = makeMarschnerLobb(33);
  const RayCaster caster(ml, TransferFunction2D::load(resolveTransferFunction("tooth_2d")));
  (void)caster;
  // A boundary-picking 2D function on Marschner-Lobb: value shell x gradient band.
  const std::string json = R"({"kind": "2d", "value_domain": [0, 1], "gradient_domain": [0, 0.2],
      "primitives": [{"type": "gaussian", "center": [0.5, 0.08], "sigma": [0.08, 0.04],
                      "color": [1.0, 0.6, 0.2], "extinction": 0.6}]})";
  const RayCaster two(ml, TransferFunction2D::parse(json, "ml boundary"));
  const Camera camera = Camera::orbit({0, 0, 0}, {32, 32, 32}, 30.0, 20.0, 1.0);
  const auto truth = two.render(camera, 24, 24, uniform(1.0 / 16.0));
  double last = -1.0;
  for (const double q : {0.5, 2.0, 8.0}) {
    RenderOptions o;
    o.step = AdaptiveStep{q, 4};
    const auto r = two.render(camera, 24, 24, o);
    const double snr = snrOf(truth.image, r.image);
    INFO("q " << q << ": SNR " << snr << " with " << r.stats.samples << " samples");
    CHECK(snr > last);
    last = snr;
  }
  CHECK(last > 35.0);
}

TEST_CASE("a sparse grid with a huge bounding box renders without allocating the box densely", "[ray_caster]") {
  openvdb::initialize();
  auto grid = openvdb::FloatGrid::create(0.0f);
  auto acc = grid->getAccessor();
  acc.setValue(openvdb::Coord(0, 0, 0), 1.0f);
  acc.setValue(openvdb::Coord(3000, 3000, 3000), 1.0f);  // a 27e9-voxel box: 108 GB as floats
  const Volume v = volumeFromGrid(grid, "huge");
  REQUIRE(std::uint64_t(v.dims().x) * v.dims().y * v.dims().z > kMaxDenseVoxels);
  const RayCaster caster(v, constantTf({1, 1, 1}, 0.1));
  const Camera camera = Camera::orthographic({0.0, 0.0, -10.0}, {0.0, 0.0, 0.0}, {0, 1, 0}, 2.0);
  RenderOptions o = uniform(0.5);
  // The fast path reads the chunked copy: two chunks around the two voxels, the background
  // between them (tau 0.1 here: sampled, not skipped) read without touching a voxel, until the
  // rays turn opaque.
  const auto r = caster.render(camera, 2, 2, o);
  CHECK(r.stats.sampler == "chunked");
  CHECK(r.stats.samples > 0);
  const auto chunked = chunkedVolume(caster.analysis());
  CHECK(chunked->chunks.size() == 2);
  CHECK(chunked->pool.memoryBytes() < 100000);
  // The reference integrator walks the tree, every sample of ~3000 voxels per ray.
  o.engine.integrator = Integrator::Reference;
  const auto tree = caster.render(camera, 2, 2, o);
  CHECK(tree.stats.sampler == "openvdb");
  CHECK_FALSE(tree.stats.skipping);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 2; ++x)
      for (int c = 0; c < 4; ++c) CHECK(r.image.at(x, y)[c] == Approx(tree.image.at(x, y)[c]).epsilon(1e-4));
  // The paper's adaptive bound runs on the chunked copy; the composite bound needs v_f: refused.
  o.engine.integrator = Integrator::Fast;
  o.step = AdaptiveStep{kDefaultOversampling, kDefaultWindowVoxels, kDefaultMinStepVoxels, AdaptiveBound::Paper};
  CHECK(caster.render(camera, 2, 2, o).stats.sampler == "chunked");
  o.step = AdaptiveStep{};
  CHECK_THROWS_AS(caster.render(camera, 2, 2, o), std::invalid_argument);
}

TEST_CASE("memoryEstimate counts the image and the derived data a render has still to build", "[ray_caster]") {
  const Volume ml = makeMarschnerLobb(33);
  const TransferFunction tf({{0.2, {0.1f, 0.3f, 1.0f}, 0.0}, {0.5, {1.0f, 0.8f, 0.3f}, 0.4}}, {0.0, 1.0}, "ml");
  const Camera camera = Camera::orbit({0, 0, 0}, {32, 32, 32}, 30.0, 20.0, 1.0);
  const double image = 24.0 * 20.0 * sizeof(glm::vec4);
  const double dense = 33.0 * 33.0 * 33.0 * sizeof(float);
  const double grid = double(ml.memoryBytes());
  {
    // Uniform through the tree, no skipping: the image only.
    RenderOptions o = uniform(0.5);
    o.engine.sampler = SamplerKind::OpenVdb;
    o.engine.skipEmpty = false;
    CHECK(RayCaster(ml, tf).memoryEstimate(24, 20, o) == image);
  }
  {
    // Adaptive, dense: the dense copy, the macro-cells and the per-cell gradient maxima (9 + 8
    // bytes per cell), the gradient and filtered grids and the filtered dense copy; after one
    // render they are cached and only the image is left.
    const RayCaster caster(ml, tf);
    RenderOptions o;
    o.step = AdaptiveStep{kDefaultOversampling, kDefaultWindowVoxels, kDefaultMinStepVoxels, AdaptiveBound::Paper};
    o.engine.integrator = Integrator::Reference;
    const double first = caster.memoryEstimate(24, 20, o);
    CHECK(first == Approx(image + 2.0 * dense + 2.0 * grid + 33.0 * 33.0 * 33.0 / 512.0 * 17.0));
    caster.render(camera, 24, 20, o);
    CHECK(caster.memoryEstimate(24, 20, o) == image);
    o.step = AdaptiveStep{2.0, 8, kDefaultMinStepVoxels, AdaptiveBound::Paper};  // another window: one more
                                                                                 // filtered grid and dense copy
    CHECK(caster.memoryEstimate(24, 20, o) == Approx(image + grid + dense));
  }
  {
    // Adaptive on the fast path: the dense copy, the macro-cells and the per-cell gradient
    // maxima built from it (no gradient grid, no max filter, no dense gradient).
    const RayCaster caster(ml, tf);
    RenderOptions o;
    o.step = AdaptiveStep{kDefaultOversampling, kDefaultWindowVoxels, kDefaultMinStepVoxels, AdaptiveBound::Paper};
    CHECK(caster.memoryEstimate(24, 20, o) == Approx(image + dense + 33.0 * 33.0 * 33.0 / 512.0 * 17.0));
    const auto r = caster.render(camera, 24, 20, o);
    CHECK(r.stats.integrator == "fast");
    CHECK(caster.memoryEstimate(24, 20, o) == image);
    // The composite bound adds v_f (its spectral pass holds a dense copy).
    o.step = AdaptiveStep{};
    CHECK(caster.memoryEstimate(24, 20, o) == Approx(image + dense));
  }
  {
    RenderOptions o;
    // Pre-integration skips empty cells too: the dense copy, the macro-cells and the table.
    o.step = PreintegratedStep{1.0, 512};
    CHECK(RayCaster(ml, tf).memoryEstimate(24, 20, o) ==
          Approx(image + dense + 33.0 * 33.0 * 33.0 / 512.0 * 9.0 + 512.0 * 512.0 * sizeof(glm::vec4)));
    o.engine.skipEmpty = false;
    CHECK(RayCaster(ml, tf).memoryEstimate(24, 20, o) == Approx(image + dense + 512.0 * 512.0 * sizeof(glm::vec4)));
  }
  RenderOptions bad = uniform(-1.0);
  CHECK_THROWS_AS(RayCaster(ml, tf).memoryEstimate(24, 20, bad), std::invalid_argument);
  CHECK_THROWS_AS(RayCaster(ml, tf).memoryEstimate(0, 20, uniform(0.5)), std::invalid_argument);
}

TEST_CASE("the library's option names parse back and a misspelt one is refused naming the choices", "[ray_caster]") {
  CHECK(parseSamplerKind("dense") == SamplerKind::Dense);
  CHECK(parseSamplerKind("openvdb") == SamplerKind::OpenVdb);
  CHECK_THROWS_WITH(parseSamplerKind("tree"), Catch::Contains("sampler 'tree': must be dense or openvdb"));
  for (const AdaptiveBound b : {AdaptiveBound::Composite, AdaptiveBound::Paper})
    CHECK(parseAdaptiveBound(adaptiveBoundName(b)) == b);
  StepPolicyRequest request;
  request.sampling = "adaptive";
  CHECK(stepPolicyName(parseStepPolicy(request)) == "adaptive");
  request.sampling = "nyquist";
  CHECK_THROWS_WITH(parseStepPolicy(request), Catch::Contains("sampling 'nyquist'"));
}
