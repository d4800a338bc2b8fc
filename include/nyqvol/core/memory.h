/// @file memory.h
/// Memory checks made before work starts: fail up front with both sizes instead of being killed.
#pragma once

#include <string>

namespace nyqvol {

/// The memory a process may still use here: physical memory, or what the address-space limit
/// (RLIMIT_AS) leaves beside the address space the process has already mapped, when that is
/// lower. 0 if neither is known.
double availableMemoryBytes();

/// Throws std::invalid_argument "<what>: needs X GiB, more than the Y GiB of memory available"
/// when bytes exceed availableMemoryBytes(): fail up front instead of being killed.
void checkMemory(double bytes, const std::string& what);

}  // namespace nyqvol
