/// @file ray_caster.h
/// Emission–absorption ray casting of a Volume through a TransferFunction (docs/conventions.md).
#pragma once

#include <nyqvol/camera.h>
#include <nyqvol/image.h>
#include <nyqvol/transfer_function.h>
#include <nyqvol/volume.h>

#include <glm/glm.hpp>

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <variant>

namespace nyqvol {

/// Uniform steps of a fixed length: samples at t0 + (i + 1/2) d, the last segment shortened to
/// end at the exit point.
struct UniformStep {
  double stepVoxels = 0.5;  ///< segment length d in index-space (voxel) units, > 0
};

/// How the ray caster chooses segment lengths. A closed set; the marching kernel is
/// instantiated per alternative, so the choice costs nothing per sample.
using StepPolicy = std::variant<UniformStep>;

/// Name of a step policy for statistics ("uniform", ...).
std::string stepPolicyName(const StepPolicy& policy);

/// Render settings.
struct RenderOptions {
  StepPolicy step = UniformStep{};
  /// Stop a ray once its transmittance T falls below this; 0 turns early termination off.
  /// The colour left out is at most T times the largest emitted colour.
  double earlyExitThreshold = 0.0;
  /// Worker threads; 0 = all hardware threads. The image does not depend on it.
  int threads = 0;
  /// Side of the square image tiles that form the parallel tasks, in pixels.
  int tileSize = 16;
  /// Called after each finished tile with (tiles done, tiles in all), from worker threads,
  /// possibly concurrently. May be empty.
  std::function<void(std::size_t, std::size_t)> progress;
};

/// Statistics of one render (docs/conventions.md, "Statistics").
struct RenderStats {
  std::string mode;                 ///< step policy name
  double stepVoxels = 0.0;          ///< uniform step (0 for other policies)
  double oversampling = 0.0;        ///< Nyquist oversampling factor q (0 for uniform)
  double windowVoxels = 0.0;        ///< max-filter window W (0 for uniform)
  int width = 0, height = 0;
  std::uint64_t rays = 0;           ///< one per pixel
  std::uint64_t raysHit = 0;        ///< rays that intersect the domain
  std::uint64_t raysTerminatedEarly = 0;
  std::uint64_t samples = 0;        ///< every reconstruction of f
  std::uint64_t samplesNonzero = 0; ///< samples where tau > 0 (the paper's count)
  std::uint64_t samplesSkipped = 0; ///< samples avoided by skipping (none yet)
  double marchedLength = 0.0;       ///< sum of clipped ray lengths marched, voxels
  double skippedLength = 0.0;       ///< ray length skipped, voxels (none yet)
  double earlyExitThreshold = 0.0;
  int threads = 0;
  double setupSeconds = 0.0;        ///< building derived data for this render
  double renderSeconds = 0.0;       ///< marching rays only
  double samplesPerSecond() const { return renderSeconds > 0.0 ? double(samples) / renderSeconds : 0.0; }
  /// JSON object with every field (snake_case names).
  std::string toJson() const;
};

/// Result of tracing one ray.
struct RayResult {
  glm::vec4 rgba{0.0f};             ///< premultiplied colour, alpha = 1 - T
  std::uint64_t samples = 0;
  std::uint64_t samplesNonzero = 0;
  double marchedLength = 0.0;
  bool hit = false;
  bool terminatedEarly = false;
};

/// Parametric interval [tEnter, tExit] (tEnter >= 0) where origin + t dir lies in [lo, hi];
/// std::nullopt when the ray misses. Robust for axis-parallel rays and degenerate boxes.
std::optional<std::pair<double, double>> clipRayToBox(const glm::dvec3& origin, const glm::dvec3& dir,
                                                      const glm::dvec3& lo, const glm::dvec3& hi);

/// Casts rays through one volume and transfer function.
/// @note render() and traceRay() are const and thread safe.
class RayCaster {
 public:
  RayCaster(Volume volume, TransferFunction transferFunction);

  /// Renders a width x height image. The same image bit for bit whatever options.threads.
  /// @throw std::invalid_argument for a zero-size image or invalid options.
  struct Result {
    Image image;
    RenderStats stats;
  };
  Result render(const Camera& camera, int width, int height, const RenderOptions& options) const;

  /// Traces one world-space ray (what render() does per pixel).
  RayResult traceRay(const Ray& worldRay, const RenderOptions& options) const;

  const Volume& volume() const { return mVolume; }
  const TransferFunction& transferFunction() const { return mTransferFunction; }

 private:
  Volume mVolume;
  TransferFunction mTransferFunction;
};

/// Throws std::invalid_argument if the options are unusable (non-positive step, threshold outside
/// [0,1), negative threads, tile size < 1), naming the option.
void validate(const RenderOptions& options);

}  // namespace nyqvol
