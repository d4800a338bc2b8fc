#include <nyqvol/render/sort_last.h>

#include <nyqvol/core/geometry.h>
#include <nyqvol/render/empty_space.h>

#include "render/integrate/reference/reference_march.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>
#include <utility>

namespace nyqvol {

namespace {

// Appends the leaves of `box` split into n (in order) and its splits (post-order), boxes from `lo`.
void split(CellRegion box, int n, int lo, int prefer, std::vector<CellRegion>& leaves, std::vector<SplitNode>& nodes) {
  if (n == 1) {
    leaves.push_back(box);
    return;
  }
  const glm::ivec3 ext = box.hi - box.lo;
  // The preferred axis while it has at least two cells for every box on it, else the longest.
  const int axis =
      prefer >= 0 && ext[prefer] >= 2 * n ? prefer : (ext.x >= ext.y && ext.x >= ext.z ? 0 : (ext.y >= ext.z ? 1 : 2));
  const int a = n / 2;
  CellRegion lower = box, upper = box;
  // The lower part's share of the axis, at least one cell for each side.
  const long long cut = (static_cast<long long>(ext[axis]) * a + n / 2) / n;
  lower.hi[axis] = upper.lo[axis] = box.lo[axis] + int(std::clamp<long long>(cut, 1, ext[axis] - 1));
  split(lower, a, lo, prefer, leaves, nodes);
  split(upper, n - a, lo + a, prefer, leaves, nodes);
  nodes.push_back({lo, lo + a, lo + n, axis, box});
}

void checkedSplit(glm::ivec3 cells, int n, int prefer, std::vector<CellRegion>& leaves, std::vector<SplitNode>& nodes) {
  if (prefer < -1 || prefer > 2)
    throw std::invalid_argument("splitCells: axis " + std::to_string(prefer) + " (need -1, 0, 1 or 2)");
  const long long count = static_cast<long long>(cells.x) * cells.y * cells.z;
  if (n < 1 || n > count)
    throw std::invalid_argument("splitCells: " + std::to_string(n) + " boxes of " + std::to_string(count) +
                                " cells (need 1 to the cell count)");
  leaves.reserve(std::size_t(n));
  split({glm::ivec3(0), cells}, n, 0, prefer, leaves, nodes);
  // A split axis as short as the boxes on its sides leaves none empty; a longer axis may be
  // split where an earlier split left too few cells: refuse rather than return an empty box.
  for (const CellRegion& b : leaves)
    if (glm::any(glm::lessThanEqual(b.hi, b.lo)))
      throw std::invalid_argument("splitCells: " + std::to_string(n) + " boxes do not fit these cells");
}

// The ranks [lo, hi) in the order a split deals its spans: its two sides' orders alternately
// (lower first), the longer side's last rank at the end. A side holds its composite in the spans
// of this order, so with equal halves rank k of each side keeps half of its own span.
std::vector<int> dealOrder(int lo, int hi) {
  if (hi - lo == 1) return {lo};
  const int a = (hi - lo) / 2;
  const std::vector<int> lower = dealOrder(lo, lo + a), upper = dealOrder(lo + a, hi);
  std::vector<int> out;
  out.reserve(std::size_t(hi - lo));
  for (std::size_t k = 0; k < upper.size(); ++k) {
    if (k < lower.size()) out.push_back(lower[k]);
    out.push_back(upper[k]);
  }
  return out;
}

}  // namespace

glm::ivec3 domainCells(const Volume& volume) { return MacroCells::cellsFor(volume.dims()); }

std::vector<CellRegion> splitCells(glm::ivec3 cells, int n, int preferAxis) {
  std::vector<CellRegion> leaves;
  std::vector<SplitNode> nodes;
  checkedSplit(cells, n, preferAxis, leaves, nodes);
  return leaves;
}

std::vector<SplitNode> splitTree(glm::ivec3 cells, int n, int preferAxis) {
  std::vector<CellRegion> leaves;
  std::vector<SplitNode> nodes;
  checkedSplit(cells, n, preferAxis, leaves, nodes);
  return nodes;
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
          if (const auto s = clipRayToBox(ray->origin, ray->direction, spans[i].first, spans[i].second))
            entry = s->first;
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

std::vector<std::uint8_t> frontBits(const Volume& volume, const Camera& camera, int width, int height, PixelSpan only) {
  const std::size_t w = std::size_t(width), all = w * std::size_t(height);
  if (only.size() == 0) only = {0, all};
  std::vector<std::uint8_t> bits(all, 0);
  const glm::dmat3 m(volume.worldToIndex());
  tbb::parallel_for(int(only.begin / w), int((std::min(only.end, all) + w - 1) / w), [&](int y) {
    const std::size_t row = std::size_t(y) * w;
    const int x0 = int(std::max(only.begin, row) - row), x1 = int(std::min(only.end, row + w) - row);
    for (int x = x0; x < x1; ++x) {
      // toIndexRay's direction before it is normalised: the same signs, no clipping needed.
      const glm::dvec3 d = m * camera.direction(x + 0.5, y + 0.5, width, height);
      std::uint8_t b = 0;
      for (int a = 0; a < 3; ++a)
        if (d[a] > 0.0) b = std::uint8_t(b | (1u << a));
      bits[std::size_t(y) * std::size_t(width) + std::size_t(x)] = b;
    }
  });
  return bits;
}

SwapSchedule::SwapSchedule(glm::ivec3 cells, int n, std::size_t pixels, int preferAxis) : mRanks(n), mPixels(pixels) {
  if (pixels == 0) throw std::invalid_argument("SwapSchedule: an image of no pixels");
  const std::vector<SplitNode> nodes = splitTree(cells, n, preferAxis);
  // What each rank holds before the next step it takes part in: its whole image at first.
  std::vector<PixelSpan> held(std::size_t(n), PixelSpan{0, pixels});
  mSteps.reserve(nodes.size());
  for (const SplitNode& node : nodes) {
    Step step;
    step.split = node;
    const int m = node.hi - node.lo;
    step.spans.resize(std::size_t(m));
    const std::vector<int> order = dealOrder(node.lo, node.hi);
    for (int k = 0; k < m; ++k)
      step.spans[std::size_t(order[std::size_t(k)] - node.lo)] = {pixels * std::size_t(k) / std::size_t(m),
                                                                  pixels * std::size_t(k + 1) / std::size_t(m)};
    // Each side's spans are sorted by begin in its deal order, so the holders of a new span are a
    // run of that order; pairs that do not overlap give no transfer.
    for (int from = node.lo; from < node.hi; ++from) {
      const PixelSpan have = held[std::size_t(from)];
      for (int to = node.lo; to < node.hi; ++to) {
        const PixelSpan want = step.spans[std::size_t(to - node.lo)];
        const std::size_t b = std::max(have.begin, want.begin), e = std::min(have.end, want.end);
        if (b < e) step.transfers.push_back({from, to, {b, e}});
      }
    }
    for (int r = node.lo; r < node.hi; ++r) held[std::size_t(r)] = step.spans[std::size_t(r - node.lo)];
    mSteps.push_back(std::move(step));
  }
  mFinal = held;
}

PixelSpan SwapSchedule::compositedBy(int rank) const {
  PixelSpan hull{mPixels, 0};
  for (const Step& step : mSteps)
    if (step.split.lo <= rank && rank < step.split.hi) {
      const PixelSpan s = step.spans[std::size_t(rank - step.split.lo)];
      hull = {std::min(hull.begin, s.begin), std::max(hull.end, s.end)};
    }
  return hull.begin < hull.end ? hull : PixelSpan{};
}

std::size_t SwapSchedule::pixelsSent(int rank) const {
  std::size_t sent = rank == 0 ? 0 : mFinal[std::size_t(rank)].size();
  for (const Step& step : mSteps)
    for (const Transfer& t : step.transfers)
      if (t.from == rank && t.to != rank) sent += t.pixels.size();
  return sent;
}

SwapRank::SwapRank(const SwapSchedule& schedule, int rank, std::vector<glm::vec4> mine, const std::uint8_t* front)
    : mSchedule(schedule), mRank(rank), mFront(front), mHeld{0, schedule.pixels()}, mPixels(std::move(mine)) {
  if (rank < 0 || rank >= schedule.ranks() || mPixels.size() != schedule.pixels())
    throw std::invalid_argument("SwapRank: rank " + std::to_string(rank) + " of " + std::to_string(schedule.ranks()) +
                                " with " + std::to_string(mPixels.size()) + " pixels for a schedule of " +
                                std::to_string(schedule.pixels()));
  for (std::size_t i = 0; i < schedule.steps().size(); ++i) {
    const SplitNode& s = schedule.steps()[i].split;
    if (s.lo <= rank && rank < s.hi) mSteps.push_back(int(i));
  }
}

std::vector<SwapRank::Message> SwapRank::receives(int step) {
  const SwapSchedule::Step& st = mSchedule.steps()[std::size_t(step)];
  const PixelSpan span = st.spans[std::size_t(mRank - st.split.lo)];
  mLower.assign(span.size(), glm::vec4(0.0f));
  mUpper.assign(span.size(), glm::vec4(0.0f));
  std::vector<Message> out;
  for (const SwapSchedule::Transfer& t : st.transfers) {
    if (t.to != mRank) continue;
    glm::vec4* dst = (t.from < st.split.mid ? mLower : mUpper).data() + (t.pixels.begin - span.begin);
    if (t.from == mRank)
      std::copy_n(mPixels.data() + (t.pixels.begin - mHeld.begin), t.pixels.size(), dst);
    else
      out.push_back({t.from, step, dst, t.pixels.size()});
  }
  return out;
}

std::vector<SwapRank::Message> SwapRank::sends(int step) {
  const SwapSchedule::Step& st = mSchedule.steps()[std::size_t(step)];
  std::vector<Message> out;
  for (const SwapSchedule::Transfer& t : st.transfers)
    if (t.from == mRank && t.to != mRank)
      out.push_back({t.to, step, mPixels.data() + (t.pixels.begin - mHeld.begin), t.pixels.size()});
  return out;
}

void SwapRank::finish(int step) {
  const SwapSchedule::Step& st = mSchedule.steps()[std::size_t(step)];
  const PixelSpan span = st.spans[std::size_t(mRank - st.split.lo)];
  const std::uint8_t bit = std::uint8_t(1u << st.split.axis);
  std::vector<glm::vec4> out(span.size());
  for (std::size_t i = 0; i < span.size(); ++i) {
    const bool lowerFirst = (mFront[span.begin + i] & bit) != 0;
    const glm::vec4& f = lowerFirst ? mLower[i] : mUpper[i];
    const glm::vec4& b = lowerFirst ? mUpper[i] : mLower[i];
    out[i] = f + (1.0f - f.a) * b;
  }
  mPixels = std::move(out);
  mHeld = span;
  mLower.clear();
  mUpper.clear();
}

Image compositeSwapped(const std::vector<Image>& parts, const SwapSchedule& schedule, const std::uint8_t* front) {
  if (parts.size() != std::size_t(schedule.ranks()))
    throw std::invalid_argument("compositeSwapped: " + std::to_string(parts.size()) + " images for " +
                                std::to_string(schedule.ranks()) + " ranks");
  const int w = parts[0].width(), h = parts[0].height();
  for (const Image& p : parts)
    if (p.width() != w || p.height() != h || p.pixels().size() != schedule.pixels())
      throw std::invalid_argument("compositeSwapped: the images do not match the schedule's size");
  std::vector<SwapRank> ranks;
  ranks.reserve(parts.size());
  for (std::size_t r = 0; r < parts.size(); ++r) ranks.emplace_back(schedule, int(r), parts[r].pixels(), front);
  for (std::size_t i = 0; i < schedule.steps().size(); ++i) {
    const SplitNode& s = schedule.steps()[i].split;
    std::vector<std::vector<SwapRank::Message>> in(std::size_t(s.hi - s.lo));
    for (int r = s.lo; r < s.hi; ++r) in[std::size_t(r - s.lo)] = ranks[std::size_t(r)].receives(int(i));
    // Every send lands in the receive posted for it: the same (peer, tag, count) seen from both ends.
    for (int r = s.lo; r < s.hi; ++r)
      for (const SwapRank::Message& m : ranks[std::size_t(r)].sends(int(i))) {
        bool delivered = false;
        for (SwapRank::Message& d : in[std::size_t(m.peer - s.lo)])
          if (d.peer == r && d.tag == m.tag && d.count == m.count && !delivered) {
            std::copy_n(m.pixels, m.count, d.pixels);
            delivered = true;
          }
        if (!delivered) throw std::logic_error("compositeSwapped: a send with no receive");
      }
    for (int r = s.lo; r < s.hi; ++r) ranks[std::size_t(r)].finish(int(i));
  }
  Image out(w, h);
  glm::vec4* pixels = reinterpret_cast<glm::vec4*>(out.data());
  for (const SwapRank& r : ranks) std::copy(r.pixels().begin(), r.pixels().end(), pixels + r.held().begin);
  return out;
}

}  // namespace nyqvol
