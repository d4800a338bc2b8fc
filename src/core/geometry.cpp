#include <nyqvol/core/geometry.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace nyqvol {

std::optional<std::pair<double, double>> clipRayToBox(const glm::dvec3& origin, const glm::dvec3& dir,
                                                      const glm::dvec3& lo, const glm::dvec3& hi) {
  double tEnter = 0.0;
  double tExit = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (dir[a] == 0.0) {
      // Parallel to this slab: inside it for every t, or never (faces count as inside).
      if (origin[a] < lo[a] || origin[a] > hi[a]) return std::nullopt;
      continue;
    }
    const double inv = 1.0 / dir[a];
    double tNear = (lo[a] - origin[a]) * inv;
    double tFar = (hi[a] - origin[a]) * inv;
    if (tNear > tFar) std::swap(tNear, tFar);
    tEnter = std::max(tEnter, tNear);
    tExit = std::min(tExit, tFar);
    if (tEnter > tExit) return std::nullopt;
  }
  if (!std::isfinite(tExit)) return std::nullopt;  // zero direction
  return std::make_pair(tEnter, tExit);
}

}  // namespace nyqvol
