// Numerical stress and the bad-input contract (issue 8): extreme steps, extinctions, data values,
// degenerate volumes and cameras, far-away and tiny or huge voxels, the NaN policy, transmittance
// drift, determinism, and the command line under failing disks, folders, memory and SIGINT.
// Every image must be finite, have alpha in [0,1] and colour at most the transfer function's
// largest colour times alpha; where a closed form exists the image must match it.
#include <nyqvol/core/image.h>
#include <nyqvol/data/vdb_grid.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/transfer_function.h>
#include <nyqvol/theory/transfer_function_2d.h>

#include "../../apps/nyqvol/signals.h"

#include <catch2/catch.hpp>

#include <chrono>
#include <climits>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "support/files.h"
#include "support/sanitizers.h"

using namespace nyqvol;
namespace fs = std::filesystem;

namespace {

/// Constant segments composite exactly whatever the step, so only float storage of the image and
/// the double-precision product of up to 1e6 factors are left: 1e-6 relative is ~10 float ulps.
constexpr double kClosedFormRelative = 1e-6;
/// Colour never exceeds maxColor * alpha in exact arithmetic (C = sum T k a <= max k (1 - T));
/// float storage of C and alpha leaves a few ulps of each.
constexpr double kColorBoundRelative = 1e-5;
constexpr double kColorBoundAbsolute = 1e-30;

const std::vector<double> kSteps = {1e-6, 1e-4, 1e-2, 0.3, 1.0, 7.0, 1e3};

TransferFunction constantTf(glm::vec3 color, double tau) {
  return TransferFunction({{0.0, color, tau}}, {0.0, 1.0}, "constant");
}

/// The sampling modes the ray caster offers, each with its defaults.
std::vector<StepPolicy> everyPolicy(double uniformStep = 0.5) {
  return {UniformStep{uniformStep}, GlobalNyquistStep{}, KrausStep{}, AdaptiveStep{}};
}

RenderOptions optionsFor(const StepPolicy& policy, bool jitter = false, int threads = 0) {
  RenderOptions o;
  o.step = policy;
  o.jitter = jitter;
  o.execution.threads = threads;
  return o;
}

/// An orthographic one-pixel camera whose single ray starts at `from` and runs along `dir`.
Camera rayCamera(glm::dvec3 from, glm::dvec3 dir, double height = 1.0) {
  const glm::dvec3 up = std::abs(dir.y) > 0.9 ? glm::dvec3(0.0, 0.0, 1.0) : glm::dvec3(0.0, 1.0, 0.0);
  return Camera::orthographic(from, from + dir, up, height);
}

/// The first pixel that breaks the invariants, or an empty string.
std::string imageProblem(const Image& image, const TransferFunction& tf) {
  const glm::vec3 maxColor = tf.maxColor();
  for (int row = 0; row < image.height(); ++row)
    for (int col = 0; col < image.width(); ++col) {
      const glm::vec4 px = image.at(col, row);
      std::ostringstream where;
      where << "pixel (" << col << "," << row << ") = (" << px.x << "," << px.y << "," << px.z << "," << px.w << "): ";
      for (int c = 0; c < 4; ++c)
        if (!std::isfinite(px[c])) return where.str() + "not finite";
      if (!(px.w >= 0.0f && px.w <= 1.0f)) return where.str() + "alpha outside [0,1]";
      for (int c = 0; c < 3; ++c) {
        const double bound = double(maxColor[c]) * double(px.w) * (1.0 + kColorBoundRelative) + kColorBoundAbsolute;
        if (px[c] < 0.0f) return where.str() + "negative colour";
        if (double(px[c]) > bound) return where.str() + "colour above maxColor * alpha";
      }
    }
  return {};
}

#define REQUIRE_SANE(image, tf)                           \
  do {                                                    \
    const std::string problem_ = imageProblem(image, tf); \
    INFO(problem_);                                       \
    CHECK(problem_.empty());                              \
  } while (false)

/// Checks one pixel against the closed form of a constant slab of optical depth tau * length.
void checkSlab(const glm::vec4& px, glm::vec3 k, double tau, double length) {
  const double alpha = -std::expm1(-tau * length);
  INFO("tau " << tau << ", length " << length << ": pixel (" << px.x << "," << px.y << "," << px.z << "," << px.w
              << "), expected alpha " << alpha);
  if (alpha == 0.0) {
    CHECK(px.w == 0.0f);
    CHECK(px.x == 0.0f);
    return;
  }
  CHECK(px.w == Approx(alpha).epsilon(kClosedFormRelative).margin(0.0));
  for (int c = 0; c < 3; ++c) CHECK(px[c] == Approx(k[c] * alpha).epsilon(kClosedFormRelative).margin(0.0));
}

std::string policyName(const StepPolicy& p) { return stepPolicyName(p); }

}  // namespace

TEST_CASE("uniform steps from 1e-6 to 1e3 voxels composite a constant slab exactly", "[stress]") {
  // Two voxels deep (a ray of length 1), so a step of 1e-6 is a million segments.
  const Volume slab = makeConstant({2, 2, 2}, 1.0f);
  const glm::vec3 k(0.9f, 0.5f, 0.2f);
  const double tau = 0.7;
  const TransferFunction tf = constantTf(k, tau);
  const RayCaster caster(slab, tf);
  for (const double step : kSteps)
    for (const bool jitter : {false, true}) {
      INFO("step " << step << (jitter ? ", jitter" : ""));
      const auto r = caster.render(rayCamera({0.5, 0.5, -3.0}, {0, 0, 1}), 1, 1, optionsFor(UniformStep{step}, jitter));
      checkSlab(r.image.at(0, 0), k, tau, 1.0);
      // Without jitter: ceil(L / d) segments (the last one shortened); with jitter one more at most.
      const double segments = std::ceil(1.0 / step - 1e-9);
      CHECK(double(r.stats.samples) >= segments);
      CHECK(double(r.stats.samples) <= segments + 1.0);
    }
}

TEST_CASE("extinction from 1e-30 to 1e30 matches the closed form under every policy", "[stress]") {
  constexpr int kDepth = 9;
  const Volume slab = makeConstant({3, 3, kDepth}, 1.0f);
  const glm::vec3 k(0.25f, 1.0f, 0.5f);
  // (Optical depths below ~1e-16 have their own case below.)
  for (const double tau : {0.0, 1e-10, 1e-3, 1.0, 1e3, 1e10, 1e20, 1e30}) {
    const TransferFunction tf = constantTf(k, tau);
    const RayCaster caster(slab, tf);
    for (const StepPolicy& policy : everyPolicy())
      for (const bool jitter : {false, true}) {
        INFO(policyName(policy) << (jitter ? " jitter" : "") << ", tau " << tau);
        const auto r = caster.render(rayCamera({1.0, 1.0, -2.0}, {0, 0, 1}), 1, 1, optionsFor(policy, jitter));
        checkSlab(r.image.at(0, 0), k, tau, kDepth - 1);
        const auto view = caster.render(Camera::orbit({0, 0, 0}, {2, 2, kDepth - 1}, 30, 20, 1.0), 12, 12,
                                        optionsFor(policy, jitter));
        REQUIRE_SANE(view.image, tf);
      }
  }
}

TEST_CASE("tiny optical depths keep alpha, so colour never exceeds maxColor times alpha", "[stress]") {
  // Output alpha is 1 - T with T a double product of exp(-tau d): for tau L below ~1e-16 T rounds
  // to 1 and alpha to 0, while the colour (a sum of T k alpha_i) keeps its ~k tau L. The
  // premultiplied pixel then has colour > alpha. Alpha needs the same summed form (or
  // -expm1(-sum of tau d)).
  constexpr int kDepth = 9;
  const Volume slab = makeConstant({3, 3, kDepth}, 1.0f);
  const glm::vec3 k(0.25f, 1.0f, 0.5f);
  for (const double tau : {1e-30, 1e-20, 1e-17}) {
    const TransferFunction tf = constantTf(k, tau);
    const RayCaster caster(slab, tf);
    for (const StepPolicy& policy : everyPolicy()) {
      INFO(policyName(policy) << ", tau " << tau);
      checkSlab(caster.render(rayCamera({1.0, 1.0, -2.0}, {0, 0, 1}), 1, 1, optionsFor(policy)).image.at(0, 0), k, tau,
                kDepth - 1);
    }
  }
  const Volume ramp = makeRamp({6, 6, 12}, {0.0f, 0.1f, 0.1f}, 0.0f);
  const TransferFunction tf(
      {{0.0, {0.0f, 0.0f, 1.0f}, 0.0}, {0.8, {1.0f, 0.5f, 0.0f}, 1e30}, {1.0, {1.0f, 1.0f, 1.0f}, 1e-30}}, {0.0, 2.0},
      "steep");
  REQUIRE_SANE(RayCaster(ramp, tf)
                   .render(Camera::orbit({0, 0, 0}, {5, 5, 11}, 40, 30, 1.0), 12, 12, optionsFor(UniformStep{}))
                   .image,
               tf);
}

