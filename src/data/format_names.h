/// @file format_names.h
/// (internal) What loadVolume() decides about a path before a reader's plugin is opened (the
/// plugins themselves call these through the host table, plugins/plugin_api.h): the DICOM file
/// tests beside nyqvol/data/dicom.h's isDicomInput(). Defined in format_names.cpp with
/// readers.h's isNiftiName(), isTiffStackName() and resolveDataFile().
#pragma once

#include <filesystem>

namespace nyqvol::readers {

/// Bytes 128..131 of the file are "DICM".
bool hasDicmPreamble(const std::filesystem::path& path);
/// A file without the preamble whose first two elements look like a DICOM data set's
/// (isDicomInput()).
bool looksLikeDicomWithoutPreamble(const std::filesystem::path& path);
/// .dcm, .dicom or .ima (any case).
bool hasDicomExtension(const std::filesystem::path& path);
/// A file named DICOMDIR (any case).
bool isDicomdirName(const std::filesystem::path& path);

}  // namespace nyqvol::readers
