// What every command shares: the usage error, option-value parsing and the exit codes.
#pragma once

#include "number_list.h"

#include <nyqvol/core/image.h>
#include <nyqvol/render/camera.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace nyqvol::app {

/// Exit status: 0 success, 2 usage or input error (one line on stderr), 1 internal failure.
constexpr int kExitInput = 2;
constexpr int kExitInternal = 1;

constexpr const char* kThreadsHelp =
    "Worker threads (0 = all; more than the hardware threads are clamped to them, and --stats and the "
    "summary report the number used)";
constexpr const char* kMaxSamplesHelp =
    "Refuse, before rendering, a render that may take more samples than this: an upper bound from the "
    "rays' lengths through the volume and the smallest step the sampling can take (0 = no limit)";

/// A usage error found after parsing (e.g. a malformed --size).
struct UsageError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

/// `count` numbers separated by `sep` in the value `text` of `option`.
inline std::vector<double> parseNumberList(const std::string& option, const std::string& text, char sep,
                                           std::size_t count) {
  const std::vector<double> values = splitNumbers(option, text, sep);
  if (values.size() != count)
    throw UsageError(option + " '" + text + "': expected " + std::to_string(count) + " numbers separated by '" +
                     std::string(1, sep) + "'");
  return values;
}

/// --size WxH.
inline glm::ivec2 parseSize(const std::string& text) {
  const auto v = parseNumberList("--size", text, 'x', 2);
  if (v[0] != std::floor(v[0]) || v[1] != std::floor(v[1]) || v[0] < 1 || v[1] < 1 || v[0] > kMaxImageSide ||
      v[1] > kMaxImageSide)
    throw UsageError("--size '" + text + "': width and height must be whole numbers from 1 to " +
                     std::to_string(kMaxImageSide));
  return {int(v[0]), int(v[1])};
}

/// --up +x|+y|+z|-x|-y|-z.
inline glm::dvec3 parseAxis(const std::string& text) {
  try {
    return parseSignedAxis(text);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--up ") + e.what());
  }
}

}  // namespace nyqvol::app
