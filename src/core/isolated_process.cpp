// The fork/pipe isolation layer (isolated_process.h).
#include "core/isolated_process.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <exception>

namespace nyqvol::isolation {

namespace fs = std::filesystem;

namespace {

std::string quoted(const fs::path& p) { return "'" + p.string() + "'"; }

void writeAll(int fd, const char* p, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) ::_exit(3);  // the parent went away; nothing to report to
    p += w;
    n -= std::size_t(w);
  }
}

bool readExact(int fd, char* p, std::size_t n) {
  while (n > 0) {
    const ssize_t r = ::read(fd, p, n);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    p += r;
    n -= std::size_t(r);
  }
  return true;
}

/// The child: default signal handlers, quiet output, the caller's setup, the work; never returns.
[[noreturn]] void runChild(int fd, const fs::path& shown, const Isolated& who,
                           const std::function<void(const Channel&)>& work) {
  // The parent's handlers are not the child's business: the program's interrupt handler removes
  // the parent's temporaries, and a fuzzer's or sanitizer's crash handler would report the
  // library's abort as a crash of its own. The child just dies; the parent reports it.
  for (int sig : {SIGABRT, SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGINT, SIGTERM, SIGHUP, SIGPIPE}) ::signal(sig, SIG_DFL);
  // The library and its codecs print warnings (and assertion messages) on their own; the parent
  // reports what matters in one line.
  const int devNull = ::open("/dev/null", O_WRONLY);
  if (devNull >= 0) {
    ::dup2(devNull, 1);
    ::dup2(devNull, 2);
  }
  const Channel channel(fd);
  try {
    if (who.childSetup) who.childSetup();
    work(channel);
  } catch (const std::exception& e) {
    channel.send(kErrorRecord, e.what());
  } catch (...) {
    channel.send(kErrorRecord, quoted(shown) + ": " + who.library + " failed with an unknown error");
  }
  ::_exit(0);  // no atexit handlers or leak checks of the parent's state
}

}  // namespace

void Channel::send(char type, std::string_view payload) const {
  char head[9];
  head[0] = type;
  const std::uint64_t n = payload.size();
  std::memcpy(head + 1, &n, 8);
  writeAll(mFd, head, 9);
  writeAll(mFd, payload.data(), payload.size());
}

void runIsolated(const fs::path& shown, const Isolated& who, const std::function<void(const Channel&)>& work,
                 const std::function<void(char, std::string_view)>& onRecord) {
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0)
    throw InputError(quoted(shown) + ": cannot start " + who.reader + " (pipe: " + std::strerror(errno) + ")");
  const pid_t pid = ::fork();
  if (pid < 0) {
    const int e = errno;
    ::close(fds[0]);
    ::close(fds[1]);
    throw InputError(quoted(shown) + ": cannot start " + who.reader + " (fork: " + std::strerror(e) + ")");
  }
  if (pid == 0) {
    ::close(fds[0]);
    runChild(fds[1], shown, who, work);
  }
  ::close(fds[1]);
  std::string lastFile;
  std::optional<std::string> error;
  std::exception_ptr failure;
  std::string payload;
  for (;;) {
    char head[9];
    if (!readExact(fds[0], head, 9)) break;
    std::uint64_t n;
    std::memcpy(&n, head + 1, 8);
    payload.resize(std::size_t(n));
    if (!readExact(fds[0], payload.data(), payload.size())) break;
    if (head[0] == kFileRecord) {
      lastFile = payload;
    } else if (head[0] == kErrorRecord) {
      error = payload;
    } else if (!failure) {
      try {
        onRecord(head[0], payload);
      } catch (...) {
        failure = std::current_exception();  // keep draining so the child can finish
      }
    }
  }
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (failure) std::rethrow_exception(failure);
  if (error) throw InputError(*error);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    const std::string how = WIFSIGNALED(status) ? "signal " + std::to_string(WTERMSIG(status))
                                                : "exit status " + std::to_string(WEXITSTATUS(status));
    throw InputError(quoted(lastFile.empty() ? shown : fs::path(lastFile)) + ": " + who.library +
                     " stopped while reading it (" + how +
                     "): the file is malformed (cut short, or a broken data element)");
  }
}

}  // namespace nyqvol::isolation
