#include <nyqvol/core/data_directory.h>
#include <nyqvol/core/fwd.h>
#include <nyqvol/theory/presets.h>

#include <algorithm>
#include <system_error>

namespace nyqvol {

namespace fs = std::filesystem;

namespace {

fs::path presetFolder() { return dataDirectory() / "tf"; }

}  // namespace

std::vector<std::string> transferFunctionPresets() {
  std::vector<std::string> names;
  std::error_code ec;
  const fs::path folder = presetFolder();
  if (!fs::is_directory(folder, ec)) return names;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    const fs::path& p = it->path();
    if (p.extension() == ".json" && it->is_regular_file(ec)) names.push_back(p.stem().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

fs::path resolveTransferFunction(const std::string& fileOrPreset) {
  std::error_code ec;
  if (!fileOrPreset.empty() && fs::is_regular_file(fileOrPreset, ec)) return fs::path(fileOrPreset);
  // A preset is a bare name; anything with a folder in it was meant as a file.
  if (!fileOrPreset.empty() && fileOrPreset.find('/') == std::string::npos) {
    const fs::path folder = presetFolder();
    fs::path candidate = folder / (fileOrPreset + ".json");
    if (fs::is_regular_file(candidate, ec)) return candidate;
    candidate = folder / fileOrPreset;  // "bone.json" also names the preset "bone"
    if (fs::path(fileOrPreset).extension() == ".json" && fs::is_regular_file(candidate, ec)) return candidate;
  }
  std::string list;
  for (const std::string& name : transferFunctionPresets()) list += (list.empty() ? "" : ", ") + name;
  if (list.empty()) list = "none in '" + presetFolder().string() + "'";
  throw InputError("transfer function '" + fileOrPreset + "': no such file or preset (presets: " + list + ")");
}

std::string presetForVolumeName(const std::string& volumeName) {
  std::string best;
  for (const std::string& name : transferFunctionPresets()) {
    if (name.size() <= best.size() || volumeName.compare(0, name.size(), name) != 0) continue;
    if (volumeName.size() == name.size() || volumeName[name.size()] == '_') best = name;
  }
  return best;
}

}  // namespace nyqvol
