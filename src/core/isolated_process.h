/// @file isolated_process.h
/// (internal) Runs work that may abort the process (a library built with its assertions on, fed
/// malformed input) in a forked child, and streams its results back through a pipe as typed
/// records. A child that dies becomes an InputError naming the last file it announced; an error
/// it reports becomes an InputError with its text. The parent never runs the work itself.
#pragma once

#include <nyqvol/core/fwd.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

namespace nyqvol::isolation {

/// Record types the layer itself reads: the file the child works on now, and an error's text.
inline constexpr char kFileRecord = 'F';
inline constexpr char kErrorRecord = 'E';

/// The child's side of the pipe: records of a type byte, a 64-bit length and the payload.
class Channel {
 public:
  explicit Channel(int fd) : mFd(fd) {}
  /// Sends one record; a parent that went away ends the child (exit status 3).
  void send(char type, std::string_view payload) const;
  /// For a caller's own record enum (its File and Error must be kFileRecord and kErrorRecord).
  template <class Enum>
  void send(Enum type, std::string_view payload) const {
    send(static_cast<char>(type), payload);
  }

 private:
  int mFd;
};

/// Appends the fields of a payload (the same process layout on both sides of fork()).
struct Packer {
  std::string out;
  void u64(std::uint64_t v) { out.append(reinterpret_cast<const char*>(&v), 8); }
  void f64(double v) { out.append(reinterpret_cast<const char*>(&v), 8); }
  void str(std::string_view s) {
    u64(s.size());
    out.append(s.data(), s.size());
  }
  void optStr(const char* s) {
    if (!s) {
      u64(std::numeric_limits<std::uint64_t>::max());
      return;
    }
    str(s);
  }
  void optStr(const std::optional<std::string>& s) {
    if (s)
      str(*s);
    else
      u64(std::numeric_limits<std::uint64_t>::max());
  }
};

/// Reads back what a Packer wrote. @throw std::logic_error on a short record.
struct Unpacker {
  std::string_view in;
  std::size_t at = 0;
  std::string_view take(std::size_t n) {
    if (n > in.size() - at) throw std::logic_error("isolated reader: short record from the child process");
    const std::string_view v = in.substr(at, n);
    at += n;
    return v;
  }
  std::uint64_t u64() {
    std::uint64_t v;
    std::memcpy(&v, take(8).data(), 8);
    return v;
  }
  double f64() {
    double v;
    std::memcpy(&v, take(8).data(), 8);
    return v;
  }
  std::string str() { return std::string(take(std::size_t(u64()))); }
  std::optional<std::string> optStr() {
    const std::uint64_t n = u64();
    if (n == std::numeric_limits<std::uint64_t>::max()) return std::nullopt;
    return std::string(take(std::size_t(n)));
  }
};

/// Who runs in the child, for messages ("the DICOM reader", "GDCM"), and what the child does
/// first (e.g. silencing the library's own tracing); stdout and stderr already go to /dev/null.
struct Isolated {
  std::string reader;
  std::string library;
  std::function<void()> childSetup;
};

/// Runs work in a forked child and hands each record it sends, other than kFileRecord and
/// kErrorRecord, to onRecord in the parent. An exception from onRecord is rethrown once the child
/// has finished (the pipe is drained first).
/// @throw InputError "'<shown>': cannot start <reader> (...)", the child's error text, or
///        "'<last file>': <library> stopped while reading it (signal N): the file is malformed ..."
void runIsolated(const std::filesystem::path& shown, const Isolated& who,
                 const std::function<void(const Channel&)>& work,
                 const std::function<void(char, std::string_view)>& onRecord);

}  // namespace nyqvol::isolation
