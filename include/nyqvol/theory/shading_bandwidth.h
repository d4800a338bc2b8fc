/// @file shading_bandwidth.h
/// How much gradient shading adds to the integrand's frequency (docs/theory.md, "The shading
/// term"). A shaded sample emits k(f) S with S = 1 - w(|grad f|) + w(|grad f|) Phi(n), n the unit
/// normal: the product of h = k(f) with S has at most the sum of their bands, and S is a function
/// of (n, |grad f|) along the ray, so eq. 21 bounds its band by v_Phi |dn/ds| + v_w |d|grad f|/ds|.
/// Here v_Phi is the material's angular bandwidth, |dn/ds| <= |Hessian f| / |grad f| the rate
/// at which the normal turns, v_w the fade's bandwidth and |d|grad f|/ds| <= |Hessian f|.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/theory/nyquist.h>
#include <nyqvol/theory/transfer_function.h>

namespace nyqvol {

/// v_Phi: the essential bandwidth (cycles per radian, energyFraction of the non-DC energy) of
/// the shading factor Phi = ambient + diffuse |cos theta| + specular |cos(theta - theta0)|^shininess
/// along a great circle of normals through the light (theta the angle from it), taken as the
/// largest over theta0 in [0, pi/2], the angle between the light and the halfway vector; so it
/// holds whatever the light and the view. 0 when diffuse and specular are both 0.
/// @throw std::invalid_argument for an invalid material (checkMaterial) or fraction outside (0,1).
NYQVOL_API double shadingAngularBandwidth(const Material& material, double energyFraction = kDefaultEnergyFraction);

/// v_w: the essential bandwidth (cycles per data unit of |grad f|) of the fade from unshaded to
/// shaded between |grad f| = threshold and 2 threshold (normalWeight()'s smoothstep), over
/// |grad f| in [0, 4 threshold] mirrored at its ends, as v_g is taken over the transfer
/// function's domain: c / threshold with c fixed (about 0.6).
/// @throw std::invalid_argument for a threshold that is not finite and > 0.
NYQVOL_API double normalWeightBandwidth(double threshold, double energyFraction = kDefaultEnergyFraction);

/// The rates a region's normals and gradient magnitudes change at along any ray through it.
struct ShadingRates {
  double turn = 0.0;      ///< largest |dn/ds|, radians per voxel, where the region is shaded
  double gradient = 0.0;  ///< largest |d|grad f|/ds| where the fade is under way, data units per voxel^2
};

/// The shading term of a region: v_Phi turn + v_w gradient, cycles per voxel.
/// @throw std::invalid_argument for a negative or NaN input.
NYQVOL_API double shadingFrequency(double angularBandwidth, double weightBandwidth, const ShadingRates& rates);

}  // namespace nyqvol
