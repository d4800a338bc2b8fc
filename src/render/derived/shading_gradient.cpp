// The precomputed shading gradient of the dense copy (shading_gradient.h).
#include "render/derived/shading_gradient.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>

namespace nyqvol {

namespace {

/// Calls f(n, a, d) for every voxel n of slice z and axis a along which it has a +1 neighbour,
/// d = v(n + e_a) - v(n).
template <class T, class F>
void forSlice(const DenseGrid& grid, const T* values, int z, F&& f) {
  const glm::ivec3 d = grid.dims;
  const std::size_t stride[3] = {1, std::size_t(d.x), std::size_t(d.x) * std::size_t(d.y)};
  for (int y = 0; y < d.y; ++y)
    for (int x = 0; x < d.x; ++x) {
      const std::size_t n = grid.index(x, y, z);
      const int at[3] = {x, y, z};
      for (int a = 0; a < 3; ++a)
        if (at[a] + 1 < d[a]) f(n, a, double(values[n + stride[a]]) - double(values[n]));
    }
}

/// The largest power of two s with s m <= 32767 (1 for m = 0).
float scaleFor(double m) {
  if (!(m > 0.0)) return 1.0f;
  int e = int(std::floor(std::log2(32767.0 / m)));
  while (std::ldexp(m, e) > 32767.0) --e;
  while (std::ldexp(m, e + 1) <= 32767.0) ++e;
  return float(std::ldexp(1.0, e));
}

}  // namespace

ShadingGradient buildShadingGradient(const DenseGrid& grid) {
  ShadingGradient out;
  out.dims = grid.dims;
  const std::size_t voxels = out.voxels();
  out.values.assign(3 * voxels + 2, 0);
  grid.visit([&](const auto* values) {
    const tbb::blocked_range<int> slices(0, grid.dims.z);
    const double largest = tbb::parallel_reduce(
        slices, 0.0,
        [&](const tbb::blocked_range<int>& r, double m) {
          for (int z = r.begin(); z != r.end(); ++z)
            forSlice(grid, values, z, [&](std::size_t, int, double d) { m = std::max(m, std::abs(d)); });
          return m;
        },
        [](double a, double b) { return std::max(a, b); });
    out.scale = scaleFor(largest);
    const double s = double(out.scale);
    std::int16_t* q = out.values.data();
    tbb::parallel_for(slices, [&](const tbb::blocked_range<int>& r) {
      for (int z = r.begin(); z != r.end(); ++z)
        forSlice(grid, values, z, [&](std::size_t n, int a, double d) {
          q[std::size_t(a) * voxels + n] = std::int16_t(std::lround(d * s));
        });
    });
  });
  return out;
}

}  // namespace nyqvol
