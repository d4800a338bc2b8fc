/// @file plugin_api.h
/// (internal) The readers and writers that need a heavy library live in plugins, shared libraries
/// that libnyqvol opens with dlopen() the first time a file needs them (plugin_loader.h), so that
/// a program that never reads such a file never loads the library:
///
///   libnyqvol_oiio.so   OpenImageIO: reading images, writing .jpg and .tif, TIFF stacks
///   libnyqvol_dicom.so  GDCM: DICOM series
///   libnyqvol_nifti.so  libnifti2: NIfTI-1/2 and Analyze
///   libnyqvol_nrrd.so   Teem: NRRD (read or mapped)
///
/// Each plugin exports two C functions: nyqvolPluginHost(), which hands it the library's internal
/// helpers (HostTable: libnyqvol exports only its public API, so the plugin cannot link them), and
/// its entry (nyqvolOiioPlugin(), ...), which returns its table of functions. A static libnyqvol
/// (and nyqvol_internal, for the tests) has the plugins built in (builtin_plugins.cpp): there the
/// entries are called directly and nothing is opened.
#pragma once

#include "core/isolated_process.h"
#include "data/format_names.h"
#include "data/readers.h"

#include <nyqvol/core/image.h>
#include <nyqvol/data/dicom.h>
#include <nyqvol/data/volume.h>

#include <filesystem>
#include <string_view>
#include <vector>

namespace nyqvol::readers {

/// libnyqvol_oiio.so's TIFF stack reader (data/tiff_stack_io.cpp).
Volume loadTiffStackWithOiio(const std::filesystem::path& path, const LoadOptions& options);

}  // namespace nyqvol::readers

namespace nyqvol::plugins {

/// Raised whenever a table below or the host table changes: a plugin of another version is
/// refused as not installed rather than called through the wrong layout.
inline constexpr int kPluginAbi = 1;

/// libnyqvol_oiio.so.
struct ImageFunctions {
  int abi;
  Image (*readImage)(const std::filesystem::path& path);
  /// Writes a .jpg/.jpeg or .tif/.tiff to tmp; messages name shown (the file the user asked for).
  void (*writeImage)(const Image& image, const std::filesystem::path& tmp, const std::filesystem::path& shown);
  Volume (*loadTiffStack)(const std::filesystem::path& path, const LoadOptions& options);
};

/// libnyqvol_dicom.so.
struct DicomFunctions {
  int abi;
  Volume (*loadDicom)(const std::filesystem::path& path, const LoadOptions& options);
  std::vector<DicomSeriesInfo> (*listDicomSeries)(const std::filesystem::path& path, bool skipBadFiles);
};

/// libnyqvol_nifti.so and libnyqvol_nrrd.so: one reader each.
struct VolumeReaderFunctions {
  int abi;
  Volume (*load)(const std::filesystem::path& path, const LoadOptions& options);
};

/// The library's internal functions the plugins call: name, then the function.
#define NYQVOL_PLUGIN_HOST_FUNCTIONS(X)                                    \
  X(quoted, readers::quoted)                                               \
  X(lower, readers::lower)                                                 \
  X(dimsText, readers::dimsText)                                           \
  X(numberText, readers::numberText)                                       \
  X(checkedByteCount, readers::checkedByteCount)                           \
  X(hostIsLittleEndian, readers::hostIsLittleEndian)                       \
  X(decodeVoxels, readers::decodeVoxels)                                   \
  X(requireFinite, readers::requireFinite)                                 \
  X(denseFromFile, readers::denseFromFile)                                 \
  X(mirrorAxis, readers::mirrorAxis)                                       \
  X(sizeProblem, readers::sizeProblem)                                     \
  X(withLoadNote, readers::withLoadNote)                                   \
  X(withDataFile, readers::withDataFile)                                   \
  X(withOtherInputFiles, readers::withOtherInputFiles)                     \
  X(axisPlacement, readers::axisPlacement)                                 \
  X(placedVolume, readers::placedVolume)                                   \
  X(inflateStream, readers::inflateStream)                                 \
  X(voxelText, readers::voxelText)                                         \
  X(shouldMap, readers::shouldMap)                                         \
  X(mappedVolume, readers::mappedVolume)                                   \
  X(resolveDataFile, readers::resolveDataFile)                             \
  X(isTiffStackName, readers::isTiffStackName)                             \
  X(hasDicmPreamble, readers::hasDicmPreamble)                             \
  X(looksLikeDicomWithoutPreamble, readers::looksLikeDicomWithoutPreamble) \
  X(hasDicomExtension, readers::hasDicomExtension)                         \
  X(isDicomdirName, readers::isDicomdirName)                               \
  X(runIsolated, isolation::runIsolated)

struct HostTable {
  int abi;
#define NYQVOL_PLUGIN_HOST_FIELD(name, function) decltype(&function) name;
  NYQVOL_PLUGIN_HOST_FUNCTIONS(NYQVOL_PLUGIN_HOST_FIELD)
#undef NYQVOL_PLUGIN_HOST_FIELD
  void (isolation::Channel::*channelSend)(char type, std::string_view payload) const;
};

}  // namespace nyqvol::plugins

/// What a plugin exports, whatever the visibility it is built with.
#define NYQVOL_PLUGIN_EXPORT extern "C" __attribute__((visibility("default")))

/// The plugins' entries. Each returns its table; nyqvolPluginHost() (plugin_host.cpp, in every
/// plugin) takes the host's, and returns false for a host of another kPluginAbi.
NYQVOL_PLUGIN_EXPORT bool nyqvolPluginHost(const nyqvol::plugins::HostTable* host);
NYQVOL_PLUGIN_EXPORT const nyqvol::plugins::ImageFunctions* nyqvolOiioPlugin();
NYQVOL_PLUGIN_EXPORT const nyqvol::plugins::DicomFunctions* nyqvolDicomPlugin();
NYQVOL_PLUGIN_EXPORT const nyqvol::plugins::VolumeReaderFunctions* nyqvolNiftiPlugin();
NYQVOL_PLUGIN_EXPORT const nyqvol::plugins::VolumeReaderFunctions* nyqvolNrrdPlugin();
