#include <nyqvol/core/io.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <system_error>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace nyqvol {

namespace fs = std::filesystem;

namespace {

std::string quotedPath(const fs::path& p) { return "'" + p.string() + "'"; }

/// What a file that is not a regular file is, for "'<path>': is a FIFO (named pipe), not a regular file".
std::string kindOf(mode_t mode) {
  if (S_ISFIFO(mode)) return "a FIFO (named pipe)";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

InputError notRegular(const fs::path& path, mode_t mode) {
  std::string where;
  std::error_code ec;
  if (fs::is_symlink(path, ec)) {
    const fs::path target = fs::canonical(path, ec);
    if (!ec) where = " (it links to " + quotedPath(target) + ")";
  }
  const std::string kind = kindOf(mode);
  return InputError(quotedPath(path) + ": is " + (kind == "not a regular file" ? "" : kind + ", ") +
                    "not a regular file" + where);
}

}  // namespace

InputFile::InputFile(const fs::path& path) : mPath(path) {
  struct stat named {};
  if (::stat(path.c_str(), &named) != 0) {
    const int err = errno;
    if (err == ENOENT || err == ENOTDIR) throw InputError(quotedPath(path) + ": no such file");
    throw InputError(quotedPath(path) + ": cannot open (" + std::strerror(err) + ")");
  }
  if (S_ISDIR(named.st_mode)) throw InputError(quotedPath(path) + ": is a folder, not a file");
  if (!S_ISREG(named.st_mode)) throw notRegular(path, named.st_mode);
  // O_NONBLOCK: should a FIFO take the file's place after stat(), opening it does not wait for a writer.
  mFd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (mFd < 0) throw InputError(quotedPath(path) + ": cannot open (" + std::strerror(errno) + ")");
  struct stat opened {};
  if (::fstat(mFd, &opened) != 0) {
    const int err = errno;
    ::close(mFd);
    throw InputError(quotedPath(path) + ": cannot read its size (" + std::strerror(err) + ")");
  }
  if (!S_ISREG(opened.st_mode)) {
    ::close(mFd);
    throw notRegular(path, opened.st_mode);
  }
  mSize = std::uint64_t(opened.st_size);
}

InputFile::~InputFile() {
  if (mFd >= 0) ::close(mFd);
}

std::string InputFile::read(std::uint64_t offset, std::uint64_t count) const {
  if (offset > mSize || count > mSize - offset)
    throw InputError(quotedPath(mPath) + ": ends at byte " + std::to_string(mSize) + ", before the " +
                     std::to_string(count) + " bytes wanted from byte " + std::to_string(offset));
  std::string bytes(std::size_t(count), '\0');
  std::uint64_t done = 0;
  while (done < count) {
    const std::size_t chunk = std::size_t(std::min<std::uint64_t>(count - done, std::uint64_t(1) << 30));
    const ssize_t got = ::pread(mFd, bytes.data() + done, chunk, off_t(offset + done));
    if (got < 0) {
      if (errno == EINTR) continue;
      throw InputError(quotedPath(mPath) + ": read failed (" + std::strerror(errno) + ")");
    }
    if (got == 0)
      throw InputError(quotedPath(mPath) + ": truncated while being read (it ended at byte " +
                       std::to_string(offset + done) + " of " + std::to_string(mSize) + ")");
    done += std::uint64_t(got);
  }
  return bytes;
}

std::string InputFile::readAll() const {
  std::string bytes = read(0, mSize);
  // A file that grew after opening (a download, a log being written) would be read short of its
  // end: refuse it rather than parse part of it.
  char extra;
  ssize_t got;
  do {
    got = ::pread(mFd, &extra, 1, off_t(mSize));
  } while (got < 0 && errno == EINTR);
  if (got > 0)
    throw InputError(quotedPath(mPath) + ": grew while being read (it had " + std::to_string(mSize) +
                     " bytes when opened)");
  return bytes;
}

fs::path InputFile::pinnedPath() const {
  const fs::path pinned = fs::path("/proc/self/fd") / std::to_string(mFd);
  std::error_code ec;
  return fs::exists(pinned, ec) ? pinned : mPath;
}

std::string readFile(const fs::path& path, std::uint64_t maxBytes) {
  const InputFile file(path);
  if (file.size() > maxBytes)
    throw InputError(quotedPath(path) + ": too large (" + std::to_string(file.size()) + " bytes; the limit is " +
                     std::to_string(maxBytes) + " bytes)");
  return file.readAll();
}

void checkOutputFolder(const fs::path& path) {
  if (path.empty()) throw InputError("output path is empty");
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::exists(dir, ec))
    throw InputError("'" + path.string() + "': output folder '" + dir.string() + "' does not exist");
  if (!fs::is_directory(dir, ec)) throw InputError("'" + path.string() + "': '" + dir.string() + "' is not a folder");
  if (::access(dir.c_str(), W_OK) != 0)
    throw InputError("'" + path.string() + "': output folder '" + dir.string() + "' is not writable");
  if (fs::is_directory(path, ec)) throw InputError("'" + path.string() + "': is a folder");
}

std::string hiddenNameWithin(const std::string& stem, const std::string& suffix, const std::string& extension) {
  const std::size_t fixed = 1 + suffix.size() + extension.size();
  std::string kept = stem;
  if (fixed + kept.size() > kMaxNameBytes) {
    kept.resize(fixed < kMaxNameBytes ? kMaxNameBytes - fixed : 0);
    // Never split a UTF-8 character: drop continuation bytes (10xxxxxx) and the lead byte they follow.
    while (!kept.empty() && (static_cast<unsigned char>(kept.back()) & 0xC0) == 0x80) kept.pop_back();
    if (!kept.empty() && (static_cast<unsigned char>(kept.back()) & 0x80)) kept.pop_back();
  }
  return "." + kept + suffix + extension;
}

fs::path temporaryPathFor(const fs::path& path) {
  static std::atomic<unsigned> counter{0};
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::string ext = path.extension().string();
  if (ext.size() > 16) ext.clear();  // a "name.with-a-long-dot-part": not a format's extension
  const std::string suffix = ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
  return dir / hiddenNameWithin(ext.empty() ? path.filename().string() : path.stem().string(), suffix, ext);
}

namespace {
TemporaryFileHook gCreated = nullptr;
TemporaryFileHook gFinished = nullptr;
}  // namespace

void setTemporaryFileHooks(TemporaryFileHook created, TemporaryFileHook finished) {
  gCreated = created;
  gFinished = finished;
}

void temporaryCreated(const fs::path& path) {
  if (gCreated) gCreated(path);
}

void temporaryFinished(const fs::path& path) {
  if (gFinished) gFinished(path);
}

void writeAtomically(const fs::path& path, const std::function<void(const fs::path&)>& write) {
  checkOutputFolder(path);
  const fs::path tmp = temporaryPathFor(path);
  if (gCreated) gCreated(tmp);
  struct Finished {
    const fs::path& p;
    ~Finished() {
      if (gFinished) gFinished(p);
    }
  } finished{tmp};
  try {
    write(tmp);
    std::error_code ec;
    fs::rename(tmp, path, ec);
    if (ec) throw InputError("'" + path.string() + "': cannot rename temporary file (" + ec.message() + ")");
  } catch (...) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw;
  }
}

void writeTextFile(const fs::path& path, std::string_view text) {
  writeAtomically(path, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw InputError("'" + path.string() + "': cannot create (" + std::strerror(errno) + ")");
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    out.flush();
    if (!out) throw InputError("'" + path.string() + "': write failed (disk full or a file-size limit?)");
  });
}

}  // namespace nyqvol
