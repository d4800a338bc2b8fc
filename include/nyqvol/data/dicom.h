/// @file dicom.h
/// DICOM inputs (read through GDCM): which paths loadVolume() hands to the DICOM reader, and the
/// series a folder or DICOMDIR holds, for `nyqvol info`.
#pragma once

#include <nyqvol/core/export.h>

#include <glm/glm.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace nyqvol {

/// One image series found in a DICOM folder, DICOMDIR or file.
struct DicomSeriesInfo {
  std::string uid;          ///< SeriesInstanceUID (0020,000E); what LoadOptions::seriesUid selects
  std::string description;  ///< SeriesDescription (0008,103E), may be empty
  std::string modality;     ///< Modality (0008,0060): CT, MR, ...
  int files = 0;            ///< image files of the series
  /// Columns, rows and slices (files, or the frames of one multi-frame file), in file order:
  /// before loadVolume() reorders axis-aligned series onto the world axes.
  glm::ivec3 dims{0};
  /// Column spacing, row spacing and slice spacing in millimetres (PixelSpacing swapped into
  /// x,y order; the slice spacing from ImagePositionPatient); 0 where unknown.
  glm::dvec3 spacingMm{0.0};
  std::string transferSyntax;  ///< the first file's transfer syntax, by name
  /// Why loadVolume() would refuse the series (mixed orientations, uneven spacing, ...); empty
  /// when its geometry is fine (pixel data is decoded only when loading).
  std::string problem;
};

/// True for what loadVolume() reads as DICOM: a folder, a file named DICOMDIR, a .dcm/.dicom/.ima
/// file, or a file of another (unknown) extension whose bytes 128..131 are the "DICM" preamble or
/// that starts like a DICOM data set without the preamble (old archives: its first two elements
/// are little-endian group 0002 or 0008 elements of sane lengths, explicit or implicit VR).
NYQVOL_API bool isDicomInput(const std::filesystem::path& path);

/// The image series under a folder (searched recursively), listed by a DICOMDIR, or in one file;
/// sorted by modality, description and UID. Readable DICOM files that are not images (reports,
/// presentation states) are left out. A candidate file (preamble, DICOM extension, DICOM start,
/// DICOMDIR entry) that GDCM cannot read, or an empty one, is refused by name unless
/// skipBadFiles (LoadOptions::skipBadDicomFiles), which leaves it out.
/// @throw InputError naming the path when it cannot be read or holds no DICOM image, or naming
///        the unreadable file ("'<f>': not a readable DICOM file (...)").
NYQVOL_API std::vector<DicomSeriesInfo> listDicomSeries(const std::filesystem::path& path, bool skipBadFiles);
NYQVOL_API std::vector<DicomSeriesInfo> listDicomSeries(const std::filesystem::path& path);

}  // namespace nyqvol
