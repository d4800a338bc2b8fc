// nyqvol: the command-line renderer. Parsing, printing and exit codes only; the work is the library's.
// Exit status: 0 success, 2 usage or input error (one line on stderr), 1 internal failure.
#include "distributed.h"
#include "number_list.h"
#include "progress.h"
#include "signals.h"
#include "spectrum_command.h"

#include <nyqvol/render/camera.h>
#include <nyqvol/output/image_io.h>
#include <nyqvol/core/memory.h>
#include <nyqvol/evaluation/evaluation.h>
#include <nyqvol/core/file_identity.h>
#include <nyqvol/core/image.h>
#include <nyqvol/core/io.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/output/info_json.h>
#include <nyqvol/render/sampling_summary.h>
#include <nyqvol/render/empty_space.h>
#include <nyqvol/render/sort_last.h>
#include <nyqvol/output/report_folder.h>
#include <nyqvol/output/stats_file.h>
#include <nyqvol/theory/presets.h>
#include <nyqvol/theory/transfer_function.h>
#include <nyqvol/theory/transfer_function_2d.h>
#include <nyqvol/data/dicom.h>
#include <nyqvol/data/volume.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace nyqvol;

namespace {

constexpr int kExitInput = 2;
constexpr int kExitInternal = 1;

constexpr const char* kThreadsHelp =
    "Worker threads (0 = all; more than the hardware threads are clamped to them, and --stats and the "
    "summary report the number used)";
constexpr const char* kMaxSamplesHelp =
    "Refuse, before rendering, a render that may take more samples than this: an upper bound from the "
    "rays' lengths through the volume and the smallest step the sampling can take (0 = no limit)";

/// A usage error found after parsing (e.g. a malformed --size).
struct UsageError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

std::vector<double> parseNumberList(const std::string& option, const std::string& text, char sep,
                                    std::size_t count) {
  const std::vector<double> values = app::splitNumbers(option, text, sep);
  if (values.size() != count)
    throw UsageError(option + " '" + text + "': expected " + std::to_string(count) + " numbers separated by '" +
                     std::string(1, sep) + "'");
  return values;
}

glm::ivec2 parseSize(const std::string& text) {
  const auto v = parseNumberList("--size", text, 'x', 2);
  if (v[0] != std::floor(v[0]) || v[1] != std::floor(v[1]) || v[0] < 1 || v[1] < 1 || v[0] > kMaxImageSide ||
      v[1] > kMaxImageSide)
    throw UsageError("--size '" + text + "': width and height must be whole numbers from 1 to " +
                     std::to_string(kMaxImageSide));
  return {int(v[0]), int(v[1])};
}

glm::dvec3 parseAxis(const std::string& text) {
  try {
    return parseSignedAxis(text);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--up ") + e.what());
  }
}

struct VolumeArgs {
  std::string path;
  std::string grid;
  std::string dims;
  std::string type;
  std::string spacing;
  std::string series;
  bool allowOutsideData = false;
  std::optional<int> frame;
  std::optional<int> channel;
  bool skipBadDicom = false;
  std::string map = "auto";
  std::string memoryBudget;
  /// Set by render: under mpirun, each rank maps the file and scans only its slab (below).
  bool rankSlab = false;
};

/// --memory-budget: bytes, with an optional K, M, G or T (powers of 1024, an optional 'iB' or
/// 'B' after it), e.g. 512M, 1.5G, 8GiB.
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
  for (const auto& [name, s] : {std::pair<const char*, double>{"K", 0x1p10}, {"M", 0x1p20}, {"G", 0x1p30}, {"T", 0x1p40}})
    if (unit == name || unit == std::string(name) + "B" || unit == std::string(name) + "IB") scale = s;
  if (used == 0 || scale == 0.0 || !std::isfinite(value) || !(value > 0.0))
    throw UsageError("--memory-budget '" + text + "': expected a size such as 512M, 1.5G or 8GiB");
  return value * scale;
}

void addVolumeOptions(CLI::App* cmd, VolumeArgs& args) {
  cmd->add_option("VOLUME", args.path,
                  "Volume file: .vdb, .nrrd/.nhdr, .nii/.nii.gz (or .hdr/.img pairs), .mhd/.mha, .tif/.tiff (or a folder of numbered .tif files), "
                  "NAME_XxYxZ_TYPE.raw, or DICOM (a series folder, a DICOMDIR, a .dcm file)")->required();
  cmd->add_option("--series", args.series,
                  "DICOM: SeriesInstanceUID of the series to load when the folder holds several (nyqvol info lists them)");
  cmd->add_option("--grid", args.grid, ".vdb: name of the grid to load (default: the first float grid)");
  cmd->add_option("--dims", args.dims, "raw: dimensions XxYxZ when the file name lacks them (must agree with a name's)");
  cmd->add_option("--type", args.type, "raw: voxel type (uint8 int8 uint16 int16 uint32 int32 float32 float64; must agree with a name's)");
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

/// Under mpirun the ranks' boxes are z slabs first (splitCells' preferred axis): contiguous runs of
/// a raw file, which each rank then reads alone. The load's scan, the render's boxes and the swap
/// schedule must all split alike.
constexpr int kRankSplitAxis = 2;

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
  const app::Ranks ranks = app::ranks();
  if (args.rankSlab && ranks.size > 1) {
    // Sort-last over a raw or NRRD file: every rank maps it (Auto becomes Always, so that all
    // ranks decide alike) and scans only the z slab of its box for the value range and NaNs,
    // the ranks' figures then combined; the render reads the slab and one cell either side.
    if (options.map == MapMode::Auto) options.map = MapMode::Always;
    auto slabs = std::make_shared<bool>(false);
    options.scanSlices = [slabs, ranks](glm::ivec3 dims) {
      const glm::ivec3 cells = MacroCells::cellsFor(dims);
      const std::vector<CellRegion> boxes = splitCells(cells, ranks.size, kRankSplitAxis);
      *slabs = std::all_of(boxes.begin(), boxes.end(), [&](const CellRegion& b) {
        return b.lo.x == 0 && b.lo.y == 0 && b.hi.x == cells.x && b.hi.y == cells.y;
      });
      if (!*slabs) return std::pair(0, dims.z);  // more ranks than slabs: every rank scans all
      const CellRegion& mine = boxes[std::size_t(ranks.rank)];
      return std::pair(mine.lo.z * MacroCells::kCellVoxels,
                       mine.hi.z == cells.z ? dims.z : mine.hi.z * MacroCells::kCellVoxels);
    };
    options.combineScan = [slabs](float& minValue, float& maxValue, std::uint64_t& nonzero) {
      if (!*slabs) return;
      minValue = float(-app::maxOverRanks(-double(minValue)));
      maxValue = float(app::maxOverRanks(double(maxValue)));
      nonzero = app::sumOverRanks(nonzero);
    };
  }
  // A mapped file that shrinks under us raises SIGBUS: named by the handler (signals.h).
  app::setMappedInput(args.path);
  Volume volume = loadVolume(args.path, options);
  app::setMappedInput(volume.mapped() ? fs::path(args.path) : fs::path());
  return volume;
}

