// `nyqvol render` under mpirun: each rank loads and renders its box of the volume's macro-cells,
// and the partial images are composited in visibility order (sort_last.h) for rank 0 to write.
// Everything the CLI does across ranks is here; distributed.h is the exchange itself.
#pragma once

#include "run_figures.h"

#include <nyqvol/data/volume.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/render/sort_last.h>

#include <string>
#include <vector>

namespace nyqvol::app {

/// Under mpirun the ranks' boxes are z slabs first (splitCells' preferred axis): contiguous runs of
/// a raw file, which each rank then reads alone. The load's scan, the render's boxes and the swap
/// schedule must all split alike.
constexpr int kRankSplitAxis = 2;

/// Under mpirun (more than one rank): every rank maps a raw or NRRD file (Auto becomes Always)
/// and scans only the z slab of its box, the ranks' figures then combined. Alone: nothing.
void scanRankSlabs(LoadOptions& options);

/// Every rank's box of the volume's cells, in rank order (none when alone).
std::vector<CellRegion> rankBoxes(const Volume& volume);

/// Sort-last: sums and maxima of every rank's figures in `result.stats` and `figures` (its
/// mappedResidentBytes), and the parts composited by binary swap ("swap") or all at rank 0
/// ("direct"), the exchange's figures then in `figures`; the composite lands in `result.image` on
/// rank 0 (`size`: the image's). Call on every rank, with more than one rank.
void compositeAcrossRanks(RayCaster::Result& result, RunFigures& figures, const std::vector<CellRegion>& boxes,
                          const Volume& volume, const Camera& camera, glm::ivec2 size, const std::string& composite);

/// The one line about the exchange that rank 0 prints after compositeAcrossRanks().
void printSortLast(const RunFigures& figures);

}  // namespace nyqvol::app
