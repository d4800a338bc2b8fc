#include <nyqvol/core/numeric.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/shading.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace nyqvol {

namespace {

WorldLight fromFrame(const Light& light, const glm::dvec3& right, const glm::dvec3& up, const glm::dvec3& forward) {
  const glm::dvec3& d = light.direction;
  if (!std::isfinite(d.x) || !std::isfinite(d.y) || !std::isfinite(d.z) || !(glm::length(d) > 0.0))
    throw std::invalid_argument("light direction (" + formatShort(d.x) + ", " + formatShort(d.y) + ", " +
                                formatShort(d.z) + "): must be a finite, non-zero vector");
  WorldLight w;
  w.l = glm::normalize(light.space == Light::Space::World ? d : d.x * right + d.y * up - d.z * forward);
  const glm::dvec3 sum = w.l - forward;  // l + v with v = -forward
  w.h = glm::length(sum) > 1e-12 ? glm::normalize(sum) : w.l;
  return w;
}

}  // namespace

WorldLight worldLight(const Light& light, const Camera& camera) {
  return fromFrame(light, camera.right(), camera.trueUp(), camera.forward());
}

WorldLight worldLight(const Light& light, const glm::dvec3& dir) {
  const glm::dvec3 forward = glm::normalize(dir);
  const glm::dvec3 up0 = std::abs(forward.y) > 0.999 ? glm::dvec3(0.0, 0.0, 1.0) : glm::dvec3(0.0, 1.0, 0.0);
  const glm::dvec3 right = glm::normalize(glm::cross(forward, up0));
  return fromFrame(light, right, glm::cross(right, forward), forward);
}

}  // namespace nyqvol
