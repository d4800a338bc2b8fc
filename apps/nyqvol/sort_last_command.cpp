#include "sort_last_command.h"

#include "distributed.h"

#include <nyqvol/render/empty_space.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <utility>

namespace nyqvol::app {

void scanRankSlabs(LoadOptions& options) {
  const Ranks r = ranks();
  if (r.size <= 1) return;
  // Sort-last over a raw or NRRD file: every rank maps it (Auto becomes Always, so that all
  // ranks decide alike) and scans only the z slab of its box for the value range and NaNs,
  // the ranks' figures then combined; the render reads the slab and one cell either side.
  if (options.map == MapMode::Auto) options.map = MapMode::Always;
  auto slabs = std::make_shared<bool>(false);
  options.scanSlices = [slabs, r](glm::ivec3 dims) {
    const glm::ivec3 cells = MacroCells::cellsFor(dims);
    const std::vector<CellRegion> boxes = splitCells(cells, r.size, kRankSplitAxis);
    *slabs = std::all_of(boxes.begin(), boxes.end(), [&](const CellRegion& b) {
      return b.lo.x == 0 && b.lo.y == 0 && b.hi.x == cells.x && b.hi.y == cells.y;
    });
    if (!*slabs) return std::pair(0, dims.z);  // more ranks than slabs: every rank scans all
    const CellRegion& mine = boxes[std::size_t(r.rank)];
    return std::pair(mine.lo.z * MacroCells::kCellVoxels,
                     mine.hi.z == cells.z ? dims.z : mine.hi.z * MacroCells::kCellVoxels);
  };
  options.combineScan = [slabs](float& minValue, float& maxValue, std::uint64_t& nonzero) {
    if (!*slabs) return;
    minValue = float(-maxOverRanks(-double(minValue)));
    maxValue = float(maxOverRanks(double(maxValue)));
    nonzero = sumOverRanks(nonzero);
  };
}

std::vector<CellRegion> rankBoxes(const Volume& volume) {
  const Ranks r = ranks();
  if (r.size <= 1) return {};
  return splitCells(domainCells(volume), r.size, kRankSplitAxis);
}

namespace {

/// The render's figures over every rank: sums of the counts, the slowest rank's times.
void combineRenderStats(RenderStats& st) {
  st.samples = sumOverRanks(st.samples);
  st.samplesNonzero = sumOverRanks(st.samplesNonzero);
  st.samplesSkipped = sumOverRanks(st.samplesSkipped);
  st.packetLaneSteps = sumOverRanks(st.packetLaneSteps);
  st.renderSeconds = maxOverRanks(st.renderSeconds);
  st.setupSeconds = maxOverRanks(st.setupSeconds);
}

}  // namespace

void compositeAcrossRanks(RayCaster::Result& result, RunFigures& figures, const std::vector<CellRegion>& boxes,
                          const Volume& volume, const Camera& camera, glm::ivec2 size, const std::string& composite) {
  // Sort-last: the parts composited in visibility order (sort_last.h), by binary swap over the
  // ranks or all at rank 0 (direct send); rank 0 writes.
  const Ranks r = ranks();
  combineRenderStats(result.stats);
  const auto start = std::chrono::steady_clock::now();
  const std::size_t pixels = std::size_t(size.x) * std::size_t(size.y);
  std::size_t sent = 0;
  if (composite == "swap") {
    const SwapSchedule schedule(domainCells(volume), r.size, pixels, kRankSplitAxis);
    const std::vector<std::uint8_t> front = frontBits(volume, camera, size.x, size.y, schedule.compositedBy(r.rank));
    result.image = swapComposite(result.image, schedule, front.data());
    for (int k = 0; k < r.size; ++k) sent = std::max(sent, schedule.pixelsSent(k));
  } else {
    std::vector<Image> parts = gatherImages(result.image);
    if (r.rank == 0) result.image = compositeSortLast(parts, boxes, volume, camera);
    sent = pixels;
  }
  figures.ranks = r.size;
  figures.composite = composite;
  figures.compositeSeconds =
      maxOverRanks(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  figures.compositeBytesPerRank = sent * sizeof(glm::vec4);
  figures.mappedResidentBytes = std::uint64_t(maxOverRanks(double(figures.mappedResidentBytes)));
}

void printSortLast(const RunFigures& f) {
  std::printf("sort-last over %d ranks, %s: at most %.2f MB sent by a rank, %.4f s to composite\n", f.ranks,
              f.composite == "swap" ? "binary swap" : "direct send to rank 0", double(f.compositeBytesPerRank) / 1e6,
              f.compositeSeconds);
}

}  // namespace nyqvol::app
