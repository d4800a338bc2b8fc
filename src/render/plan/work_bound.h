/// @file work_bound.h
/// Bounds on the work of a render before it starts: the smallest step a policy can take, the ray
/// lengths through the domain, the samples they bound, and a pre-integration table's sub-steps;
/// internal to the render part.
#pragma once

#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>

#include <string>

namespace nyqvol {

/// A number as "%g" prints it, for messages.
std::string number(double x);

/// The smallest segment a policy can take, and what sets it (naming the option, library and CLI).
struct SmallestStep {
  double stepVoxels = 0.0;
  double perRay = 2.0;  ///< samples a ray may take beyond length / step: its first and last segments
  std::string what;
};

struct ShadingTerm;

/// The smallest segment of options.step; `tight` resolves global, kraus and adaptive steps (which
/// builds max|f'| or v_f), else their minimum step. A tight bound adds the shading term `shading`
/// (computed here when null).
SmallestStep smallestStep(const RayCaster& caster, const RenderOptions& options, bool tight,
                          const ShadingTerm* shading = nullptr);

/// Rays that may meet the domain box and their summed length inside it, voxels.
struct RayLengths {
  double rays = 0.0;
  double lengthVoxels = 0.0;
};

/// Every ray counted with the box's diagonal, the longest chord it has.
RayLengths quickRayLengths(const Volume& volume, int width, int height);
/// Each pixel's ray clipped to the box; rows summed in order, so the sum does not depend on threads.
RayLengths tightRayLengths(const Volume& volume, const Camera& camera, int width, int height, int threads);
/// Segments of a ray of length L at steps >= d: the first (jitter-shortened) one, ceil((L - first) / d)
/// more; the relative slack covers the rounding of t.
double samplesFor(const RayLengths& rays, const SmallestStep& step);
/// The transfer-function samples a PreintegrationTable build takes: entry (i, j) integrates with
/// max(1, ceil(|v_j - v_i| / dv)) sub-steps, at most kMaxPreintegrationSubSteps, dv = 1 / (2 q v_g)
/// over the function's value range (preintegration.h); summed by span |i - j|, O(resolution).
double tableSubSteps(const TransferFunction& tf, const PreintegratedStep& p, double tfBandwidth);

}  // namespace nyqvol
