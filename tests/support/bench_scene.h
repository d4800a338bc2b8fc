/// @file bench_scene.h
/// The benchmarks' scenes: a bundled or synthetic volume, its transfer-function preset and the
/// orbit view of the README's and docs' pictures, so the numbers describe the images shown there; and the
/// NYQVOL_BENCH=small switch (what CI runs).
#pragma once

#include "support/files.h"

#include <nyqvol/data/volume.h>
#include <nyqvol/render/camera.h>

#include <cstdlib>
#include <functional>
#include <string>

namespace nyqvol::test {

/// NYQVOL_BENCH=small: the quick configuration CI runs.
inline bool smallConfig() {
  const char* v = std::getenv("NYQVOL_BENCH");
  return v && std::string(v) == "small";
}

struct Scene {
  std::string name;
  std::function<Volume()> volume;
  std::string preset;
  double azimuth, elevation;  ///< orbit view, degrees
  glm::dvec3 up;
};

inline Volume bundled(const std::string& file) { return loadVolume(dataFile(file)); }

inline Scene bundledScene(const std::string& name, const std::string& file, const std::string& preset, double azimuth,
                          double elevation, glm::dvec3 up) {
  return {name, [file] { return bundled(file); }, preset, azimuth, elevation, up};
}

inline Scene toothScene() { return bundledScene("tooth", "tooth_103x94x161_uint8.raw", "tooth", 90, 10, {0, 0, 1}); }
inline Scene hipipScene() { return bundledScene("hipip", "hipip_64x64x64_uint8.raw", "hipip", 30, 20, {0, 1, 0}); }
inline Scene neghipScene() { return bundledScene("neghip", "neghip_64x64x64_uint8.raw", "neghip", 30, 20, {0, 1, 0}); }
inline Scene headsqScene() { return bundledScene("headsq", "headsq.nhdr", "headsq", 150, 15, {0, 0, -1}); }
inline Scene cloudScene() {
  return bundledScene("wdas_cloud", "wdas_cloud_sixteenth.vdb", "wdas_cloud", 30, 10, {0, 1, 0});
}
inline Scene marschnerLobbScene(int n) {
  return {
      "marschner_lobb_" + std::to_string(n), [n] { return makeMarschnerLobb(n); }, "marschner_lobb", 30, 20, {0, 1, 0}};
}

/// The scene's orbit camera around the volume's world box (square image, 30 degree field of view).
inline Camera cameraFor(const Volume& volume, const Scene& scene) {
  const glm::dvec3 lo = glm::dvec3(volume.indexMin()), hi = glm::dvec3(volume.indexMin() + volume.dims() - 1);
  const glm::dvec3 wlo = glm::dvec3(volume.indexToWorld() * glm::dvec4(lo, 1.0));
  const glm::dvec3 whi = glm::dvec3(volume.indexToWorld() * glm::dvec4(hi, 1.0));
  return Camera::orbit(glm::min(wlo, whi), glm::max(wlo, whi), scene.azimuth, scene.elevation, 1.0,
                       Projection::Perspective, 30.0, scene.up);
}

}  // namespace nyqvol::test