TEST_CASE("a transfer function that ramps to an extinction of 1e30 gives sane images", "[stress]") {
  const Volume ramp = makeRamp({6, 6, 12}, {0.0f, 0.1f, 0.1f}, 0.0f);
  const TransferFunction tf(
      {{0.0, {0.0f, 0.0f, 1.0f}, 0.0}, {0.8, {1.0f, 0.5f, 0.0f}, 1e30}, {1.0, {1.0f, 1.0f, 1.0f}, 1e-3}}, {0.0, 2.0},
      "steep");
  const RayCaster caster(ramp, tf);
  for (const StepPolicy& policy : everyPolicy())
    for (const bool jitter : {false, true}) {
      INFO(policyName(policy) << (jitter ? " jitter" : ""));
      REQUIRE_SANE(
          caster.render(Camera::orbit({0, 0, 0}, {5, 5, 11}, 40, 30, 1.0), 12, 12, optionsFor(policy, jitter)).image,
          tf);
    }
}

TEST_CASE("data values from -1e30 to 1e30 render sane images under every policy", "[stress]") {
  constexpr double kHuge = 1e30;
  // f runs from -1e30 to 1e30 along z, so gradients are ~3e29 per voxel and their squares
  // overflow float.
  const Volume ramp = makeRamp({5, 5, 8}, {0.0f, 0.0f, float(2.0 * kHuge / 7.0)}, float(-kHuge));
  CHECK(ramp.minValue() == Approx(-kHuge).epsilon(1e-6));
  CHECK(ramp.maxValue() == Approx(kHuge).epsilon(1e-6));
  const TransferFunction banded(
      {{-kHuge, {1.0f, 0.0f, 0.0f}, 0.0}, {0.0, {0.0f, 1.0f, 0.0f}, 0.5}, {kHuge, {0.0f, 0.0f, 1.0f}, 0.0}},
      {-kHuge, kHuge}, "huge");
  // A constant g: v_g = 0 against max|f'| ~ 3e29 (or an overflowed gradient magnitude): 0 * inf
  // must not become a NaN step.
  const TransferFunction flat({{-kHuge, {0.5f, 0.5f, 0.5f}, 0.2}}, {-kHuge, kHuge}, "flat");
  for (const TransferFunction* tf : {&banded, &flat}) {
    const RayCaster caster(ramp, *tf);
    for (const StepPolicy& policy : everyPolicy())
      for (const bool jitter : {false, true}) {
        INFO(tf->name() << ", " << policyName(policy) << (jitter ? " jitter" : ""));
        const auto centre = caster.render(rayCamera({2.0, 2.0, -1.0}, {0, 0, 1}), 1, 1, optionsFor(policy, jitter));
        REQUIRE_SANE(centre.image, *tf);
        CHECK(centre.image.at(0, 0).w > 0.0f);
        if (tf == &flat) checkSlab(centre.image.at(0, 0), glm::vec3(0.5f), 0.2, 7.0);
        REQUIRE_SANE(
            caster.render(Camera::orbit({0, 0, 0}, {4, 4, 7}, 30, 20, 1.0), 10, 10, optionsFor(policy, jitter)).image,
            *tf);
      }
  }
}

TEST_CASE("the largest float data values render sane images under every policy", "[stress]") {
  // Differences of +-FLT_MAX overflow to inf even before squaring.
  const float big = std::numeric_limits<float>::max();
  std::vector<float> values(4 * 4 * 4);
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = (i % 3 == 0) ? big : (i % 3 == 1 ? -big : 0.0f);
  const Volume wild = makeDenseVolume({4, 4, 4}, values, "wild");
  // The widest function there is: adjacent points may be at most FLT_MAX apart (the lookup
  // interpolates in float), so [-FLT_MAX, FLT_MAX] takes a point in the middle.
  CHECK_THROWS_AS(TransferFunction({{-double(big), {1.0f, 0.0f, 0.0f}, 0.1}, {double(big), {0.0f, 0.0f, 1.0f}, 0.3}},
                                   {-double(big), double(big)}, "too wide"),
                  std::invalid_argument);
  const TransferFunction tf(
      {{-double(big), {1.0f, 0.0f, 0.0f}, 0.1}, {0.0, {0.0f, 1.0f, 0.0f}, 0.2}, {double(big), {0.0f, 0.0f, 1.0f}, 0.3}},
      {-double(big), double(big)}, "widest");
  const RayCaster caster(wild, tf);
  for (const StepPolicy& policy : everyPolicy())
    for (const bool jitter : {false, true}) {
      INFO(policyName(policy) << (jitter ? " jitter" : ""));
      REQUIRE_SANE(
          caster.render(Camera::orbit({0, 0, 0}, {3, 3, 3}, 30, 20, 1.0), 8, 8, optionsFor(policy, jitter)).image, tf);
    }
}

TEST_CASE("NaN and infinite voxels are refused by makeDenseVolume, naming the first one", "[stress]") {
  const glm::ivec3 dims(3, 2, 2);
  for (const float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                          -std::numeric_limits<float>::infinity()}) {
    std::vector<float> values(12, 1.0f);
    values[2 + 1 * 3 + 0 * 6] = bad;  // voxel (2,1,0)
    values[0 + 0 * 3 + 1 * 6] = bad;  // voxel (0,0,1): later in memory order
    const std::string what = std::isnan(bad) ? "nan" : (bad > 0 ? "inf" : "-inf");
    INFO(what);
    try {
      makeDenseVolume(dims, values, "bad");
      FAIL("accepted a volume with a " << what << " voxel");
    } catch (const std::invalid_argument& e) {
      const std::string m = e.what();
      INFO(m);
      CHECK(m.find("(2,1,0)") != std::string::npos);
      CHECK(m.find(" " + what) != std::string::npos);
      CHECK(m.find("(0,0,1)") == std::string::npos);
    }
  }
  CHECK_THROWS_AS(makeConstant({2, 2, 2}, std::numeric_limits<float>::quiet_NaN()), std::invalid_argument);
  CHECK_THROWS_AS(makeConstant({2, 2, 2}, std::numeric_limits<float>::infinity()), std::invalid_argument);
}

namespace {

fs::path scratchFolder(const std::string& name) { return test::freshFolder("stress", name); }

void writeBytes(const fs::path& path, const void* data, std::size_t size) {
  std::ofstream out(path, std::ios::binary);
  out.write(static_cast<const char*>(data), std::streamsize(size));
}

std::string loadError(const fs::path& path) {
  try {
    loadVolume(path);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(accepted)";
}

}  // namespace

TEST_CASE("NaN and infinite voxels in raw and NRRD files are refused, naming the file and voxel", "[stress]") {
  const fs::path dir = scratchFolder("nan-files");
  for (const double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                           -std::numeric_limits<double>::infinity()}) {
    const std::string what = std::isnan(bad) ? "nan" : (bad > 0 ? "inf" : "-inf");
    std::vector<float> f32(12, 2.0f);
    std::vector<double> f64(12, 2.0);
    f32[2 + 3] = float(bad);  // voxel (2,1,0)
    f64[2 + 3] = bad;
    f32[11] = float(bad);
    f64[11] = bad;
    const fs::path raw32 = dir / ("bad_3x2x2_float32.raw");
    const fs::path raw64 = dir / ("bad_3x2x2_float64.raw");
    writeBytes(raw32, f32.data(), f32.size() * sizeof(float));
    writeBytes(raw64, f64.data(), f64.size() * sizeof(double));
    const fs::path nrrd = dir / "bad.nrrd";
    {
      std::ofstream out(nrrd, std::ios::binary);
      out << "NRRD0004\ntype: float\ndimension: 3\nsizes: 3 2 2\nendian: little\nencoding: raw\n\n";
      out.write(reinterpret_cast<const char*>(f32.data()), std::streamsize(f32.size() * sizeof(float)));
    }
    for (const fs::path& p : {raw32, raw64, nrrd}) {
      const std::string m = loadError(p);
      INFO(what << ": " << m);
      CHECK(m.find(p.filename().string()) != std::string::npos);
      CHECK(m.find("(2,1,0)") != std::string::npos);
      CHECK(m.find(" " + what) != std::string::npos);
    }
  }
}

