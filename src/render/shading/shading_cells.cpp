// Per macro-cell rates of the shading term from the dense volume's Hessian.
#include "render/shading/shading_cells.h"

#include <nyqvol/render/empty_space.h>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace nyqvol {

namespace {

/// Central differences at voxel (i, j, k), clamped to the grid (one-sided at the border).
struct VoxelDerivatives {
  const DenseGrid& grid;
  float at(int i, int j, int k) const {
    const glm::ivec3& n = grid.dims;
    return grid.at(std::clamp(i, 0, n.x - 1), std::clamp(j, 0, n.y - 1), std::clamp(k, 0, n.z - 1));
  }
  /// g and H at the voxel, and the range of the values the stencil read. At the border the
  /// stencil moves inwards by a voxel (a clamped one would read a second difference of 0 on one
  /// side: a false kink).
  void operator()(int i, int j, int k, glm::dvec3& g, glm::dmat3& h, float& lo, float& hi) const {
    const auto inside = [](int x, int n) { return n >= 3 ? std::clamp(x, 1, n - 2) : x; };
    i = inside(i, grid.dims.x);
    j = inside(j, grid.dims.y);
    k = inside(k, grid.dims.z);
    const int p[3] = {i, j, k};
    const float c0 = at(i, j, k);
    lo = hi = c0;
    const auto read = [&](int x, int y, int z) {
      const float v = at(x, y, z);
      lo = std::min(lo, v);
      hi = std::max(hi, v);
      return double(v);
    };
    const double c = c0;
    for (int a = 0; a < 3; ++a) {
      int lo[3] = {p[0], p[1], p[2]}, hi[3] = {p[0], p[1], p[2]};
      --lo[a];
      ++hi[a];
      const double fl = read(lo[0], lo[1], lo[2]), fh = read(hi[0], hi[1], hi[2]);
      g[a] = 0.5 * (fh - fl);
      h[a][a] = fh - 2.0 * c + fl;
      for (int b = a + 1; b < 3; ++b) {
        int q[4][3];
        for (int s = 0; s < 4; ++s) {
          q[s][0] = p[0], q[s][1] = p[1], q[s][2] = p[2];
          q[s][a] += (s & 1) ? 1 : -1;
          q[s][b] += (s & 2) ? 1 : -1;
        }
        const double m = 0.25 * (read(q[3][0], q[3][1], q[3][2]) - read(q[2][0], q[2][1], q[2][2]) -
                                 read(q[1][0], q[1][1], q[1][2]) + read(q[0][0], q[0][1], q[0][2]));
        h[a][b] = h[b][a] = m;
      }
    }
  }
};

double frobenius(const glm::dmat3& m) {
  double s = 0.0;
  for (int c = 0; c < 3; ++c) s += glm::dot(m[c], m[c]);
  return std::sqrt(s);
}

}  // namespace

std::vector<glm::vec2> shadingCellRates(const DenseGrid& grid, const glm::dmat3& normalMatrix, double threshold,
                                        const TransferFunction* tf) {
  constexpr int kB = MacroCells::kCellVoxels;
  const glm::ivec3 dims = grid.dims;
  const glm::ivec3 cells = MacroCells::cellsFor(dims);
  std::vector<glm::vec2> rates(std::size_t(cells.x) * std::size_t(cells.y) * std::size_t(cells.z), glm::vec2(0.0f));
  const VoxelDerivatives derivatives{grid};
  const double shadedFrom = 0.5 * threshold, fadeTo = 3.0 * threshold;
  // One layer of cells per task: the rates of its voxels (z from the layer's footprint), then
  // each cell's maxima over its footprint, as MacroCells takes its value ranges.
  tbb::parallel_for(tbb::blocked_range<int>(0, cells.z), [&](const tbb::blocked_range<int>& r) {
    std::vector<glm::vec2> layer;
    for (int cz = r.begin(); cz != r.end(); ++cz) {
      const int z0 = std::max(0, cz * kB - 1);
      const int z1 = cz == cells.z - 1 ? dims.z - 1 : std::min(dims.z - 1, (cz + 1) * kB + 1);
      const std::size_t plane = std::size_t(dims.x) * std::size_t(dims.y);
      layer.assign(plane * std::size_t(z1 - z0 + 1), glm::vec2(0.0f));
      for (int k = z0; k <= z1; ++k)
        for (int j = 0; j < dims.y; ++j)
          for (int i = 0; i < dims.x; ++i) {
            glm::dvec3 g;
            glm::dmat3 h;
            float lo, hi;
            derivatives(i, j, k, g, h, lo, hi);
            const double gl = glm::length(g);
            if (!(gl >= shadedFrom)) continue;
            if (tf && tf->zeroExtinctionOver(lo, hi)) continue;  // emits nothing to shade
            const double hf = frobenius(h);
            // The world normal n = N g / |N g| turns at (I - n n^T) N H d / |N g| along d: only
            // the part of N H d across n turns it (along n it changes |N g| alone).
            const glm::dvec3 ng = normalMatrix * g;
            const double ngl = glm::length(ng);
            const glm::dvec3 n = ng / ngl;
            const glm::dmat3 across = (glm::dmat3(1.0) - glm::outerProduct(n, n)) * (normalMatrix * h);
            const double turn = frobenius(across) / ngl;
            layer[std::size_t(k - z0) * plane + std::size_t(j) * std::size_t(dims.x) + std::size_t(i)] =
                glm::vec2(float(turn), gl <= fadeTo ? float(hf) : 0.0f);
          }
      for (int cy = 0; cy < cells.y; ++cy)
        for (int cx = 0; cx < cells.x; ++cx) {
          const glm::ivec3 c(cx, cy, cz);
          glm::ivec3 v0, v1;
          for (int a = 0; a < 3; ++a) {
            v0[a] = std::max(0, c[a] * kB - 1);
            v1[a] = c[a] == cells[a] - 1 ? dims[a] - 1 : std::min(dims[a] - 1, (c[a] + 1) * kB + 1);
          }
          glm::vec2 m(0.0f);
          for (int k = v0.z; k <= v1.z; ++k)
            for (int j = v0.y; j <= v1.y; ++j)
              for (int i = v0.x; i <= v1.x; ++i)
                m = glm::max(
                    m, layer[std::size_t(k - z0) * plane + std::size_t(j) * std::size_t(dims.x) + std::size_t(i)]);
          rates[(std::size_t(cz) * std::size_t(cells.y) + std::size_t(cy)) * std::size_t(cells.x) + std::size_t(cx)] =
              m;
        }
    }
  });
  return rates;
}

}  // namespace nyqvol
