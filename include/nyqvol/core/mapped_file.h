/// @file mapped_file.h
/// Read-only memory maps of a byte range of a file: how raw and NRRD volumes too large to copy
/// are read (the kernel's page cache is then the cache, and clean pages are dropped under memory
/// pressure instead of being swapped).
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/core/io.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>

namespace nyqvol {

/// `length` bytes of a regular file from `offset`, mapped read-only and private, followed by at
/// least `slackBytes` of zeros that belong to no file (anonymous memory): readers that load a
/// word at the last byte (the ray packets' gathers, core/memory.h kLargeSlackBytes) stay inside
/// the mapping even where the file ends at a page boundary.
/// @note The file must not shrink while it is mapped: reading a page past a shortened end raises
/// SIGBUS (the CLI's readers check the size when they map; a file replaced by rename is safe,
/// the mapping keeps the old one).
class NYQVOL_API MappedFile {
 public:
  /// @throw InputError naming the file: what InputFile refuses, a range past its end, a failed map.
  MappedFile(const std::filesystem::path& path, std::uint64_t offset, std::uint64_t length,
             std::size_t slackBytes = kDefaultSlackBytes);
  ~MappedFile();
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;

  static constexpr std::size_t kDefaultSlackBytes = 64;

  const std::filesystem::path& path() const { return mPath; }
  /// The range's first byte.
  const unsigned char* data() const { return mData; }
  std::uint64_t size() const { return mLength; }
  /// The file's size and modification time (ns since the epoch) when it was mapped.
  std::uint64_t fileSize() const { return mFileSize; }
  std::int64_t modifiedNs() const { return mModifiedNs; }
  /// Bytes of the file's pages this process has touched and still holds mapped (the mapping's
  /// Rss in /proc/self/smaps; pages other processes read are not counted): what a reader of part
  /// of the file actually read. 0 where /proc is not readable.
  std::uint64_t residentBytes() const;

 private:
  std::filesystem::path mPath;
  void* mBase = nullptr;  ///< the whole reservation (file pages, then slack)
  std::size_t mBaseBytes = 0;
  const unsigned char* mData = nullptr;
  std::uint64_t mLength = 0;
  std::uint64_t mFileSize = 0;
  std::int64_t mModifiedNs = 0;
};

}  // namespace nyqvol
