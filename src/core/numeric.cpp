#include <nyqvol/core/numeric.h>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace nyqvol {

std::string formatNumber(double x) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, r.ptr);
}

std::string formatNumber(float x) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, r.ptr);
}

std::string formatShort(double x) {
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

void requireFraction(const char* what, double fraction) {
  if (!(fraction > 0.0 && fraction < 1.0))
    throw std::invalid_argument(std::string(what) + " must lie in (0, 1), exclusive (got " + formatNumber(fraction) +
                                ")");
}

}  // namespace nyqvol
