#include <nyqvol/io.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <system_error>

#include <unistd.h>

namespace nyqvol {

namespace fs = std::filesystem;

std::string readFile(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError("'" + path.string() + "': no such file");
  if (fs::is_directory(path, ec)) throw InputError("'" + path.string() + "': is a folder, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("'" + path.string() + "': cannot open (" + std::strerror(errno) + ")");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw InputError("'" + path.string() + "': read failed");
  return std::move(text).str();
}

void checkOutputFolder(const fs::path& path) {
  if (path.empty()) throw InputError("output path is empty");
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::exists(dir, ec))
    throw InputError("'" + path.string() + "': output folder '" + dir.string() + "' does not exist");
  if (!fs::is_directory(dir, ec))
    throw InputError("'" + path.string() + "': '" + dir.string() + "' is not a folder");
  if (::access(dir.c_str(), W_OK) != 0)
    throw InputError("'" + path.string() + "': output folder '" + dir.string() + "' is not writable");
  if (fs::is_directory(path, ec)) throw InputError("'" + path.string() + "': is a folder");
}

fs::path temporaryPathFor(const fs::path& path) {
  static std::atomic<unsigned> counter{0};
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::string name = "." + path.stem().string() + ".tmp-" + std::to_string(::getpid()) + "-" +
                     std::to_string(counter++) + path.extension().string();
  return dir / name;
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
    if (!out) throw InputError("'" + path.string() + "': write failed (disk full?)");
  });
}

}  // namespace nyqvol
