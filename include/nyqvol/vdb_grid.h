/// @file vdb_grid.h
/// The OpenVDB side of a Volume: its float grid and domain. Include only where the grid is needed
/// (a translation unit that includes OpenVDB costs ~15 s to compile).
#pragma once

#include <nyqvol/volume.h>

#include <openvdb/openvdb.h>

namespace nyqvol {

/// What a Volume shares between its copies.
struct VolumeData {
  openvdb::FloatGrid::ConstPtr grid;
  std::string name;
  std::string gridName;
  std::filesystem::path sourcePath;
  std::vector<GridInfo> gridsInFile;
  glm::ivec3 indexMin{0};
  glm::ivec3 dims{1};
  glm::dmat4 indexToWorld{1.0};
  glm::dmat4 worldToIndex{1.0};
  float minValue = 0.0f;
  float maxValue = 0.0f;
};

/// Wraps an OpenVDB float grid.
/// @param name short name for messages and statistics.
/// @param domain the index box of the domain; default: the grid's active voxel bounding box.
/// @throw InputError if the domain is empty, the transform is not affine, or a value is not finite
/// (the message names the first bad voxel).
Volume volumeFromGrid(openvdb::FloatGrid::Ptr grid, std::string name,
                      std::optional<openvdb::CoordBBox> domain = std::nullopt,
                      std::filesystem::path sourcePath = {}, std::vector<GridInfo> gridsInFile = {});

/// Initialises the OpenVDB library once (thread safe; called by every loader).
void initializeOpenVdb();

}  // namespace nyqvol
