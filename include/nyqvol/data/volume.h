/// @file volume.h
/// Scalar volumes: loading (.vdb, raw, NRRD, NIfTI, TIFF stacks), writing, synthetic fields, and their metadata.
///
/// Every volume is an OpenVDB float grid with an index-to-world transform; this header keeps
/// OpenVDB out of view (include nyqvol/vdb_grid.h for the grid itself). The domain is the box of
/// voxel centres [indexMin, indexMin + dims - 1]; rays are clipped to it (docs/conventions.md).
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/core/fwd.h>

#include <glm/glm.hpp>

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace nyqvol {

/// Voxel types of raw and NRRD files.
enum class ScalarType { UInt8, Int8, UInt16, Int16, UInt32, Int32, Float32, Float64 };

/// Canonical name ("uint8", "int16", "float32", ...).
NYQVOL_API std::string_view toString(ScalarType type);
/// Parses a canonical name. @throw std::invalid_argument naming the allowed names.
NYQVOL_API ScalarType scalarTypeFromString(std::string_view name);
/// Bytes per voxel.
NYQVOL_API std::size_t scalarTypeSize(ScalarType type);

/// Dims and type of a raw file, from its name NAME_XxYxZ_TYPE.raw.
struct RawLayout {
  glm::ivec3 dims{0};
  ScalarType type = ScalarType::UInt8;
};

/// Parses NAME_XxYxZ_TYPE.raw (directory part ignored); std::nullopt when the name does not
/// follow the pattern. @throw std::invalid_argument when it follows it with an unknown TYPE.
NYQVOL_API std::optional<RawLayout> parseRawName(const std::filesystem::path& path);

/// A grid found in a .vdb file.
struct GridInfo {
  std::string name;
  std::string valueType;  ///< OpenVDB value type name: "float", "double", "vec3s", ...
};

/// Whether loadVolume() reads a raw or NRRD file's voxels through a memory map (MappedFile)
/// instead of copying them into an OpenVDB tree.
enum class MapMode {
  /// Map when the file allows it and its in-memory form (the file's bytes read, 4 bytes a voxel
  /// decoded, about 4 more for the tree) would exceed the memory budget.
  Auto,
  Always,  ///< map whenever the file allows it (otherwise load it into memory)
  Never,   ///< always load into memory
};

/// The memory budget a load or render works under when none is given: half of what
/// availableMemoryBytes() (core/memory.h) reports.
NYQVOL_API double defaultMemoryBudgetBytes();

/// Options for loadVolume().
struct LoadOptions {
  std::string gridName;               ///< .vdb: grid to load; empty = the first float grid
  std::optional<glm::ivec3> rawDims;  ///< raw: dims when the name does not carry them (must agree when it does)
  std::optional<ScalarType>
      rawType;  ///< raw: voxel type when the name does not carry a known one (must agree when it does)
  /// raw, TIFF stacks: world units per voxel (default 1,1,1); overrides NRRD and NIfTI spacings
  std::optional<glm::dvec3> spacing;
  /// raw, TIFF stacks: world position of voxel (0,0,0) (default 0); overrides a NRRD 'space
  /// origin' (the position of the file's first voxel, also on a mirrored axis) and a NIfTI origin
  std::optional<glm::dvec3> origin;
  /// NRRD: read a detached header's 'data file' even when it lies outside the header's folder (an
  /// absolute path, a ../ escape, a symlink out); by default such a header is refused.
  bool allowDataOutsideHeaderFolder = false;
  /// NIfTI: the frame (volume along the 4th axis, from 0) to load from a 4D file; a 4D file with
  /// more than one frame is refused without it.
  std::optional<int> frame;
  /// TIFF: the channel (from 0) to load from an ImageJ hyperstack, whose pages interleave channels
  /// and slices (channel fastest); a hyperstack of several channels is refused without it.
  std::optional<int> channel;
  /// DICOM: SeriesInstanceUID of the series to load from a folder or DICOMDIR holding several
  /// (listDicomSeries() in nyqvol/data/dicom.h lists them); empty = the only series.
  std::string seriesUid;
  /// DICOM: leave out the files of a folder or DICOMDIR that look like DICOM (preamble, extension,
  /// a DICOMDIR entry) but cannot be read (empty, corrupt, GDCM stops on them), and name them in
  /// loadNote(); by default the first such file is an InputError naming it.
  bool skipBadDicomFiles = false;
  /// Raw and NRRD: map the voxels instead of reading them (see MapMode). A file can be mapped
  /// when its voxels are uncompressed (raw files; NRRD's raw encoding), uint8, int8, uint16,
  /// int16 or float32, in this machine's byte order, on axes that are not mirrored. A mapped
  /// volume is what the fast path renders without copying; its OpenVDB tree (the reference
  /// integrator, --precise, the composite bound's gradient grid, writing it) is built on first
  /// use, when it fits the budget.
  MapMode map = MapMode::Auto;
  /// Bytes the volume's in-memory forms may take (MapMode::Auto's test, the mapped volume's
  /// tree); 0: defaultMemoryBudgetBytes().
  double memoryBudgetBytes = 0.0;
  /// A mapped volume: the voxel slices [first, last) along z that the load scans for the value
  /// range, the non-zero count and non-finite voxels, from the file's dims (a sort-last rank's
  /// slab, so that it reads only its part; the ranks' slabs must tile the file, and each then
  /// checks its own slices for NaN). Unset, or a volume that is read into memory: every slice.
  std::function<std::pair<int, int>(glm::ivec3 dims)> scanSlices;
  /// Called with what the scan of those slices found (minimum, maximum, non-zero voxels) to turn
  /// it into the whole file's (a reduction over the ranks); unset: the slices' figures stand.
  std::function<void(float& minValue, float& maxValue, std::uint64_t& nonzero)> combineScan;
};

/// An immutable scalar volume (cheap to copy: shares its grid).
/// @note Thread safe for concurrent reads.
class NYQVOL_API Volume {
 public:
  explicit Volume(std::shared_ptr<const VolumeData> data);

  const VolumeData& data() const { return *mData; }
  std::shared_ptr<const VolumeData> dataPtr() const { return mData; }

  /// Short name: the file stem or the synthetic field's name.
  const std::string& name() const;
  /// Name of the grid (the .vdb grid, or "density" for other sources).
  const std::string& gridName() const;
  /// File the volume came from (empty for synthetic volumes).
  const std::filesystem::path& sourcePath() const;
  /// The data file a detached header (.nhdr) names, or a NIfTI/Analyze pair's .img, resolved;
  /// empty for other sources.
  const std::filesystem::path& dataFilePath() const;
  /// Every file the load read: the source (when it is a file), its data file and every other one
  /// (each slice of a stack or series, a DICOMDIR's references, both halves of a header pair), so
  /// that no output replaces any of them (file_identity.h). Empty for synthetic volumes.
  std::vector<std::filesystem::path> inputFiles() const;
  /// Grids the source .vdb file holds (empty for other sources).
  const std::vector<GridInfo>& gridsInFile() const;
  /// What loading did to the file's values or chose among them, for `nyqvol info` ("level set
  /// converted to a fog volume", "NIfTI frame 2 of 5", "NIfTI scl_slope 2 and scl_inter 1
  /// applied"); empty when the stored values are used as they are.
  const std::string& loadNote() const;

  /// Index of the first voxel of the domain box.
  glm::ivec3 indexMin() const;
  /// Voxels along each axis of the domain box (>= 1).
  glm::ivec3 dims() const;
  /// World units per voxel along each index axis.
  glm::dvec3 spacing() const;
  /// World position of index (0,0,0).
  glm::dvec3 origin() const;
  /// Affine index-to-world matrix (column vectors, world = M * (i,j,k,1)).
  const glm::dmat4& indexToWorld() const;
  /// Inverse of indexToWorld().
  const glm::dmat4& worldToIndex() const;

  /// Smallest and largest value over the domain box (inactive voxels count as the background).
  float minValue() const;
  float maxValue() const;
  /// The grid's background value (what inactive voxels hold).
  float background() const;
  /// Active voxels of the grid (tiles counted by the voxels they cover).
  std::uint64_t activeVoxelCount() const;
  /// Bytes the grid occupies in memory (a mapped volume: 0 until its tree is built).
  std::size_t memoryBytes() const;
  /// Whether the voxels are read through a memory map of the file (LoadOptions::map).
  bool mapped() const;
  /// Bytes of the file mapped (0 unless mapped()).
  std::uint64_t mappedBytes() const;
  /// Of those, the bytes this process has read and holds (MappedFile::residentBytes()).
  std::uint64_t mappedResidentBytes() const;

 private:
  std::shared_ptr<const VolumeData> mData;
};

/// An axis-aligned box in world space.
struct WorldBox {
  glm::dvec3 lo{0.0}, hi{0.0};
};
/// The world-space bounds of the domain box's eight corners (voxel centres), under indexToWorld().
NYQVOL_API WorldBox worldBox(const Volume& volume);

/// Loads a volume, choosing the reader by extension: .vdb, .nrrd/.nhdr, .nii/.nii.gz, NIfTI-1 or
/// Analyze .hdr/.img pairs (from either file; dataFilePath() names the .img), .tif/.tiff
/// (a multi-page TIFF: one z slice per page), a folder of numbered .tif/.tiff files (one prefix,
/// no gaps, ordered by the number; a folder holding DICOM files is DICOM), otherwise raw.
/// DICOM (isDicomInput() in nyqvol/data/dicom.h: a folder, a DICOMDIR, a .dcm file or a file with the
/// DICM preamble) loads one series in patient coordinates (millimetres, DICOM's LPS axes), its
/// slices ordered along their normal, rescaled to modality units (Hounsfield units for CT).
///
/// Inputs are read through InputFile (nyqvol/io.h): special files are refused by name, sizes are
/// checked before reading. A NRRD axis whose 'space directions' entry is negative is mirrored: its
/// voxels are stored in reverse order with the origin moved to the file's last voxel, so every
/// sample keeps the world position the header gives it and the spacing stays positive; a NIfTI
/// axis with a negative sform/qform direction is mirrored the same way. A level-set .vdb grid
/// (signed distances) is converted to a fog volume (openvdb::tools::sdfToFogVolume: 0 outside,
/// rising to 1 inside the surface) and loadNote() says so.
/// @throw InputError naming the file and the problem (missing, not a regular file, truncated, bad
///        header, rotated directions, non-spatial kinds, NaN or out-of-float-range voxel, ...)
/// @throw std::invalid_argument for contradictory options (also raw dims or type that contradict the name).
NYQVOL_API Volume loadVolume(const std::filesystem::path& path, const LoadOptions& options = {});

/// Builds a volume from a dense array (x fastest, then y, then z).
/// @param spacing world units per voxel; @param origin world position of voxel (0,0,0).
/// @throw std::invalid_argument if values.size() != dims product, dims < 1, or a value is not finite.
NYQVOL_API Volume makeDenseVolume(glm::ivec3 dims, const std::vector<float>& values, std::string name,
                                  glm::dvec3 spacing = glm::dvec3(1.0), glm::dvec3 origin = glm::dvec3(0.0));

/// Writes the domain box as NAME_XxYxZ_TYPE-style raw data (values converted to type, clamped).
/// The file name is the caller's choice. Written to a temporary file and renamed.
NYQVOL_API void writeRaw(const Volume& volume, const std::filesystem::path& path, ScalarType type);
/// Writes an attached-header .nrrd (float32, spacings and origin), raw or gzip encoded.
NYQVOL_API void writeNrrd(const Volume& volume, const std::filesystem::path& path, bool gzip);
/// Writes the grid to a .vdb file under its gridName().
NYQVOL_API void writeVdb(const Volume& volume, const std::filesystem::path& path);

/// Synthetic fields (unit spacing, origin 0) for tests and demos.
/// A constant field of the given value.
NYQVOL_API Volume makeConstant(glm::ivec3 dims, float value);
/// f(i,j,k) = offset + dot(gradientPerVoxel, (i,j,k)).
NYQVOL_API Volume makeRamp(glm::ivec3 dims, glm::vec3 gradientPerVoxel, float offset);
/// The Marschner–Lobb function (1994), range [0,1], on [-1,1]^3.
NYQVOL_API double marschnerLobb(glm::dvec3 p, double fM = 6.0, double alpha = 0.25);
/// Marschner–Lobb sampled at n^3 voxels: voxel i sits at x = -1 + 2 i / (n - 1).
NYQVOL_API Volume makeMarschnerLobb(int n, double fM = 6.0, double alpha = 0.25);
/// One isotropic Gaussian: amplitude * exp(-|x - center|^2 / (2 sigma^2)), in voxel units.
struct GaussianBlob {
  glm::dvec3 centerVoxels{0.0};
  double sigmaVoxels = 1.0;
  double amplitude = 1.0;
};
/// Sum of Gaussian blobs.
NYQVOL_API Volume makeGaussianBlobs(glm::ivec3 dims, const std::vector<GaussianBlob>& blobs);

}  // namespace nyqvol
