/// @file data_directory.h
/// Where the bundled data (volumes and transfer-function presets) lies.
#pragma once

#include <nyqvol/core/export.h>

#include <filesystem>

namespace nyqvol {

/// The data folder used for presets and bundled volumes: $NYQVOL_DATA_DIR when it names a folder,
/// else share/nyqvol beside the installed library (found relative to the library, so a moved
/// install prefix still finds it), else, in a build tree, the source tree's data/.
NYQVOL_API std::filesystem::path dataDirectory();

}  // namespace nyqvol
