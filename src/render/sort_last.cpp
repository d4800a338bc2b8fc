#include <nyqvol/render/sort_last.h>

#include <nyqvol/core/geometry.h>
#include <nyqvol/render/empty_space.h>

#include "render/march.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>
#include <utility>

namespace nyqvol {

namespace {

void split(CellRegion box, int n, std::vector<CellRegion>& out) {
  if (n == 1) {
    out.push_back(box);
    return;
  }
  const glm::ivec3 ext = box.hi - box.lo;
  const int axis = ext.x >= ext.y && ext.x >= ext.z ? 0 : (ext.y >= ext.z ? 1 : 2);
  const int a = n / 2;
  CellRegion lower = box, upper = box;
  // The lower part's share of the axis, at least one cell for each side.
  const long long cut = (static_cast<long long>(ext[axis]) * a + n / 2) / n;
  lower.hi[axis] = upper.lo[axis] = box.lo[axis] + int(std::clamp<long long>(cut, 1, ext[axis] - 1));
  split(lower, a, out);
  split(upper, n - a, out);
}

}  // namespace

glm::ivec3 domainCells(const Volume& volume) { return MacroCells::cellsFor(volume.dims()); }

std::vector<CellRegion> splitCells(glm::ivec3 cells, int n) {
  const long long count = static_cast<long long>(cells.x) * cells.y * cells.z;
  if (n < 1 || n > count)
    throw std::invalid_argument("splitCells: " + std::to_string(n) + " boxes of " + std::to_string(count) +
                                " cells (need 1 to the cell count)");
  std::vector<CellRegion> out;
  out.reserve(std::size_t(n));
  split({glm::ivec3(0), cells}, n, out);
  // A split axis as short as the boxes on its sides leaves none empty; a longer axis may be
  // split where an earlier split left too few cells: refuse rather than return an empty box.
  for (const CellRegion& b : out)
    if (glm::any(glm::lessThanEqual(b.hi, b.lo)))
      throw std::invalid_argument("splitCells: " + std::to_string(n) + " boxes do not fit these cells");
  return out;
}

Image compositeSortLast(const std::vector<Image>& parts, const std::vector<CellRegion>& boxes, const Volume& volume,
                        const Camera& camera) {
  if (parts.empty() || parts.size() != boxes.size())
    throw std::invalid_argument("compositeSortLast: " + std::to_string(parts.size()) + " images for " +
                                std::to_string(boxes.size()) + " boxes");
  const int w = parts[0].width(), h = parts[0].height();
  for (const Image& p : parts)
    if (p.width() != w || p.height() != h) throw std::invalid_argument("compositeSortLast: the images differ in size");
  // Each box in index space: its cells' voxels [8 lo, 8 hi) of the domain, as sample positions.
  const double kB = MacroCells::kCellVoxels;
  const glm::dvec3 origin(volume.indexMin());
  std::vector<std::pair<glm::dvec3, glm::dvec3>> spans(boxes.size());
  for (std::size_t i = 0; i < boxes.size(); ++i)
    spans[i] = {origin + glm::dvec3(boxes[i].lo) * kB, origin + glm::dvec3(boxes[i].hi) * kB};
  Image out(w, h);
  tbb::parallel_for(0, h, [&](int y) {
    std::vector<std::pair<double, std::size_t>> order(parts.size());
    for (int x = 0; x < w; ++x) {
      const auto ray = toIndexRay(volume, camera.ray(x + 0.5, y + 0.5, w, h));
      for (std::size_t i = 0; i < parts.size(); ++i) {
        double entry = std::numeric_limits<double>::infinity();
        if (ray)
          if (const auto s = clipRayToBox(ray->origin, ray->direction, spans[i].first, spans[i].second)) entry = s->first;
        order[i] = {entry, i};
      }
      std::sort(order.begin(), order.end());
      glm::vec4 c(0.0f);
      for (const auto& [entry, i] : order) c += (1.0f - c.a) * parts[i].at(x, y);
      out.at(x, y) = c;
    }
  });
  return out;
}

}  // namespace nyqvol
