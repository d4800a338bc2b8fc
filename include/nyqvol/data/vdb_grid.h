/// @file vdb_grid.h
/// The OpenVDB side of a Volume: its float grid and domain. Include only where the grid is needed
/// (a translation unit that includes OpenVDB costs ~15 s to compile).
#pragma once

#include <nyqvol/data/volume.h>

#include <openvdb/openvdb.h>

namespace nyqvol {

/// Smallest voxel volume (|det| of the index-to-world map) an OpenVDB transform holds: its maps
/// refuse |det| < 3e-15 as "nearly singular"; a little margin above that.
inline constexpr double kMinVdbVoxelVolume = 4e-15;

/// What a Volume shares between its copies.
struct VolumeData {
  openvdb::FloatGrid::ConstPtr grid;
  std::string name;
  std::string gridName;
  std::filesystem::path sourcePath;
  std::filesystem::path dataFilePath;  ///< a detached header's data file (.nhdr), else empty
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
};

/// Wraps an OpenVDB float grid.
/// @param name short name for messages and statistics.
/// @param domain the index box of the domain; default: the grid's active voxel bounding box.
/// @param indexToWorld replaces the grid's transform as the volume's index-to-world map (for maps
/// OpenVDB cannot represent); default: the grid's transform.
/// @throw InputError if the domain is empty, the transform is not affine, or a value is not finite
/// (the message names the first bad voxel).
Volume volumeFromGrid(openvdb::FloatGrid::Ptr grid, std::string name,
                      std::optional<openvdb::CoordBBox> domain = std::nullopt,
                      std::filesystem::path sourcePath = {}, std::vector<GridInfo> gridsInFile = {},
                      std::optional<glm::dmat4> indexToWorld = std::nullopt);

/// Initialises the OpenVDB library once (thread safe; called by every loader).
void initializeOpenVdb();

}  // namespace nyqvol
