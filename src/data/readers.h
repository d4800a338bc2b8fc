/// @file readers.h
/// The library's private side of loadVolume(): the readers that live in their own files and the
/// helpers they share with volume_io.cpp (not installed).
#pragma once

#include <nyqvol/data/volume.h>

#include <glm/glm.hpp>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace nyqvol {
class InputFile;  // nyqvol/core/io.h
}

namespace nyqvol::readers {

/// "'<path>'", for messages.
std::string quoted(const std::filesystem::path& p);
std::string lower(std::string s);
/// "XxYxZ".
std::string dimsText(glm::ivec3 d);
/// Shortest text that reads back as v.
std::string numberText(double v);
/// Bytes that dims voxels of type need. @throw InputError when that is 2^64 bytes or more.
std::uint64_t checkedByteCount(const std::filesystem::path& path, glm::ivec3 d, ScalarType type);
bool hostIsLittleEndian();
/// Converts voxels of a file type to float (x fastest); bigEndian as the bytes are stored.
/// @throw InputError naming the voxel for a float64 value beyond the float range.
std::vector<float> decodeVoxels(const std::filesystem::path& path, const char* bytes, glm::ivec3 dims, ScalarType type,
                                bool bigEndian);
/// @throw InputError naming the file and the first voxel that is NaN or infinite.
void requireFinite(const std::vector<float>& values, glm::ivec3 dims, const std::filesystem::path& path);
/// A dense volume (x fastest) that remembers its file; values are checked to be finite.
/// @throw InputError naming the file for bad values or a placement OpenVDB cannot hold.
Volume denseFromFile(const std::filesystem::path& path, glm::ivec3 dims, std::vector<float> values, glm::dvec3 spacing,
                     glm::dvec3 origin);
/// Reverses the x-fastest array along axis: the last voxel along it becomes voxel 0.
void mirrorAxis(std::vector<float>& values, glm::ivec3 dims, int axis);
/// "'<path>': truncated: <what><actual> bytes, expected ..." or "size does not match ...".
std::string sizeProblem(const std::filesystem::path& path, std::uint64_t actual, std::uint64_t expected,
                        glm::ivec3 dims, ScalarType type, const char* what);
/// A copy of volume that remembers the file (or folder) it was loaded from (sourcePath()).
Volume withSource(const Volume& volume, const std::filesystem::path& path);
/// A copy of volume with its load note set (see Volume::loadNote()).
Volume withLoadNote(const Volume& volume, std::string note);
/// A copy of volume that names the data file its detached header pointed to.
Volume withDataFile(const Volume& volume, std::filesystem::path dataFile);
/// A copy of volume that also names files (beyond its source and data file) the load read, so that
/// no output replaces them (Volume::inputFiles()).
Volume withOtherInputFiles(const Volume& volume, std::vector<std::filesystem::path> files);

/// Diagonal index-to-world placement: world[a] = origin[a] + index[a] * spacing[a], where the
/// file's axes with a negative direction have been mirrored (their voxels reversed).
struct AxisPlacement {
  glm::dvec3 spacing{1.0};
  glm::dvec3 origin{0.0};
  glm::bvec3 mirrored{false};
};
/// The placement of an affine index-to-world map with columns m[0..2] (directions) and m[3]
/// (the position of the file's voxel 0), for a volume of dims voxels; rotations and axis swaps
/// are refused naming what: "<what> is not axis aligned (...)".
/// @throw InputError naming the file.
AxisPlacement axisPlacement(const std::filesystem::path& path, const glm::dmat4& m, glm::ivec3 dims,
                            const std::string& what);

/// A volume of the file's voxels (x fastest) placed by a whole affine index-to-world map m
/// (columns m[0..2]: the file's axes; m[3]: the position of its voxel 0): axis swaps and mirrors
/// (directions along the world axes to within 1e-9 of their length) reorder the voxels onto the
/// world axes with positive spacing; any other map (oblique, sheared) is kept as the volume's
/// affine map (Volume::indexToWorld()). originOverride (LoadOptions::origin) replaces the world
/// position of the volume's voxel (0,0,0). Values are checked to be finite (the file's voxel named).
/// alignedTolerance: off-axis components up to this fraction of a direction's length count as
/// zero (1e-9: rounding of printed values; DICOM's cosines take 1e-4). name: the volume's name
/// (empty: the file's stem).
/// @throw InputError naming the file and what (the map's name) for a degenerate map.
inline constexpr double kDefaultAlignedTolerance = 1e-9;
Volume placedVolume(const std::filesystem::path& path, glm::ivec3 dims, std::vector<float> values, const glm::dmat4& m,
                    const std::string& what, const std::optional<glm::dvec3>& originOverride = std::nullopt,
                    double alignedTolerance = kDefaultAlignedTolerance, const std::string& name = "");

/// How inflateStream() reads its bytes: a gzip stream (one or more members), or a zlib or gzip
/// one (the header tells).
enum class StreamFormat { Gzip, ZlibOrGzip };
/// Inflates the stream of file's bytes [begin, end) with zlib's inflate() (not gzread(), which
/// takes a stream cut short for a whole one), writing the inflated bytes [skip, skip + outSize)
/// to out and discarding the rest. The stream must end properly: every member reaches its end,
/// where zlib checks its trailer (gzip: CRC-32 and ISIZE; zlib: Adler-32); nothing but further
/// gzip members may follow it. Errors name shown. @return the bytes the stream inflates to.
/// @throw InputError "'<shown>': truncated gzip stream (no trailer)...", "corrupt gzip stream
/// (...)", "... bytes after the end of the gzip stream (trailing junk)".
std::uint64_t inflateStream(const std::filesystem::path& shown, const InputFile& file, std::uint64_t begin,
                            std::uint64_t end, StreamFormat format, std::uint64_t skip, char* out, std::size_t outSize);

/// "(i,j,k)" of the n-th voxel (x fastest), for messages.
std::string voxelText(std::size_t n, glm::ivec3 dims);

/// Whether voxels of a file type can be mapped as they are (mapped_volume.cpp): uint8, int8,
/// uint16, int16, float32 in this machine's byte order.
bool mappableType(ScalarType type);
/// Bytes loading a file into memory takes: its bytes, the decoded floats, the tree (estimate).
double inMemoryLoadBytes(glm::ivec3 dims, ScalarType type);
/// Whether to map a file's voxels (LoadOptions::map and memoryBudgetBytes) rather than read them;
/// the caller has checked the layout (uncompressed, host order, no mirrored axis, the data's
/// offset a multiple of the voxel size), or passes
/// mappable = false where it does not hold.
/// @throw std::invalid_argument (checkMemory()) naming the file when it is to be loaded and the
/// load needs more memory than the process may have.
bool shouldMap(const std::filesystem::path& path, const LoadOptions& options, glm::ivec3 dims, ScalarType type,
               bool mappable = true);
/// A volume over the voxels of dataPath from offset, mapped (MappedFile) and scanned once in
/// parallel for the value range, the non-zero count and the first non-finite voxel (refused by
/// name, as a loaded file's); path names the file the user gave (messages, sourcePath()).
/// @throw InputError naming the file.
Volume mappedVolume(const std::filesystem::path& path, const std::filesystem::path& dataPath, std::uint64_t offset,
                    glm::ivec3 dims, ScalarType type, glm::dvec3 spacing, glm::dvec3 origin,
                    const LoadOptions& options);

/// A detached header's data file. Relative names resolve against the header's folder and, once
/// symlinks and ../ are resolved, must stay inside it; absolute names are refused too, unless
/// allowOutside (LoadOptions::allowDataOutsideHeaderFolder): a header is often downloaded with
/// its data, and should not make us read whatever file it names. field prefixes the name in
/// messages ("data file: ", "ElementDataFile = ").
/// @throw InputError naming the header.
std::filesystem::path resolveDataFile(const std::filesystem::path& header, const std::string& name, bool allowOutside,
                                      const std::string& field);

/// NRRD (.nrrd, .nhdr) through Teem's nrrd library (nrrd_io.cpp).
Volume loadNrrd(const std::filesystem::path& path, const LoadOptions& options);

/// NIfTI-1 and NIfTI-2 (.nii, .nii.gz) and header/image pairs (.hdr + .img, NIfTI-1 or Analyze
/// 7.5; either gzipped) through libnifti (nifti_io.cpp). A pair's volume names its .img as its
/// data file (Volume::dataFilePath()).
Volume loadNifti(const std::filesystem::path& path, const LoadOptions& options);
/// True for the names loadNifti() reads (any case): .nii, .nii.gz, .hdr, .hdr.gz, and .img or
/// .img.gz when the .hdr of the same stem lies beside it (a raw file may be called .img too).
bool isNiftiName(const std::filesystem::path& path);

/// MetaImage (.mhd header with its data file, .mha with the data after the header) by nyqvol's
/// own reader (metaimage_io.cpp): 3D scalar MET_* types, raw or zlib-compressed data.
Volume loadMetaImage(const std::filesystem::path& path, const LoadOptions& options);
/// True for .mhd and .mha names (any case).
bool isMetaImageName(const std::filesystem::path& path);

/// TIFF stacks through OpenImageIO (tiff_stack_io.cpp): a multi-page .tif/.tiff, or a folder of
/// slice_<N>.tif files numbered without gaps.
Volume loadTiffStack(const std::filesystem::path& path, const LoadOptions& options);
/// True for .tif/.tiff names and for folders that hold slice_<N>.tif files.
bool isTiffStackName(const std::filesystem::path& path);

}  // namespace nyqvol::readers