/// --adaptive-bound NAME.
/// The library's policy for the command's options (parseStepPolicy: one vocabulary with Python),
/// its messages naming the options as spelled here.
StepPolicy stepPolicyFromArgs(const StepPolicyRequest& request) {
  try {
    return parseStepPolicy(request);
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    if (what.rfind("adaptive bound ", 0) == 0) throw UsageError("--adaptive-bound " + what.substr(15));
    throw UsageError("--" + what);
  }
}

/// What render and compare share: the volume, transfer function, camera and image size.
struct SceneArgs {
  VolumeArgs volume;
  std::string tf;
  std::string camera;
  std::string view = "30,20";
  std::string projection = "perspective";
  double fov = 30.0;
  std::string upAxis = "+y";
  std::string size = "512x512";
  std::string shading = "auto";
  std::string light = "headlight";
  std::string shadingStep = "on";
  std::string clipBox;
  std::vector<std::string> clipPlanes;
};

/// --clip-box X0,Y0,Z0,X1,Y1,Z1 (index space; world:... for world) and --clip-plane A,B,C,D (repeated).
ClipOptions clipFromArgs(const SceneArgs& a) {
  ClipOptions c;
  if (!a.clipBox.empty()) {
    std::string text = a.clipBox;
    ClipOptions::Box box;
    if (text.rfind("world:", 0) == 0) {
      box.world = true;
      text = text.substr(6);
    }
    const auto v = parseNumberList("--clip-box", text, ',', 6);
    box.lo = glm::dvec3(v[0], v[1], v[2]);
    box.hi = glm::dvec3(v[3], v[4], v[5]);
    c.box = box;
  }
  if (a.clipPlanes.size() > kMaxClipPlanes)
    throw UsageError("--clip-plane given " + std::to_string(a.clipPlanes.size()) + " times: at most " +
                     std::to_string(kMaxClipPlanes));
  for (const std::string& p : a.clipPlanes) {
    const auto v = parseNumberList("--clip-plane", p, ',', 4);
    if (!(glm::length(glm::dvec3(v[0], v[1], v[2])) > 0.0))
      throw UsageError("--clip-plane '" + p + "': the normal (a, b, c) must not be zero");
    c.planes.emplace_back(v[0], v[1], v[2], v[3]);
  }
  return c;
}

/// --shading auto|on|off|A,D,S,N and --light headlight|X,Y,Z|world:X,Y,Z.
ShadingOptions shadingFromArgs(const SceneArgs& a) {
  ShadingOptions s;
  if (a.shading == "on") {
    s.enabled = true;
  } else if (a.shading == "off") {
    s.enabled = false;
  } else if (a.shading != "auto") {
    const auto m = parseNumberList("--shading", a.shading, ',', 4);
    s.enabled = true;
    s.material = Material{m[0], m[1], m[2], m[3]};
    try {
      checkMaterial(*s.material);
    } catch (const std::invalid_argument& e) {
      throw UsageError("--shading '" + a.shading + "': " + e.what());
    }
  }
  if (a.shadingStep == "off")
    s.stepTerm = false;
  else if (a.shadingStep != "on")
    throw UsageError("--shading-step '" + a.shadingStep + "': must be on or off");
  if (a.light != "headlight") {
    std::string text = a.light;
    if (text.rfind("world:", 0) == 0) {
      s.light.space = Light::Space::World;
      text = text.substr(6);
    }
    const auto d = parseNumberList("--light", text, ',', 3);
    s.light.direction = glm::dvec3(d[0], d[1], d[2]);
    if (!(glm::length(s.light.direction) > 0.0))
      throw UsageError("--light '" + a.light + "': the direction must not be zero");
  }
  return s;
}

void addSceneOptions(CLI::App* cmd, SceneArgs& a, const std::string& defaultSize) {
  a.size = defaultSize;
  addVolumeOptions(cmd, a.volume);
  cmd->add_option("--tf", a.tf, "Transfer function: a JSON file or a preset name (default: the "
                                "preset matching the volume's name)");
  cmd->add_option("--camera", a.camera, "Camera JSON file (overrides --view)");
  cmd->add_option("--view", a.view, "Orbit view 'azimuth,elevation' in degrees around the volume")
      ->capture_default_str();
  cmd->add_option("--up", a.upAxis, "World axis the --view orbit turns about and keeps up (+x +y +z -x -y -z)")
      ->capture_default_str();
  cmd->add_option("--projection", a.projection, "perspective or orthographic (for --view)")->capture_default_str();
  cmd->add_option("--fov", a.fov, "Vertical field of view in degrees (for --view)")->capture_default_str();
  cmd->add_option("--size", a.size, "Image size WxH in pixels")->capture_default_str();
  cmd->add_option("--shading", a.shading,
                  "Gradient shading: auto (on when the transfer function has a 'shading' material), on, off, "
                  "or ambient,diffuse,specular,shininess")->capture_default_str();
  cmd->add_option("--shading-step", a.shadingStep,
                  "on: global and adaptive steps shrink where shaded normals turn fast (the shading term); "
                  "off: the unshaded bound's steps")->capture_default_str();
  cmd->add_option("--clip-box", a.clipBox,
                  "Keep only this box: X0,Y0,Z0,X1,Y1,Z1 in voxels, or world:X0,..,Z1 in world units");
  cmd->add_option("--clip-plane", a.clipPlanes,
                  "Keep the side A x + B y + C z + D >= 0 of a world-space plane 'A,B,C,D' (up to 6 times)")
      ->allow_extra_args(false);
  cmd->add_option("--light", a.light,
                  "Light direction towards the light: headlight, X,Y,Z in camera space (x right, y up, z towards "
                  "the viewer) or world:X,Y,Z")->capture_default_str();
}

