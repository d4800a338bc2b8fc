// summarizeSampling: what each step rule predicts for a volume, without rendering.
#include <nyqvol/render/sampling_summary.h>

#include "render/derived_cache.h"
#include "render/policy.h"

#include <nyqvol/theory/nyquist.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace nyqvol {

SamplingSummary summarizeSampling(const RayCaster& caster, double oversampling, int windowVoxels,
                                  double minStepVoxels, std::optional<double> tfBandwidth) {
  RenderOptions check;
  check.step = AdaptiveStep{oversampling, windowVoxels, minStepVoxels};
  check.tfBandwidth = tfBandwidth;
  validate(check);
  const Volume& volume = caster.volume();
  const glm::ivec3 lo = volume.indexMin(), hi = volume.indexMin() + volume.dims() - 1;
  const double diagonal = glm::length(glm::dvec3(hi - lo));
  SamplingSummary s;
  s.tfBandwidth = tfBandwidth ? *tfBandwidth : caster.tfBandwidth();
  s.maxGradient = caster.maxGradient();
  s.vh = s.tfBandwidth * s.maxGradient;
  s.globalStep = clampUniform(nyquistStep(s.tfBandwidth, s.maxGradient, oversampling), minStepVoxels, diagonal);
  s.dataBandwidth = caster.dataBandwidth();
  s.krausStep = clampUniform(krausStep(s.tfBandwidth, s.dataBandwidth, dataRange(volume), oversampling), minStepVoxels, diagonal);

  const auto filtered = caster.filteredGradient(adaptiveFilterWindow(windowVoxels));
  const auto acc = vdbGrid(*filtered).getConstAccessor();
  std::vector<float> values;
  values.reserve(std::size_t(volume.dims().x) * volume.dims().y * volume.dims().z);
  double inverseSteps = 0.0;
  for (int z = lo.z; z <= hi.z; ++z)
    for (int y = lo.y; y <= hi.y; ++y)
      for (int x = lo.x; x <= hi.x; ++x) {
        const float m = acc.getValue(openvdb::Coord(x, y, z));
        values.push_back(m);
        inverseSteps += 1.0 / adaptiveStep(s.tfBandwidth, m, oversampling, minStepVoxels, windowVoxels);
      }
  std::sort(values.begin(), values.end());
  const double fractions[5] = {0.0, 0.5, 0.9, 0.99, 1.0};
  for (int i = 0; i < 5; ++i)
    s.filteredPercentiles[i] = values[std::min(values.size() - 1, std::size_t(fractions[i] * double(values.size())))];
  s.adaptiveSamplesPerVoxel = inverseSteps / double(values.size());
  s.rayLengthVoxels = double(glm::max(glm::max(hi.x - lo.x, hi.y - lo.y), hi.z - lo.z));
  s.globalSamplesPerRay = std::ceil(s.rayLengthVoxels / s.globalStep);
  s.krausSamplesPerRay = std::ceil(s.rayLengthVoxels / s.krausStep);
  s.adaptiveSamplesPerRay = s.rayLengthVoxels * s.adaptiveSamplesPerVoxel;
  return s;
}

}  // namespace nyqvol
