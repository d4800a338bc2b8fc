// Per macro-cell rates of the shading term from the dense volume's Hessian.
#include "render/shading/shading_cells.h"

#include <nyqvol/render/empty_space.h>
#include <nyqvol/render/shading.h>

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

/// The smallest value v of `entries` (value, weight) such that the weight of the entries at or
/// below v is at least `fraction` of their total weight; 0 for no weight. Sorts `entries`.
float weightedPercentile(std::vector<glm::vec2>& entries, double fraction) {
  double total = 0.0;
  for (const glm::vec2& e : entries) total += double(e.y);
  if (!(total > 0.0)) return 0.0f;
  std::sort(entries.begin(), entries.end(), [](const glm::vec2& a, const glm::vec2& b) { return a.x < b.x; });
  double below = 0.0;
  for (const glm::vec2& e : entries) {
    below += double(e.y);
    if (below >= fraction * total) return e.x;
  }
  return entries.back().x;
}

double frobenius(const glm::dmat3& m) {
  double s = 0.0;
  for (int c = 0; c < 3; ++c) s += glm::dot(m[c], m[c]);
  return std::sqrt(s);
}

}  // namespace

namespace {

/// One voxel's rates and how much its shading can show.
struct VoxelRate {
  float turn = 0.0f;      ///< the normal's turn rate (0 where unshaded)
  float gradient = 0.0f;  ///< |H|_F where the fade is under way, else 0
  float weight = 0.0f;    ///< tau(f) w(|g|): the emission its shading scales (0: counts for nothing)
  bool counted = false;   ///< shaded (|g| >= threshold / 2) and tau > 0 over its stencil
};

/// The rates of voxel (i, j, k) (see shadingCellRates()).
VoxelRate voxelRate(const VoxelDerivatives& derivatives, const glm::dmat3& normalMatrix, double threshold,
                    const TransferFunction* tf, int i, int j, int k) {
  glm::dvec3 g;
  glm::dmat3 h;
  float lo, hi;
  derivatives(i, j, k, g, h, lo, hi);
  VoxelRate out;
  const double gl = glm::length(g);
  if (!(gl >= 0.5 * threshold)) return out;
  if (tf && tf->zeroExtinctionOver(lo, hi)) return out;  // emits nothing to shade
  // The world normal n = N g / |N g| turns at (I - n n^T) N H d / |N g| along d: only the part
  // of N H d across n turns it (along n it changes |N g| alone).
  const glm::dvec3 ng = normalMatrix * g;
  const double ngl = glm::length(ng);
  const glm::dvec3 n = ng / ngl;
  const glm::dmat3 across = (glm::dmat3(1.0) - glm::outerProduct(n, n)) * (normalMatrix * h);
  out.turn = float(frobenius(across) / ngl);
  out.gradient = gl <= 3.0 * threshold ? float(frobenius(h)) : 0.0f;
  const float tau = tf ? tf->extinction(derivatives.at(i, j, k)) : 1.0f;
  out.weight = float(double(tau) * normalWeight(gl, threshold));
  out.counted = true;
  return out;
}

/// A cell's (turn, gradient) over the voxel rates of its footprint: the largest (fraction >= 1),
/// or the weighted percentile `fraction` of each (weights VoxelRate::weight).
glm::vec2 reduceCell(const std::vector<VoxelRate>& rates, double fraction, std::vector<glm::vec2>& turns,
                     std::vector<glm::vec2>& gradients) {
  if (fraction >= 1.0) {
    glm::vec2 m(0.0f);
    for (const VoxelRate& r : rates)
      if (r.counted) m = glm::max(m, glm::vec2(r.turn, r.gradient));
    return m;
  }
  turns.clear();
  gradients.clear();
  for (const VoxelRate& r : rates) {
    if (!r.counted || !(r.weight > 0.0f)) continue;
    turns.push_back({r.turn, r.weight});
    if (r.gradient > 0.0f) gradients.push_back({r.gradient, r.weight});
  }
  return {weightedPercentile(turns, fraction), weightedPercentile(gradients, fraction)};
}

/// The footprint of cell c (its voxels and one around, clamped to the grid): [v0, v1].
void cellFootprint(glm::ivec3 c, glm::ivec3 cells, glm::ivec3 dims, glm::ivec3& v0, glm::ivec3& v1) {
  constexpr int kB = MacroCells::kCellVoxels;
  for (int a = 0; a < 3; ++a) {
    v0[a] = std::max(0, c[a] * kB - 1);
    v1[a] = c[a] == cells[a] - 1 ? dims[a] - 1 : std::min(dims[a] - 1, (c[a] + 1) * kB + 1);
  }
}

}  // namespace

std::vector<glm::vec2> shadingCellRates(const DenseGrid& grid, const glm::dmat3& normalMatrix, double threshold,
                                        const TransferFunction* tf, double fraction) {
  const glm::ivec3 dims = grid.dims;
  const glm::ivec3 cells = MacroCells::cellsFor(dims);
  std::vector<glm::vec2> rates(std::size_t(cells.x) * std::size_t(cells.y) * std::size_t(cells.z), glm::vec2(0.0f));
  const VoxelDerivatives derivatives{grid};
  const std::size_t plane = std::size_t(dims.x) * std::size_t(dims.y);
  // One layer of cells per task: the rates of its voxels (z from the layer's footprint), then
  // each cell's reduction over its footprint, as MacroCells takes its value ranges.
  tbb::parallel_for(tbb::blocked_range<int>(0, cells.z), [&](const tbb::blocked_range<int>& r) {
    std::vector<VoxelRate> layer, footprint;
    std::vector<glm::vec2> turns, gradients;
    for (int cz = r.begin(); cz != r.end(); ++cz) {
      glm::ivec3 l0, l1;
      cellFootprint({0, 0, cz}, cells, dims, l0, l1);
      layer.assign(plane * std::size_t(l1.z - l0.z + 1), VoxelRate{});
      for (int k = l0.z; k <= l1.z; ++k)
        for (int j = 0; j < dims.y; ++j)
          for (int i = 0; i < dims.x; ++i)
            layer[std::size_t(k - l0.z) * plane + std::size_t(j) * std::size_t(dims.x) + std::size_t(i)] =
                voxelRate(derivatives, normalMatrix, threshold, tf, i, j, k);
      for (int cy = 0; cy < cells.y; ++cy)
        for (int cx = 0; cx < cells.x; ++cx) {
          glm::ivec3 v0, v1;
          cellFootprint({cx, cy, cz}, cells, dims, v0, v1);
          footprint.clear();
          for (int k = v0.z; k <= v1.z; ++k)
            for (int j = v0.y; j <= v1.y; ++j)
              for (int i = v0.x; i <= v1.x; ++i)
                footprint.push_back(
                    layer[std::size_t(k - l0.z) * plane + std::size_t(j) * std::size_t(dims.x) + std::size_t(i)]);
          rates[(std::size_t(cz) * std::size_t(cells.y) + std::size_t(cy)) * std::size_t(cells.x) + std::size_t(cx)] =
              reduceCell(footprint, fraction, turns, gradients);
        }
    }
  });
  return rates;
}

}  // namespace nyqvol