struct Scene {
  Volume volume;
  TransferFunction tf;                    ///< 1D (a transparent stand-in when tf2d is set)
  std::optional<TransferFunction2D> tf2d;
  Camera camera;
  glm::ivec2 size;
  std::filesystem::path tfPath;  ///< the transfer function's file (a preset's too)
  RayCaster caster() const { return tf2d ? RayCaster(volume, *tf2d) : RayCaster(volume, tf); }
  std::string tfName() const { return tf2d ? tf2d->name() : tf.name(); }
};

std::string presetList() {
  std::string s;
  for (const auto& p : transferFunctionPresets()) s += (s.empty() ? "" : ", ") + p;
  return s;
}

/// The default preset of a DICOM series: ct_soft for CT (Hounsfield units), else none.
std::string dicomPreset(const VolumeArgs& args) {
  for (const DicomSeriesInfo& s : listDicomSeries(args.path, args.skipBadDicom))
    if ((args.series.empty() || s.uid == args.series) && s.modality == "CT") return "ct_soft";
  return "";
}

/// A volume with one voxel along an axis has a domain without thickness: every ray misses it, and
/// an empty image would look like a transfer-function mistake.
void checkRenderable(const Volume& volume, const std::string& path) {
  const glm::ivec3 d = volume.dims();
  for (int a = 0; a < 3; ++a)
    if (d[a] < 2)
      throw InputError("'" + path + "': " + std::to_string(d.x) + "x" + std::to_string(d.y) + "x" +
                       std::to_string(d.z) + " voxels, one along " + std::string(1, "xyz"[a]) +
                       ": a volume needs at least 2 voxels along each axis to have an inside to render");
}

Scene loadScene(const SceneArgs& a) {
  const glm::ivec2 size = parseSize(a.size);
  Volume volume = loadFromArgs(a.volume);
  checkRenderable(volume, a.volume.path);
  std::string tfArg = a.tf;
  if (tfArg.empty()) {
    tfArg = presetForVolumeName(volume.name());
    if (tfArg.empty() && isDicomInput(a.volume.path)) {
      try {
        tfArg = dicomPreset(a.volume);
      } catch (const InputError&) {
        // Not a DICOM series after all (a folder of TIFF slices loaded above): no CT preset.
      }
    }
    if (tfArg.empty())
      throw UsageError("no --tf given and no preset matches volume '" + volume.name() + "' (presets: " +
                       presetList() + ")");
  }
  const fs::path tfPath = resolveTransferFunction(tfArg);
  const std::string tfText = readFile(tfPath);
  std::optional<TransferFunction2D> tf2d;
  std::optional<TransferFunction> tf1d;
  if (TransferFunction2D::isTwoDimensional(tfText)) {
    tf2d = TransferFunction2D::parse(tfText, tfPath.string());
    tf1d = TransferFunction({{0.0, {0.0f, 0.0f, 0.0f}, 0.0}}, {0.0, 1.0}, tfPath.string());
  } else {
    tf1d = TransferFunction::parse(tfText, tfPath.string());
  }
  const TransferFunction& tf = *tf1d;
  if (!a.camera.empty()) return {volume, tf, tf2d, Camera::load(a.camera), size, tfPath};
  const auto v = parseNumberList("--view", a.view, ',', 2);
  Projection projection;
  if (a.projection == "perspective") projection = Projection::Perspective;
  else if (a.projection == "orthographic") projection = Projection::Orthographic;
  else throw UsageError("--projection '" + a.projection + "': must be perspective or orthographic");
  Camera camera = Camera::orbit(volume, v[0], v[1], double(size.x) / double(size.y), projection, a.fov,
                                parseAxis(a.upAxis));
  return {volume, tf, tf2d, camera, size, tfPath};
}

/// The files a scene read, for the rule that no output replaces an input (file_identity.h).
std::vector<RolePath> sceneInputs(const SceneArgs& a, const Scene& scene) {
  // Every file the load read: a header pair's both halves, each slice of a stack or series, a
  // DICOMDIR and its references (Volume::inputFiles()).
  std::vector<RolePath> inputs{{"the volume", a.volume.path}, {"the volume's data file", scene.volume.dataFilePath()}};
  for (const RolePath& r : inputRoles("the volume", scene.volume.inputFiles())) inputs.push_back(r);
  inputs.push_back({"the camera", a.camera});
  inputs.push_back({"the transfer function", scene.tfPath});
  return inputs;
}

struct RenderArgs {
  SceneArgs scene;
  StepPolicyRequest policy;  ///< --sampling and its parameters, the library's names and defaults
  std::optional<double> tfBandwidth;
  bool jitter = false;
  double earlyExit = kDefaultEarlyExit;
  bool noSkip = false;
  bool precise = false;
  std::string simd = "auto";
  std::string sampler = "dense";
  int threads = 0;
  double maxSamples = kDefaultMaxSamples;
  std::string out;
  std::string stats;
  std::string cacheDir;
  bool noCache = false;
  std::string composite = "swap";
  std::string background;
  bool quiet = false;
};

/// --background 'r,g,b' (none when empty).
std::optional<glm::vec3> parseBackground(const std::string& text) {
  if (text.empty()) return std::nullopt;
  const auto bg = parseNumberList("--background", text, ',', 3);
  for (const double c : bg)
    if (!(c >= 0.0 && c <= 1.0))  // also refuses NaN
      throw UsageError("--background '" + text + "': each component must be a number from 0 to 1");
  return glm::vec3(bg[0], bg[1], bg[2]);
}

