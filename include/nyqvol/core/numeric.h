/// @file numeric.h
/// Small numeric helpers every part shares: pi, the negligible-power threshold of the bandwidth
/// searches, number formatting for messages and files, and the energy-fraction check.
#pragma once

#include <nyqvol/core/export.h>

#include <string>

namespace nyqvol {

/// pi to double precision.
inline constexpr double kPi = 3.14159265358979323846;

/// Non-DC power at or below this fraction of a signal's mean square (DC included) is rounding
/// noise, not a frequency: double FFT round-off leaves ~1e-32 of it and float-stored data ~1e-14,
/// so anything this small means "constant" and a bandwidth is 0 rather than a random bin.
inline constexpr double kNegligiblePower = 1e-24;

/// Shortest text that reads back to the same double (std::to_chars), so written numbers
/// round-trip exactly: "0.1", "1e-30", "inf", "nan".
NYQVOL_API std::string formatNumber(double x);
/// Shortest text that reads back to the same float: a colour stored as 0.8f prints as "0.8",
/// not as the double 0.800000011920929.
NYQVOL_API std::string formatNumber(float x);
/// Six significant digits ("%.6g"), infinities as "inf" / "-inf": numbers in reports and labels.
NYQVOL_API std::string formatShort(double x);

/// Checks an energy fraction.
/// @param what names the parameter in the message, e.g. "essentialBandwidth: energyFraction".
/// @throw std::invalid_argument "<what> must lie in (0, 1), exclusive (got <fraction>)" unless
///        0 < fraction < 1.
NYQVOL_API void requireFraction(const char* what, double fraction);

}  // namespace nyqvol