TEST_CASE("dims whose voxel count wraps around 64 bits are refused, not looped over", "[stress][fuzz]") {
  // 2097152 x 2097152 x 4194304 = 2^64 voxels: the unchecked product was 0 bytes, so an empty file
  // passed the size check and makeDenseVolume then ran (practically) forever.
  const fs::path dir = scratchFolder("wrap");
  const fs::path raw = dir / "wrap_2097152x2097152x4194304_uint8.raw";
  std::ofstream(raw, std::ios::binary).flush();
  const std::string rawError = loadError(raw);
  INFO(rawError);
  CHECK(rawError.find("2^64") != std::string::npos);
  const fs::path nrrd = dir / "wrap.nrrd";
  std::ofstream(nrrd, std::ios::binary) << "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2097152 2097152 4194304\n"
                                           "encoding: raw\n\n";
  const std::string nrrdError = loadError(nrrd);
  INFO(nrrdError);
  CHECK(nrrdError.find("2^64") != std::string::npos);
}

TEST_CASE("a gzip NRRD whose sizes need more than its data can inflate to is refused before allocating",
          "[stress][fuzz]") {
  // 1000^3 float32 is 4 GB; 20 bytes of deflate can make at most ~20 KB. The reader allocated the
  // 4 GB first (std::bad_alloc on small machines, an OOM kill on others).
  const fs::path dir = scratchFolder("gzip-claim");
  const fs::path nrrd = dir / "claim.nrrd";
  std::ofstream(nrrd, std::ios::binary)
      << "NRRD0004\ntype: float\ndimension: 3\nsizes: 1000 1000 1000\nendian: little\n"
         "encoding: gzip\n\n"
      << std::string("\x1f\x8b\x08\0\0\0\0\0\0\x03\x03\0\0\0\0\0\0\0\0\0", 20);
  const std::string m = loadError(nrrd);
  INFO(m);
  CHECK(m.find("claim.nrrd") != std::string::npos);
  CHECK(m.find("cannot hold") != std::string::npos);
}

namespace {

/// What each fuzz target does with an input (fuzz/fuzz_*.cpp), minus libFuzzer: only the
/// documented exceptions may come out.
void replayFuzzInput(const std::string& target, const std::string& bytes, const fs::path& dir) {
  const auto write = [&](const std::string& name, std::string_view content) {
    std::ofstream(dir / name, std::ios::binary | std::ios::trunc)
        .write(content.data(), std::streamsize(content.size()));
    return dir / name;
  };
  try {
    if (target == "fuzz_raw") {
      if (bytes.size() < 4) return;
      static const char* const kTypes[] = {"uint8", "int8", "uint16", "int16", "uint32", "int32", "float32", "float64"};
      const auto b = [&](int i) { return int(static_cast<unsigned char>(bytes[std::size_t(i)])); };
      const std::string name = "fuzz_" + std::to_string(1 + b(1) % 16) + "x" + std::to_string(1 + b(2) % 16) + "x" +
                               std::to_string(1 + b(3) % 16) + "_" + kTypes[b(0) % 8] + ".raw";
      // As fuzz/fuzz_raw.cpp: a 2x2 render with a function over the volume's own value range.
      const Volume volume = loadVolume(write(name, std::string_view(bytes).substr(4)));
      const double lo = volume.minValue(), hi = volume.maxValue();
      const TransferFunction tf({{lo, {0.0f, 0.0f, 1.0f}, 0.0}, {hi, {1.0f, 1.0f, 1.0f}, 0.5}},
                                {lo, hi > lo ? hi : lo + 1.0}, "fuzz");
      const glm::dvec3 boxMax = glm::dvec3(volume.dims() - 1) + 1.0;
      RenderOptions options;
      options.step = UniformStep{0.5};
      options.execution.threads = 1;
      const Image image = RayCaster(volume, tf)
                              .render(Camera::orbit({-0.5, -0.5, -0.5}, boxMax - 0.5, 30.0, 20.0, 1.0), 2, 2, options)
                              .image;
      const std::string problem = imageProblem(image, tf);
      if (!problem.empty()) throw std::runtime_error("fuzz_raw replay: " + problem);
    } else if (target == "fuzz_nrrd") {
      const auto marker = bytes.find("\xFF\xFE");
      if (marker != std::string::npos) write("data.raw", std::string_view(bytes).substr(marker + 2));
      loadVolume(
          write(marker != std::string::npos ? "fuzz.nhdr" : "fuzz.nrrd", std::string_view(bytes).substr(0, marker)));
    } else if (target == "fuzz_nifti") {
      // As fuzz/fuzz_nifti.cpp: .nii.gz when the bytes start with the gzip magic, frame 0.
      const bool gz = bytes.size() >= 2 && bytes[0] == '\x1f' && bytes[1] == '\x8b';
      LoadOptions options;
      options.frame = 0;
      loadVolume(write(gz ? "fuzz.nii.gz" : "fuzz.nii", bytes), options);
    } else if (target == "fuzz_dicom") {
      loadVolume(write("fuzz.dcm", bytes));
    } else if (target == "fuzz_tiff") {
      // As fuzz/fuzz_tiff.cpp: channel 1 when the last byte is odd.
      LoadOptions options;
      if (!bytes.empty() && (static_cast<unsigned char>(bytes.back()) & 1) != 0) options.channel = 1;
      loadVolume(write("fuzz.tif", bytes), options);
    } else if (target == "fuzz_metaimage") {
      // As fuzz/fuzz_metaimage.cpp: a .mhd and its data.raw after a 0xFF 0xFE marker, else a .mha.
      const auto marker = bytes.find("\xFF\xFE");
      if (marker != std::string::npos) write("data.raw", std::string_view(bytes).substr(marker + 2));
      loadVolume(
          write(marker != std::string::npos ? "fuzz.mhd" : "fuzz.mha", std::string_view(bytes).substr(0, marker)));
    } else if (target == "fuzz_vdb") {
      loadVolume(write("fuzz.vdb", bytes));
    } else if (target == "fuzz_tf_json") {
      TransferFunction::parse(TransferFunction::parse(bytes, "fuzz.json").toJson(), "round trip");
    } else if (target == "fuzz_tf2d_json") {
      const TransferFunction2D tf = TransferFunction2D::parse(bytes, "fuzz.json");
      const auto [v0, v1] = tf.valueDomain();
      const auto [g0, g1] = tf.gradientDomain();
      for (const double v : {-1e30, v0, 0.5 * (v0 + v1), v1, 1e30})
        for (const double g : {0.0, g0, 0.5 * (g0 + g1), g1, 1e30}) {
          const TfSample s = tf(float(v), float(g));
          if (!(s.extinction >= 0.0f) || !std::isfinite(s.extinction))
            throw std::runtime_error("fuzz_tf2d_json replay: extinction " + std::to_string(s.extinction));
        }
    } else if (target == "fuzz_camera_json") {
      Camera::parse(Camera::parse(bytes, "fuzz.json").toJson(), "round trip");
    }
  } catch (const InputError&) {
  } catch (const std::invalid_argument&) {
  }
}

}  // namespace

#if defined(__SANITIZE_ADDRESS__)
constexpr bool kAddressSanitizer = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kAddressSanitizer = true;
#else
constexpr bool kAddressSanitizer = false;
#endif
#else
constexpr bool kAddressSanitizer = false;
#endif

