// What render and compare share: the scene's options (volume, transfer function, camera, image
// size, shading, clipping) and the scene they load.
#pragma once

#include "volume_args.h"

#include <nyqvol/core/file_identity.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/render/volume_analysis.h>
#include <nyqvol/theory/transfer_function.h>
#include <nyqvol/theory/transfer_function_2d.h>

#include <CLI/CLI.hpp>

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace nyqvol::app {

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
  std::string shadingStep = "off";
  std::optional<double> gradientThreshold;  ///< --gradient-threshold (a fraction of the data range per voxel)
  std::string clipBox;
  std::vector<std::string> clipPlanes;
};

/// Registers the scene's options on `cmd` (VOLUME and its options among them); --size defaults to
/// `defaultSize`.
void addSceneOptions(CLI::App* cmd, SceneArgs& a, const std::string& defaultSize);

/// --clip-box X0,Y0,Z0,X1,Y1,Z1 (index space; world:... for world) and --clip-plane A,B,C,D (repeated).
ClipOptions clipFromArgs(const SceneArgs& a);

/// --shading auto|on|off|A,D,S,N and --light headlight|X,Y,Z|world:X,Y,Z.
ShadingOptions shadingFromArgs(const SceneArgs& a);

struct Scene {
  Volume volume;
  TransferFunction tf;  ///< 1D (a transparent stand-in when tf2d is set)
  std::optional<TransferFunction2D> tf2d;
  Camera camera;
  glm::ivec2 size;
  std::filesystem::path tfPath;  ///< the transfer function's file (a preset's too)
  RayCaster caster() const { return tf2d ? RayCaster(volume, *tf2d) : RayCaster(volume, tf); }
  /// The volume's and transfer function's derived data, configured before a RayCaster renders from it.
  std::shared_ptr<VolumeAnalysis> analysis() const {
    return tf2d ? std::make_shared<VolumeAnalysis>(volume, *tf2d) : std::make_shared<VolumeAnalysis>(volume, tf);
  }
  std::string tfName() const { return tf2d ? tf2d->name() : tf.name(); }
};

/// A volume with one voxel along an axis has a domain without thickness: every ray misses it, and
/// an empty image would look like a transfer-function mistake.
void checkRenderable(const Volume& volume, const std::string& path);

/// The volume, transfer function (--tf, else the volume's preset), camera and size the options name.
Scene loadScene(const SceneArgs& a);

/// The files a scene read, for the rule that no output replaces an input (file_identity.h).
std::vector<RolePath> sceneInputs(const SceneArgs& a, const Scene& scene);

}  // namespace nyqvol::app
