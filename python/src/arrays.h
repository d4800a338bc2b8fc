/// @file arrays.h
/// numpy arrays to and from the library's volumes and images, for the Python module.
#pragma once

#include <nyqvol/core/image.h>
#include <nyqvol/data/volume.h>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>

namespace nyqvol::python {

/// A volume from a C-contiguous 3D array indexed [z, y, x] (x fastest in memory, as the library's
/// dense order), of uint8, int8, uint16, int16, uint32, int32, float32 or float64. uint8, int8,
/// uint16, int16 and float32 arrays are borrowed (borrowVolume): read where they lie, in their
/// own precision, the volume holding a reference to the array; uint32, int32 and float64 are
/// converted once to float32 voxels the volume owns. `copy`, an array whose buffer ends too near
/// a page boundary for the kernels' slack, or one that is not aligned: its voxels are copied, as
/// they are, into memory the volume owns. Past kMaxBorrowedBytes the values go into an OpenVDB
/// float grid. @throw std::invalid_argument (ValueError) for a non-array, another rank, an empty
/// or non-contiguous array, another dtype, a non-native byte order, or a value that is NaN,
/// infinite or beyond float's range.
Volume volumeFromArray(const pybind11::handle& array, const glm::dvec3& spacing, const glm::dvec3& origin,
                       std::string name, bool copy);

/// The volume's domain box as a float32 array [z, y, x], without a copy beyond the one that makes
/// it dense (a mapped or borrowed volume's voxels converted where they lie, with no tree built):
/// the array owns it through a capsule.
pybind11::array_t<float> volumeToArray(const Volume& volume);

/// The image as a float32 array (height, width, 4), row 0 at the top, premultiplied linear RGBA.
/// No copy: the image moves into a capsule that the array's base holds.
pybind11::array_t<float> imageToArray(Image&& image);

/// An Image from a float array (height, width, 4) or (height, width, 3) (alpha 1), any strides;
/// `what` names the argument in errors. @throw std::invalid_argument (ValueError).
Image imageFromArray(const pybind11::handle& array, const std::string& what);

}  // namespace nyqvol::python
