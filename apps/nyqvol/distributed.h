/// @file distributed.h
/// The CLI's MPI side (issue 19): when built with NYQVOL_MPI and started by mpirun with more than
/// one process, `nyqvol render` renders on every rank the box of macro-cells splitCells() gives
/// it (sort_last.h), rank 0 gathers the partial images, composites them and writes the outputs.
/// Built without MPI (or run alone), there is one rank and nothing here does anything.
#pragma once

#include <nyqvol/core/image.h>
#include <nyqvol/render/sort_last.h>

#include <cstdint>
#include <vector>

namespace nyqvol::app {

struct Ranks {
  int rank = 0;
  int size = 1;
};

/// Initialises MPI when this process was started by mpirun (Open MPI's OMPI_COMM_WORLD_SIZE is
/// set); a plain run does not touch MPI. Call once, first thing in main().
void initRanks(int& argc, char**& argv);
/// This process's rank and the number of ranks (0 and 1 without MPI).
Ranks ranks();
/// Finalises MPI if initRanks() initialised it (call before a normal exit).
void finalizeRanks();
/// Ends every rank at once with `code` (MPI_Abort), after an error on this one; a plain exit
/// without MPI.
[[noreturn]] void abortRanks(int code);

/// Rank 0 receives every rank's image (all of one size), in rank order; the others get none.
std::vector<Image> gatherImages(const Image& mine);
/// Binary swap over every rank (SwapSchedule, sort_last.h): each rank's whole partial image in,
/// the composite on rank 0 (the other ranks get an empty image). `front`: frontBits() of the
/// image. Non-blocking point-to-point messages, one exchange per step of the schedule, then a
/// gather of the final spans. @throw std::invalid_argument for an image too large for MPI's counts.
Image swapComposite(const Image& mine, const SwapSchedule& schedule, const std::uint8_t* front);

/// Sums over the ranks, the result on every rank.
std::uint64_t sumOverRanks(std::uint64_t value);
/// The largest value over the ranks, on every rank.
double maxOverRanks(double value);

}  // namespace nyqvol::app
