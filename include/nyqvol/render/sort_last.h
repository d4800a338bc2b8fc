/// @file sort_last.h
/// Sort-last rendering (issue 19, part 2's foundation): the domain's macro-cells split into boxes
/// by a k-d split, each box rendered on its own (SortLastOptions::cells: the whole domain's
/// lattices and steps, the other cells empty), and the partial images composited per pixel in
/// visibility order. Everything here runs in one process; an MPI transport hands the partial
/// images between ranks.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/core/image.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>

#include <glm/glm.hpp>

#include <cstddef>
#include <cstdint>
#include <vector>

namespace nyqvol {

/// Splits the cells [0, cells) into n boxes (n >= 1, at most the cell count) by a k-d split:
/// each box's longest axis, in proportion to the share of boxes on each side (n = a + b with
/// a = n / 2 taking the lower part), so the boxes hold about equal cell counts. Deterministic.
/// `preferAxis` (0, 1, 2; -1 none): cut that axis instead while it has two cells or more for each
/// box on it, so the boxes are slabs of it: z for a raw file, whose z slabs are contiguous runs of
/// the file, which a rank then reads alone (LoadOptions::scanSlices, VolumeAnalysis::macroCellsOfSlab).
/// @throw std::invalid_argument for n < 1, more boxes than cells or another axis.
NYQVOL_API std::vector<CellRegion> splitCells(glm::ivec3 cells, int n, int preferAxis = -1);

/// One split of the k-d tree behind splitCells(): boxes [lo, mid) lie below the cut along `axis`,
/// boxes [mid, hi) above it; `cells` is the union of both sides.
struct SplitNode {
  int lo = 0, mid = 0, hi = 0;
  int axis = 0;
  CellRegion cells;
};

/// The n - 1 splits of splitCells(cells, n, preferAxis), each after the splits of its two sides (post-order),
/// the root last. @throw std::invalid_argument as splitCells().
NYQVOL_API std::vector<SplitNode> splitTree(glm::ivec3 cells, int n, int preferAxis = -1);

/// The macro-cell grid of a volume's domain (MacroCells::cellsFor(dims)).
NYQVOL_API glm::ivec3 domainCells(const Volume& volume);

/// Composites the renders of the boxes of a partition of the cells (parts[i] rendered with
/// sampleCells = boxes[i], premultiplied RGBA, one size) into the whole image: per pixel, the
/// parts in the order its ray enters their boxes (front to back; ties by index), each under the
/// ones before: C = C_front + (1 - A_front) C_back. Clip regions do not change the order (the
/// boxes are convex and disjoint along every ray).
/// @throw std::invalid_argument for no parts, sizes that differ, or as many boxes as parts not given.
NYQVOL_API Image compositeSortLast(const std::vector<Image>& parts, const std::vector<CellRegion>& boxes,
                                   const Volume& volume, const Camera& camera);

/// A run of pixels [begin, end) of a row-major image (index row * width + col).
struct PixelSpan {
  std::size_t begin = 0, end = 0;
  std::size_t size() const { return end - begin; }
};

/// Per pixel, bit a (0 = x, 1 = y, 2 = z) set when the pixel's ray runs towards +a in the volume's
/// index space: the boxes below a cut along a are then in front of those above it (a ray that
/// crosses the plane meets the lower side first). A ray parallel to the plane meets at most one
/// side, and one that misses the volume meets none, so their bits do not matter.
/// `only`: compute just those pixels (the others 0), e.g. SwapSchedule::compositedBy(rank); empty: all.
NYQVOL_API std::vector<std::uint8_t> frontBits(const Volume& volume, const Camera& camera, int width, int height,
                                               PixelSpan only = {});

/// Binary swap generalised to any number of ranks, over the k-d tree of splitCells(cells, n).
/// Every rank starts with its whole partial image. At each split (post-order), the split's ranks
/// hold pieces of their side's composite that cover the image; the split's image is cut into as
/// many equal spans as it has ranks, dealt to the ranks alternately from the two sides (lower 0,
/// upper 0, lower 1, ...), and each rank receives its span from the holders on each side and
/// composites the two, front over back by frontBits(). With n a power of two this is binary swap
/// (each rank keeps half of what it holds and swaps the other half with its partner); otherwise
/// the spans overlap two holders at most at their ends. After the root each rank holds 1/n of the
/// image, which rank 0 gathers.
class NYQVOL_API SwapSchedule {
 public:
  /// One rank's pixels sent to another (from == to: kept).
  struct Transfer {
    int from = 0, to = 0;
    PixelSpan pixels;
  };
  struct Step {
    SplitNode split;
    std::vector<PixelSpan> spans;  // the span of rank split.lo + i after this step
    std::vector<Transfer> transfers;
  };

