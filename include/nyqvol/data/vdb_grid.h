/// @file vdb_grid.h
/// The OpenVDB side of a Volume: its float grid and domain. Include only where the grid is needed
/// (a translation unit that includes OpenVDB costs ~15 s to compile).
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/data/volume.h>

#include <openvdb/openvdb.h>

#include <cstdint>
#include <memory>
#include <mutex>

namespace nyqvol {

class MappedFile;

/// Smallest voxel volume (|det| of the index-to-world map) an OpenVDB transform holds: its maps
/// refuse |det| < 3e-15 as "nearly singular"; a little margin above that.
inline constexpr double kMinVdbVoxelVolume = 4e-15;

/// The most bytes of one block of MappedVoxels::contentHash.
inline constexpr std::uint64_t kContentHashBlockBytes = std::uint64_t(1) << 20;

/// The voxels of a volume read through a memory map of its file (LoadOptions::map): x fastest,
/// this machine's byte order, of a type the fast path reads as it is (VoxelStorage). The
/// OpenVDB tree is built from them only when something asks for it (VolumeData::tree()).
struct MappedVoxels {
  std::shared_ptr<const MappedFile> file;
  const void* voxels = nullptr;
  ScalarType type = ScalarType::UInt8;
  glm::dvec3 spacing{1.0}, origin{0.0};  ///< the placement the tree gets
  std::uint64_t nonzero = 0;             ///< voxels other than 0 (the tree's active voxels)
  /// A hash of the voxel bytes of the z slices [hashedSlices.x, hashedSlices.y), the ones the load
  /// scanned (LoadOptions::scanSlices; all of them otherwise), computed in that scan: the sum mod
  /// 2^64 of the XXH64 of each block (a slice cut in pieces of kContentHashBlockBytes) seeded with
  /// the block's index in the file, so it is the same whatever the thread count, and the hashes of
  /// slabs that tile the file add up to the whole file's. The cell cache's key (cell_cache.h).
  std::uint64_t contentHash = 0;
  glm::ivec2 hashedSlices{0};
  double budgetBytes = 0.0;  ///< the memory budget the tree must fit (LoadOptions)
  /// The tree, once built (under the mutex).
  mutable std::mutex mutex;
  mutable openvdb::FloatGrid::ConstPtr tree;
};

/// What a Volume shares between its copies.
struct NYQVOL_API VolumeData {
  /// The OpenVDB grid; null for a mapped volume (read it through tree()).
  openvdb::FloatGrid::ConstPtr grid;
  /// Where set, the voxels are read from a memory map of the file (grid stays null).
  std::shared_ptr<const MappedVoxels> mapped;
  std::string name;
  std::string gridName;
  std::filesystem::path sourcePath;
  std::filesystem::path dataFilePath;  ///< a detached header's data file (.nhdr), else empty
  /// Every other file the load read (a stack's slices, a series' files, a DICOMDIR's references,
  /// a header pair's other half); see Volume::inputFiles().
  std::vector<std::filesystem::path> otherInputFiles;
  std::vector<GridInfo> gridsInFile;
  std::string loadNote;  ///< see Volume::loadNote()
  glm::ivec3 indexMin{0};
  glm::ivec3 dims{1};
  glm::dmat4 indexToWorld{1.0};
  glm::dmat4 worldToIndex{1.0};
  /// False when indexToWorld is finer than an OpenVDB transform can hold (a voxel volume below
  /// 3e-15, e.g. micrometre voxels in metres): the grid then carries a unit transform, the exact
  /// map lives here only, and writeVdb() refuses the volume.
  bool gridHoldsTransform = true;
  float minValue = 0.0f;
  float maxValue = 0.0f;

  /// The grid; for a mapped volume built from the mapped voxels on first use (the same grid
  /// loading the file into memory gives), once the memory budget allows it.
  /// @throw std::invalid_argument naming the file when the tree would exceed the budget.
  const openvdb::FloatGrid& tree() const { return *treePtr(); }
  openvdb::FloatGrid::ConstPtr treePtr() const;
};

/// Wraps an OpenVDB float grid.
/// @param name short name for messages and statistics.
/// @param domain the index box of the domain; default: the grid's active voxel bounding box.
/// @param indexToWorld replaces the grid's transform as the volume's index-to-world map (for maps
/// OpenVDB cannot represent); default: the grid's transform.
/// @throw InputError if the domain is empty, the transform is not affine, or a value is not finite
/// (the message names the first bad voxel).
NYQVOL_API Volume volumeFromGrid(openvdb::FloatGrid::Ptr grid, std::string name,
                                 std::optional<openvdb::CoordBBox> domain = std::nullopt,
                                 std::filesystem::path sourcePath = {}, std::vector<GridInfo> gridsInFile = {},
                                 std::optional<glm::dmat4> indexToWorld = std::nullopt);

/// Initialises the OpenVDB library once (thread safe; called by every loader).
NYQVOL_API void initializeOpenVdb();

}  // namespace nyqvol
