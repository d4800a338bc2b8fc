// `nyqvol view`'s renders: one frame request of the page (camera, size, sampling, shading, clip
// plane, transfer function) turned into the scene options `nyqvol render` takes, rendered with a
// caster kept per transfer function, and cancelled when a newer request arrives.
#pragma once

#include "../scene_args.h"

#include <nyqvol/render/ray_caster.h>

#include <nlohmann/json.hpp>

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace nyqvol::app {

/// Largest image side and pixel count a frame request may ask for.
inline constexpr int kMaxViewSide = 4096;
inline constexpr std::uint64_t kMaxViewPixels = std::uint64_t(1) << 24;

/// A request the page sent that cannot be rendered (answered 400 with the message).
struct BadRequest : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

/// One frame the page asks for, in the words of `nyqvol render`'s options (so that the command
/// line that reproduces it is these strings).
struct FrameRequest {
  double azimuth = 30.0, elevation = 20.0;
  double zoom = 1.0;  ///< the eye moved towards the target by this factor (1: --view's framing)
  glm::ivec2 size{512, 512};
  StepPolicyRequest policy;             ///< "uniform" (step), "global" or "adaptive" (oversampling)
  std::optional<double> targetSnr;      ///< "target": renderToTarget() picks the plan (policy: its adaptive base)
  std::string shading = "auto";         ///< --shading auto|on|off
  std::string light = "headlight";      ///< --light
  std::vector<std::string> clipPlanes;  ///< --clip-plane A,B,C,D (at most one from the page)
  std::string tfJson;                   ///< the transfer function as JSON; empty: the scene's
  std::string tfName;                   ///< a preset the page says it is (used on the command line when it matches)
  bool estimate = true;
};

/// Parses the page's JSON body. @throw BadRequest naming the field and what is wrong.
FrameRequest parseFrameRequest(const std::string& body);

/// A finished frame: the image as PNG bytes (unassociated sRGB, as `nyqvol render` writes) and
/// its statistics as JSON.
struct Frame {
  std::string png;
  nlohmann::ordered_json stats;
};

/// Thrown out of a render's progress callback when a newer request moved the generation: TBB
/// cancels the tile loop and rethrows it in the caller.
struct RenderCancelled {};

/// The volume, its transfer functions' casters and the renders, one at a time.
class ViewSession {
 public:
  /// `scene` as loadScene() gave it; `args` the command's scene options (for the command line).
  ViewSession(Scene scene, SceneArgs args, RenderOptions base);

  /// Marks a new request: the render in progress stops at its next tile. Returns its generation.
  std::uint64_t begin() { return ++mGeneration; }
  /// Renders `request` unless a newer one began first. Returns nothing when cancelled.
  /// @throw BadRequest for options the renderer refuses.
  std::optional<Frame> render(const FrameRequest& request, std::uint64_t generation);
  /// Samples per ray on a grid of `columns` columns (the statistics' per-pixel view), the rays
  /// traced on every thread; nothing when a newer request began first.
  std::optional<nlohmann::ordered_json> sampleMap(const FrameRequest& request, int columns, std::uint64_t generation);
  /// The scene's description for the page: volume, histogram, transfer function, presets, view.
  nlohmann::ordered_json describe() const;
  /// The shell text that renders the same picture with `nyqvol render`.
  std::string commandLine(const FrameRequest& request, const std::string& program) const;
  /// Cancels whatever renders (used when the server stops).
  void cancelAll() { ++mGeneration; }

 private:
  std::shared_ptr<const RayCaster> casterFor(const FrameRequest& request);
  RenderOptions optionsFor(const FrameRequest& request) const;
  Camera cameraFor(const FrameRequest& request) const;

  Scene mScene;
  SceneArgs mArgs;
  RenderOptions mBase;
  std::string mSceneTfJson;  ///< the scene's transfer function, canonical (toJson())
  std::atomic<std::uint64_t> mGeneration{0};
  std::mutex mRenderMutex;  ///< one render at a time: each takes every thread
  std::mutex mCasterMutex;
  std::string mCasterKey;
  std::shared_ptr<const RayCaster> mCaster;
  nlohmann::ordered_json mHistogram;
};

/// PNG bytes of the image (8-bit RGBA, colour divided by alpha and sRGB-encoded as writeImage()).
std::string encodePng(const Image& image);

}  // namespace nyqvol::app
