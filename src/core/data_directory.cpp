#include <nyqvol/core/data_directory.h>

#include <algorithm>
#include <cstdlib>
#include <string>
#include <system_error>

#include <dlfcn.h>

namespace nyqvol {

namespace fs = std::filesystem;

namespace {

/// The folder holding the program or library that this code was linked into.
fs::path moduleFolder() {
  Dl_info info{};
  if (::dladdr(reinterpret_cast<const void*>(&dataDirectory), &info) == 0 || !info.dli_fname) return {};
  std::error_code ec;
  const fs::path module = fs::canonical(info.dli_fname, ec);
  return ec ? fs::path() : module.parent_path();
}

}  // namespace

fs::path dataDirectory() {
  std::error_code ec;
  if (const char* env = std::getenv("NYQVOL_DATA_DIR"); env && *env && fs::is_directory(env, ec)) return fs::path(env);
  // Relative to this library (or, linked statically, the program): the installed layout
  // (lib/../share/nyqvol, bin/../share/nyqvol), then the build tree's (src/../../data, ...), so an
  // install prefix works wherever it is moved and no absolute path is built in.
  const fs::path here = moduleFolder();
  std::string candidates = NYQVOL_DATA_CANDIDATES;
  fs::path first;
  for (std::size_t start = 0; !here.empty() && start <= candidates.size();) {
    const std::size_t end = std::min(candidates.find(':', start), candidates.size());
    const fs::path dir = (here / candidates.substr(start, end - start)).lexically_normal();
    if (first.empty()) first = dir;
    if (fs::is_directory(dir / "tf", ec)) return dir;
    start = end + 1;
  }
  return first.empty() ? fs::path("data") : first;  // missing: messages name where it was looked for
}

}  // namespace nyqvol