  /// The tree of splitCells(cells, n, preferAxis). @throw std::invalid_argument as splitCells(),
  /// or for no pixels.
  SwapSchedule(glm::ivec3 cells, int n, std::size_t pixels, int preferAxis = -1);

  int ranks() const { return mRanks; }
  std::size_t pixels() const { return mPixels; }
  const std::vector<Step>& steps() const { return mSteps; }
  /// The span `rank` holds after the last step (the part rank 0 gathers from it).
  PixelSpan finalSpan(int rank) const { return mFinal[std::size_t(rank)]; }
  /// The pixels `rank` composites at some step (their hull; for n a power of two, the first
  /// step's span: half the image), where it needs frontBits(). Empty for one rank.
  PixelSpan compositedBy(int rank) const;
  /// The pixels `rank` sends to other ranks over the steps and the gather (times 16 bytes).
  std::size_t pixelsSent(int rank) const;

 private:
  int mRanks = 1;
  std::size_t mPixels = 0;
  std::vector<Step> mSteps;
  std::vector<PixelSpan> mFinal;
};

/// One rank's side of a SwapSchedule, whatever moves the pixels between ranks: for each step in
/// order that includes this rank, post receives() and sends(), move them, then finish(). The
/// pointers stay valid until finish().
class NYQVOL_API SwapRank {
 public:
  struct Message {
    int peer = 0;  // the other rank
    int tag = 0;   // the step's index in the schedule
    glm::vec4* pixels = nullptr;
    std::size_t count = 0;
  };

  /// `mine`: this rank's whole partial image (schedule.pixels() pixels); `front`: frontBits().
  SwapRank(const SwapSchedule& schedule, int rank, std::vector<glm::vec4> mine, const std::uint8_t* front);

  /// The steps this rank takes part in, in order (indices into schedule.steps()).
  const std::vector<int>& steps() const { return mSteps; }
  /// Buffers for the pixels other ranks send this rank at `step` (its own kept pixels are copied).
  std::vector<Message> receives(int step);
  /// This rank's pixels the other ranks of `step` need (read-only).
  std::vector<Message> sends(int step);
  /// Composites the two sides of `step` over this rank's new span, once its receives have arrived.
  void finish(int step);

  PixelSpan held() const { return mHeld; }
  const std::vector<glm::vec4>& pixels() const { return mPixels; }

 private:
  const SwapSchedule& mSchedule;
  int mRank = 0;
  const std::uint8_t* mFront = nullptr;
  std::vector<int> mSteps;
  PixelSpan mHeld;
  std::vector<glm::vec4> mPixels;         // over mHeld
  std::vector<glm::vec4> mLower, mUpper;  // the step's two sides over the new span
};

/// Runs a SwapSchedule in one process (every rank in turn, pixels copied between them) and
/// assembles the image: the same arithmetic as the ranks' exchange, for tests and single-process
/// use. parts[r]: box r's render. @throw std::invalid_argument for parts that do not match.
NYQVOL_API Image compositeSwapped(const std::vector<Image>& parts, const SwapSchedule& schedule,
                                  const std::uint8_t* front);

}  // namespace nyqvol
