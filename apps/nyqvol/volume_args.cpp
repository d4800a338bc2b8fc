#include "volume_args.h"

#include "cli_common.h"
#include "signals.h"
#include "sort_last_command.h"

#include <cctype>
#include <cmath>
#include <exception>
#include <filesystem>
#include <utility>

namespace nyqvol::app {

namespace fs = std::filesystem;

double memoryBudgetFromArg(const std::string& text) {
  std::size_t used = 0;
  double value = 0.0;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  std::string unit = text.substr(used);
  for (char& c : unit) c = char(std::toupper(static_cast<unsigned char>(c)));
  double scale = 0.0;
  if (unit.empty() || unit == "B") scale = 1.0;
  for (const auto& [name, s] :
       {std::pair<const char*, double>{"K", 0x1p10}, {"M", 0x1p20}, {"G", 0x1p30}, {"T", 0x1p40}})
    if (unit == name || unit == std::string(name) + "B" || unit == std::string(name) + "IB") scale = s;
  if (used == 0 || scale == 0.0 || !std::isfinite(value) || !(value > 0.0))
    throw UsageError("--memory-budget '" + text + "': expected a size such as 512M, 1.5G or 8GiB");
  return value * scale;
}

void addVolumeOptions(CLI::App* cmd, VolumeArgs& args) {
  cmd->add_option("VOLUME", args.path,
                  "Volume file: .vdb, .nrrd/.nhdr, .nii/.nii.gz (or .hdr/.img pairs), .mhd/.mha, .tif/.tiff (or a "
                  "folder of numbered .tif files), "
                  "NAME_XxYxZ_TYPE.raw, or DICOM (a series folder, a DICOMDIR, a .dcm file)")
      ->required();
  cmd->add_option(
      "--series", args.series,
      "DICOM: SeriesInstanceUID of the series to load when the folder holds several (nyqvol info lists them)");
  cmd->add_option("--grid", args.grid, ".vdb: name of the grid to load (default: the first float grid)");
  cmd->add_option("--dims", args.dims,
                  "raw: dimensions XxYxZ when the file name lacks them (must agree with a name's)");
  cmd->add_option("--type", args.type,
                  "raw: voxel type (uint8 int8 uint16 int16 uint32 int32 float32 float64; must agree with a name's)");
  cmd->add_option("--spacing", args.spacing, "raw: voxel spacing x,y,z in world units (default 1,1,1)");
  cmd->add_option("--frame", args.frame, "NIfTI: frame of a 4D file to load (0 = the first)");
  cmd->add_option("--channel", args.channel,
                  "TIFF: channel of an ImageJ hyperstack to load (0 = the first); a hyperstack is refused without it");
  cmd->add_flag("--skip-bad-dicom", args.skipBadDicom,
                "DICOM: leave out files that look like DICOM but cannot be read (named in info's load note) "
                "instead of refusing the series");
  cmd->add_flag("--allow-outside-data", args.allowOutsideData,
                ".nhdr: read a 'data file' outside the header's folder (absolute, ../ or a symlink out)");
  cmd->add_option("--map", args.map,
                  "raw, NRRD: read the voxels through a memory map instead of copying them: auto (when the "
                  "in-memory copy would exceed --memory-budget), always (where the file allows), never")
      ->check(CLI::IsMember({"auto", "always", "never"}))
      ->capture_default_str();
  cmd->add_option("--memory-budget", args.memoryBudget,
                  "Memory the volume's in-memory forms may take, e.g. 512M or 8G (default: half the memory available)");
}

namespace {

/// --dims, --type and --spacing: a raw file's layout when its name does not say it all.
void rawLayoutFromArgs(const VolumeArgs& args, LoadOptions& options) {
  if (!args.dims.empty()) {
    const auto d = parseNumberList("--dims", args.dims, 'x', 3);
    constexpr double kMaxDim = 2147483647.0;  // dims are ints
    for (double v : d)
      if (!(v >= 1.0 && v <= kMaxDim) || v != std::floor(v))
        throw UsageError("--dims '" + args.dims + "': dims must be whole numbers from 1 to 2147483647");
    options.rawDims = glm::ivec3(int(d[0]), int(d[1]), int(d[2]));
  }
  if (!args.type.empty()) {
    try {
      options.rawType = scalarTypeFromString(args.type);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--type: ") + e.what());
    }
  }
  if (!args.spacing.empty()) {
    const auto s = parseNumberList("--spacing", args.spacing, ',', 3);
    options.spacing = glm::dvec3(s[0], s[1], s[2]);
  }
}

}  // namespace

Volume loadFromArgs(const VolumeArgs& args) {
  LoadOptions options;
  options.gridName = args.grid;
  options.seriesUid = args.series;
  options.allowDataOutsideHeaderFolder = args.allowOutsideData;
  options.frame = args.frame;
  options.channel = args.channel;
  options.skipBadDicomFiles = args.skipBadDicom;
  options.map = args.map == "always" ? MapMode::Always : args.map == "never" ? MapMode::Never : MapMode::Auto;
  if (!args.memoryBudget.empty()) options.memoryBudgetBytes = memoryBudgetFromArg(args.memoryBudget);
  rawLayoutFromArgs(args, options);
  if (args.rankSlab) scanRankSlabs(options);
  // A mapped file that shrinks under us raises SIGBUS: named by the handler (signals.h).
  setMappedInput(args.path);
  Volume volume = loadVolume(args.path, options);
  setMappedInput(volume.mapped() ? fs::path(args.path) : fs::path());
  return volume;
}

}  // namespace nyqvol::app
