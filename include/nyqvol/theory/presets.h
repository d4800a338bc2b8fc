/// @file presets.h
/// The bundled transfer-function presets (data/tf/NAME.json): listing them, resolving a --tf
/// argument to a file, and choosing one for a volume by its name.
#pragma once

#include <nyqvol/core/export.h>

#include <filesystem>
#include <string>
#include <vector>

namespace nyqvol {

/// Resolves a --tf argument: an existing file, or the name of a preset in the data folder
/// (data/tf/NAME.json). The data folder is $NYQVOL_DATA_DIR, else share/nyqvol beside the installed
/// library, else (in a build tree) the source tree's data/.
/// @throw InputError naming the argument and listing the presets when neither exists.
NYQVOL_API std::filesystem::path resolveTransferFunction(const std::string& fileOrPreset);
/// Names of the presets in the data folder (sorted).
NYQVOL_API std::vector<std::string> transferFunctionPresets();
/// The preset whose name is a prefix of the volume's name (e.g. "tooth" for tooth_103x94x161_uint8),
/// the longest such, or an empty string.
NYQVOL_API std::string presetForVolumeName(const std::string& volumeName);

}  // namespace nyqvol
