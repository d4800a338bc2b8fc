#include <nyqvol/core/memory.h>

#include <sys/mman.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <stdexcept>

namespace nyqvol {

namespace {

/// The process's mapped address space (what RLIMIT_AS counts), bytes; 0 where /proc is missing.
double mappedBytes() {
  std::ifstream statm("/proc/self/statm");
  double pages = 0.0;
  const long pageSize = ::sysconf(_SC_PAGE_SIZE);
  if (!(statm >> pages) || pageSize <= 0) return 0.0;
  return pages * double(pageSize);
}

}  // namespace

double availableMemoryBytes() {
  const long pages = ::sysconf(_SC_PHYS_PAGES), pageSize = ::sysconf(_SC_PAGE_SIZE);
  double available = pages > 0 && pageSize > 0 ? double(pages) * double(pageSize) : 0.0;
  struct rlimit limit {};
  if (::getrlimit(RLIMIT_AS, &limit) == 0 && limit.rlim_cur != RLIM_INFINITY) {
    // The limit counts everything mapped already (libraries, heaps, thread stacks) as well.
    const double left = std::max(1.0, double(limit.rlim_cur) - mappedBytes());
    available = available > 0.0 ? std::min(available, left) : left;
  }
  return available;
}

void checkMemory(double bytes, const std::string& what) {
  const double available = availableMemoryBytes();
  if (available > 0.0 && bytes > available) {
    char buf[160];
    std::snprintf(buf, sizeof buf, ": needs %.1f GiB, more than the %.1f GiB of memory available", bytes / 1073741824.0,
                  available / 1073741824.0);
    throw std::invalid_argument(what + buf);
  }
}

void* allocateLarge(std::size_t bytes, std::size_t alignment) {
  constexpr std::size_t kHugePage = std::size_t(2) << 20;
  const bool huge = bytes >= kHugePage;
  const std::size_t align = std::max(huge ? kHugePage : alignment, sizeof(void*));
  void* p = nullptr;
  if (bytes > std::size_t(-1) - kLargeSlackBytes) throw std::bad_alloc();
  if (posix_memalign(&p, align, bytes + kLargeSlackBytes) != 0) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
  if (huge) madvise(p, bytes - bytes % kHugePage, MADV_HUGEPAGE);  // advice only: ignored where unsupported
#endif
  return p;
}

void freeLarge(void* p) noexcept { std::free(p); }

}  // namespace nyqvol
