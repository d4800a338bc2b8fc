#include <nyqvol/core/mapped_file.h>

#include <nyqvol/core/fwd.h>

#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>

namespace nyqvol {

namespace {

std::string quoted(const std::filesystem::path& p) { return "'" + p.string() + "'"; }

}  // namespace

MappedFile::MappedFile(const std::filesystem::path& path, std::uint64_t offset, std::uint64_t length,
                       std::size_t slackBytes)
    : mPath(path), mLength(length) {
  const InputFile file(path);  // refuses what is missing, a folder or not a regular file
  mFileSize = file.size();
  if (offset > mFileSize || length > mFileSize - offset)
    throw InputError(quoted(path) + ": truncated: " + std::to_string(mFileSize) + " bytes, the data needs " +
                     std::to_string(offset) + " + " + std::to_string(length));
  struct stat st {};
  if (::fstat(file.fd(), &st) != 0) throw InputError(quoted(path) + ": cannot stat (" + std::strerror(errno) + ")");
  mModifiedNs = std::int64_t(st.st_mtim.tv_sec) * 1000000000 + std::int64_t(st.st_mtim.tv_nsec);

  const std::uint64_t page = std::uint64_t(::sysconf(_SC_PAGESIZE));
  const std::uint64_t start = offset / page * page, lead = offset - start;
  const std::uint64_t fileBytes = lead + length;
  const std::uint64_t total = (fileBytes + slackBytes + page - 1) / page * page;
  if (total > std::uint64_t(SIZE_MAX)) throw InputError(quoted(path) + ": too large to map on this system");
  // One anonymous reservation (zeros) for the file's pages and the slack, then the file mapped
  // over its front: the slack is then ours whatever the file's length.
  void* base = ::mmap(nullptr, std::size_t(total), PROT_READ, MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
  if (base == MAP_FAILED)
    throw InputError(quoted(path) + ": cannot map " + std::to_string(total) + " bytes (" + std::strerror(errno) + ")");
  if (fileBytes > 0) {
    void* at = ::mmap(base, std::size_t(fileBytes), PROT_READ, MAP_PRIVATE | MAP_FIXED | MAP_NORESERVE, file.fd(),
                      off_t(start));
    if (at == MAP_FAILED) {
      const int e = errno;
      ::munmap(base, std::size_t(total));
      throw InputError(quoted(path) + ": cannot map (" + std::strerror(e) + ")");
    }
  }
  mBase = base;
  mBaseBytes = std::size_t(total);
  mData = static_cast<const unsigned char*>(base) + lead;
}

MappedFile::~MappedFile() {
  if (mBase) ::munmap(mBase, mBaseBytes);
}

std::uint64_t MappedFile::residentBytes() const {
  std::ifstream smaps("/proc/self/smaps");
  char start[32];
  std::snprintf(start, sizeof start, "%lx-", static_cast<unsigned long>(reinterpret_cast<std::uintptr_t>(mBase)));
  std::string line;
  bool ours = false;
  while (std::getline(smaps, line)) {
    if (line.rfind(start, 0) == 0) {
      ours = true;
      continue;
    }
    if (ours && line.rfind("Rss:", 0) == 0) return std::uint64_t(std::strtoull(line.c_str() + 4, nullptr, 10)) * 1024;
  }
  return 0;
}

}  // namespace nyqvol
