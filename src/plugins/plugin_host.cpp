// Linked into every plugin (never into libnyqvol): the library's internal functions the plugin's
// code calls (readers.h, format_names.h, isolated_process.h), each forwarding to libnyqvol's own
// through the host table that nyqvolPluginHost() receives before anything else is called.
#include "plugins/plugin_api.h"

#include <utility>

namespace {

const nyqvol::plugins::HostTable* gHost = nullptr;

}  // namespace

bool nyqvolPluginHost(const nyqvol::plugins::HostTable* host) {
  if (!host || host->abi != nyqvol::plugins::kPluginAbi) return false;
  gHost = host;
  return true;
}

namespace nyqvol {

namespace fs = std::filesystem;

namespace readers {

std::string quoted(const fs::path& p) { return gHost->quoted(p); }
std::string lower(std::string s) { return gHost->lower(std::move(s)); }
std::string dimsText(glm::ivec3 d) { return gHost->dimsText(d); }
std::string numberText(double v) { return gHost->numberText(v); }
std::uint64_t checkedByteCount(const fs::path& path, glm::ivec3 d, ScalarType type) {
  return gHost->checkedByteCount(path, d, type);
}
bool hostIsLittleEndian() { return gHost->hostIsLittleEndian(); }
std::vector<float> decodeVoxels(const fs::path& path, const char* bytes, glm::ivec3 dims, ScalarType type,
                                bool bigEndian) {
  return gHost->decodeVoxels(path, bytes, dims, type, bigEndian);
}
void requireFinite(const std::vector<float>& values, glm::ivec3 dims, const fs::path& path) {
  gHost->requireFinite(values, dims, path);
}
Volume denseFromFile(const fs::path& path, glm::ivec3 dims, std::vector<float> values, glm::dvec3 spacing,
                     glm::dvec3 origin) {
  return gHost->denseFromFile(path, dims, std::move(values), spacing, origin);
}
void mirrorAxis(std::vector<float>& values, glm::ivec3 dims, int axis) { gHost->mirrorAxis(values, dims, axis); }
std::string sizeProblem(const fs::path& path, std::uint64_t actual, std::uint64_t expected, glm::ivec3 dims,
                        ScalarType type, const char* what) {
  return gHost->sizeProblem(path, actual, expected, dims, type, what);
}
Volume withLoadNote(const Volume& volume, std::string note) { return gHost->withLoadNote(volume, std::move(note)); }
Volume withDataFile(const Volume& volume, fs::path dataFile) {
  return gHost->withDataFile(volume, std::move(dataFile));
}
Volume withOtherInputFiles(const Volume& volume, std::vector<fs::path> files) {
  return gHost->withOtherInputFiles(volume, std::move(files));
}
AxisPlacement axisPlacement(const fs::path& path, const glm::dmat4& m, glm::ivec3 dims, const std::string& what) {
  return gHost->axisPlacement(path, m, dims, what);
}
Volume placedVolume(const fs::path& path, glm::ivec3 dims, std::vector<float> values, const glm::dmat4& m,
                    const std::string& what, const std::optional<glm::dvec3>& originOverride, double alignedTolerance,
                    const std::string& name) {
  return gHost->placedVolume(path, dims, std::move(values), m, what, originOverride, alignedTolerance, name);
}
std::uint64_t inflateStream(const fs::path& shown, const InputFile& file, std::uint64_t begin, std::uint64_t end,
                            StreamFormat format, std::uint64_t skip, char* out, std::size_t outSize) {
  return gHost->inflateStream(shown, file, begin, end, format, skip, out, outSize);
}
std::string voxelText(std::size_t n, glm::ivec3 dims) { return gHost->voxelText(n, dims); }
bool shouldMap(const fs::path& path, const LoadOptions& options, glm::ivec3 dims, ScalarType type, bool mappable) {
  return gHost->shouldMap(path, options, dims, type, mappable);
}
Volume mappedVolume(const fs::path& path, const fs::path& dataPath, std::uint64_t offset, glm::ivec3 dims,
                    ScalarType type, glm::dvec3 spacing, glm::dvec3 origin, const LoadOptions& options) {
  return gHost->mappedVolume(path, dataPath, offset, dims, type, spacing, origin, options);
}
fs::path resolveDataFile(const fs::path& header, const std::string& name, bool allowOutside, const std::string& field) {
  return gHost->resolveDataFile(header, name, allowOutside, field);
}
bool isTiffStackName(const fs::path& path) { return gHost->isTiffStackName(path); }
bool hasDicmPreamble(const fs::path& path) { return gHost->hasDicmPreamble(path); }
bool looksLikeDicomWithoutPreamble(const fs::path& path) { return gHost->looksLikeDicomWithoutPreamble(path); }
bool hasDicomExtension(const fs::path& path) { return gHost->hasDicomExtension(path); }
bool isDicomdirName(const fs::path& path) { return gHost->isDicomdirName(path); }

}  // namespace readers

namespace isolation {

void Channel::send(char type, std::string_view payload) const { (this->*gHost->channelSend)(type, payload); }

void runIsolated(const fs::path& shown, const Isolated& who, const std::function<void(const Channel&)>& work,
                 const std::function<void(char, std::string_view)>& onRecord) {
  gHost->runIsolated(shown, who, work, onRecord);
}

}  // namespace isolation

}  // namespace nyqvol
