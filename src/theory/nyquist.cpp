#include <nyqvol/theory/nyquist.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace nyqvol {

namespace {

void requireNonNegative(double x, const char* what) {
  if (!(x >= 0.0)) throw std::invalid_argument(std::string(what) + " " + std::to_string(x) + ": must be >= 0");
}

void requirePositive(double x, const char* what) {
  if (!(x > 0.0) || !std::isfinite(x))
    throw std::invalid_argument(std::string(what) + " " + std::to_string(x) + ": must be positive and finite");
}

}  // namespace

double nyquistStep(double tfBandwidth, double maxDerivative, double oversampling) {
  requireNonNegative(tfBandwidth, "transfer-function bandwidth");
  requireNonNegative(maxDerivative, "max |f'|");
  requirePositive(oversampling, "oversampling");
  const double vh = tfBandwidth * maxDerivative;  // cycles per voxel (eq. 13)
  if (vh == 0.0) return std::numeric_limits<double>::infinity();
  return 1.0 / (2.0 * oversampling * vh);  // inf * anything stays inf; 1/inf = 0 never happens for finite q
}

double krausStep(double tfBandwidth, double dataBandwidth, double dataRange, double oversampling) {
  requireNonNegative(tfBandwidth, "transfer-function bandwidth");
  requireNonNegative(dataBandwidth, "data bandwidth");
  requireNonNegative(dataRange, "data range");
  requirePositive(oversampling, "oversampling");
  const double v = M_PI * dataBandwidth * tfBandwidth * dataRange;
  if (v == 0.0) return std::numeric_limits<double>::infinity();
  return 1.0 / (2.0 * oversampling * v);
}

double adaptiveStep(double tfBandwidth, double maxDerivative, double oversampling, double minStepVoxels,
                    double windowVoxels) {
  const double step = nyquistStep(tfBandwidth, maxDerivative, oversampling);
  // step is in [0, inf]; 0 only when v_h overflows to inf, which the clamp turns into the minimum.
  return std::clamp(step, minStepVoxels, windowVoxels);
}

double compositeFrequency(double dataBandwidth, double localTfBandwidth, double maxDerivative, bool constant) {
  requireNonNegative(dataBandwidth, "data bandwidth");
  requireNonNegative(localTfBandwidth, "local transfer-function bandwidth");
  requireNonNegative(maxDerivative, "max |f'|");
  if (constant) return 0.0;
  return std::max(dataBandwidth, localTfBandwidth * maxDerivative);
}

double compositeStep(double dataBandwidth, double localTfBandwidth, double maxDerivative, bool constant,
                     double oversampling, double minStepVoxels, double windowVoxels) {
  requirePositive(oversampling, "oversampling");
  if (constant) return std::numeric_limits<double>::infinity();
  return stepForFrequency(compositeFrequency(dataBandwidth, localTfBandwidth, maxDerivative, false), oversampling,
                          minStepVoxels, windowVoxels);
}

double stepForFrequency(double frequency, double oversampling, double minStepVoxels, double windowVoxels) {
  requirePositive(oversampling, "oversampling");
  requireNonNegative(frequency, "frequency");
  if (frequency == 0.0) return windowVoxels;
  return std::clamp(1.0 / (2.0 * oversampling * frequency), minStepVoxels, windowVoxels);
}

}  // namespace nyqvol
