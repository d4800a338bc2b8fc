/// @file colormap.h
/// The colour maps of nyqvol's false-colour pictures: error images (magma) and frequency maps
/// (inferno). Both take t in [0, 1] (clamped) and return linear RGB, interpolated between sRGB stops.
#pragma once

#include <nyqvol/core/export.h>

#include <glm/glm.hpp>

namespace nyqvol {

/// matplotlib's "magma" at t = 0, 1/8, ..., 1 with t = 0 pure black ("no error" is unmistakable),
/// interpolated in double. @note Thread-safe.
NYQVOL_API glm::vec3 magmaColour(double t);

/// A few stops of matplotlib's "inferno", interpolated in float: the frequency map's scale.
/// @note Thread-safe.
NYQVOL_API glm::vec3 infernoColour(double t);

}  // namespace nyqvol
