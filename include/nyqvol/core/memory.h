/// @file memory.h
/// Memory checks made before work starts: fail up front with both sizes instead of being killed.
#pragma once

#include <nyqvol/core/export.h>

#include <cstddef>
#include <new>
#include <string>
#include <utility>
#include <vector>

namespace nyqvol {

/// The memory a process may still use here: physical memory, or what the address-space limit
/// (RLIMIT_AS) leaves beside the address space the process has already mapped, when that is
/// lower. 0 if neither is known.
NYQVOL_API double availableMemoryBytes();

/// Throws std::invalid_argument "<what>: needs X GiB, more than the Y GiB of memory available"
/// when bytes exceed availableMemoryBytes(): fail up front instead of being killed.
NYQVOL_API void checkMemory(double bytes, const std::string& what);

/// Allocates `bytes` aligned for T; blocks of 2 MiB and more are 2 MiB aligned and advised to
/// the kernel as transparent huge pages (madvise MADV_HUGEPAGE), so touching them first takes
/// one page fault per 2 MiB instead of one per 4 KiB: on this project's virtual machines a 64 MiB
/// buffer's first touch took 0.18-0.24 s with 4 KiB pages and 6 ms with huge pages.
/// kLargeSlackBytes more are allocated past the end, never written: the ray-packet kernels gather
/// a 4-byte word at each voxel of an 8- or 16-bit buffer, so the last voxel's word may reach up to
/// 3 bytes past it (render/packet_kernel_impl.h).
/// @throw std::bad_alloc.
NYQVOL_API void* allocateLarge(std::size_t bytes, std::size_t alignment);
inline constexpr std::size_t kLargeSlackBytes = 64;
/// Frees what allocateLarge() returned.
NYQVOL_API void freeLarge(void* p) noexcept;

/// A std::allocator for the big dense buffers (dense copies of volumes and derived grids):
/// allocateLarge() underneath. Stateless; all instances compare equal.
template <class T>
struct LargeAllocator {
  using value_type = T;
  LargeAllocator() = default;
  template <class U>
  LargeAllocator(const LargeAllocator<U>&) noexcept {}
  T* allocate(std::size_t n) {
    if (n > std::size_t(-1) / sizeof(T)) throw std::bad_alloc();
    return static_cast<T*>(allocateLarge(n * sizeof(T), alignof(T)));
  }
  void deallocate(T* p, std::size_t) noexcept { freeLarge(p); }
  /// Default-initialises: a vector(n) or resize(n) of a trivial type leaves its elements
  /// uninitialised (the dense copies write every one, in parallel, so the pages are first touched
  /// by the threads that fill them); construct with a value to fill.
  template <class U>
  void construct(U* p) noexcept(noexcept(::new (static_cast<void*>(p)) U)) {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
  template <class U>
  bool operator==(const LargeAllocator<U>&) const noexcept {
    return true;
  }
  template <class U>
  bool operator!=(const LargeAllocator<U>&) const noexcept {
    return false;
  }
};

/// The float buffer of a dense grid.
using FloatBuffer = std::vector<float, LargeAllocator<float>>;

}  // namespace nyqvol
