#include <nyqvol/render/ray_caster.h>
#include <nyqvol/render/sampling_summary.h>
#include <nyqvol/theory/nyquist.h>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>

using namespace nyqvol;

TEST_CASE("the sampling summary's estimates are eq. 13 and the Kraus bound of the caster's own figures",
          "[sampling_summary]") {
  const Volume v = makeMarschnerLobb(33);
  const TransferFunction tf({{0.0, {1, 1, 1}, 0.0}, {0.5, {1, 0.5, 0.2}, 2.0}, {1.0, {1, 1, 1}, 0.0}}, {0, 1}, "tent");
  const RayCaster caster(v, tf);
  const double q = 2.0, minStep = 0.01;
  const SamplingSummary s = summarizeSampling(caster, q, 4, minStep);
  CHECK(s.tfBandwidth == Approx(caster.analysis().tfBandwidth()));
  CHECK(s.maxGradient == Approx(caster.analysis().maxGradient()));
  CHECK(s.vh == Approx(s.tfBandwidth * s.maxGradient));
  CHECK(s.globalStep == Approx(std::max(minStep, 1.0 / (2.0 * q * s.vh))));
  CHECK(s.dataBandwidth == Approx(caster.analysis().dataBandwidth()));
  CHECK(s.krausStep > 0.0);
  // Adaptive never samples more densely than the global step everywhere.
  CHECK(s.adaptiveSamplesPerRay <= s.globalSamplesPerRay * (1.0 + 1e-9));
  CHECK(s.emptyCells + s.constantCells + s.steppedCells > 0);
  // An override of v_g scales eq. 13 with it.
  const SamplingSummary doubled = summarizeSampling(caster, q, 4, minStep, 2.0 * s.tfBandwidth);
  CHECK(doubled.vh == Approx(2.0 * s.vh));
}
