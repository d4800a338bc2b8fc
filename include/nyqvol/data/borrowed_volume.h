/// @file borrowed_volume.h
/// Volumes over memory the caller lends (a numpy array): its voxels read in place, in their own
/// precision, the way a mapped file's are (LoadOptions::map), with no copy and no OpenVDB tree
/// until something asks for one.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/data/volume.h>

#include <cstdint>
#include <memory>
#include <string>

namespace nyqvol {

/// The most bytes of voxels a volume may borrow. Past the dense limit (kMaxDenseBytes, 1 GiB) the
/// fast path keeps the per-cell tables of a mapped volume in a cache keyed by its file, which a
/// borrowed volume does not have: larger arrays are copied by the caller instead.
inline constexpr std::uint64_t kMaxBorrowedBytes = std::uint64_t(1) << 30;

/// Whether borrowVolume() reads voxels of `type` as they are: uint8, int8, uint16, int16 and
/// float32 (the fast path's voxel storages) in this machine's byte order; the types a raw file can
/// be mapped with.
NYQVOL_API bool borrowableType(ScalarType type);

/// A volume over `dims.x * dims.y * dims.z` voxels of `type` at `voxels` (x fastest, then y, then
/// z; aligned for the type), read in place, read-only. `owner` keeps that memory alive: the volume
/// and every copy of it and of its derived data hold it, and release it with the last one (from
/// whichever thread that is). At least kLargeSlackBytes (core/memory.h) past the last voxel must
/// be readable: the ray-packet kernels load a word at each voxel (allocateLarge() and MappedFile
/// leave that slack). One parallel pass finds the value range, the non-zero voxels and any
/// non-finite one (refused, by its voxel). The volume is mapped() (read in place) but has no
/// file: sourcePath() is empty, mappedResidentBytes() 0; its tree is built on first use, within
/// defaultMemoryBudgetBytes(), as a mapped file's.
/// @warning The memory must not change while the volume lives: its value range and whatever has
/// been derived from it (tables, gradients, the tree) would no longer match the voxels.
/// @param spacing world units per voxel; @param origin world position of voxel (0,0,0).
/// @throw std::invalid_argument for a type borrowableType() refuses, null voxels or owner, voxels
///        not aligned for the type, dims < 1, more than kMaxBorrowedBytes, a placement
///        makeDenseVolume() refuses, or a float voxel that is NaN or infinite.
NYQVOL_API Volume borrowVolume(ScalarType type, const void* voxels, glm::ivec3 dims, glm::dvec3 spacing,
                               glm::dvec3 origin, std::shared_ptr<const void> owner, std::string name);

/// Whether the volume reads memory lent to borrowVolume() (then mapped() is true as well).
NYQVOL_API bool isBorrowed(const Volume& volume);

}  // namespace nyqvol
