// mpi_bench: sort-last's exchange under mpirun (issue 19, part 2). Run as
//   mpirun --oversubscribe -np N ./build/tests/mpi_bench      (N >= 2; NYQVOL_BENCH=small: 128x128)
// Each rank renders its k-d box of the tooth (512x512, uniform step 0.5; one thread a rank
// throughout); then, side by
// side in one run: binary swap against the direct send to rank 0 (median of 5 of each: time on the
// slowest rank, bytes the busiest rank sends), the two images checked against each other; a
// ping-pong between ranks 0 and 1 for the per-message latency and the bandwidth; the per-pixel cost
// of one composite; and from those a weak-scaling model to 1,024 ranks (docs/distributed.md).
// Not a Catch2 program: every rank runs main(), and rank 0 prints.
#include "../../apps/nyqvol/distributed.h"

#include <nyqvol/render/ray_caster.h>
#include <nyqvol/render/sort_last.h>
#include <nyqvol/theory/presets.h>
#include <nyqvol/theory/transfer_function.h>

#include <mpi.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

using namespace nyqvol;

namespace {

double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

/// The slowest rank's time of `f`, median of `reps` runs, every run starting together.
template <class F>
double timedOverRanks(int reps, F&& f) {
  std::vector<double> t;
  for (int i = 0; i < reps; ++i) {
    MPI_Barrier(MPI_COMM_WORLD);
    const double start = now();
    f();
    t.push_back(app::maxOverRanks(now() - start));
  }
  return median(t);
}

/// One-way time of a `bytes` message between ranks 0 and 1 (half a round trip, median of reps).
double pingPong(std::size_t bytes, int reps) {
  std::vector<char> buffer(std::max<std::size_t>(bytes, 1));
  const int rank = app::ranks().rank;
  std::vector<double> t;
  for (int i = 0; i < reps; ++i) {
    MPI_Barrier(MPI_COMM_WORLD);
    const double start = now();
    if (rank == 0) {
      MPI_Send(buffer.data(), int(bytes), MPI_BYTE, 1, 7, MPI_COMM_WORLD);
      MPI_Recv(buffer.data(), int(bytes), MPI_BYTE, 1, 7, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    } else if (rank == 1) {
      MPI_Recv(buffer.data(), int(bytes), MPI_BYTE, 0, 7, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      MPI_Send(buffer.data(), int(bytes), MPI_BYTE, 0, 7, MPI_COMM_WORLD);
    }
    t.push_back((now() - start) / 2.0);
  }
  double mine = median(t);
  MPI_Bcast(&mine, 1, MPI_DOUBLE, 0, MPI_COMM_WORLD);
  return mine;
}

struct Costs {
  double latency = 0.0;  // seconds a message
  double secondsPerByte = 0.0;
  double overPerPixel = 0.0;    // one "front over back" of a pixel, seconds
  double copyPerPixel = 0.0;    // a rank's image copied into the exchange
  double rayPerPixel = 0.0;     // frontBits()
  double directPerPixel = 0.0;  // compositeSortLast: a + b parts per pixel
  double directPerPart = 0.0;
};

/// The modelled exchange for n ranks and `pixels` pixels: binary swap from its schedule (each
/// rank: a latency per message, its bytes, its composited pixels; the busiest rank's sum, the
/// steps of a split running together), plus rank 0's gather; direct send: rank 0 receives n - 1
/// images one after another and composites n parts per pixel.
std::pair<double, double> modelExchange(int n, std::size_t pixels, const Costs& c) {
  const double px = double(pixels), bytes = 16.0;
  const double direct = double(n - 1) * (c.latency + px * bytes * c.secondsPerByte) +
                        px * (c.directPerPixel + double(n) * c.directPerPart);
  // The cell grid only shapes the k-d tree; a cube of cells fine enough for 1,024 boxes.
  const SwapSchedule schedule(glm::ivec3(64), n, pixels);
  std::vector<double> rankTime(std::size_t(n), 0.0);
  for (int r = 0; r < n; ++r)
    rankTime[std::size_t(r)] = px * c.copyPerPixel + double(schedule.compositedBy(r).size()) * c.rayPerPixel;
  for (const SwapSchedule::Step& st : schedule.steps())
    for (int r = st.split.lo; r < st.split.hi; ++r) {
      double t = double(st.spans[std::size_t(r - st.split.lo)].size()) * c.overPerPixel;
      for (const SwapSchedule::Transfer& tr : st.transfers)
        if (tr.from == r && tr.to != r) t += c.latency + double(tr.pixels.size()) * bytes * c.secondsPerByte;
      rankTime[std::size_t(r)] += t;
    }
  const double gather =
      double(n - 1) * c.latency + (px - double(schedule.finalSpan(0).size())) * bytes * c.secondsPerByte;
  return {*std::max_element(rankTime.begin(), rankTime.end()) + gather, direct};
}

int run() {
  const app::Ranks rk = app::ranks();
  if (rk.size < 2) {
    std::fprintf(stderr, "mpi_bench: run it under mpirun with 2 or more ranks (mpirun --oversubscribe -np 4 %s)\n",
                 "./build/tests/mpi_bench");
    return 2;
  }
  const char* mode = std::getenv("NYQVOL_BENCH");
  const bool small = mode && std::string(mode) == "small";
  const int size = small ? 128 : 512;
  const std::size_t pixels = std::size_t(size) * std::size_t(size);
  const bool root = rk.rank == 0;
  // One thread a rank, everything (render, composites): ranks on one machine do not then fight
  // over its cores, and the per-pixel costs are one core's.
  const tbb::global_control oneThread(tbb::global_control::max_allowed_parallelism, 1);

  const Volume tooth = loadVolume(std::string(NYQVOL_TEST_DATA_DIR) + "/tooth_103x94x161_uint8.raw");
  const RayCaster caster(tooth, TransferFunction::load(resolveTransferFunction("tooth")));
  const Camera camera = Camera::orbit(tooth, 60.0, 20.0, 1.0);
  const std::vector<CellRegion> boxes =
      splitCells(domainCells(tooth), rk.size, 2);  // z first, as nyqvol render (kRankSplitAxis)
  RenderOptions options;
  options.step = UniformStep{0.5};
  options.execution.threads = 1;
  options.sortLast.cells = boxes[std::size_t(rk.rank)];
  caster.render(camera, size, size, options);  // warm: the dense copy and the tables
  const RayCaster::Result mine = caster.render(camera, size, size, options);
  const double renderMax = app::maxOverRanks(mine.stats.renderSeconds);
  const double samples = double(app::sumOverRanks(mine.stats.samples));

  const SwapSchedule schedule(domainCells(tooth), rk.size, pixels, 2);
  Image swapped, direct;
  // Each exchange traces the rays it orders the parts by: the swap the pixels a rank composites.
  const double swapSeconds = timedOverRanks(5, [&] {
    const std::vector<std::uint8_t> front = frontBits(tooth, camera, size, size, schedule.compositedBy(rk.rank));
    swapped = app::swapComposite(mine.image, schedule, front.data());
  });
  const std::vector<std::uint8_t> front = frontBits(tooth, camera, size, size);
  const double directSeconds = timedOverRanks(5, [&] {
    std::vector<Image> parts = app::gatherImages(mine.image);
    if (root) direct = compositeSortLast(parts, boxes, tooth, camera);
  });
  const double gatherSeconds = timedOverRanks(5, [&] { std::vector<Image> parts = app::gatherImages(mine.image); });
  std::size_t swapBytes = 0;
  for (int r = 0; r < rk.size; ++r) swapBytes = std::max(swapBytes, schedule.pixelsSent(r) * 16);

  Costs costs;
  costs.latency = pingPong(8, 400);
  const std::size_t big = pixels * 8;  // half an image, binary swap's first message
  costs.secondsPerByte = std::max(0.0, (pingPong(big, 20) - costs.latency) / double(big));
  int bad = 0;
  if (root) {
    // One process's costs. A pixel's over: SwapRank::finish() of the two ranks of a 2-rank
    // schedule, the pixels in place (each composites half the image).
    const SwapSchedule pair(domainCells(tooth), 2, pixels);
    std::vector<double> t;
    for (int i = 0; i < 5; ++i) {
      std::vector<SwapRank> two;
      for (int r = 0; r < 2; ++r) two.emplace_back(pair, r, mine.image.pixels(), front.data());
      for (SwapRank& r : two) r.receives(0);
      const double start = now();
      for (SwapRank& r : two) r.finish(0);
      t.push_back(now() - start);
    }
    costs.overPerPixel = median(t) / double(pixels);
    t.clear();
    for (int i = 0; i < 5; ++i) {
      const double start = now();
      const std::vector<glm::vec4> copy = mine.image.pixels();
      t.push_back(now() - start);
      if (copy.size() != pixels) bad = 1;
    }
    costs.copyPerPixel = median(t) / double(pixels);
    t.clear();
    for (int i = 0; i < 5; ++i) {
      const double start = now();
      const std::vector<std::uint8_t> bits = frontBits(tooth, camera, size, size);
      t.push_back(now() - start);
      if (bits.size() != pixels) bad = 1;
    }
    costs.rayPerPixel = median(t) / double(pixels);
    // The direct composite per pixel: a ray each, then a box test and an over per part; fitted
    // as a + b parts from 2 and 8 parts.
    auto directTime = [&](int parts) {
      const std::vector<CellRegion> b = splitCells(domainCells(tooth), parts);
      const std::vector<Image> all(std::size_t(parts), mine.image);
      std::vector<double> t2;
      for (int i = 0; i < 3; ++i) {
        const double start = now();
        const Image c = compositeSortLast(all, b, tooth, camera);
        t2.push_back(now() - start);
        if (c.width() != size) bad = 1;
      }
      return median(t2) / double(pixels);
    };
    const double d2 = directTime(2), d8 = directTime(8);
    costs.directPerPart = std::max(0.0, (d8 - d2) / 6.0);
    costs.directPerPixel = std::max(0.0, d2 - 2.0 * costs.directPerPart);
    const auto [modelSwap, modelDirect] = modelExchange(rk.size, pixels, costs);

    float worst = 0.0f;
    for (std::size_t i = 0; i < pixels * 4; ++i)
      worst = std::max(worst, std::abs(swapped.data()[i] - direct.data()[i]));
    std::printf(
        "mpi_bench: tooth %dx%d, uniform step 0.5, %d ranks (z slabs first, as nyqvol render), one thread each\n", size,
        size, rk.size);
    std::printf("  render: %.0f k samples over the ranks, the slowest rank %.4f s\n", samples / 1e3, renderMax);
    std::printf("  %-34s %10s %16s\n", "exchange", "seconds", "MB sent, most");
    std::printf("  %-34s %10.5f %16.3f\n", "binary swap (generalised)", swapSeconds, double(swapBytes) / 1e6);
    std::printf("  %-34s %10.5f %16.3f  (rank 0 receives %.3f MB)\n", "direct send to rank 0", directSeconds,
                double(pixels * 16) / 1e6, double(pixels * 16) * double(rk.size - 1) / 1e6);
    std::printf("  (of which the gather %.5f s)\n", gatherSeconds);
    std::printf("  swap vs direct image: largest difference %.2g\n", double(worst));
    if (!(worst <= 4e-6f)) bad = 1;
    std::printf(
        "  measured costs: message latency %.2f us, %.2f GB/s; a pixel's over %.2f ns, copy %.2f ns, ray order "
        "%.2f ns;\n  direct composite %.1f ns a pixel + %.1f ns a part\n",
        costs.latency * 1e6, 1e-9 / std::max(costs.secondsPerByte, 1e-15), costs.overPerPixel * 1e9,
        costs.copyPerPixel * 1e9, costs.rayPerPixel * 1e9, costs.directPerPixel * 1e9, costs.directPerPart * 1e9);
    std::printf("  the model below at %d ranks: swap %.5f s, direct %.5f s (measured above)\n", rk.size, modelSwap,
                modelDirect);
    std::printf("  (ranks share this machine's memory: a network's latency is higher and its bandwidth lower)\n");

    // The weak-scaling model: one brick per rank at this run's per-brick render time, ranks
    // growing, the image fixed (a brick's share of the image then shrinks, so the render time per
    // rank is if anything smaller: this is the pessimistic side).
    std::printf("\n  weak-scaling model (one brick per rank rendered in %.4f s, image %dx%d; swap, direct):\n",
                renderMax, size, size);
    std::printf("  %6s %12s %12s %10s %10s\n", "ranks", "swap s", "direct s", "eff swap", "eff direct");
    for (int n = 2; n <= 1024; n *= 2) {
      const auto [s, d] = modelExchange(n, pixels, costs);
      std::printf("  %6d %12.5f %12.5f %9.1f%% %9.1f%%\n", n, s, d, 100.0 * renderMax / (renderMax + s),
                  100.0 * renderMax / (renderMax + d));
    }
    // The same with a cluster's network instead of shared memory (assumed, not measured here).
    Costs net = costs;
    net.latency = 2e-6;
    net.secondsPerByte = 1.0 / 10e9;
    std::printf("\n  the same on an assumed network (2 us a message, 10 GB/s):\n");
    std::printf("  %6s %12s %12s %10s %10s\n", "ranks", "swap s", "direct s", "eff swap", "eff direct");
    for (int n = 2; n <= 1024; n *= 2) {
      const auto [s, d] = modelExchange(n, pixels, net);
      std::printf("  %6d %12.5f %12.5f %9.1f%% %9.1f%%\n", n, s, d, 100.0 * renderMax / (renderMax + s),
                  100.0 * renderMax / (renderMax + d));
    }
  }
  MPI_Bcast(&bad, 1, MPI_INT, 0, MPI_COMM_WORLD);
  return bad ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  app::initRanks(argc, argv);
  int status = 1;
  try {
    status = run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mpi_bench (rank %d): %s\n", app::ranks().rank, e.what());
    app::abortRanks(1);
  }
  app::finalizeRanks();
  return status;
}
