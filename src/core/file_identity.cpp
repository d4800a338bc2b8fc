#include <nyqvol/core/file_identity.h>
#include <nyqvol/core/fwd.h>

#include <optional>
#include <utility>

#include <sys/stat.h>

namespace nyqvol {

namespace fs = std::filesystem;

namespace {

/// Device and inode of the file a path resolves to, plus a name when the path does not exist yet
/// (then the device and inode are its folder's).
struct Identity {
  dev_t device = 0;
  ino_t inode = 0;
  std::string name;
  bool operator==(const Identity& o) const { return device == o.device && inode == o.inode && name == o.name; }
};

std::optional<Identity> existingIdentity(const fs::path& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return std::nullopt;
  return Identity{st.st_dev, st.st_ino, {}};
}

std::optional<Identity> outputIdentity(const fs::path& path) {
  if (auto id = existingIdentity(path)) return id;
  // A dangling symbolic link: the write replaces the link itself, so it is its own identity.
  const fs::path folder = path.has_parent_path() ? path.parent_path() : fs::path(".");
  auto id = existingIdentity(folder);
  if (!id) return std::nullopt;  // the writer reports the missing folder
  id->name = path.filename().string();
  return id;
}

std::string describe(const RolePath& p) { return "'" + p.path.string() + "' (" + p.role + ")"; }

}  // namespace

void checkOutputsAreNotInputs(const std::vector<RolePath>& outputs, const std::vector<RolePath>& inputs) {
  std::vector<std::pair<Identity, const RolePath*>> seen;
  for (const RolePath& in : inputs) {
    if (in.path.empty()) continue;
    if (auto id = existingIdentity(in.path)) seen.emplace_back(*id, &in);
  }
  const std::size_t inputCount = seen.size();
  for (const RolePath& out : outputs) {
    if (out.path.empty()) continue;
    const std::optional<Identity> id = outputIdentity(out.path);
    if (!id) continue;
    for (std::size_t i = 0; i < seen.size(); ++i)
      if (seen[i].first == *id)
        throw InputError(describe(out) + " is the same file as " + describe(*seen[i].second) +
                         (i < inputCount ? ": refusing to replace an input" : ": two outputs cannot share a file"));
    seen.emplace_back(*id, &out);
  }
}

void checkFolderHoldsNoInputs(const RolePath& folder, const std::vector<RolePath>& inputs) {
  if (folder.path.empty()) return;
  const std::optional<Identity> dir = existingIdentity(folder.path);
  if (!dir) return;
  for (const RolePath& in : inputs) {
    if (in.path.empty() || !existingIdentity(in.path)) continue;
    std::error_code ec;
    fs::path p = fs::weakly_canonical(fs::absolute(in.path, ec), ec);
    if (ec) continue;
    for (;;) {
      if (auto id = existingIdentity(p); id && *id == *dir)
        throw InputError(describe(folder) + " holds " + describe(in) + ": refusing to replace an input");
      if (!p.has_relative_path()) break;
      p = p.parent_path();
    }
  }
}

std::vector<RolePath> inputRoles(const std::string& role, const std::vector<fs::path>& files) {
  std::vector<RolePath> roles;
  for (std::size_t i = 0; i < files.size(); ++i) roles.push_back({i == 0 ? role : role + "'s file", files[i]});
  return roles;
}

}  // namespace nyqvol
