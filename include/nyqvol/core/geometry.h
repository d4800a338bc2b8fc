/// @file geometry.h
/// Ray and box geometry shared by the parts that march along rays (render) and sample along them
/// (theory's spectra).
#pragma once

#include <nyqvol/core/export.h>

#include <glm/glm.hpp>

#include <optional>
#include <utility>

namespace nyqvol {

/// Parametric interval [tEnter, tExit] (tEnter >= 0) where origin + t dir lies in [lo, hi];
/// std::nullopt when the ray misses. Robust for axis-parallel rays and degenerate boxes.
NYQVOL_API std::optional<std::pair<double, double>> clipRayToBox(const glm::dvec3& origin, const glm::dvec3& dir,
                                                                 const glm::dvec3& lo, const glm::dvec3& hi);

}  // namespace nyqvol