TEST_CASE("inputs the fuzzers found are handled with documented errors", "[stress][fuzz]") {
  const fs::path regressions = fs::path(NYQVOL_TEST_DATA_DIR).parent_path() / "tests" / "fuzz_regressions";
  const fs::path dir = scratchFolder("fuzz-replay");
  std::size_t replayed = 0;
  if (fs::is_directory(regressions))
    for (const auto& target : fs::directory_iterator(regressions)) {
      if (!target.is_directory()) continue;
      for (const auto& input : fs::directory_iterator(target.path())) {
        // oom-*: OpenVDB allocates a size read from the file; std::bad_alloc (then InputError) in a
        // normal build, but ASan reports the allocation itself and stops. ub-openvdb-*: OpenVDB
        // reads a file byte into a bool (cmake/sanitizer_ignorelist.txt); UBSan stops there.
        const std::string file = input.path().filename().string();
        if (kAddressSanitizer && (file.rfind("oom-", 0) == 0 || file.rfind("ub-openvdb-", 0) == 0)) {
          WARN("skipped under AddressSanitizer: " << input.path().filename().string());
          continue;
        }
        INFO(input.path().string());
        CHECK_NOTHROW(replayFuzzInput(target.path().filename().string(), test::slurp(input.path()), dir));
        ++replayed;
      }
    }
  // The seed corpus too: valid inputs that must stay loadable.
  const fs::path seeds = fs::path(NYQVOL_TEST_DATA_DIR).parent_path() / "fuzz" / "corpus";
  for (const auto& target : fs::directory_iterator(seeds))
    for (const auto& input : fs::directory_iterator(target.path())) {
      INFO(input.path().string());
      CHECK_NOTHROW(replayFuzzInput(target.path().filename().string(), test::slurp(input.path()), dir));
      ++replayed;
    }
  CHECK(replayed > 0);
}

TEST_CASE("constant volumes match the closed form under every policy", "[stress]") {
  const TransferFunction tf({{0.0, {0.0f, 0.0f, 0.0f}, 0.0}, {1.0, {1.0f, 0.6f, 0.2f}, 0.4}}, {0.0, 1.0}, "ramp");
  for (const float value : {0.0f, 0.25f, 1.0f, 1e30f, -1e30f}) {
    const Volume constant = makeConstant({4, 5, 7}, value);
    const RayCaster caster(constant, tf);
    const TfSample s = tf(value);
    for (const StepPolicy& policy : everyPolicy(0.3))
      for (const bool jitter : {false, true}) {
        INFO("value " << value << ", " << policyName(policy) << (jitter ? " jitter" : ""));
        const auto r = caster.render(rayCamera({1.5, 2.0, -1.0}, {0, 0, 1}), 1, 1, optionsFor(policy, jitter));
        checkSlab(r.image.at(0, 0), s.color, s.extinction, 6.0);
        REQUIRE_SANE(
            caster.render(Camera::orbit({0, 0, 0}, {3, 4, 6}, 30, 20, 1.0), 10, 10, optionsFor(policy, jitter)).image,
            tf);
      }
  }
}

TEST_CASE("1x1x1, 1xNxN, Nx1x1 and 2x2x2 volumes render sane images under every policy", "[stress]") {
  const glm::vec3 k(1.0f, 0.5f, 0.25f);
  const double tau = 0.3;
  const TransferFunction tf = constantTf(k, tau);
  const TransferFunction ramped({{0.0, {0.0f, 0.0f, 0.0f}, 0.0}, {8.0, {1.0f, 1.0f, 1.0f}, 0.5}}, {0.0, 8.0}, "ramped");
  struct Case {
    glm::ivec3 dims;
    glm::dvec3 from, dir;
    double length;  // of the ray inside the (possibly degenerate) domain box
  };
  const std::vector<Case> cases = {
      {{1, 1, 1}, {0, 0, -1}, {0, 0, 1}, 0.0},      // through the single point
      {{1, 1, 1}, {0.5, 0, -1}, {0, 0, 1}, 0.0},    // beside it
      {{1, 8, 8}, {0, 3, -1}, {0, 0, 1}, 7.0},      // in the plane x = 0
      {{1, 8, 8}, {-2, 3, 3}, {1, 0, 0}, 0.0},      // across the plane
      {{8, 1, 1}, {-1, 0, 0}, {1, 0, 0}, 7.0},      // along the line
      {{8, 1, 1}, {3, -1, 0}, {0, 1, 0}, 0.0},      // across the line
      {{2, 2, 2}, {0.5, 0.5, -1}, {0, 0, 1}, 1.0},  // through the middle
      {{2, 2, 2}, {1, 1, -1}, {0, 0, 1}, 1.0},      // along an edge
  };
  for (const Case& c : cases) {
    const Volume constant = makeConstant(c.dims, 1.0f);
    std::vector<float> values(std::size_t(c.dims.x) * c.dims.y * c.dims.z);
    for (std::size_t i = 0; i < values.size(); ++i) values[i] = float(i % 9);
    const Volume varying = makeDenseVolume(c.dims, values, "varying");
    const glm::dvec3 hi = glm::dvec3(c.dims - 1);
    for (const StepPolicy& policy : everyPolicy())
      for (const bool jitter : {false, true}) {
        INFO(c.dims.x << "x" << c.dims.y << "x" << c.dims.z << ", ray from (" << c.from.x << "," << c.from.y << ","
                      << c.from.z << "), " << policyName(policy) << (jitter ? " jitter" : ""));
        const RayCaster caster(constant, tf);
        checkSlab(caster.render(rayCamera(c.from, c.dir), 1, 1, optionsFor(policy, jitter)).image.at(0, 0), k, tau,
                  c.length);
        // orbit() needs a box with volume: frame the degenerate box padded by half a voxel.
        const Camera view = Camera::orbit(-glm::dvec3(0.5), hi + 0.5, 30, 20, 1.0);
        REQUIRE_SANE(caster.render(view, 9, 9, optionsFor(policy, jitter)).image, tf);
        REQUIRE_SANE(RayCaster(varying, ramped).render(view, 9, 9, optionsFor(policy, jitter)).image, ramped);
      }
  }
}

TEST_CASE("a window of 2^20 voxels and oversampling from 1e-3 to 1e3 give sane images", "[stress]") {
  const Volume blobs = makeGaussianBlobs({12, 12, 12}, {{{4, 5, 6}, 1.5, 1.0}, {{8, 8, 4}, 3.0, 0.6}});
  const TransferFunction tf(
      {{0.1, {0.2f, 0.3f, 1.0f}, 0.0}, {0.5, {1.0f, 0.8f, 0.3f}, 0.8}, {0.9, {1.0f, 1.0f, 1.0f}, 0.1}}, {0.0, 1.0},
      "blobs");
  const RayCaster caster(blobs, tf);
  const Camera view = Camera::orbit({0, 0, 0}, {11, 11, 11}, 30, 20, 1.0);
  for (const double q : {1e-3, 1e-2, 0.5, 2.0, 10.0, 1e3}) {
    for (const StepPolicy& policy :
         {StepPolicy(GlobalNyquistStep{q}), StepPolicy(KrausStep{q}), StepPolicy(AdaptiveStep{q})}) {
      INFO(policyName(policy) << ", q " << q);
      const auto r = caster.render(view, 8, 8, optionsFor(policy));
      REQUIRE_SANE(r.image, tf);
      CHECK(r.stats.smallestStepVoxels >= kDefaultMinStepVoxels * (1.0 - 1e-12));
    }
  }
  for (const int window : {1, 2, 1 << 10, 1 << 20}) {
    INFO("window " << window);
    const auto r = caster.render(view, 8, 8, optionsFor(AdaptiveStep{2.0, window}));
    REQUIRE_SANE(r.image, tf);
    CHECK(r.stats.raysHit > 0);
  }
}

TEST_CASE("an adaptive window at the top of int's range is refused or rendered, never undefined", "[stress]") {
  // adaptiveFilterWindow(W) = 2 * ((W + 1) / 2) + 1 overflows int for W > 2^30 - 1 (signed
  // overflow is undefined: UBSan stops here). The request must be refused with
  // std::invalid_argument or rendered.
  const RayCaster caster(makeRamp({4, 4, 4}, {0.1f, 0.0f, 0.0f}, 0.0f),
                         TransferFunction({{0.0, {1, 1, 1}, 0.0}, {1.0, {1, 1, 1}, 1.0}}, {0.0, 1.0}, "t"));
  for (const int window : {(1 << 30) - 1, 1 << 30, INT_MAX}) {
    INFO("window " << window);
    try {
      const auto r = caster.render(rayCamera({1.5, 1.5, -1}, {0, 0, 1}), 1, 1, optionsFor(AdaptiveStep{2.0, window}));
      CHECK(std::isfinite(r.image.at(0, 0).w));
    } catch (const std::invalid_argument& e) {
      INFO(e.what());
      CHECK(std::string(e.what()).find("window") != std::string::npos);
    }
    CHECK(adaptiveFilterWindow(window) >= window);
  }
}

