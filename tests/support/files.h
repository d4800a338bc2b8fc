/// @file files.h
/// Shared file helpers for tests: read and write whole files, fresh scratch folders, bundled data
/// files, folder listings.
#pragma once

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

namespace nyqvol::test {

namespace fs = std::filesystem;

inline std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

inline void writeText(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

/// A fresh, empty folder under the test build's tmp folder (also after a test that took its
/// permissions away).
inline fs::path freshFolder(const std::string& suite, const std::string& name) {
  const fs::path dir = fs::path(NYQVOL_TEST_TMP_DIR) / suite / name;
  std::error_code ignored;
  fs::permissions(dir, fs::perms::owner_all, fs::perm_options::add, ignored);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

/// A bundled data file's path.
inline std::string dataFile(const std::string& name) { return std::string(NYQVOL_TEST_DATA_DIR) + "/" + name; }

/// The names of the files and folders in `dir`, sorted, leaving out the capture files of runCli().
inline std::vector<std::string> folderEntries(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (n != ".stdout.txt" && n != ".stderr.txt") names.push_back(n);
  }
  std::sort(names.begin(), names.end());
  return names;
}

/// folderEntries() as one space-separated string.
inline std::string listFolder(const fs::path& dir) {
  const std::vector<std::string> names = folderEntries(dir);
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : " ") + n;
  return s;
}

}  // namespace nyqvol::test