RenderOptions renderOptionsFromArgs(const RenderArgs& a) {
  RenderOptions options;
  options.step = stepPolicyFromArgs(a.policy);
  options.tfBandwidth = a.tfBandwidth;
  options.jitter = a.jitter;
  options.shading = shadingFromArgs(a.scene);
  options.clip = clipFromArgs(a.scene);
  options.earlyExitThreshold = a.earlyExit;
  options.skipEmpty = !a.noSkip;
  options.integrator = a.precise ? Integrator::Reference : Integrator::Fast;
  options.simd = a.simd;
  if (a.sampler == "dense") options.sampler = SamplerKind::Dense;
  else if (a.sampler == "openvdb") options.sampler = SamplerKind::OpenVdb;
  else throw UsageError("--sampler '" + a.sampler + "': must be dense or openvdb");
  options.threads = a.threads;
  options.maxSamples = a.maxSamples;
  validate(options);
  return options;
}

/// The premultiplied image composited over an opaque colour (e.g. for pictures in documents).
Image overBackground(const Image& image, const glm::vec3& background) {
  Image opaque = image;
  for (int y = 0; y < opaque.height(); ++y)
    for (int x = 0; x < opaque.width(); ++x) {
      glm::vec4& p = opaque.at(x, y);
      p = glm::vec4(glm::vec3(p) + (1.0f - p.w) * background, 1.0f);
    }
  return opaque;
}