TEST_CASE("cameras inside, on a face, on an edge, along each axis and grazing see the closed form", "[stress]") {
  const glm::ivec3 dims(5, 5, 9);  // domain [0,4] x [0,4] x [0,8]
  const Volume slab = makeConstant(dims, 1.0f);
  const glm::vec3 k(0.6f, 0.9f, 0.3f);
  const double tau = 0.15;
  const TransferFunction tf = constantTf(k, tau);
  const RayCaster caster(slab, tf);
  struct Case {
    const char* what;
    glm::dvec3 from, dir;
    double length;
  };
  const double graze = 1e-9;
  const std::vector<Case> cases = {
      {"inside, looking +z", {2, 2, 3}, {0, 0, 1}, 5.0},
      {"inside, looking -x", {2.5, 1, 3}, {-1, 0, 0}, 2.5},
      {"on the face z = 0", {2, 2, 0}, {0, 0, 1}, 8.0},
      {"on the face z = 8, looking out", {2, 2, 8}, {0, 0, 1}, 0.0},
      {"on the face x = 0, along it", {0, 2, -3}, {0, 0, 1}, 8.0},
      {"on the edge x = y = 0, along it", {0, 0, -3}, {0, 0, 1}, 8.0},
      {"on the edge x = y = 4, along it", {4, 4, -3}, {0, 0, 1}, 8.0},
      {"at a corner, along an edge", {0, 0, 0}, {1, 0, 0}, 4.0},
      {"along +x", {-1, 2, 4}, {1, 0, 0}, 4.0},
      {"along -x", {9, 2, 4}, {-1, 0, 0}, 4.0},
      {"along +y", {2, -1, 4}, {0, 1, 0}, 4.0},
      {"along -y", {2, 9, 4}, {0, -1, 0}, 4.0},
      {"along +z", {2, 2, -1}, {0, 0, 1}, 8.0},
      {"along -z", {2, 2, 20}, {0, 0, -1}, 8.0},
      {"grazing the face y = 4 just inside", {-1, 4 - graze, 4}, {1, 0, 0}, 4.0},
      {"grazing the face y = 4 exactly", {-1, 4, 4}, {1, 0, 0}, 4.0},
      {"grazing the face y = 4 just outside", {-1, 4 + graze, 4}, {1, 0, 0}, 0.0},
      {"a diagonal from corner to corner", {0, 0, 0}, glm::normalize(glm::dvec3(4, 4, 8)), std::sqrt(96.0)},
      {"a diagonal from outside to the far corner", {-4, -4, -8}, glm::normalize(glm::dvec3(4, 4, 8)), std::sqrt(96.0)},
  };
  for (const Case& c : cases)
    for (const StepPolicy& policy : everyPolicy())
      for (const bool jitter : {false, true}) {
        INFO(c.what << ", " << policyName(policy) << (jitter ? " jitter" : ""));
        checkSlab(caster.render(rayCamera(c.from, c.dir), 1, 1, optionsFor(policy, jitter)).image.at(0, 0), k, tau,
                  c.length);
        // A perspective camera at the same place sees the same closed form along its central ray.
        const glm::dvec3 up = std::abs(c.dir.y) > 0.9 ? glm::dvec3(0, 0, 1) : glm::dvec3(0, 1, 0);
        const Camera pinhole = Camera::perspective(c.from, c.from + c.dir, up, 60.0);
        checkSlab(caster.render(pinhole, 1, 1, optionsFor(policy, jitter)).image.at(0, 0), k, tau, c.length);
        REQUIRE_SANE(caster.render(pinhole, 7, 7, optionsFor(policy, jitter)).image, tf);
      }
}

TEST_CASE("a spacing of 1e-6 loads from raw and NRRD and renders, and .vdb output refuses it by name", "[stress]") {
  // OpenVDB's maps throw ArithmeticError ("nearly singular") for |det| < 3e-15, i.e. isotropic
  // spacing below ~1.4e-5: micrometre voxels in metres. The volume keeps the exact map itself.
  const std::vector<float> values(5 * 5 * 9, 1.0f);
  const glm::dvec3 tiny(1e-6);
  const Volume made = makeDenseVolume({5, 5, 9}, values, "tiny", tiny, glm::dvec3(1e6));
  CHECK(made.spacing().x == Approx(1e-6).epsilon(1e-12));
  CHECK(made.origin().z == 1e6);
  const fs::path dir = fs::path(NYQVOL_TEST_TMP_DIR) / "stress-tiny-spacing";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path raw = dir / "tiny_5x5x9_uint8.raw";
  std::ofstream(raw, std::ios::binary) << std::string(5 * 5 * 9, '\x01');
  LoadOptions options;
  options.spacing = tiny;
  const Volume fromRaw = loadVolume(raw, options);
  CHECK(fromRaw.spacing().y == Approx(1e-6).epsilon(1e-12));
  const fs::path nrrd = dir / "tiny.nrrd";
  std::ofstream(nrrd, std::ios::binary)
      << "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nspacings: 1e-6 1e-6 1e-6\n"
         "encoding: raw\n\n"
      << std::string(8, '\x01');
  const Volume fromNrrd = loadVolume(nrrd);
  CHECK(fromNrrd.spacing().z == Approx(1e-6).epsilon(1e-12));
  // The closed form through the whole 9-voxel column (8 voxel lengths), camera in metres.
  const TransferFunction tf({{0.0, {1.0f, 0.5f, 0.25f}, 0.2}}, {0.0, 2.0}, "constant");
  const glm::dvec3 from = glm::dvec3(1e6) + tiny * glm::dvec3(2.0, 2.0, -3.0);
  const Camera along = Camera::orthographic(from, from + glm::dvec3(0, 0, 1), {0, 1, 0}, 1e-6);
  for (const StepPolicy& policy : everyPolicy())
    checkSlab(RayCaster(made, tf).render(along, 1, 1, optionsFor(policy)).image.at(0, 0), {1.0f, 0.5f, 0.25f}, 0.2,
              8.0);
  // NRRD keeps the spacing through a round trip; .vdb cannot, and says so naming the file.
  writeNrrd(made, dir / "round.nrrd", false);
  CHECK(loadVolume(dir / "round.nrrd").spacing().x == Approx(1e-6).epsilon(1e-12));
  CHECK_THROWS_AS(writeVdb(made, dir / "tiny.vdb"), InputError);
  CHECK_THROWS_WITH(writeVdb(made, dir / "tiny.vdb"), Catch::Contains("tiny.vdb") && Catch::Contains("spacing"));
  CHECK_FALSE(fs::exists(dir / "tiny.vdb"));
  // Zero, negative, non-finite and subnormal voxel volumes stay refused.
  for (const glm::dvec3 bad : {glm::dvec3(0.0), glm::dvec3(-1e-6), glm::dvec3(1e-200)})
    CHECK_THROWS_AS(makeDenseVolume({5, 5, 9}, values, "bad", bad), std::invalid_argument);
}

