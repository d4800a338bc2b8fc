#include "scene_args.h"

#include "cli_common.h"

#include <nyqvol/core/io.h>
#include <nyqvol/core/numeric.h>
#include <nyqvol/data/dicom.h>
#include <nyqvol/render/shading.h>
#include <nyqvol/theory/presets.h>

#include <glm/glm.hpp>

#include <cmath>

namespace nyqvol::app {

namespace fs = std::filesystem;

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
  try {
    s.stepTerm = parseShadingStepTerm(a.shadingStep);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--shading-step: ") + e.what());
  }
  if (a.gradientThreshold && !(*a.gradientThreshold >= 0.0 && std::isfinite(*a.gradientThreshold)))
    throw UsageError("--gradient-threshold " + formatShort(*a.gradientThreshold) +
                     ": must be finite and >= 0 (a fraction of the data range per voxel; 0: no fade)");
  s.gradientThreshold = a.gradientThreshold;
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
  cmd->add_option("--tf", a.tf,
                  "Transfer function: a JSON file or a preset name (default: the "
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
                  "or ambient,diffuse,specular,shininess")
      ->capture_default_str();
  cmd->add_option("--shading-step", a.shadingStep,
                  "off: the unshaded bound's steps; median (or on): global and adaptive steps shrink where "
                  "shaded normals turn fast, by each macro-cell's opacity-weighted median turn rate; max: by its "
                  "largest (the worst case)")
      ->capture_default_str();
  cmd->add_option("--clip-box", a.clipBox,
                  "Keep only this box: X0,Y0,Z0,X1,Y1,Z1 in voxels, or world:X0,..,Z1 in world units");
  cmd->add_option("--clip-plane", a.clipPlanes,
                  "Keep the side A x + B y + C z + D >= 0 of a world-space plane 'A,B,C,D' (up to 6 times)")
      ->allow_extra_args(false);
  cmd->add_option("--gradient-threshold", a.gradientThreshold,
                  "Shading fades out below this |grad f|, a fraction of the data range per voxel (0: no fade); "
                  "default: the transfer function's gradient_threshold, else from the volume's noise");
  cmd->add_option("--light", a.light,
                  "Light direction towards the light: headlight, X,Y,Z in camera space (x right, y up, z towards "
                  "the viewer) or world:X,Y,Z")
      ->capture_default_str();
}

namespace {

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

}  // namespace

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
      throw UsageError("no --tf given and no preset matches volume '" + volume.name() + "' (presets: " + presetList() +
                       ")");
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
  if (a.projection == "perspective")
    projection = Projection::Perspective;
  else if (a.projection == "orthographic")
    projection = Projection::Orthographic;
  else
    throw UsageError("--projection '" + a.projection + "': must be perspective or orthographic");
  Camera camera =
      Camera::orbit(volume, v[0], v[1], double(size.x) / double(size.y), projection, a.fov, parseAxis(a.upAxis));
  return {volume, tf, tf2d, camera, size, tfPath};
}

std::vector<RolePath> sceneInputs(const SceneArgs& a, const Scene& scene) {
  // Every file the load read: a header pair's both halves, each slice of a stack or series, a
  // DICOMDIR and its references (Volume::inputFiles()).
  std::vector<RolePath> inputs{{"the volume", a.volume.path}, {"the volume's data file", scene.volume.dataFilePath()}};
  for (const RolePath& r : inputRoles("the volume", scene.volume.inputFiles())) inputs.push_back(r);
  inputs.push_back({"the camera", a.camera});
  inputs.push_back({"the transfer function", scene.tfPath});
  return inputs;
}

}  // namespace nyqvol::app