int runRender(const RenderArgs& a) {
  const glm::ivec2 requested = parseSize(a.scene.size);
  checkImageSize(requested.x, requested.y);
  const std::optional<glm::vec3> background = parseBackground(a.background);
  const fs::path out =
      a.out.empty() ? fs::path(fs::path(a.scene.volume.path).stem().string() + ".png") : fs::path(a.out);
  checkImageOutputPath(out);  // fail before any work, not after it
  if (!a.stats.empty()) checkOutputFolder(a.stats);

  SceneArgs sceneArgs = a.scene;
  sceneArgs.volume.rankSlab = true;  // under mpirun: each rank reads its slab of a raw or NRRD file
  Scene scene = loadScene(sceneArgs);
  checkOutputsAreNotInputs({{"--out", out}, {"--stats", a.stats}}, sceneInputs(a.scene, scene));
  const Volume& volume = scene.volume;
  const glm::ivec2 size = scene.size;
  const std::optional<Camera> camera = scene.camera;

  RenderOptions options = renderOptionsFromArgs(a);
  // Under mpirun (NYQVOL_MPI): this rank's box of the domain's cells; rank 0 writes the outputs.
  const app::Ranks ranks = app::ranks();
  std::vector<CellRegion> boxes;
  if (ranks.size > 1) {
    boxes = splitCells(domainCells(volume), ranks.size, kRankSplitAxis);
    options.sampleCells = boxes[std::size_t(ranks.rank)];
  }
  const bool quiet = a.quiet || ranks.rank != 0;
  app::ProgressBar bar("rendering " + volume.name());
  // A mapped volume past the dense limit first streams through its file (setup), with its own bar.
  app::ProgressBar tablesBar("reading " + volume.name() + " for its per-cell tables");
  if (!quiet)
    options.progress = [&bar, &tablesBar](std::size_t done, std::size_t total) {
      if (done == 1) tablesBar.finish();
      bar.update(done, total);
    };

  RayCaster caster = scene.caster();
  // A mapped volume's per-cell tables are kept beside the output (or in --cache-dir) for the next run.
  if (volume.mapped() && !a.noCache) {
    const std::filesystem::path folder =
        !a.cacheDir.empty() ? std::filesystem::path(a.cacheDir)
                            : (out.parent_path().empty() ? std::filesystem::path(".") : out.parent_path());
    if (!a.cacheDir.empty() && !std::filesystem::is_directory(folder))
      throw InputError("--cache-dir '" + a.cacheDir + "' is not a folder");
    caster.setCacheFolder(folder);
  }
  if (volume.mapped() && !quiet)
    caster.setSetupProgress([&tablesBar](std::size_t done, std::size_t total) { tablesBar.update(done, total); });
  // The writer's 8-bit copy and the --background composite live beside the image: count them too.
  checkMemory(caster.memoryEstimate(size.x, size.y, options) + imageWriteBytes(size.x, size.y, out) +
                  (background ? double(size.x) * double(size.y) * sizeof(glm::vec4) : 0.0),
              stepPolicyName(options.step) + " rendering of '" + volume.name() + "' at " + a.scene.size + " to '" +
                  out.string() + "'");
  RayCaster::Result result = caster.render(*camera, size.x, size.y, options);
  bar.finish();
  if (volume.mapped()) result.stats.mappedResidentBytes = volume.mappedResidentBytes();
  if (ranks.size > 1) {
    // Sort-last: the parts composited in visibility order (sort_last.h), by binary swap over the
    // ranks or all at rank 0 (direct send); rank 0 writes.
    RenderStats& st = result.stats;
    st.samples = app::sumOverRanks(st.samples);
    st.samplesNonzero = app::sumOverRanks(st.samplesNonzero);
    st.samplesSkipped = app::sumOverRanks(st.samplesSkipped);
    st.packetLaneSteps = app::sumOverRanks(st.packetLaneSteps);
    st.renderSeconds = app::maxOverRanks(st.renderSeconds);
    st.setupSeconds = app::maxOverRanks(st.setupSeconds);
    const auto start = std::chrono::steady_clock::now();
    const std::size_t pixels = std::size_t(size.x) * std::size_t(size.y);
    std::size_t sent = 0;
    if (a.composite == "swap") {
      const SwapSchedule schedule(domainCells(volume), ranks.size, pixels, kRankSplitAxis);
      const std::vector<std::uint8_t> front = frontBits(volume, *camera, size.x, size.y, schedule.compositedBy(ranks.rank));
      result.image = app::swapComposite(result.image, schedule, front.data());
      for (int r = 0; r < ranks.size; ++r) sent = std::max(sent, schedule.pixelsSent(r));
    } else {
      std::vector<Image> parts = app::gatherImages(result.image);
      if (ranks.rank == 0) result.image = compositeSortLast(parts, boxes, volume, *camera);
      sent = pixels;
    }
    st.ranks = ranks.size;
    st.composite = a.composite;
    st.compositeSeconds = app::maxOverRanks(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    st.compositeBytesPerRank = sent * sizeof(glm::vec4);
    st.mappedResidentBytes = std::uint64_t(app::maxOverRanks(double(st.mappedResidentBytes)));
    if (ranks.rank != 0) return 0;
    if (!quiet)
      std::printf("sort-last over %d ranks, %s: at most %.2f MB sent by a rank, %.4f s to composite\n", ranks.size,
                  a.composite == "swap" ? "binary swap" : "direct send to rank 0", double(st.compositeBytesPerRank) / 1e6,
                  st.compositeSeconds);
  }

  if (background) writeImage(overBackground(result.image, *background), out);
  else writeImage(result.image, out);
  std::optional<app::TempFileGuard> imageGuard;  // an interrupt while the stats are written removes the image too
  if (!a.stats.empty()) imageGuard.emplace(out);
  if (!a.stats.empty()) {
    try {
      writeTextFile(a.stats, renderStatsJson({volume.sourcePath().string(), scene.tfName(), out.string()}, *camera,
                                             result.stats));
    } catch (...) {
      std::error_code ignored;
      fs::remove(out, ignored);  // the command failed: leave neither file
      throw;
    }
  }
  const RenderStats& s = result.stats;
  if (!quiet)
    std::printf("%s: %dx%d, %s step %g, %llu samples (%llu nonzero), %.3f s, %.1f M samples/s on %d threads\n",
                out.string().c_str(), s.width, s.height, s.mode.c_str(),
                s.mode == "adaptive" ? s.meanStepVoxels : s.stepVoxels,
                (unsigned long long)s.samples, (unsigned long long)s.samplesNonzero, s.renderSeconds,
                s.samplesPerSecond() * 1e-6, s.threads);
  if (!quiet && s.mapped)
    std::printf("  voxels read through a memory map of the file; setup %.3f s%s%s\n", s.setupSeconds,
                s.cellCache.empty() ? "" : ", per-cell tables ", s.cellCache.c_str());
  return 0;
}

struct CompareArgs {
  SceneArgs scene;
  std::string report;
  std::vector<std::string> steps = {"4", "2", "1", "0.5", "0.25", "0.125"};
  std::vector<std::string> oversample = {"0.5", "1", "2", "4"};
  std::vector<std::string> windows = {"2", "4", "8"};
  std::vector<std::string> preSteps = {"4", "2", "1", "0.5"};
  double truthStep = 1.0 / 16.0;
  int refinements = 4;
  bool noGlobal = false, noKraus = false, noPaper = false, jitter = false, quiet = false, overwrite = false,
       precise = false;
  double minStep = kDefaultMinStepVoxels;
  std::optional<double> tfBandwidth;
  int threads = 0;
  double maxSamples = kDefaultMaxSamples;
};

int runCompare(const CompareArgs& a, const std::string& commandLine) {
  const glm::ivec2 requested = parseSize(a.scene.size);
  checkImageSize(requested.x, requested.y);
  if (a.report.empty()) throw UsageError("--report DIR is required");
  // Every rank would run the whole sweep and race for the one report folder.
  if (app::ranks().size > 1)
    throw UsageError("compare does not run under mpirun (" + std::to_string(app::ranks().size) +
                     " ranks): run it as one process; `nyqvol render` is the command that splits a volume over ranks");
  checkReportFolder(a.report, a.overwrite);  // before the sweep, not after it
  SweepConfig config;
  config.uniformSteps = app::numberItems("--steps", a.steps);
  config.oversampling = app::numberItems("--oversample", a.oversample);
  config.windows.clear();
  for (double w : app::numberItems("--windows", a.windows)) {
    if (w != std::floor(w) || w < 1)
      throw UsageError("--windows '" + app::joinItems(a.windows) + "': windows are whole voxels >= 1");
    config.windows.push_back(int(w));
  }
  config.preintegratedSteps = app::numberItems("--preintegrated-steps", a.preSteps);
  config.global = !a.noGlobal;
  config.kraus = !a.noKraus;
  config.paperAdaptive = !a.noPaper;
  config.shading = shadingFromArgs(a.scene);
  config.clip = clipFromArgs(a.scene);
  config.truthStepVoxels = a.truthStep;
  config.maxTruthRefinements = a.refinements;
  config.minStepVoxels = a.minStep;
  config.tfBandwidth = a.tfBandwidth;
  config.jitter = a.jitter;
  config.threads = a.threads;
  config.maxSamples = a.maxSamples;
  config.integrator = a.precise ? Integrator::Reference : Integrator::Fast;

  const Scene scene = loadScene(a.scene);
  checkFolderHoldsNoInputs({"--report", a.report}, sceneInputs(a.scene, scene));
  if (scene.tf2d) {
    // Kraus and pre-integration are 1D constructions.
    config.kraus = false;
    config.preintegratedSteps.clear();
  }
  const RayCaster caster = scene.caster();
  const auto start = std::chrono::steady_clock::now();
  const Comparison c = runComparison(caster, scene.camera, scene.size.x, scene.size.y, config,
                                     [&](std::size_t i, std::size_t n, const std::string& what) {
    if (a.quiet) return;
    const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::fprintf(stderr, "[%zu/%zu %6.1fs] %s\n", i + 1, n, t, what.c_str());
  });
  ReportInfo info{scene.volume.sourcePath().string(), scene.tfName(), scene.camera, commandLine,
                  scene.size.x, scene.size.y};
  writeReport(c, info, a.report, a.overwrite);

  std::printf("truth: uniform %g voxels, convergence %.2f dB vs best sweep %.2f dB (%s%s)\n", c.truthStepVoxels,
              c.truthConvergenceSnr, c.bestSweepSnr, c.truthGoodEnough ? "good enough" : "NOT good enough",
              c.truthRefinements ? ", refined automatically" : "");
  std::printf("%-22s %10s %12s %12s %9s %9s %9s %12s\n", "run", "step", "samples", "nonzero", "seconds", "SNR dB",
              "PSNR dB", "fast vs ref");
  for (const SweepRun& r : c.runs) {
    char own[32] = "-";  // not measured: the reference rendered it, or adaptive (another discretisation)
    if (!std::isnan(r.integratorSnr)) std::snprintf(own, sizeof own, "%.2f", r.integratorSnr);
    std::printf("%-22s %10.4g %12llu %12llu %9.3f %9.2f %9.2f %12s\n", r.label.c_str(), r.stepVoxels,
                (unsigned long long)r.stats.samples, (unsigned long long)r.stats.samplesNonzero,
                r.stats.renderSeconds, r.errors.snr, r.errors.psnr, own);
  }
  const Dominance d = frontDominates(modeFront(c, "adaptive"), modeFront(c, "uniform"));
  std::printf("adaptive front dominates uniform on %zu of %zu comparable points%s\n", d.dominated, d.compared,
              d.holds() ? " (dominates)" : "");
  std::printf("report: %s/index.html\n", a.report.c_str());
  return 0;
}

struct InfoArgs {
  VolumeArgs volume;
  bool json = false;
  std::string tf;
  double oversample = kDefaultOversampling;
  int window = kDefaultWindowVoxels;
  double minStep = kDefaultMinStepVoxels;
  std::optional<double> tfBandwidth;
};

void printVolume(const Volume& v) {
  std::printf("name           %s\n", v.name().c_str());
  std::printf("file           %s\n", v.sourcePath().string().c_str());
  std::printf("grid           %s\n", v.gridName().c_str());
  if (!v.gridsInFile().empty()) {
    std::string names;
    for (const auto& g : v.gridsInFile()) names += (names.empty() ? "" : ", ") + g.name + " (" + g.valueType + ")";
    std::printf("grids in file  %s\n", names.c_str());
  }
  if (!v.loadNote().empty()) std::printf("loaded as      %s\n", v.loadNote().c_str());
  std::printf("dims           %d x %d x %d\n", v.dims().x, v.dims().y, v.dims().z);
  std::printf("index min      %d, %d, %d\n", v.indexMin().x, v.indexMin().y, v.indexMin().z);
  std::printf("spacing        %g, %g, %g\n", v.spacing().x, v.spacing().y, v.spacing().z);
  std::printf("origin         %g, %g, %g\n", v.origin().x, v.origin().y, v.origin().z);
  std::printf("value range    %g .. %g\n", v.minValue(), v.maxValue());
  std::printf("background     %g\n", v.background());
  std::printf("active voxels  %llu\n", (unsigned long long)v.activeVoxelCount());
  std::printf("memory         %.2f MB\n", double(v.memoryBytes()) / 1e6);
  if (v.mapped()) std::printf("mapped         %.2f MB of the file (read through a memory map)\n", double(v.mappedBytes()) / 1e6);
}

void printNyquist(const InfoArgs& a, const SamplingSummary& nyq) {
  std::printf("\nNyquist (q = %g, W = %d, min step %g)\n", a.oversample, a.window, a.minStep);
  std::printf("v_g            %.6g cycles per data unit (transfer function)\n", nyq.tfBandwidth);
  std::printf("max|f'|        %.6g data units per voxel\n", nyq.maxGradient);
  std::printf("v_h            %.6g cycles per voxel (eq. 13: v_g max|f'|)\n", nyq.vh);
  std::printf("global step    %.6g voxels\n", nyq.globalStep);
  std::printf("v_f            %.6g cycles per voxel (data)\n", nyq.dataBandwidth);
  std::printf("kraus step     %.6g voxels (pi v_f v_g)\n", nyq.krausStep);
  std::printf("filtered |f'|  p0 %.4g  p50 %.4g  p90 %.4g  p99 %.4g  max %.4g\n", nyq.filteredPercentiles[0],
              nyq.filteredPercentiles[1], nyq.filteredPercentiles[2], nyq.filteredPercentiles[3],
              nyq.filteredPercentiles[4]);
  std::printf("samples / ray  global %.0f  kraus %.0f  adaptive %.1f  (a ray of %.0f voxels)\n",
              nyq.globalSamplesPerRay, nyq.krausSamplesPerRay, nyq.adaptiveSamplesPerRay, nyq.rayLengthVoxels);
  std::printf("\nBounds per macro-cell (%llu empty, %llu constant, %llu stepped)\n",
              (unsigned long long)nyq.emptyCells, (unsigned long long)nyq.constantCells,
              (unsigned long long)nyq.steppedCells);
  std::printf("paper          v_g m: %.4g samples per voxel over the non-empty cells\n", nyq.paperCellSamplesPerVoxel);
  std::printf("composite      max(v_f, v_g(I) m): %.4g samples per voxel; v_h median %.4g, max %.4g cycles per voxel\n",
              nyq.compositeSamplesPerVoxel, nyq.compositeMedianFrequency, nyq.compositeMaxFrequency);
  std::printf("v_g(I)         largest %.6g cycles per data unit (table built in %.1f ms)\n", nyq.maxLocalTfBandwidth,
              1e3 * nyq.rangeTableSeconds);
}

nlohmann::ordered_json seriesJson(const std::vector<DicomSeriesInfo>& list) {
  nlohmann::ordered_json out = nlohmann::ordered_json::array();
  for (const DicomSeriesInfo& s : list)
    out.push_back({{"uid", s.uid}, {"description", s.description}, {"modality", s.modality}, {"files", s.files},
                   {"dims", {s.dims.x, s.dims.y, s.dims.z}},
                   {"spacing_mm", {s.spacingMm.x, s.spacingMm.y, s.spacingMm.z}},
                   {"transfer_syntax", s.transferSyntax}, {"problem", s.problem}});
  return out;
}

void printSeries(const std::vector<DicomSeriesInfo>& list) {
  std::printf("DICOM series   %zu\n", list.size());
  for (const DicomSeriesInfo& s : list) {
    std::printf("  %s  %s  '%s'  %d files  %d x %d x %d  spacing %g, %g, %g mm  %s\n", s.uid.c_str(),
                s.modality.c_str(), s.description.c_str(), s.files, s.dims.x, s.dims.y, s.dims.z, s.spacingMm.x,
                s.spacingMm.y, s.spacingMm.z, s.transferSyntax.c_str());
    if (!s.problem.empty()) std::printf("    not loadable: %s\n", s.problem.c_str());
  }
}

int runInfo(const InfoArgs& a) {
  // A DICOM folder is listed first; with several series and no --series, the list is the answer.
  std::optional<std::vector<DicomSeriesInfo>> series;
  if (isDicomInput(a.volume.path)) series = listDicomSeries(a.volume.path, a.volume.skipBadDicom);
  if (series && series->size() > 1 && a.volume.series.empty()) {
    if (a.json) {
      nlohmann::ordered_json j;
      j["file"] = a.volume.path;
      j["dicom_series"] = seriesJson(*series);
      std::cout << j.dump(2) << "\n";
    } else {
      printSeries(*series);
      std::printf("(several series: pass --series UID to load one)\n");
    }
    return 0;
  }
  const Volume v = loadFromArgs(a.volume);
  nlohmann::ordered_json j = nlohmann::ordered_json::parse(volumeInfoJson(v));
  if (series) j["dicom_series"] = seriesJson(*series);
  std::optional<SamplingSummary> nyq;
  if (!a.tf.empty()) {
    const TransferFunction tf = TransferFunction::load(resolveTransferFunction(a.tf));
    nyq = summarizeSampling(RayCaster(v, tf), a.oversample, a.window, a.minStep, a.tfBandwidth);
    j["nyquist"] = nlohmann::ordered_json::parse(
        samplingSummaryJson({tf.name(), a.oversample, a.window, a.minStep}, *nyq));
  }
  if (a.json) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  printVolume(v);
  if (series) printSeries(*series);
  if (nyq) printNyquist(a, *nyq);
  return 0;
}

void addRenderCommand(CLI::App& app, RenderArgs& render) {
  CLI::App* renderCmd = app.add_subcommand("render", "Render a volume to an image (and statistics)");
  addSceneOptions(renderCmd, render.scene, "512x512");
  renderCmd->add_option("--sampling", render.policy.sampling,
                        "Step policy: uniform (--step), global (eq. 13 over the volume), kraus (pi v_f v_g), "
                        "adaptive (per macro-cell, --adaptive-bound), preintegrated (paper 4.2, at --step)")
      ->capture_default_str();
  renderCmd->add_option("--adaptive-bound", render.policy.adaptiveBound,
                        "Adaptive: composite (max(v_f, v_g(I) m) per macro-cell, docs/theory.md) or paper "
                        "(eq. 13, v_g m, paper 4.1)")->capture_default_str();
  renderCmd->add_option("--table-resolution", render.policy.tableResolution,
                        "Pre-integration table entries per axis")->capture_default_str();
  renderCmd->add_option("--table-oversample", render.policy.tableOversampling,
                        "Pre-integration: q of the value-domain step 1/(2 q v_g)")->capture_default_str();
  renderCmd->add_option("--step", render.policy.stepVoxels, "Uniform step in voxels (--sampling uniform)")->capture_default_str();
  renderCmd->add_option("--oversample", render.policy.oversampling,
                        "Oversampling factor q: step = 1/(2 q v_h)")->capture_default_str();
  renderCmd->add_option("--window", render.policy.windowVoxels,
                        "Adaptive: max-filter window W in voxels (also the largest step)")->capture_default_str();
  renderCmd->add_option("--min-step", render.policy.minStepVoxels, "Smallest step in voxels (Nyquist modes)")->capture_default_str();
  renderCmd->add_option("--tf-bandwidth", render.tfBandwidth,
                        "Override v_g, the transfer function's essential bandwidth (cycles per data unit)");
  renderCmd->add_flag("--jitter", render.jitter, "Offset each ray's first step by a per-pixel random fraction");
  renderCmd->add_flag("--no-skip", render.noSkip, "Turn empty-space skipping off (for comparisons)");
  renderCmd->add_flag("--precise", render.precise,
                      "Double-precision reference integrator (exact exp per segment) instead of the float hot loop");
  renderCmd->add_option("--simd", render.simd,
                        "Ray packets on the fast uniform march: auto (widest this CPU runs), off, sse2, avx2 or "
                        "avx512; the image is the same bit for bit")
      ->capture_default_str();
  renderCmd->add_option("--sampler", render.sampler, "Reconstruction path: dense (fast) or openvdb (tree accessors)")
      ->capture_default_str();
  renderCmd->add_option("--early-exit", render.earlyExit,
                        "Stop a ray when its transmittance falls below T (0 = off)")->capture_default_str();
  renderCmd->add_option("--threads", render.threads, kThreadsHelp)->capture_default_str();
  renderCmd->add_option("--max-samples", render.maxSamples, kMaxSamplesHelp)->capture_default_str();
  renderCmd->add_option("--out", render.out, "Output image (.png .jpg .exr .tif); default VOLUME_STEM.png");
  renderCmd->add_option("--stats", render.stats, "Write statistics as JSON to this file");
  renderCmd->add_option("--cache-dir", render.cacheDir,
                        "Mapped volumes: folder for the per-cell tables kept between runs (default: the output's folder)");
  renderCmd->add_flag("--no-cache", render.noCache, "Mapped volumes: neither read nor write the per-cell table cache");
  renderCmd->add_option("--composite", render.composite,
                        "Under mpirun: binary swap (each rank composites a share) or direct (rank 0 composites all)")
      ->check(CLI::IsMember({"swap", "direct"}))
      ->capture_default_str();
  renderCmd->add_option("--background", render.background,
                        "Composite over this linear RGB colour 'r,g,b' (default: keep alpha)");
  renderCmd->add_flag("--quiet,-q", render.quiet, "Print nothing on success");
}

void addCompareCommand(CLI::App& app, CompareArgs& compare) {
  CLI::App* compareCmd = app.add_subcommand(
      "compare", "Render a fine-step ground truth and a sweep of step policies; report SNR against samples");
  addSceneOptions(compareCmd, compare.scene, "128x128");
  compareCmd->add_option("--report", compare.report, "Report folder (index.html, results.csv/json, plots, images)")
      ->required();
  compareCmd->add_flag("--overwrite", compare.overwrite,
                       "Replace DIR when it holds an earlier nyqvol report and nothing else (never anything else)");
  compareCmd->add_option("--steps", compare.steps, "Uniform steps in voxels, comma separated ('none' for none)")
      ->delimiter(',')->allow_extra_args(false)->default_str(app::joinItems(compare.steps));
  compareCmd->add_option("--oversample", compare.oversample, "Oversampling factors q for global, kraus, adaptive")
      ->delimiter(',')->allow_extra_args(false)->default_str(app::joinItems(compare.oversample));
  compareCmd->add_option("--windows", compare.windows, "Adaptive windows W in voxels")
      ->delimiter(',')->allow_extra_args(false)->default_str(app::joinItems(compare.windows));
  compareCmd->add_option("--preintegrated-steps", compare.preSteps, "Pre-integrated steps in voxels ('none' for none)")
      ->delimiter(',')->allow_extra_args(false)->default_str(app::joinItems(compare.preSteps));
  compareCmd->add_option("--truth-step", compare.truthStep, "Ground-truth uniform step in voxels")
      ->capture_default_str();
  compareCmd->add_option("--truth-refinements", compare.refinements,
                         "Halve the truth step up to this many times until it is 10 dB better than the sweep")
      ->capture_default_str();
  compareCmd->add_flag("--no-global", compare.noGlobal, "Leave out the global eq. 13 runs");
  compareCmd->add_flag("--no-kraus", compare.noKraus, "Leave out the Kraus runs");
  compareCmd->add_flag("--no-paper", compare.noPaper,
                       "Leave out the adaptive runs with the paper's bound (paper-qQ-WW; adaptive-* take the "
                       "composite one)");
  compareCmd->add_option("--min-step", compare.minStep, "Smallest step in voxels (Nyquist modes)")
      ->capture_default_str();
  compareCmd->add_option("--tf-bandwidth", compare.tfBandwidth, "Override v_g (cycles per data unit)");
  compareCmd->add_flag("--jitter", compare.jitter, "Jitter the first step of every ray");
  compareCmd->add_flag("--precise", compare.precise,
                       "Render the sweep with the reference integrator too (by default it takes the float hot loop, "
                       "and each fast run is rendered again with the reference to report the fast path's own error)");
  compareCmd->add_option("--threads", compare.threads, kThreadsHelp)->capture_default_str();
  compareCmd->add_option("--max-samples", compare.maxSamples,
                         "Refuse, before rendering, a comparison whose renders (the truth with every "
                         "refinement, the sweep) may take more samples in all than this (0 = no limit)")
      ->capture_default_str();
  compareCmd->add_flag("--quiet,-q", compare.quiet, "No progress lines on stderr");
}

void addInfoCommand(CLI::App& app, InfoArgs& info) {
  CLI::App* infoCmd = app.add_subcommand("info", "Print a volume's dims, spacing, value range, grids and memory; "
                                                 "with --tf, the Nyquist estimates");
  addVolumeOptions(infoCmd, info.volume);
  infoCmd->add_flag("--json", info.json, "Print JSON");
  infoCmd->add_option("--tf", info.tf, "Transfer function (file or preset): also print v_g, max|f'|, v_h, steps");
  infoCmd->add_option("--oversample", info.oversample, "Oversampling factor q")->capture_default_str();
  infoCmd->add_option("--window", info.window, "Max-filter window W in voxels")->capture_default_str();
  infoCmd->add_option("--min-step", info.minStep, "Smallest step in voxels")->capture_default_str();
  infoCmd->add_option("--tf-bandwidth", info.tfBandwidth, "Override v_g (cycles per data unit)");
}

/// Runs the parsed subcommand; `command` names it for the error line.
int runParsed(const CLI::App& app, const RenderArgs& render, const CompareArgs& compare, const InfoArgs& info,
              int argc, char** argv, const char*& command) {
  if (app.got_subcommand("render")) {
    command = "nyqvol render";
    return runRender(render);
  }
  if (app.got_subcommand("compare")) {
    command = "nyqvol compare";
    std::string commandLine = "nyqvol";
    for (int i = 1; i < argc; ++i) commandLine += std::string(" ") + argv[i];
    return runCompare(compare, commandLine);
  }
  if (app.got_subcommand("spectrum")) {
    command = "nyqvol spectrum";
    return nyqvol::app::runSpectrumCommand();
  }
  if (app.got_subcommand("info")) {
    command = "nyqvol info";
    return runInfo(info);
  }
  return kExitInternal;
}

}  // namespace