TEST_CASE("volumes far from the origin and with spacing 1e-12 to 1e6 render like their unit copies", "[stress]") {
  const glm::ivec3 dims(5, 5, 9);
  const std::size_t n = std::size_t(dims.x) * dims.y * dims.z;
  std::vector<float> constant(n, 1.0f), ramp(n);
  for (std::size_t i = 0; i < n; ++i) ramp[i] = 0.1f * float(i / (dims.x * dims.y)) + 0.02f * float(i % dims.x);
  const TransferFunction tf({{0.0, {0.0f, 0.2f, 1.0f}, 0.0}, {1.0, {1.0f, 0.8f, 0.4f}, 0.3}}, {0.0, 1.0}, "ramp");
  // World coordinates near 1e6 keep ~1.2e-10 absolute in double: 1.2e-4 voxel at spacing 1e-6,
  // so the ramp pixel moves by about that fraction. Spacing 1e-12 is placed at the origin only
  // (at 1e6 double cannot tell its voxels apart).
  constexpr double kPlacementRelative = 1e-3;
  const Volume unitRamp = makeDenseVolume(dims, ramp, "unit");
  // Below ~1.6e-5 (voxel volume 4e-15) OpenVDB's maps cannot hold the spacing: the volume keeps
  // its exact map itself (VolumeData::gridHoldsTransform false); both paths are covered.
  struct Placement {
    double spacing, offset;
  };
  std::vector<Placement> placements = {{1e-12, 0.0}};
  for (const double spacing : {1e-6, 2e-5, 1.0, 1e6})
    for (const double offset : {0.0, 1e6, -1e6}) placements.push_back({spacing, offset});
  for (const auto [spacing, offset] : placements) {
    const glm::dvec3 s(spacing), o(offset, -offset, offset);
    const Volume c = makeDenseVolume(dims, constant, "constant", s, o);
    const Volume r = makeDenseVolume(dims, ramp, "ramp", s, o);
    const glm::dvec3 from = o + s * glm::dvec3(2.0, 2.0, -3.0);
    const Camera along = Camera::orthographic(from, from + glm::dvec3(0, 0, 1), {0, 1, 0}, spacing);
    const Camera view = Camera::orbit(o, o + s * glm::dvec3(dims - 1), 30, 20, 1.0);
    const Camera unitView = Camera::orbit({0, 0, 0}, glm::dvec3(dims - 1), 30, 20, 1.0);
    for (const StepPolicy& policy : everyPolicy())
      for (const bool jitter : {false, true}) {
        INFO("spacing " << spacing << ", offset " << offset << ", " << policyName(policy) << (jitter ? " jitter" : ""));
        const TfSample one = tf(1.0f);
        checkSlab(RayCaster(c, tf).render(along, 1, 1, optionsFor(policy, jitter)).image.at(0, 0), one.color,
                  one.extinction, 8.0);
        const RayCaster rampCaster(r, tf);
        const glm::vec4 px = rampCaster.render(along, 1, 1, optionsFor(policy, jitter)).image.at(0, 0);
        const glm::vec4 unit = RayCaster(unitRamp, tf)
                                   .render(rayCamera({2.0, 2.0, -3.0}, {0, 0, 1}), 1, 1, optionsFor(policy, jitter))
                                   .image.at(0, 0);
        for (int ch = 0; ch < 4; ++ch) CHECK(px[ch] == Approx(unit[ch]).epsilon(kPlacementRelative).margin(1e-7));
        const Image image = rampCaster.render(view, 10, 10, optionsFor(policy, jitter)).image;
        REQUIRE_SANE(image, tf);
        const Image unitImage = RayCaster(unitRamp, tf).render(unitView, 10, 10, optionsFor(policy, jitter)).image;
        double alpha = 0.0, unitAlpha = 0.0;
        for (int y = 0; y < 10; ++y)
          for (int x = 0; x < 10; ++x) alpha += image.at(x, y).w, unitAlpha += unitImage.at(x, y).w;
        CHECK(alpha == Approx(unitAlpha).epsilon(kPlacementRelative));
      }
  }
}

TEST_CASE("transmittance does not drift over 1e7 steps of a constant segment", "[stress]") {
  // A ray of length 1 at step 1e-7: ten million factors exp(-tau d). Float accumulation would
  // lose it entirely for tau d = 1e-10 (1 - 1e-10 rounds to 1 in float).
  constexpr double kSteps7 = 1e7;
  const Volume slab = makeConstant({2, 2, 2}, 1.0f);
  const glm::vec3 k(1.0f);
  struct Case {
    double tau;
    // Bound on |T - exp(-tau L)| / exp(-tau L) that float storage of alpha allows (half an ulp
    // of alpha relative to T), plus room for a drift of 1e-10 per ten million steps.
    double relativeT;
  };
  for (const Case c : {Case{1e-3, 1e-9}, Case{5.0, 1e-5}}) {
    const RayCaster caster(slab, constantTf(k, c.tau));
    const auto start = std::chrono::steady_clock::now();
    const auto r =
        caster.render(rayCamera({0.5, 0.5, -1.0}, {0, 0, 1}), 1, 1, optionsFor(UniformStep{1.0 / kSteps7}, false, 1));
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double exactT = std::exp(-c.tau);
    const double T = 1.0 - double(r.image.at(0, 0).w);
    const double drift = std::abs(T - exactT) / exactT;
    const double alphaError = std::abs(double(r.image.at(0, 0).w) + std::expm1(-c.tau)) / -std::expm1(-c.tau);
    std::printf(
        "transmittance drift over %llu steps, tau L = %g: |T - exp(-tau L)| / exp(-tau L) = %.3g, "
        "alpha relative error %.3g (%.2f s)\n",
        (unsigned long long)r.stats.samples, c.tau, drift, alphaError, seconds);
    INFO("tau " << c.tau << ": T " << T << " against " << exactT);
    CHECK(double(r.stats.samples) >= kSteps7 - 1.0);
    CHECK(double(r.stats.samples) <= kSteps7 + 1.0);
    CHECK(drift < c.relativeT);
    CHECK(alphaError < kClosedFormRelative);
  }
}

namespace {

/// Renders with `options` at 1 thread, then at 2, 8 and all threads, with a fresh caster and again
/// with the same one: every image and sample count must equal the first bit for bit.
template <class MakeCaster>
void requireDeterministic(const MakeCaster& makeCaster, RenderOptions options, const Camera& camera) {
  const RayCaster caster = makeCaster();
  options.execution.threads = 1;
  options.execution.tileSize = 4;  // many tiles, so threads really interleave
  const auto serial = caster.render(camera, 20, 16, options);
  REQUIRE(serial.stats.samplesNonzero > 0);
  for (const int threads : {2, 8, 0}) {
    options.execution.threads = threads;
    const auto parallel = caster.render(camera, 20, 16, options);
    INFO(threads << " threads");
    CHECK(parallel.image == serial.image);
    CHECK(parallel.stats.samples == serial.stats.samples);
    CHECK(parallel.stats.samplesNonzero == serial.stats.samplesNonzero);
    CHECK(parallel.stats.samplesSkipped == serial.stats.samplesSkipped);
  }
  // A fresh caster (nothing cached) and a repeated run give the same image.
  options.execution.threads = 2;
  CHECK(makeCaster().render(camera, 20, 16, options).image == serial.image);
  CHECK(caster.render(camera, 20, 16, options).image == serial.image);
}

}  // namespace

TEST_CASE(
    "every sampling mode gives the same image bit for bit on 1, 2, 8 and all threads, with and without "
    "jitter, skipping and the dense sampler",
    "[stress]") {
  const Volume ml = makeMarschnerLobb(17);
  const TransferFunction tf(
      {{0.2, {0.1f, 0.3f, 1.0f}, 0.0}, {0.5, {1.0f, 0.8f, 0.3f}, 0.6}, {0.8, {1.0f, 1.0f, 1.0f}, 0.05}}, {0.0, 1.0},
      "ml");
  const Camera camera = Camera::orbit({0, 0, 0}, {16, 16, 16}, 30, 25, 1.25);
  std::vector<StepPolicy> policies = everyPolicy(0.37);
  policies.push_back(PreintegratedStep{0.8});
  int combinations = 0;
  for (const StepPolicy& policy : policies)
    for (const bool jitter : {false, true})
      for (const bool skip : {false, true})
        for (const SamplerKind sampler : {SamplerKind::Dense, SamplerKind::OpenVdb}) {
          INFO(policyName(policy) << (jitter ? ", jitter" : "") << (skip ? ", skipping" : "")
                                  << (sampler == SamplerKind::Dense ? ", dense" : ", openvdb"));
          RenderOptions options = optionsFor(policy, jitter);
          options.engine.skipEmpty = skip;
          options.engine.sampler = sampler;
          REQUIRE_SANE(RayCaster(ml, tf).render(camera, 20, 16, options).image, tf);
          requireDeterministic([&] { return RayCaster(ml, tf); }, options, camera);
          ++combinations;
        }
  CHECK(combinations == 40);
  // 2D transfer functions (value, |grad f|) in each mode they support.
  const std::string json = R"({"kind": "2d", "value_domain": [0, 1], "gradient_domain": [0, 0.4],
      "primitives": [{"type": "gaussian", "center": [0.5, 0.15], "sigma": [0.1, 0.08],
                      "color": [1.0, 0.6, 0.2], "extinction": 0.6}]})";
  const TransferFunction2D tf2 = TransferFunction2D::parse(json, "ml boundary");
  for (const StepPolicy& policy :
       {StepPolicy{UniformStep{0.37}}, StepPolicy{GlobalNyquistStep{}}, StepPolicy{AdaptiveStep{}}})
    for (const bool jitter : {false, true}) {
      INFO("2D " << policyName(policy) << (jitter ? ", jitter" : ""));
      requireDeterministic([&] { return RayCaster(ml, tf2); }, optionsFor(policy, jitter), camera);
    }
}

// ---------------------------------------------------------------------------------------------
// The command line under failing folders, disks, memory and signals.

