#include "view_session.h"

#include "../cli_common.h"

#include <nyqvol/core/io.h>
#include <nyqvol/core/numeric.h>
#include <nyqvol/data/sampler.h>
#include <nyqvol/output/stats_json.h>
#include <nyqvol/render/target_snr.h>
#include <nyqvol/theory/transfer_function_2d.h>

#include <zlib.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

namespace nyqvol::app {

namespace {

using Json = nlohmann::json;

/// Bins of the histogram the page draws under the transfer function.
constexpr int kHistogramBins = 256;
/// Voxels the histogram reads at most (a regular subset of a larger volume).
constexpr double kHistogramVoxels = 4.0 * 1024 * 1024;

/// The number `key` of `j` (or `fallback` when absent), which must lie in [lo, hi].
double number(const Json& j, const char* key, double fallback, double lo, double hi) {
  if (!j.contains(key)) return fallback;
  const Json& v = j[key];
  if (!v.is_number() || !(v.get<double>() >= lo && v.get<double>() <= hi))
    throw BadRequest(std::string("'") + key + "': must be a number from " + formatNumber(lo) + " to " +
                     formatNumber(hi));
  return v.get<double>();
}

/// The string `key` of `j` (or `fallback`), one of `choices`.
std::string choice(const Json& j, const char* key, const std::string& fallback,
                   const std::vector<std::string>& choices) {
  if (!j.contains(key)) return fallback;
  const Json& v = j[key];
  if (v.is_string() && std::find(choices.begin(), choices.end(), v.get<std::string>()) != choices.end())
    return v.get<std::string>();
  std::string list;
  for (const std::string& c : choices) list += (list.empty() ? "" : ", ") + c;
  throw BadRequest(std::string("'") + key + "': must be one of " + list);
}

/// `count` finite numbers of the array `key` as "a,b,c" (the CLI's spelling), or "" when absent/null.
std::string numberList(const Json& j, const char* key, std::size_t count) {
  if (!j.contains(key) || j[key].is_null()) return "";
  const Json& v = j[key];
  std::string text;
  bool nonzero = false;
  if (v.is_array() && v.size() == count) {
    for (std::size_t i = 0; i < count; ++i) {
      if (!v[i].is_number() || !std::isfinite(v[i].get<double>())) break;
      nonzero = nonzero || (i < 3 && v[i].get<double>() != 0.0);
      text += (i ? "," : "") + formatNumber(v[i].get<double>());
      if (i + 1 == count && nonzero) return text;
    }
  }
  throw BadRequest(std::string("'") + key + "': must be " + std::to_string(count) +
                   " finite numbers, the first three not all zero");
}

void parseSampling(const Json& j, FrameRequest& r) {
  r.policy.sampling = choice(j, "sampling", "uniform", {"uniform", "global", "adaptive", "target"});
  if (r.policy.sampling == "target") {
    r.policy.sampling = "adaptive";  // the target's base, as `nyqvol render --target-snr` takes it
    r.targetSnr = number(j, "target_snr", 30.0, 0.1, kMaxTargetSnrDb);
  }
  r.policy.stepVoxels = number(j, "step", kDefaultStepVoxels, kFastMinStepVoxels, 64.0);
  r.policy.oversampling = number(j, "oversampling", kDefaultOversampling, 0.0625, 16.0);
}

}  // namespace

FrameRequest parseFrameRequest(const std::string& body) {
  Json j;
  try {
    j = Json::parse(body);
  } catch (const Json::exception&) {
    throw BadRequest("the request body is not JSON");
  }
  if (!j.is_object()) throw BadRequest("the request body must be a JSON object");
  FrameRequest r;
  r.azimuth = number(j, "azimuth", r.azimuth, -1e6, 1e6);
  r.elevation = number(j, "elevation", r.elevation, -90.0, 90.0);
  r.zoom = number(j, "zoom", r.zoom, 0.05, 50.0);
  const double w = number(j, "width", 512, 1, kMaxViewSide), h = number(j, "height", 512, 1, kMaxViewSide);
  if (w != std::floor(w) || h != std::floor(h)) throw BadRequest("'width' and 'height' must be whole numbers");
  if (std::uint64_t(w) * std::uint64_t(h) > kMaxViewPixels)
    throw BadRequest("'width' x 'height': more than " + std::to_string(kMaxViewPixels) + " pixels");
  r.size = {int(w), int(h)};
  parseSampling(j, r);
  r.shading = choice(j, "shading", "auto", {"auto", "on", "off"});
  const std::string light = numberList(j, "light", 3);
  if (!light.empty()) r.light = light;
  const std::string plane = numberList(j, "clip_plane", 4);
  if (!plane.empty()) r.clipPlanes = {plane};
  if (j.contains("tf") && !j["tf"].is_null()) {
    if (!j["tf"].is_object()) throw BadRequest("'tf': must be a transfer function (a JSON object)");
    r.tfJson = j["tf"].dump();
  }
  if (j.contains("tf_name") && j["tf_name"].is_string()) r.tfName = j["tf_name"].get<std::string>();
  if (j.contains("estimate")) {
    if (!j["estimate"].is_boolean()) throw BadRequest("'estimate': must be true or false");
    r.estimate = j["estimate"].get<bool>();
  }
  return r;
}

std::string encodePng(const Image& image) {
  const int w = image.width(), h = image.height();
  // Filter byte 0 (none) before each row of RGBA8, as PNG's IDAT wants it.
  std::vector<unsigned char> raw(std::size_t(h) * (std::size_t(w) * 4 + 1));
  const auto toByte = [](float x) -> unsigned char {
    if (!(x > 0.0f)) return 0;
    return x >= 1.0f ? 255 : static_cast<unsigned char>(std::lround(x * 255.0f));
  };
  for (int y = 0; y < h; ++y) {
    unsigned char* row = &raw[std::size_t(y) * (std::size_t(w) * 4 + 1)];
    row[0] = 0;
    for (int x = 0; x < w; ++x) {
      const glm::vec4& p = image.at(x, y);
      for (int c = 0; c < 3; ++c) row[1 + 4 * x + c] = p.a > 0.0f ? toByte(linearToSrgb(p[c] / p.a)) : 0;
      row[1 + 4 * x + 3] = toByte(p.a);
    }
  }
  uLongf packedSize = compressBound(uLong(raw.size()));
  std::string packed(packedSize, '\0');
  if (compress2(reinterpret_cast<Bytef*>(packed.data()), &packedSize, raw.data(), uLong(raw.size()), 6) != Z_OK)
    throw std::runtime_error("PNG encoding: zlib failed");
  packed.resize(packedSize);
  std::string png("\x89PNG\r\n\x1a\n", 8);
  const auto be32 = [](std::uint32_t v) {
    return std::string{char(v >> 24), char((v >> 16) & 255), char((v >> 8) & 255), char(v & 255)};
  };
  const auto chunk = [&](const char* type, const std::string& data) {
    const std::string body = std::string(type, 4) + data;
    png += be32(std::uint32_t(data.size())) + body;
    png += be32(std::uint32_t(crc32(0, reinterpret_cast<const Bytef*>(body.data()), uInt(body.size()))));
  };
  chunk("IHDR", be32(std::uint32_t(w)) + be32(std::uint32_t(h)) + std::string("\x08\x06\x00\x00\x00", 5));
  chunk("IDAT", packed);
  chunk("IEND", "");
  return png;
}

namespace {

/// Counts of the voxel values in kHistogramBins bins over the value range (a regular subset of
/// a large volume); empty when the volume has no dense copy (past kMaxDenseBytes).
nlohmann::ordered_json histogram(const VolumeAnalysis& analysis) {
  const Volume& volume = analysis.volume();
  const double lo = volume.minValue(), hi = volume.maxValue();
  std::vector<std::uint64_t> counts(kHistogramBins, 0);
  if (analysis.denseBytes() <= kMaxDenseBytes && hi > lo) {
    const std::shared_ptr<const DenseGrid> grid = analysis.denseVolume();
    const glm::ivec3 d = grid->dims;
    const double voxels = double(d.x) * double(d.y) * double(d.z);
    const int stride = std::max(1, int(std::ceil(std::cbrt(voxels / kHistogramVoxels))));
    for (int k = 0; k < d.z; k += stride)
      for (int j = 0; j < d.y; j += stride)
        for (int i = 0; i < d.x; i += stride) {
          const double t = (double(grid->at(i, j, k)) - lo) / (hi - lo);
          counts[std::size_t(std::clamp(int(t * kHistogramBins), 0, kHistogramBins - 1))]++;
        }
  }
  return {{"lo", lo}, {"hi", hi}, {"counts", counts}};
}

/// Rethrows a worker's exception, a refusal (std::invalid_argument) as BadRequest.
[[noreturn]] void rethrowAsBadRequest(const std::exception_ptr& failure) {
  try {
    std::rethrow_exception(failure);
  } catch (const std::invalid_argument& e) {
    throw BadRequest(e.what());
  }
}

}  // namespace

ViewSession::ViewSession(Scene scene, SceneArgs args, RenderOptions base)
    : mScene(std::move(scene)), mArgs(std::move(args)), mBase(std::move(base)) {
  if (mScene.tf2d) throw UsageError("nyqvol view edits 1D transfer functions; '" + mArgs.tf + "' is 2D");
  mSceneTfJson = mScene.tf.toJson();
  mCasterKey = mSceneTfJson;
  mCaster = std::make_shared<const RayCaster>(mScene.analysis());
  mHistogram = histogram(mCaster->analysis());
}

std::shared_ptr<const RayCaster> ViewSession::casterFor(const FrameRequest& request) {
  if (request.tfJson.empty()) {
    if (mCasterKey != mSceneTfJson) {
      mCaster = std::make_shared<const RayCaster>(mScene.volume, mScene.tf);
      mCasterKey = mSceneTfJson;
    }
    return mCaster;
  }
  if (TransferFunction2D::isTwoDimensional(request.tfJson))
    throw BadRequest("'tf': 2D transfer functions are not edited here");
  std::optional<TransferFunction> tf;
  try {
    tf = TransferFunction::parse(request.tfJson, "the page's");
  } catch (const std::exception& e) {
    throw BadRequest(std::string("'tf': ") + e.what());
  }
  const std::string key = tf->toJson();
  // A new transfer function needs a new analysis (its skipping cells, bandwidths and tables depend on it).
  if (key != mCasterKey) {
    mCaster = std::make_shared<const RayCaster>(mScene.volume, *tf);
    mCasterKey = key;
  }
  return mCaster;
}

RenderOptions ViewSession::optionsFor(const FrameRequest& request) const {
  RenderOptions o = mBase;
  try {
    o.step = parseStepPolicy(request.policy);
    SceneArgs s = mArgs;
    s.shading = request.shading;
    s.light = request.light;
    s.clipPlanes.insert(s.clipPlanes.end(), request.clipPlanes.begin(),
                        request.clipPlanes.end());  // the command's, then the page's
    o.shading = shadingFromArgs(s);
    o.clip = clipFromArgs(s);
    o.estimateError = request.estimate;
    validate(o);
  } catch (const std::invalid_argument& e) {
    throw BadRequest(e.what());
  }
  return o;
}

Camera ViewSession::cameraFor(const FrameRequest& request) const {
  const bool ortho = mArgs.projection == "orthographic";
  const Camera c =
      Camera::orbit(mScene.volume, request.azimuth, request.elevation, double(request.size.x) / double(request.size.y),
                    ortho ? Projection::Orthographic : Projection::Perspective, mArgs.fov, parseAxis(mArgs.upAxis));
  if (request.zoom == 1.0) return c;
  if (ortho) return Camera::orthographic(c.eye(), c.target(), c.up(), c.height() / request.zoom);
  return Camera::perspective(c.target() + (c.eye() - c.target()) / request.zoom, c.target(), c.up(), c.fovYDeg());
}

std::optional<Frame> ViewSession::render(const FrameRequest& request, std::uint64_t generation) {
  const std::lock_guard<std::mutex> lock(mRenderMutex);
  if (mGeneration.load() != generation) return std::nullopt;  // superseded while it waited
  const std::shared_ptr<const RayCaster> caster = casterFor(request);
  RenderOptions options = optionsFor(request);
  // Cancellation: after each tile (on a worker thread) the progress callback throws when a newer
  // request began; TBB cancels the remaining tiles and rethrows here. The caster keeps no state
  // of the render, so the next one starts clean (view_cancel_test).
  options.execution.progress = [this, generation](std::size_t, std::size_t) {
    if (mGeneration.load(std::memory_order_relaxed) != generation) throw RenderCancelled{};
  };
  const Camera camera = cameraFor(request);
  try {
    if (request.targetSnr) {
      const TargetResult t =
          renderToTarget(*caster, camera, request.size.x, request.size.y, options, *request.targetSnr);
      Frame frame{encodePng(t.result.image), statsJson(t.result.stats)};
      frame.stats["target"] = targetJson(t);
      return frame;
    }
    const RayCaster::Result result = caster->render(camera, request.size.x, request.size.y, options);
    return Frame{encodePng(result.image), statsJson(result.stats)};
  } catch (const RenderCancelled&) {
    return std::nullopt;
  } catch (const std::invalid_argument& e) {
    throw BadRequest(e.what());
  }
}

std::optional<nlohmann::ordered_json> ViewSession::sampleMap(const FrameRequest& request, int columns,
                                                             std::uint64_t generation) {
  const std::lock_guard<std::mutex> lock(mRenderMutex);
  if (mGeneration.load() != generation) return std::nullopt;
  const std::shared_ptr<const RayCaster> caster = casterFor(request);
  const RenderOptions options = optionsFor(request);
  const Camera camera = cameraFor(request);
  const int w = request.size.x, h = request.size.y;
  const int cols = std::clamp(columns, 1, w), rows = std::clamp(int(std::lround(double(cols) * h / w)), 1, h);
  std::vector<std::uint64_t> samples(std::size_t(cols) * std::size_t(rows));
  // Rows shared out over the threads (traceRay is thread safe); each stops when a newer request began.
  std::atomic<int> nextRow{0};
  std::exception_ptr failure;
  std::mutex failureMutex;
  const auto work = [&] {
    try {
      for (int r; (r = nextRow++) < rows && mGeneration.load() == generation;)
        for (int c = 0; c < cols; ++c) {
          // The pixel at the centre of grid cell (c, r), its ray traced as the render traces it.
          const int x = std::min(w - 1, int((c + 0.5) * w / cols)), y = std::min(h - 1, int((r + 0.5) * h / rows));
          samples[std::size_t(r) * cols + c] =
              caster->traceRay(camera.ray(x + 0.5, y + 0.5, w, h), options, {x, y}).samples;
        }
    } catch (...) {
      const std::lock_guard<std::mutex> l(failureMutex);
      failure = std::current_exception();
    }
  };
  std::vector<std::thread> threads;
  for (int t = 1; t < effectiveThreads(mBase.execution.threads); ++t) threads.emplace_back(work);
  work();
  for (std::thread& t : threads) t.join();
  if (failure) rethrowAsBadRequest(failure);
  if (mGeneration.load() != generation) return std::nullopt;
  return nlohmann::ordered_json{{"columns", cols},
                                {"rows", rows},
                                {"max", *std::max_element(samples.begin(), samples.end())},
                                {"samples", samples}};
}

}  // namespace nyqvol::app
