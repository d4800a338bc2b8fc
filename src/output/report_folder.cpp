#include <nyqvol/core/fwd.h>
#include <nyqvol/core/io.h>
#include <nyqvol/output/report_folder.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <set>
#include <system_error>
#include <vector>

#include <unistd.h>

namespace nyqvol {

namespace fs = std::filesystem;

namespace {

constexpr int kMarkerVersion = 1;

std::string quoted(const fs::path& p) { return "'" + p.string() + "'"; }

fs::path normalizedFolder(const fs::path& dir);

/// "report folder 'SPELLING'", with the absolute path when the spelling is not it ('.', 'out/').
std::string named(const fs::path& shown) {
  std::string s = "report folder " + quoted(shown);
  try {
    const fs::path full = normalizedFolder(shown);
    if (full != shown) s += " (" + full.string() + ")";
  } catch (const std::exception&) {
  }
  return s;
}

/// The folder a user's spelling names, absolute and without a trailing separator
/// ("out/" and "out/." are "out"; "." is the working folder).
fs::path normalizedFolder(const fs::path& dir) {
  if (dir.empty()) throw InputError("report folder: the path is empty");
  fs::path p = fs::absolute(dir).lexically_normal();
  while (p.has_relative_path() && p.filename().empty()) p = p.parent_path();
  if (!p.has_relative_path())
    throw InputError("report folder " + quoted(dir) + ": the file system's root cannot be one");
  return p;
}

/// Every entry under `root`, relative, folders with a trailing '/', links and special files with
/// a trailing '@' (never written by a report, so never listed in a marker). The marker itself is left out.
std::vector<std::string> entriesUnder(const fs::path& root) {
  std::vector<std::string> entries;
  for (auto it = fs::recursive_directory_iterator(root); it != fs::recursive_directory_iterator(); ++it) {
    std::string rel = it->path().lexically_relative(root).generic_string();
    if (rel == kReportMarkerName) continue;
    const fs::file_status s = it->symlink_status();
    if (fs::is_symlink(s))
      rel += '@';
    else if (fs::is_directory(s))
      rel += '/';
    else if (!fs::is_regular_file(s))
      rel += '@';
    entries.push_back(std::move(rel));
  }
  std::sort(entries.begin(), entries.end());
  return entries;
}

/// The entries an earlier report's marker lists. @throw InputError when there is no valid marker.
std::vector<std::string> markerEntries(const fs::path& shown, const fs::path& dir) {
  const fs::path marker = dir / kReportMarkerName;
  std::error_code ec;
  if (!fs::is_regular_file(fs::symlink_status(marker, ec)))
    throw InputError(named(shown) + ": exists and holds no nyqvol report (no " + std::string(kReportMarkerName) +
                     " marker), so nothing in it is replaced");
  try {
    const nlohmann::json j = nlohmann::json::parse(readFile(marker));
    if (j.at("nyqvol_report").get<int>() != kMarkerVersion) throw std::runtime_error("unknown version");
    return j.at("entries").get<std::vector<std::string>>();
  } catch (const std::exception& e) {
    throw InputError(named(shown) + ": its " + std::string(kReportMarkerName) + " marker is not one nyqvol wrote (" +
                     e.what() + "), so nothing in it is replaced");
  }
}

/// Removes what an earlier report listed, files first, then its folders deepest first; anything
/// else that appeared meanwhile stays (and so does the folder holding it).
void removeListed(const fs::path& dir, std::vector<std::string> listed) {
  std::error_code ec;
  // A folder's entries have longer names than the folder: longest first empties folders before them.
  std::sort(listed.begin(), listed.end(),
            [](const std::string& a, const std::string& b) { return a.size() > b.size(); });
  for (const std::string& e : listed) {
    if (e.empty() || e.back() == '@' || e.find("..") != std::string::npos) continue;
    const fs::path p = dir / (e.back() == '/' ? e.substr(0, e.size() - 1) : e);
    const fs::file_status s = fs::symlink_status(p, ec);
    if (e.back() == '/' ? fs::is_directory(s) : fs::is_regular_file(s)) fs::remove(p, ec);  // a folder only when empty
  }
  fs::remove(dir / kReportMarkerName, ec);
  fs::remove(dir, ec);
}

/// A hidden name beside `target` that does not exist yet: .NAME.<what>-PID-N
fs::path freshSibling(const fs::path& target, const std::string& what) {
  static std::atomic<unsigned> counter{0};
  for (;;) {
    const fs::path p =
        target.parent_path() /
        hiddenNameWithin(target.filename().string(),
                         "." + what + "-" + std::to_string(::getpid()) + "-" + std::to_string(counter++), "");
    std::error_code ec;
    if (!fs::exists(fs::symlink_status(p, ec))) return p;
  }
}

ReportMoveHook gMoveHook = nullptr;

}  // namespace

void setReportMoveHook(ReportMoveHook hook) { gMoveHook = hook; }

void checkReportFolder(const fs::path& dirIn, bool overwrite) {
  const fs::path dir = normalizedFolder(dirIn);
  std::error_code ec;
  if (!fs::is_directory(dir.parent_path(), ec))
    throw InputError(named(dirIn) + ": its parent " + quoted(dir.parent_path()) + " does not exist");
  const fs::file_status s = fs::symlink_status(dir, ec);
  if (!fs::exists(s)) return;
  if (fs::is_symlink(s)) throw InputError(named(dirIn) + ": is a symbolic link (name the folder itself)");
  if (!fs::is_directory(s)) throw InputError(named(dirIn) + ": exists and is not a folder");
  if (fs::is_empty(dir, ec)) return;
  if (!overwrite)
    throw InputError(
        named(dirIn) +
        ": exists and is not empty (only an earlier nyqvol report is replaced, and only with --overwrite)");
  const std::vector<std::string> listed = markerEntries(dirIn, dir);
  const std::set<std::string> known(listed.begin(), listed.end());
  for (const std::string& e : entriesUnder(dir))
    if (!known.count(e))
      throw InputError(named(dirIn) + ": holds '" + (e.back() == '@' ? e.substr(0, e.size() - 1) : e) +
                       "', which no nyqvol report wrote, so nothing in it is replaced");
}

ReportFolder::ReportFolder(const fs::path& dir, bool overwrite)
    : mShown(dir), mTarget(normalizedFolder(dir)), mOverwrite(overwrite) {
  checkReportFolder(dir, overwrite);
  mStaging = freshSibling(mTarget, "tmp");
  // Registered before it exists, so an interrupted program removes the half-written folder.
  temporaryCreated(mStaging);
  std::error_code ec;
  if (!fs::create_directory(mStaging, ec) || ec) {
    temporaryFinished(mStaging);
    throw InputError(named(mShown) + ": cannot create " + quoted(mStaging) + " (" + ec.message() + ")");
  }
}

ReportFolder::~ReportFolder() {
  if (mCommitted) return;
  std::error_code ec;
  fs::remove_all(mStaging, ec);  // our own folder, made by the constructor
  temporaryFinished(mStaging);
}

void ReportFolder::commit() {
  nlohmann::ordered_json marker;
  marker["nyqvol_report"] = kMarkerVersion;
  marker["entries"] = entriesUnder(mStaging);
  writeTextFile(mStaging / kReportMarkerName, marker.dump(1) + "\n");

  checkReportFolder(mShown, mOverwrite);  // the folder may have changed while the report was made
  std::error_code ec;
  // Without --overwrite nothing but an empty folder is ever replaced, even when another command
  // created the report between the check above and here: rename(2) moves a folder onto nothing or
  // onto an empty folder only, and fails (ENOTEMPTY, EEXIST) on anything else.
  if (gMoveHook) gMoveHook(mTarget);
  const bool replacing = mOverwrite && fs::is_directory(mTarget, ec) && !fs::is_empty(mTarget, ec);
  if (!replacing) {
    fs::rename(mStaging, mTarget, ec);  // onto nothing, or onto an empty folder
    if (ec == std::errc::directory_not_empty || ec == std::errc::file_exists || ec == std::errc::not_a_directory)
      throw InputError(named(mShown) +
                       ": was created by another command while this report was made; "
                       "refusing to replace it (only --overwrite replaces an earlier nyqvol report)");
    if (ec) throw InputError(named(mShown) + ": cannot move the report into place (" + ec.message() + ")");
  } else {
    const std::vector<std::string> listed = markerEntries(mShown, mTarget);
    const fs::path aside = freshSibling(mTarget, "old");
    fs::rename(mTarget, aside, ec);
    if (ec) throw InputError(named(mShown) + ": cannot move the earlier report aside (" + ec.message() + ")");
    fs::rename(mStaging, mTarget, ec);
    if (ec) {
      std::error_code ignored;
      fs::rename(aside, mTarget, ignored);
      throw InputError(named(mShown) + ": cannot move the report into place (" + ec.message() + ")");
    }
    removeListed(aside, listed);
  }
  mCommitted = true;
  temporaryFinished(mStaging);
}

}  // namespace nyqvol
