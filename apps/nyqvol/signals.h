/// @file signals.h
/// SIGINT/SIGTERM/SIGHUP handling for the CLI: temporary output files registered here are removed
/// (unlink(), async-signal-safe), and registered folders with their contents (raw system calls),
/// before the program exits with status 128 + signal (130 for SIGINT, 143 SIGTERM, 129 SIGHUP).
/// SIGXFSZ is ignored, so a write beyond a file-size limit fails (EFBIG) and is cleaned up.
#pragma once

#include <cstddef>
#include <filesystem>

namespace nyqvol::app {

/// Temporaries that can be registered at once; registering more throws std::length_error.
inline constexpr std::size_t kMaxTemporaries = 64;
/// Longest registered path in bytes (a longer one throws std::length_error).
inline constexpr std::size_t kMaxTemporaryPath = 4095;

/// Installs the SIGINT, SIGTERM and SIGHUP handlers and ignores SIGXFSZ (idempotent). The handler unlinks every
/// registered temporary file, removes every registered folder with what it holds (up to 6 levels deep; symbolic links
/// inside are removed, not followed), then calls _exit(128 + signal).
void installInterruptHandlers();

/// Registers a temporary file to remove on interruption. Thread safe; lock-free, so the handler
/// may run at any moment, on any thread. Registering the same path twice registers it once.
/// @throw std::length_error when the path is too long or the registry is full.
void registerTemporary(const std::filesystem::path& path);
/// Forgets a path (it was renamed into place or removed). Unknown paths are ignored. Thread safe.
void unregisterTemporary(const std::filesystem::path& path);

/// Names the input file the command reads through a memory map (a mapped raw or NRRD volume).
/// Reading a page of it after it shrank raises SIGBUS; the handler installInterruptHandlers()
/// sets then prints "nyqvol: '<path>': the file shrank while it was read through a memory map
/// (SIGBUS); no output was written", removes the registered temporaries and exits 2. Without a
/// mapped input, SIGBUS keeps its default action. Call before the work starts (an empty path
/// forgets the input); the path is truncated to kMaxTemporaryPath bytes.
void setMappedInput(const std::filesystem::path& path);

/// Registers a path for its lifetime: construct before creating the temporary, destroy after the
/// rename (or the removal on error).
class TempFileGuard {
 public:
  explicit TempFileGuard(std::filesystem::path path);
  ~TempFileGuard();
  TempFileGuard(const TempFileGuard&) = delete;
  TempFileGuard& operator=(const TempFileGuard&) = delete;

 private:
  std::filesystem::path mPath;
};

}  // namespace nyqvol::app
