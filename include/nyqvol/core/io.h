/// @file io.h
/// File helpers: whole-file reads with clear errors and the temporary-file-then-rename rule.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/core/fwd.h>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <string_view>

namespace nyqvol {

/// The most bytes readFile() reads unless told otherwise: JSON files and NRRD headers (64 MiB).
constexpr std::uint64_t kMaxTextFileBytes = std::uint64_t(64) << 20;

/// A regular file open for reading. What is not one (a FIFO, a character or block device, a
/// socket, also behind a symlink) is refused by name after stat() and before any open for reading;
/// the open uses O_NONBLOCK, so a FIFO swapped in meanwhile cannot block, and fstat() on the open
/// descriptor checks again. Its size is the one fstat() gave then.
/// @throw InputError "'<path>': no such file", "is a folder, not a file",
///        "is a FIFO (named pipe), not a regular file", "cannot open (...)".
/// @note read() is positional (pread), so one InputFile may be read from several threads.
class NYQVOL_API InputFile {
 public:
  explicit InputFile(const std::filesystem::path& path);
  ~InputFile();
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;

  const std::filesystem::path& path() const { return mPath; }
  /// Bytes, from fstat() when opened.
  std::uint64_t size() const { return mSize; }
  /// count bytes from offset. @throw InputError naming the path if the file ends first (it
  /// shrank after opening) or a read fails.
  std::string read(std::uint64_t offset, std::uint64_t count) const;
  /// All size() bytes. @throw InputError as read(), and if the file grew after opening.
  std::string readAll() const;
  /// A name that opens this same file whatever happens to path() meanwhile (/proc/self/fd/N), for
  /// libraries that open files by name; path() where the system has no such names.
  std::filesystem::path pinnedPath() const;
  /// The open descriptor (for mmap, MappedFile); owned by this InputFile.
  int fd() const { return mFd; }

 private:
  std::filesystem::path mPath;
  int mFd = -1;
  std::uint64_t mSize = 0;
};

/// Reads a whole regular file (see InputFile) of at most maxBytes, refusing a larger one by its
/// size before reading. @throw InputError "'<path>': cannot open (...)", "too large (...)",
/// "is a character device, not a regular file" and similar.
NYQVOL_API std::string readFile(const std::filesystem::path& path, std::uint64_t maxBytes = kMaxTextFileBytes);

/// Throws InputError unless path's folder exists and is a folder ("output folder '<dir>' does not exist").
NYQVOL_API void checkOutputFolder(const std::filesystem::path& path);

/// A temporary name beside path that keeps its extension (so format-by-extension writers work):
/// FOLDER/.STEM.tmp-PID-N.EXT, with STEM shortened (at a UTF-8 character boundary) where the
/// name would exceed the file system's 255-byte limit on a name (a legal 249-byte output name
/// must not fail for its temporary's sake).
NYQVOL_API std::filesystem::path temporaryPathFor(const std::filesystem::path& path);

/// "." + stem + suffix + extension, where stem is cut at a UTF-8 character boundary so that the
/// whole name is at most kMaxNameBytes bytes (the temporaries of writeAtomically and of report
/// folders).
inline constexpr std::size_t kMaxNameBytes = 255;
NYQVOL_API std::string hiddenNameWithin(const std::string& stem, const std::string& suffix,
                                        const std::string& extension);

/// Calls write(temporary) then renames the temporary onto path; on any exception the temporary
/// is removed and the exception rethrown, so no partial file is left behind.
NYQVOL_API void writeAtomically(const std::filesystem::path& path,
                                const std::function<void(const std::filesystem::path&)>& write);

/// Called with each temporary file writeAtomically() creates, and again when it is renamed or
/// removed: lets an application delete unfinished temporaries when it is interrupted (the CLI's
/// SIGINT handler). Hooks must be set before any writing starts; null turns them off.
using TemporaryFileHook = void (*)(const std::filesystem::path&);
NYQVOL_API void setTemporaryFileHooks(TemporaryFileHook created, TemporaryFileHook finished);

/// Calls the hooks for a temporary a writer made itself, e.g. the folder writeReport() fills
/// before renaming it into place (a hook receiving a folder removes it with its contents).
NYQVOL_API void temporaryCreated(const std::filesystem::path& path);
NYQVOL_API void temporaryFinished(const std::filesystem::path& path);

/// Writes text to path atomically. @throw InputError naming the path.
NYQVOL_API void writeTextFile(const std::filesystem::path& path, std::string_view text);

}  // namespace nyqvol
