#include "signals.h"

#include <array>
#include <atomic>
#include <csignal>
#include <cstring>
#include <stdexcept>
#include <string>

#include <cerrno>
#include <cstdint>

#include <fcntl.h>
#include <sys/syscall.h>
#include <unistd.h>

namespace nyqvol::app {

namespace {

/// A slot's state: the handler reads only Ready slots, so it never sees a half-written path.
enum SlotState : int { kFree = 0, kBusy = 1, kReady = 2 };

struct Slot {
  std::atomic<int> state{kFree};
  char path[kMaxTemporaryPath + 1] = {};
};

static_assert(std::atomic<int>::is_always_lock_free, "the signal handler needs lock-free atomics");

std::array<Slot, kMaxTemporaries> gSlots;
std::atomic<bool> gInstalled{false};

/// The signals that remove registered temporaries and end the program with 128 + signal.
constexpr int kCleanupSignals[] = {SIGINT, SIGTERM, SIGHUP};

/// Deepest folder nesting removeTree() descends (a compare report is two deep).
constexpr int kMaxTreeDepth = 6;

/// Removes the folder open as `dir` (its contents, then itself via `parent`/`name`), with system
/// calls only: openat, getdents64, unlinkat, close. Symbolic links are removed, never followed.
/// Returns whether the folder is gone; each pass must remove something, so it always ends.
bool removeTree(int parent, const char* name, int depth) {
  const int dir = ::openat(parent, name, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
  if (dir < 0) return false;
  alignas(8) char buffer[2048];
  bool removedAny = true;
  // Re-read from the start after each pass: unlinking while iterating may skip entries.
  while (removedAny) {
    removedAny = false;
    ::lseek(dir, 0, SEEK_SET);
    long n;
    while ((n = ::syscall(SYS_getdents64, dir, buffer, sizeof buffer)) > 0) {
      for (long at = 0; at < n;) {
        struct Entry {
          std::uint64_t ino;
          std::int64_t off;
          unsigned short reclen;
          unsigned char type;
          char name[1];
        };
        const auto* e = reinterpret_cast<const Entry*>(buffer + at);
        at += e->reclen;
        if (std::strcmp(e->name, ".") == 0 || std::strcmp(e->name, "..") == 0) continue;
        if (::unlinkat(dir, e->name, 0) == 0) {
          removedAny = true;
        } else if (errno == EISDIR && depth < kMaxTreeDepth && removeTree(dir, e->name, depth + 1)) {
          removedAny = true;
        }
      }
    }
  }
  ::close(dir);
  return ::unlinkat(parent, name, AT_REMOVEDIR) == 0;
}

/// Removes every registered temporary (async-signal-safe).
void removeTemporaries() {
  for (Slot& slot : gSlots) {
    if (slot.state.load(std::memory_order_acquire) != kReady) continue;
    if (::unlink(slot.path) != 0 && errno == EISDIR) removeTree(AT_FDCWD, slot.path, 0);
  }
}

extern "C" void onInterrupt(int signal) {
  // Only async-signal-safe calls here: atomic loads, unlink, the system calls of removeTree, _exit.
  removeTemporaries();
  ::_exit(128 + signal);
}

/// The mapped input's path (setMappedInput()); empty until set.
Slot gMappedInput;

void writeAll(const char* text) {
  std::size_t left = std::strlen(text);
  while (left > 0) {
    const ssize_t n = ::write(2, text, left);
    if (n <= 0) return;
    text += n;
    left -= std::size_t(n);
  }
}

extern "C" void onBusError(int signal) {
  if (gMappedInput.state.load(std::memory_order_acquire) != kReady) {
    // Not ours to explain: the default action (a core dump) with the same signal.
    ::signal(signal, SIG_DFL);
    ::raise(signal);
    return;
  }
  writeAll("nyqvol: '");
  writeAll(gMappedInput.path);
  writeAll("': the file shrank while it was read through a memory map (SIGBUS); no output was written\n");
  removeTemporaries();
  ::_exit(2);
}

}  // namespace

void installInterruptHandlers() {
  if (gInstalled.exchange(true)) return;
  struct sigaction action {};
  action.sa_handler = onInterrupt;
  sigemptyset(&action.sa_mask);
  // One cleanup at a time: a SIGTERM during the SIGINT cleanup waits (and never runs: _exit).
  for (const int signal : kCleanupSignals) sigaddset(&action.sa_mask, signal);
  action.sa_flags = 0;
  for (const int signal : kCleanupSignals) {
    // Respect an ignored signal (e.g. `nohup` or a background job started with SIGINT ignored).
    struct sigaction previous {};
    sigaction(signal, nullptr, &previous);
    if (previous.sa_handler == SIG_IGN) continue;
    sigaction(signal, &action, nullptr);
  }
  struct sigaction bus {};
  bus.sa_handler = onBusError;
  sigemptyset(&bus.sa_mask);
  for (const int signal : kCleanupSignals) sigaddset(&bus.sa_mask, signal);
  sigaction(SIGBUS, &bus, nullptr);
  // A file-size limit (ulimit -f) would otherwise kill the program mid-write, leaving the temporary;
  // ignored, the write fails with EFBIG and the writer removes what it began.
  std::signal(SIGXFSZ, SIG_IGN);
}

void setMappedInput(const std::filesystem::path& path) {
  if (path.empty()) {
    gMappedInput.state.store(kFree, std::memory_order_release);
    return;
  }
  std::string text = path.native();
  if (text.size() > kMaxTemporaryPath) text.resize(kMaxTemporaryPath);
  gMappedInput.state.store(kBusy, std::memory_order_release);
  std::memcpy(gMappedInput.path, text.c_str(), text.size() + 1);
  gMappedInput.state.store(kReady, std::memory_order_release);
}

void registerTemporary(const std::filesystem::path& path) {
  const std::string& text = path.native();
  if (text.size() > kMaxTemporaryPath)
    throw std::length_error("temporary file '" + text + "': path longer than " + std::to_string(kMaxTemporaryPath) +
                            " bytes");
  for (Slot& slot : gSlots)
    if (slot.state.load(std::memory_order_acquire) == kReady && text == slot.path) return;
  for (Slot& slot : gSlots) {
    int expected = kFree;
    if (!slot.state.compare_exchange_strong(expected, kBusy, std::memory_order_acq_rel)) continue;
    std::memcpy(slot.path, text.c_str(), text.size() + 1);
    slot.state.store(kReady, std::memory_order_release);
    return;
  }
  throw std::length_error("temporary file '" + text + "': more than " + std::to_string(kMaxTemporaries) +
                          " temporaries registered at once");
}

void unregisterTemporary(const std::filesystem::path& path) {
  const std::string& text = path.native();
  for (Slot& slot : gSlots) {
    if (slot.state.load(std::memory_order_acquire) != kReady || text != slot.path) continue;
    int expected = kReady;
    if (!slot.state.compare_exchange_strong(expected, kBusy, std::memory_order_acq_rel)) continue;
    slot.path[0] = '\0';
    slot.state.store(kFree, std::memory_order_release);
  }
}

TempFileGuard::TempFileGuard(std::filesystem::path path) : mPath(std::move(path)) { registerTemporary(mPath); }

TempFileGuard::~TempFileGuard() { unregisterTemporary(mPath); }

}  // namespace nyqvol::app