namespace {

struct Run {
  int status = -1;  ///< exit status, or -1 when killed by a signal
  int signal = 0;   ///< the signal that killed it
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// Runs the CLI through the shell; `prefix` runs before it in the same shell (ulimit, trap).
Run runCli(const std::string& args, const fs::path& logDir, const std::string& prefix = "") {
  const fs::path out = logDir / "stdout.txt", err = logDir / "stderr.txt";
  const std::string cmd =
      prefix + "'" + std::string(NYQVOL_CLI_PATH) + "' " + args + " >'" + out.string() + "' 2>'" + err.string() + "'";
  const int raw = std::system(cmd.c_str());
  Run r;
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  r.signal = WIFSIGNALED(raw) ? WTERMSIG(raw) : 0;
  r.out = slurp(out);
  r.err = slurp(err);
  fs::remove(out);
  fs::remove(err);
  return r;
}

std::string dataFile(const std::string& name) { return std::string(NYQVOL_TEST_DATA_DIR) + "/" + name; }

std::size_t lineCount(const std::string& s) {
  std::size_t n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

std::vector<std::string> filesIn(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  return names;
}

/// A failed command: status 2, one line naming `mention`, and nothing left in `outDir`.
void requireInputError(const Run& r, const std::string& mention, const fs::path& outDir) {
  INFO("status " << r.status << ", stderr: " << r.err);
  CHECK(r.status == 2);
  CHECK(lineCount(r.err) == 1);
  CHECK(r.err.find(mention) != std::string::npos);
  const auto left = filesIn(outDir);
  INFO("left behind: " << (left.empty() ? std::string("nothing") : left.front()));
  CHECK(left.empty());
}

const std::string kSmallVolume = "nucleon_41x41x41_uint8.raw";

}  // namespace

TEST_CASE("an image larger than the pixel limit fails up front with exit status 2", "[stress][cli]") {
  const fs::path logs = scratchFolder("huge-logs"), out = scratchFolder("huge-out");
  // Refused, not attempted: a render would run past the timeout (exit 124, not 2).
  const Run r =
      runCli("render " + dataFile(kSmallVolume) + " --size 65536x65536 --out '" + (out / "x.exr").string() + "'", logs,
             "timeout 120 ");
  requireInputError(r, "65536x65536", out);
}

TEST_CASE("an image that needs more memory than the process may have fails with exit status 2", "[stress][cli]") {
  // 40000 x 40000 float RGBA is 25.6 GB: more than this machine's memory, and far more than the
  // 8 GiB of address space the shell allows here (so the test is safe on any machine). The CLI
  // checks physical memory and RLIMIT_AS before any work and exits 2, instead of meeting
  // std::bad_alloc (exit 1) or the OOM killer halfway.
#if defined(__SANITIZE_ADDRESS__) || NYQVOL_HAS_FEATURE(address_sanitizer)
  WARN(
      "skipped under AddressSanitizer: its shadow memory reserves ~15 TB of address space, so no "
      "sanitized program starts under ulimit -v; the normal build runs this case");
  return;
#endif
  const fs::path logs = scratchFolder("memory-logs"), out = scratchFolder("memory-out");
  const Run r =
      runCli("render " + dataFile(kSmallVolume) + " --size 40000x40000 --out '" + (out / "x.exr").string() + "'", logs,
             "ulimit -v 8388608; ");
  requireInputError(r, "40000x40000", out);
}

TEST_CASE("a sampling request whose derived data cannot fit fails up front with exit status 2", "[stress][cli]") {
#if defined(__SANITIZE_ADDRESS__) || NYQVOL_HAS_FEATURE(address_sanitizer)
  WARN("skipped under AddressSanitizer: no sanitized program starts under ulimit -v");
  return;
#endif
  // A sparse .vdb of two voxels whose box (640^3 = 2.6e8 voxels) still takes the dense path:
  // adaptive sampling on the reference integrator needs a dense float copy (the values are not
  // integers) and a dense filtered gradient, 1.05 GB each, more than the 1.5 GiB of address
  // space allowed. The file itself is a few kB and loads in that space; uniform sampling through
  // the tree renders it, and so does the fast adaptive march, which needs the dense copy and only
  // a few bytes per macro-cell more.
  const fs::path dir = scratchFolder("derived-memory"), logs = scratchFolder("derived-memory-logs");
  const fs::path vdb = dir / "two_voxels.vdb", vdb8 = dir / "two_voxels_8bit.vdb";
  for (const auto& [path, value] : {std::pair{vdb, 0.5f}, std::pair{vdb8, 1.0f}}) {
    initializeOpenVdb();
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setName("density");
    grid->tree().setValue(openvdb::Coord(0, 0, 0), value);
    grid->tree().setValue(openvdb::Coord(639, 639, 639), value);
    openvdb::io::File file(path.string());
    file.write({grid});
    file.close();
  }
  const fs::path out = scratchFolder("derived-memory-out");
  const std::string common =
      "render '" + vdb.string() + "' --tf nucleon --size 8x8 --quiet --out '" + (out / "x.png").string() + "'";
  const Run refused = runCli(common + " --sampling adaptive --precise", logs, "ulimit -v 1572864; ");
  requireInputError(refused, "needs", out);
  CHECK(refused.err.find("adaptive") != std::string::npos);
  // The composite bound (the default) needs v_f, whose spectral pass copies the box densely too.
  const Run composite = runCli(common + " --sampling adaptive", logs, "ulimit -v 1572864; ");
  requireInputError(composite, "needs", out);
  // The same box of integer values is held as uint8 (0.26 GB): the composite bound fits.
  const Run native = runCli("render '" + vdb8.string() + "' --tf nucleon --size 8x8 --quiet --out '" +
                                (out / "x.png").string() + "' --sampling adaptive",
                            logs, "ulimit -v 1572864; ");
  INFO("uint8 composite stderr: " << native.err);
  CHECK(native.status == 0);
  CHECK(fs::exists(out / "x.png"));
  fs::remove(out / "x.png");
  const Run fast = runCli(common + " --sampling adaptive --adaptive-bound paper", logs, "ulimit -v 1572864; ");
  INFO("fast adaptive stderr: " << fast.err);
  CHECK(fast.status == 0);
  CHECK(fs::exists(out / "x.png"));
  fs::remove(out / "x.png");
  const Run uniform =
      runCli(common + " --sampling uniform --step 64 --no-skip --sampler openvdb", logs, "ulimit -v 1572864; ");
  INFO("stderr: " << uniform.err);
  CHECK(uniform.status == 0);
  CHECK(fs::exists(out / "x.png"));
}

TEST_CASE("a write that runs out of space fails with exit status 2 and leaves no file", "[stress][cli]") {
  // RLIMIT_FSIZE makes write() fail with EFBIG, as a full disk fails with ENOSPC; SIGXFSZ is
  // ignored so the write returns the error instead of killing the process. (/dev/full is not a
  // folder: the temporary-then-rename rule cannot write beside it.)
  const fs::path logs = scratchFolder("full-logs");
  SECTION("the image") {
    const fs::path out = scratchFolder("full-image");
    const Run r = runCli("render " + dataFile(kSmallVolume) + " --size 256x256 --step 1 --quiet --out '" +
                             (out / "x.exr").string() + "'",
                         logs, "trap '' XFSZ; ulimit -f 16; ");
    requireInputError(r, "x.exr", out);
  }
  SECTION("the statistics after the image") {
    const fs::path out = scratchFolder("full-stats");
    const Run r = runCli("render " + dataFile(kSmallVolume) + " --size 4x4 --step 1 --quiet --out '" +
                             (out / "x.png").string() + "' --stats '" + (out / "x.json").string() + "'",
                         logs, "trap '' XFSZ; ulimit -f 1; ");
    requireInputError(r, "x.json", out);
  }
}

TEST_CASE("a read-only output folder fails with exit status 2 and leaves no file", "[stress][cli]") {
  const fs::path logs = scratchFolder("readonly-logs");
  const fs::path out = scratchFolder("readonly-out");
  fs::permissions(out, fs::perms::owner_read | fs::perms::owner_exec | fs::perms::group_read | fs::perms::group_exec |
                           fs::perms::others_read | fs::perms::others_exec);
  // Root (as in CI containers) may write into a 0555 folder anyway: then the folder is not
  // read-only for this process and the case cannot be tested here.
  const fs::path probe = out / "probe";
  const int fd = ::open(probe.c_str(), O_CREAT | O_WRONLY, 0644);
  if (fd >= 0) {
    ::close(fd);
    fs::remove(probe);
    WARN("skipped the 0555 folder: this process (uid " << ::getuid() << ") can write into it anyway");
  } else {
    const Run r =
        runCli("render " + dataFile(kSmallVolume) + " --size 8x8 --out '" + (out / "x.png").string() + "'", logs);
    requireInputError(r, "x.png", out);
  }
  // A folder no one can create files in, root included: /proc.
  const Run r = runCli("render " + dataFile(kSmallVolume) + " --size 8x8 --step 1 --out /proc/nyqvol_stress.png", logs);
  INFO("stderr: " << r.err);
  CHECK(r.status == 2);
  CHECK(lineCount(r.err) == 1);
  CHECK(r.err.find("/proc/nyqvol_stress.png") != std::string::npos);
  fs::permissions(out, fs::perms::owner_all, fs::perm_options::add);
}

TEST_CASE("the interrupt handler removes registered temporary files and exits 128 + signal on SIGINT, SIGTERM, SIGHUP",
          "[stress][signals]") {
  const fs::path dir = scratchFolder("signals");
  const fs::path kept = dir / "kept.tmp", removed = dir / "removed.tmp", other = dir / "other.tmp";
  // A half-written report folder: files two levels deep, more than one getdents64 buffer of
  // names, and a symbolic link to a file outside that must be removed, not followed.
  const fs::path folder = dir / ".report.tmp-1", outside = dir / "outside.txt";
  for (const fs::path& p : {kept, removed, other, outside}) std::ofstream(p) << "partial";
  for (const int sig : {SIGINT, SIGTERM, SIGHUP}) {
    std::ofstream(removed) << "partial";
    fs::create_directories(folder / "images" / "deeper");
    for (int i = 0; i < 150; ++i)
      std::ofstream(folder / "images" / ("uniform-with-a-long-label-" + std::to_string(i) + ".png")) << "png";
    std::ofstream(folder / "images" / "deeper" / "x.svg") << "svg";
    std::ofstream(folder / "index.html") << "<html>";
    fs::create_symlink(outside, folder / "link-out");
    fs::create_directory_symlink(dir, folder / "link-up");
    const pid_t child = ::fork();
    REQUIRE(child >= 0);
    if (child == 0) {
      app::installInterruptHandlers();
      app::registerTemporary(folder);
      app::registerTemporary(removed);
      app::registerTemporary(kept);
      app::unregisterTemporary(kept);  // renamed into place: must survive
      { app::TempFileGuard guard(other); }
      ::raise(sig);
      ::_exit(3);  // not reached
    }
    int status = 0;
    REQUIRE(::waitpid(child, &status, 0) == child);
    INFO("signal " << sig);
    REQUIRE(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 128 + sig);
    CHECK_FALSE(fs::exists(removed));
    CHECK_FALSE(fs::exists(fs::symlink_status(folder)));
    CHECK(fs::exists(kept));
    CHECK(fs::exists(other));
    CHECK(slurp(outside) == "partial");
  }
}

namespace {

/// A field of /proc/<pid>/status ("SigCgt:" is hex); 0 if unreadable.
unsigned long long caughtSignals(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  const std::string field = "SigCgt:";
  std::string line;
  while (std::getline(in, line))
    if (line.rfind(field, 0) == 0) return std::stoull(line.substr(field.size()), nullptr, 16);
  return 0;
}

/// CPU seconds (user + system) the process has used, from /proc/<pid>/stat; 0 if unreadable.
double cpuSeconds(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string stat((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t close = stat.rfind(')');  // the command name may hold spaces
  if (close == std::string::npos) return 0.0;
  std::istringstream fields(stat.substr(close + 2));
  std::string f;
  unsigned long long utime = 0, stime = 0;
  for (int i = 3; i <= 15 && fields >> f; ++i) {  // fields 14 and 15: utime, stime in clock ticks
    if (i == 14) utime = std::stoull(f);
    if (i == 15) stime = std::stoull(f);
  }
  return double(utime + stime) / double(::sysconf(_SC_CLK_TCK));
}

/// Starts `nyqvol ARGS...` with stderr to `log` and stdout to /dev/null.
pid_t spawnCli(const std::string& log, const std::vector<std::string>& args) {
  const pid_t child = ::fork();
  if (child != 0) return child;
  const int errFd = ::open(log.c_str(), O_CREAT | O_WRONLY | O_TRUNC, 0644);
  ::dup2(errFd, 2);
  const int nullFd = ::open("/dev/null", O_WRONLY);
  ::dup2(nullFd, 1);
  std::vector<char*> argv{const_cast<char*>(NYQVOL_CLI_PATH)};
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  ::execv(NYQVOL_CLI_PATH, argv.data());
  ::_exit(127);
}

/// Synchronises on the child's state, not on time: true once it has installed its handler for
/// `sig` (SigCgt in /proc) and used 0.5 CPU seconds (loading the tooth takes milliseconds; the
/// renders these tests start take minutes).
bool waitUntilRendering(pid_t child, int sig) {
  for (int i = 0; i < 3000; ++i) {
    if ((caughtSignals(child) & (1ull << (sig - 1))) != 0 && cpuSeconds(child) >= 0.5) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

/// The child's wait status once it exits, within 10 s; otherwise it is killed and the test fails.
int waitForExit(pid_t child, const std::string& after) {
  int status = 0;
  pid_t waited = 0;
  for (int i = 0; i < 200 && waited == 0; ++i) {
    waited = ::waitpid(child, &status, WNOHANG);
    if (waited == 0) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  if (waited == 0) {
    ::kill(child, SIGKILL);
    ::waitpid(child, &status, 0);
    FAIL("the render did not stop within 10 s of " + after);
  }
  return status;
}

}  // namespace

TEST_CASE("an interrupted render exits 130 and leaves no output file", "[stress][cli]") {
  // main.cpp installs app::installInterruptHandlers() and writeAtomically registers its
  // temporary (apps/nyqvol/signals.h): SIGINT mid-render removes it and exits 130.
  const fs::path out = scratchFolder("sigint-out");
  const fs::path logs = scratchFolder("sigint-logs");
  const std::string log = (logs / "stderr.txt").string();
  const pid_t child = spawnCli(
      log, {"render", dataFile("tooth_103x94x161_uint8.raw"), "--size", "1024x1024", "--step", "0.001", "--threads",
            "2", "--quiet", "--out", (out / "x.png").string(), "--stats", (out / "x.json").string()});
  REQUIRE(child >= 0);
  const bool rendering = waitUntilRendering(child, SIGINT);
  INFO("the child reached its render: " << rendering);
  ::kill(child, SIGINT);
  const int status = waitForExit(child, "SIGINT");
  INFO("stderr: " << slurp(log));
  CHECK(fs::is_empty(out));
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 130);
}

TEST_CASE("a mapped volume file that shrinks mid-render ends the render with its name, exit 2, and no output",
          "[stress][cli]") {
  // Reading a page of a memory-mapped file past its new end raises SIGBUS; the CLI's handler
  // (apps/nyqvol/signals.h, setMappedInput) names the file, removes the temporaries, exits 2.
  const fs::path out = scratchFolder("sigbus-out");
  const fs::path logs = scratchFolder("sigbus-logs");
  const fs::path volume = logs / "tooth_103x94x161_uint8.raw";
  fs::copy_file(dataFile("tooth_103x94x161_uint8.raw"), volume);
  const std::string log = (logs / "stderr.txt").string();
  const pid_t child = spawnCli(
      log, {"render", volume.string(), "--map", "always", "--size", "1024x1024", "--step", "0.001", "--threads", "2",
            "--quiet", "--out", (out / "x.png").string(), "--stats", (out / "x.json").string()});
  REQUIRE(child >= 0);
  // The file is in the child's memory maps once it is loaded (mapped and scanned); the render
  // then runs for minutes. (Its SIGBUS handler cannot tell: AddressSanitizer catches SIGBUS from
  // the start.)
  const auto mapsFile = [&] {
    std::ifstream maps("/proc/" + std::to_string(child) + "/maps");
    std::string line;
    while (std::getline(maps, line))
      if (line.find(volume.filename().string()) != std::string::npos) return true;
    return false;
  };
  bool rendering = false;
  for (int i = 0; i < 3000 && !rendering; ++i) {
    rendering = mapsFile() && cpuSeconds(child) >= 0.5;
    if (!rendering) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  INFO("the child reached its render: " << rendering);
  fs::resize_file(volume, 0);
  const int status = waitForExit(child, "the truncation");
  const std::string err = slurp(log);
  INFO("stderr: " << err);
  CHECK(fs::is_empty(out));
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 2);
  CHECK(err.find(volume.string()) != std::string::npos);
  CHECK(err.find("shrank while it was read through a memory map") != std::string::npos);
}
