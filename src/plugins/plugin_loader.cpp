// Finds, opens and hands the host table to the plugins (plugin_api.h, plugin_loader.h).
#include "plugins/plugin_loader.h"

#include <nyqvol/core/io.h>

#include <dlfcn.h>

#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <string>

namespace nyqvol::plugins {

namespace fs = std::filesystem;

namespace {

constexpr const char* kFolderVariable = "NYQVOL_PLUGIN_DIR";

const HostTable& hostTable() {
  static const HostTable host = [] {
    HostTable t{};
    t.abi = kPluginAbi;
#define NYQVOL_PLUGIN_HOST_SET(name, function) t.name = &function;
    NYQVOL_PLUGIN_HOST_FUNCTIONS(NYQVOL_PLUGIN_HOST_SET)
#undef NYQVOL_PLUGIN_HOST_SET
    t.channelSend = &isolation::Channel::send;  // the non-template overload
    return t;
  }();
  return host;
}

/// A symbol of the plugin as a function pointer (POSIX's dlsym() idiom).
template <class Function>
Function symbol(void* handle, const char* name) {
  Function f = nullptr;
  void* address = dlsym(handle, name);
  static_assert(sizeof(f) == sizeof(address), "function and object pointers differ in size");
  std::memcpy(&f, &address, sizeof(f));
  return f;
}

/// dlopen()s file and returns its table, or nullptr with why said.
template <class Table>
const Table* openFile(const std::string& file, const char* entry, std::string& why) {
  void* handle = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!handle) {
    const char* e = dlerror();
    why = e ? e : file + ": cannot be opened";
    return nullptr;
  }
  const auto host = symbol<bool (*)(const HostTable*)>(handle, "nyqvolPluginHost");
  const auto table = symbol<const Table* (*)()>(handle, entry);
  const Table* t = host && table && host(&hostTable()) ? table() : nullptr;
  if (!t || t->abi != kPluginAbi) {
    why = file + (host && table ? " was built for another version of libnyqvol" : " is not a nyqvol plugin");
    dlclose(handle);
    return nullptr;
  }
  return t;  // never closed: its functions are used until the process ends
}

/// The files to try for lib<name>: in each plugin folder, then (without NYQVOL_PLUGIN_DIR) by
/// name alone, which the dynamic loader looks up in its own folders.
std::vector<std::string> candidates(const std::string& file) {
  std::vector<std::string> files;
  for (const fs::path& folder : pluginFolders()) files.push_back((folder / file).string());
  if (!std::getenv(kFolderVariable)) files.push_back(file);
  return files;
}

template <class Table>
const Table& openPlugin(const std::string& name, const char* entry, const std::string& context,
                        const std::string& format) {
  static std::mutex mutex;
  static std::map<std::string, const Table*> opened;
  const std::lock_guard<std::mutex> lock(mutex);
  if (const auto it = opened.find(name); it != opened.end()) return *it->second;
  const Table* table = static_cast<const Table*>(builtinPlugin(name));
  const std::string file = "libnyqvol_" + name + ".so";
  std::string why = std::string(kFolderVariable) + " names no folder";
  const std::vector<std::string> files = table ? std::vector<std::string>() : candidates(file);
  for (std::size_t i = 0; i < files.size() && !table; ++i) {
    std::string thisWhy;
    table = openFile<Table>(files[i], entry, thisWhy);
    if (i == 0) why = thisWhy;  // the first place searched says most
  }
  if (!table) throw InputError(context + ": " + format + " support (" + file + ") is not installed: " + why);
  opened.emplace(name, table);
  return *table;
}

}  // namespace

std::vector<fs::path> pluginFolders() {
  if (const char* folder = std::getenv(kFolderVariable)) {
    if (*folder == '\0') return {};
    return {fs::path(folder)};
  }
  Dl_info info{};
  void* self = nullptr;
  const auto function = &pluginFolders;
  std::memcpy(&self, &function, sizeof(self));
  if (dladdr(self, &info) && info.dli_fname && *info.dli_fname) {
    std::error_code ec;
    const fs::path library = fs::absolute(info.dli_fname, ec);
    if (!ec) return {library.parent_path()};
  }
  return {};
}

const ImageFunctions& oiioPlugin(const std::string& context, const std::string& format) {
  return openPlugin<ImageFunctions>("oiio", "nyqvolOiioPlugin", context, format);
}

const DicomFunctions& dicomPlugin(const std::string& context) {
  return openPlugin<DicomFunctions>("dicom", "nyqvolDicomPlugin", context, "DICOM");
}

const VolumeReaderFunctions& niftiPlugin(const std::string& context) {
  return openPlugin<VolumeReaderFunctions>("nifti", "nyqvolNiftiPlugin", context, "NIfTI");
}

const VolumeReaderFunctions& nrrdPlugin(const std::string& context) {
  return openPlugin<VolumeReaderFunctions>("nrrd", "nyqvolNrrdPlugin", context, "NRRD");
}

}  // namespace nyqvol::plugins