namespace {

/// Prints a command's error and returns its exit status; under mpirun, ends every rank with it
/// (a rank that fails must not leave the others waiting in the exchange).
int fail(const char* command, const std::string& what, int status) {
  const app::Ranks r = app::ranks();
  if (r.size > 1) {
    std::fprintf(stderr, "%s (rank %d of %d): %s\n", command, r.rank, r.size, what.c_str());
    app::abortRanks(status);
  }
  std::fprintf(stderr, "%s: %s\n", command, what.c_str());
  return status;
}

}  // namespace

int main(int argc, char** argv) {
  nyqvol::app::initRanks(argc, argv);  // MPI, when started by mpirun (distributed.h)
  struct Finalize {
    ~Finalize() { nyqvol::app::finalizeRanks(); }
  } finalize;
  // SIGINT/SIGTERM/SIGHUP remove unfinished temporary outputs and exit 130/143/129; SIGXFSZ is ignored.
  nyqvol::app::installInterruptHandlers();
  nyqvol::setTemporaryFileHooks(&nyqvol::app::registerTemporary, &nyqvol::app::unregisterTemporary);
  CLI::App app{"nyqvol " NYQVOL_VERSION ": a volume ray caster that samples as densely as the data and "
               "the transfer function need (Bergner et al. 2006)", "nyqvol"};
  // The version, and the ray-packet kernels this CPU runs (--simd auto takes the first).
  std::string kernels;
  for (const std::string& k : simdKernels()) kernels += (kernels.empty() ? "" : " ") + k;
  app.set_version_flag("--version", std::string("nyqvol " NYQVOL_VERSION "\nray packets (--simd): ") +
                                        (kernels.empty() ? "none (scalar loop only)" : kernels));
  app.require_subcommand(1);

  RenderArgs render;
  addRenderCommand(app, render);
  CompareArgs compare;
  addCompareCommand(app, compare);
  InfoArgs info;
  addInfoCommand(app, info);
  nyqvol::app::addSpectrumCommand(app);

  const char* command = "nyqvol";
  try {
    app.parse(argc, argv);
    return runParsed(app, render, compare, info, argc, argv, command);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    return fail(command, std::string(e.what()) + " (see --help)", kExitInput);
  } catch (const InputError& e) {
    return fail(command, e.what(), kExitInput);
  } catch (const std::invalid_argument& e) {
    return fail(command, e.what(), kExitInput);
  } catch (const std::exception& e) {
    return fail(command, std::string("internal error: ") + e.what(), kExitInternal);
  }
  return kExitInternal;
}
