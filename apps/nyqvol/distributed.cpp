#include "distributed.h"

#include <climits>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

#ifdef NYQVOL_WITH_MPI
#include <mpi.h>
#endif

namespace nyqvol::app {

namespace {

bool gInitialised = false;
Ranks gRanks;

}  // namespace

#ifdef NYQVOL_WITH_MPI

void initRanks(int& argc, char**& argv) {
  const char* size = std::getenv("OMPI_COMM_WORLD_SIZE");
  if (!size || std::atoi(size) < 2) return;
  int provided = 0;
  // Only the main thread calls MPI (TBB's workers render; the exchange happens after).
  MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided);
  gInitialised = true;
  MPI_Comm_rank(MPI_COMM_WORLD, &gRanks.rank);
  MPI_Comm_size(MPI_COMM_WORLD, &gRanks.size);
}

void finalizeRanks() {
  if (gInitialised) MPI_Finalize();
  gInitialised = false;
}

void abortRanks(int code) {
  std::fflush(stdout);
  std::fflush(stderr);
  if (gInitialised) MPI_Abort(MPI_COMM_WORLD, code);
  std::exit(code);
}

std::vector<Image> gatherImages(const Image& mine) {
  if (gRanks.size == 1) return {mine};
  const int w = mine.width(), h = mine.height();
  const std::size_t floats = std::size_t(w) * std::size_t(h) * 4;
  if (floats > std::size_t(1) << 30) throw std::invalid_argument("an image too large to gather over MPI");
  std::vector<float> all(gRanks.rank == 0 ? floats * std::size_t(gRanks.size) : 0);
  MPI_Gather(mine.data(), int(floats), MPI_FLOAT, all.data(), int(floats), MPI_FLOAT, 0, MPI_COMM_WORLD);
  std::vector<Image> out;
  if (gRanks.rank != 0) return out;
  for (int r = 0; r < gRanks.size; ++r) {
    Image image(w, h);
    std::memcpy(image.data(), all.data() + floats * std::size_t(r), floats * sizeof(float));
    out.push_back(std::move(image));
  }
  return out;
}

Image swapComposite(const Image& mine, const SwapSchedule& schedule, const std::uint8_t* front) {
  if (schedule.ranks() != gRanks.size) throw std::invalid_argument("a swap schedule for another number of ranks");
  if (schedule.pixels() * 4 > std::size_t(INT_MAX))
    throw std::invalid_argument("an image too large to composite over MPI");
  SwapRank me(schedule, gRanks.rank, mine.pixels(), front);
  std::vector<MPI_Request> requests;
  for (const int step : me.steps()) {
    requests.clear();
    for (const SwapRank::Message& m : me.receives(step)) {
      requests.emplace_back();
      MPI_Irecv(m.pixels, int(m.count * 4), MPI_FLOAT, m.peer, m.tag, MPI_COMM_WORLD, &requests.back());
    }
    for (const SwapRank::Message& m : me.sends(step)) {
      requests.emplace_back();
      MPI_Isend(m.pixels, int(m.count * 4), MPI_FLOAT, m.peer, m.tag, MPI_COMM_WORLD, &requests.back());
    }
    MPI_Waitall(int(requests.size()), requests.data(), MPI_STATUSES_IGNORE);
    me.finish(step);
  }
  // Rank 0 gathers the final spans into place.
  std::vector<int> counts(std::size_t(gRanks.size)), offsets(std::size_t(gRanks.size));
  for (int r = 0; r < gRanks.size; ++r) {
    counts[std::size_t(r)] = int(schedule.finalSpan(r).size() * 4);
    offsets[std::size_t(r)] = int(schedule.finalSpan(r).begin * 4);
  }
  Image out;
  if (gRanks.rank == 0) out = Image(mine.width(), mine.height());
  MPI_Gatherv(me.pixels().data(), counts[std::size_t(gRanks.rank)], MPI_FLOAT, gRanks.rank == 0 ? out.data() : nullptr,
              counts.data(), offsets.data(), MPI_FLOAT, 0, MPI_COMM_WORLD);
  return out;
}

std::uint64_t sumOverRanks(std::uint64_t value) {
  if (gRanks.size == 1) return value;
  unsigned long long in = value, out = 0;
  MPI_Allreduce(&in, &out, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, MPI_COMM_WORLD);
  return out;
}

double maxOverRanks(double value) {
  if (gRanks.size == 1) return value;
  double out = 0.0;
  MPI_Allreduce(&value, &out, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  return out;
}

#else

void initRanks(int&, char**&) {}
void finalizeRanks() {}
void abortRanks(int code) { std::exit(code); }
std::vector<Image> gatherImages(const Image& mine) { return {mine}; }
Image swapComposite(const Image& mine, const SwapSchedule&, const std::uint8_t*) { return mine; }
std::uint64_t sumOverRanks(std::uint64_t value) { return value; }
double maxOverRanks(double value) { return value; }

#endif

Ranks ranks() { return gRanks; }

}  // namespace nyqvol::app
