#include "arrays.h"

#include <nyqvol/data/sampler.h>

#include <cfloat>
#include <cmath>
#include <cstdint>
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

template <class T>
void convert(const void* data, std::vector<float>& out, const glm::ivec3& dims) {
  const T* p = static_cast<const T*>(data);
  for (std::size_t i = 0; i < out.size(); ++i) {
    if constexpr (std::is_floating_point_v<T>) {
      const T v = p[i];
      if (!std::isfinite(v) || std::abs(double(v)) > double(FLT_MAX)) {
        char text[64];
        std::snprintf(text, sizeof text, "%.9g", double(v));
        throw std::invalid_argument("volume array: value " + std::string(text) + " at " + indexText(i, dims) +
                                    (std::isfinite(v) ? " is beyond float32's range" : " is not finite"));
      }
    }
    out[i] = float(p[i]);
  }
}

}  // namespace

Volume volumeFromArray(const py::handle& object, const glm::dvec3& spacing, const glm::dvec3& origin,
                       std::string name) {
  if (!py::isinstance<py::array>(object))
    throw std::invalid_argument("volume array: expected a numpy array indexed [z, y, x], got " +
                                std::string(py::str(py::type::of(object).attr("__name__"))));
  const py::array a = py::reinterpret_borrow<py::array>(object);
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
  const glm::ivec3 dims(int(a.shape(2)), int(a.shape(1)), int(a.shape(0)));
  const char kind = dt.kind();
  const py::ssize_t size = dt.itemsize();
  std::vector<float> values(std::size_t(a.size()));
  const void* data = a.data();
  {
    py::gil_scoped_release release;  // the array stays referenced by `a`
    if (kind == 'u' && size == 1)
      convert<std::uint8_t>(data, values, dims);
    else if (kind == 'i' && size == 1)
      convert<std::int8_t>(data, values, dims);
    else if (kind == 'u' && size == 2)
      convert<std::uint16_t>(data, values, dims);
    else if (kind == 'i' && size == 2)
      convert<std::int16_t>(data, values, dims);
    else if (kind == 'u' && size == 4)
      convert<std::uint32_t>(data, values, dims);
    else if (kind == 'i' && size == 4)
      convert<std::int32_t>(data, values, dims);
    else if (kind == 'f' && size == 4)
      convert<float>(data, values, dims);
    else if (kind == 'f' && size == 8)
      convert<double>(data, values, dims);
    else {
      py::gil_scoped_acquire acquire;
      throw std::invalid_argument("volume array of dtype " + std::string(py::str(py::object(dt))) +
                                  ": must be uint8, int8, uint16, int16, uint32, int32, float32 or float64");
    }
  }
  py::gil_scoped_release release;
  return makeDenseVolume(dims, values, std::move(name), spacing, origin);
}

py::array_t<float> volumeToArray(const Volume& volume) {
  auto dense = std::make_unique<DenseGrid>();
  {
    py::gil_scoped_release release;
    *dense = denseCopy(volume.data().tree(), volume.indexMin(), volume.dims(), VoxelStorage::Float32);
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
