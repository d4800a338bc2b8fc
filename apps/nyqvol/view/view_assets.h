// The viewer's page (index.html, view.js, view.css in apps/nyqvol/view/), embedded into the
// program at build time by embed.cmake: nothing is read from disk or the network at run time.
#pragma once

#include <cstddef>
#include <string_view>

namespace nyqvol::app {

struct ViewAsset {
  const char* name;  ///< the file's name, e.g. "view.js"
  const unsigned char* data;
  std::size_t size;
};

/// The embedded file of that exact name, or nullptr.
const ViewAsset* findViewAsset(std::string_view name);

}  // namespace nyqvol::app
