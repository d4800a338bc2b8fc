#include "arrays.h"

#include <nyqvol/core/memory.h>
#include <nyqvol/data/borrowed_volume.h>
#include <nyqvol/data/sampler.h>

#include <unistd.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace py = pybind11;

namespace nyqvol::python {
namespace {

std::string shapeText(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

/// "[z, y, x]" of the flat index i in an array of dims (x, y, z).
std::string indexText(std::size_t i, const glm::ivec3& dims) {
  const std::size_t x = i % std::size_t(dims.x), y = (i / std::size_t(dims.x)) % std::size_t(dims.y),
                    z = i / (std::size_t(dims.x) * std::size_t(dims.y));
  return "[" + std::to_string(z) + ", " + std::to_string(y) + ", " + std::to_string(x) + "]";
}

/// Whether value v (at flat index i) fits a float voxel; throws naming it [z, y, x] otherwise.
template <class T>
void requireFloatValue(T v, std::size_t i, const glm::ivec3& dims) {
  if constexpr (std::is_floating_point_v<T>) {
    if (!std::isfinite(v) || std::abs(double(v)) > double(FLT_MAX)) {
      char text[64];
      std::snprintf(text, sizeof text, "%.9g", double(v));
      throw std::invalid_argument("volume array: value " + std::string(text) + " at " + indexText(i, dims) +
                                  (std::isfinite(v) ? " is beyond float32's range" : " is not finite"));
    }
  }
}

template <class T>
void convert(const void* data, float* out, std::size_t count, const glm::ivec3& dims) {
  const T* p = static_cast<const T*>(data);
  for (std::size_t i = 0; i < count; ++i) {
    requireFloatValue(p[i], i, dims);
    out[i] = float(p[i]);
  }
}

/// The library's voxel type of a dtype (kind and size). @throw std::invalid_argument naming it.
ScalarType scalarTypeOf(const py::dtype& dt) {
  const char kind = dt.kind();
  const py::ssize_t size = dt.itemsize();
  if (kind == 'u' && size == 1) return ScalarType::UInt8;
  if (kind == 'i' && size == 1) return ScalarType::Int8;
  if (kind == 'u' && size == 2) return ScalarType::UInt16;
  if (kind == 'i' && size == 2) return ScalarType::Int16;
  if (kind == 'u' && size == 4) return ScalarType::UInt32;
  if (kind == 'i' && size == 4) return ScalarType::Int32;
  if (kind == 'f' && size == 4) return ScalarType::Float32;
  if (kind == 'f' && size == 8) return ScalarType::Float64;
  throw std::invalid_argument("volume array of dtype " + std::string(py::str(py::object(dt))) +
                              ": must be uint8, int8, uint16, int16, uint32, int32, float32 or float64");
}

/// Converts `count` voxels of `type` to float into `out` (float64's checked for float's range).
void convertToFloat(ScalarType type, const void* data, float* out, std::size_t count, const glm::ivec3& dims) {
  switch (type) {
    case ScalarType::UInt8: return convert<std::uint8_t>(data, out, count, dims);
    case ScalarType::Int8: return convert<std::int8_t>(data, out, count, dims);
    case ScalarType::UInt16: return convert<std::uint16_t>(data, out, count, dims);
    case ScalarType::Int16: return convert<std::int16_t>(data, out, count, dims);
    case ScalarType::UInt32: return convert<std::uint32_t>(data, out, count, dims);
    case ScalarType::Int32: return convert<std::int32_t>(data, out, count, dims);
    case ScalarType::Float32: return convert<float>(data, out, count, dims);
    case ScalarType::Float64: return convert<double>(data, out, count, dims);
  }
}

/// The checks every volume array passes, in order; returns it as an array.
py::array checkedVolumeArray(const py::handle& object) {
  if (!py::isinstance<py::array>(object))
    throw std::invalid_argument("volume array: expected a numpy array indexed [z, y, x], got " +
                                std::string(py::str(py::type::of(object).attr("__name__"))));
  py::array a = py::reinterpret_borrow<py::array>(object);
  if (a.ndim() != 3)
    throw std::invalid_argument("volume array of shape " + shapeText(a) + ": a volume needs 3 dimensions, [z, y, x]");
  if (a.size() == 0) throw std::invalid_argument("volume array of shape " + shapeText(a) + " is empty");
  if (!(a.flags() & py::array::c_style))
    throw std::invalid_argument("volume array of shape " + shapeText(a) +
                                " is not C-contiguous: pass numpy.ascontiguousarray(a) (which copies it)");
  const py::dtype dt = a.dtype();
  if (!dt.attr("isnative").cast<bool>())
    throw std::invalid_argument("volume array of dtype " + std::string(py::str(py::object(dt))) +
                                ": not in the machine's byte order; pass a.astype(a.dtype.newbyteorder('='))");
  if (a.shape(0) > INT32_MAX || a.shape(1) > INT32_MAX || a.shape(2) > INT32_MAX)
    throw std::invalid_argument("volume array of shape " + shapeText(a) +
                                ": each axis must hold at most 2^31 - 1 voxels");
  return a;
}

/// A reference to the array that the library may drop from any thread: the deleter takes the GIL
/// to release it (and leaves it be once the interpreter is gone).
std::shared_ptr<const void> pythonOwner(const py::array& a) {
  PyObject* object = a.ptr();
  Py_INCREF(object);
  return std::shared_ptr<const void>(object, [](const void* p) {
    if (!Py_IsInitialized()) return;
    py::gil_scoped_acquire gil;
    Py_DECREF(static_cast<PyObject*>(const_cast<void*>(p)));
  });
}

/// `bytes` of memory the volume owns (allocateLarge: aligned, with the kernels' slack after it).
std::shared_ptr<void> ownedBuffer(std::size_t bytes) {
  return std::shared_ptr<void>(allocateLarge(bytes, 64), [](void* p) { freeLarge(p); });
}

/// Whether the kernels may read the array's buffer where it lies: aligned for its type, and the
/// kLargeSlackBytes past its end on the last byte's page (memory is readable a page at a time;
/// past a page boundary nothing says the next page is mapped).
bool readableInPlace(const void* data, std::size_t bytes, std::size_t itemSize) {
  const auto first = reinterpret_cast<std::uintptr_t>(data);
  const std::uintptr_t page = std::uintptr_t(sysconf(_SC_PAGESIZE));
  const std::uintptr_t last = first + bytes - 1;
  return first % itemSize == 0 && last / page == (last + kLargeSlackBytes) / page;
}

/// The array's voxels as a volume reads them: borrowed where they lie (the fast path's types,
/// unless `copy` or the buffer is not readableInPlace), else a copy the volume owns, as they are
/// or (uint32, int32, float64) converted to float32. Sets `type` to the voxels' type.
std::shared_ptr<const void> voxelsOf(const py::array& a, ScalarType& type, bool copy, const glm::ivec3& dims) {
  const std::size_t count = std::size_t(a.size()), bytes = std::size_t(a.nbytes());
  if (borrowableType(type) && !copy && readableInPlace(a.data(), bytes, std::size_t(a.itemsize())))
    return std::shared_ptr<const void>(pythonOwner(a), a.data());  // the owner's count, the array's data
  if (borrowableType(type)) {
    auto owned = ownedBuffer(bytes);
    py::gil_scoped_release release;  // the array stays referenced by `a`
    std::memcpy(owned.get(), a.data(), bytes);
    return owned;
  }
  auto owned = ownedBuffer(count * sizeof(float));
  {
    py::gil_scoped_release release;
    convertToFloat(type, a.data(), static_cast<float*>(owned.get()), count, dims);
  }
  type = ScalarType::Float32;
  return owned;
}

/// The first value of the array a float volume cannot hold, named [z, y, x] (throws); returns
/// when there is none.
void requireFloatValues(const py::array& a, ScalarType type, const glm::ivec3& dims) {
  const std::size_t count = std::size_t(a.size());
  if (type == ScalarType::Float32)
    for (std::size_t i = 0; i < count; ++i) requireFloatValue(static_cast<const float*>(a.data())[i], i, dims);
}

}  // namespace

Volume volumeFromArray(const py::handle& object, const glm::dvec3& spacing, const glm::dvec3& origin, std::string name,
                       bool copy) {
  const py::array a = checkedVolumeArray(object);
  const glm::ivec3 dims(int(a.shape(2)), int(a.shape(1)), int(a.shape(0)));
  ScalarType type = scalarTypeOf(a.dtype());
  const std::uint64_t held = std::uint64_t(borrowableType(type) ? a.nbytes() : a.size() * py::ssize_t(sizeof(float)));
  if (held > kMaxBorrowedBytes) {  // too large to borrow: into the volume's OpenVDB float grid
    std::vector<float> values(std::size_t(a.size()));
    py::gil_scoped_release release;  // the array stays referenced by `a`
    convertToFloat(type, a.data(), values.data(), values.size(), dims);
    return makeDenseVolume(dims, values, std::move(name), spacing, origin);
  }
  std::shared_ptr<const void> voxels = voxelsOf(a, type, copy, dims);
  try {
    py::gil_scoped_release release;
    return borrowVolume(type, voxels.get(), dims, spacing, origin, voxels, std::move(name));
  } catch (const std::invalid_argument&) {
    requireFloatValues(a, type, dims);  // the message in the array's own [z, y, x] terms
    throw;
  }
}

py::array_t<float> volumeToArray(const Volume& volume) {
  auto dense = std::make_unique<DenseGrid>();
  {
    py::gil_scoped_release release;
    if (const auto& mapped = volume.data().mapped) {  // read in place: converted, without the tree
      const glm::ivec3 d = volume.dims();
      dense->dims = d;
      dense->values.resize(std::size_t(d.x) * std::size_t(d.y) * std::size_t(d.z));
      convertToFloat(mapped->type, mapped->voxels, dense->values.data(), dense->values.size(), d);
    } else {
      *dense = denseCopy(volume.data().tree(), volume.indexMin(), volume.dims(), VoxelStorage::Float32);
    }
  }
  const glm::ivec3 d = dense->dims;
  float* data = dense->values.data();
  py::capsule owner(dense.get(), [](void* p) { delete static_cast<DenseGrid*>(p); });
  dense.release();
  const py::ssize_t f = sizeof(float);
  return py::array_t<float>({py::ssize_t(d.z), py::ssize_t(d.y), py::ssize_t(d.x)}, {f * d.x * d.y, f * d.x, f}, data,
                            owner);
}

py::array_t<float> imageToArray(Image&& image) {
  auto owned = std::make_unique<Image>(std::move(image));
  const py::ssize_t w = owned->width(), h = owned->height(), f = sizeof(float);
  float* data = owned->data();
  py::capsule owner(owned.get(), [](void* p) { delete static_cast<Image*>(p); });
  owned.release();
  return py::array_t<float>({h, w, py::ssize_t(4)}, {f * 4 * w, f * 4, f}, data, owner);
}

Image imageFromArray(const py::handle& object, const std::string& what) {
  if (!py::isinstance<py::array>(object))
    throw std::invalid_argument(what + ": expected a numpy array (height, width, 4), got " +
                                std::string(py::str(py::type::of(object).attr("__name__"))));
  const py::array raw = py::reinterpret_borrow<py::array>(object);
  if (raw.ndim() != 3 || (raw.shape(2) != 4 && raw.shape(2) != 3) || raw.shape(0) < 1 || raw.shape(1) < 1)
    throw std::invalid_argument(what + " of shape " + shapeText(raw) +
                                ": must be (height, width, 4) or (height, width, 3)");
  if (raw.dtype().kind() != 'f')
    throw std::invalid_argument(what + " of dtype " + std::string(py::str(py::object(raw.dtype()))) +
                                ": must be a float array");
  if (raw.shape(0) > INT32_MAX || raw.shape(1) > INT32_MAX)
    throw std::invalid_argument(what + " of shape " + shapeText(raw) + ": too large");
  const auto a = py::array_t<double, py::array::forcecast>::ensure(raw);  // any strides, any float type
  const auto v = a.unchecked<3>();
  Image image(int(a.shape(1)), int(a.shape(0)));
  const bool rgb = a.shape(2) == 3;
  for (py::ssize_t y = 0; y < a.shape(0); ++y)
    for (py::ssize_t x = 0; x < a.shape(1); ++x)
      image.at(int(x), int(y)) =
          glm::vec4(float(v(y, x, 0)), float(v(y, x, 1)), float(v(y, x, 2)), rgb ? 1.0f : float(v(y, x, 3)));
  return image;
}

}  // namespace nyqvol::python
