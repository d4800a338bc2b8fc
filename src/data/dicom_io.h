// The DICOM reader behind loadVolume() (private to the library; the public part is nyqvol/data/dicom.h).
#pragma once

#include <nyqvol/data/dicom.h>
#include <nyqvol/data/volume.h>

namespace nyqvol {

/// Reads one series of a folder, DICOMDIR or file (see loadVolume()).
/// @throw InputError naming the path (or the file of the series) and the problem.
Volume loadDicom(const std::filesystem::path& path, const LoadOptions& options);

}  // namespace nyqvol
