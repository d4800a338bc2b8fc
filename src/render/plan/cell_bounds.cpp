// The per-cell adaptive bounds (cell_bounds.h) and the refinements' names
// (parseAdaptiveRefinements, ray_caster.h).
#include "render/plan/cell_bounds.h"

#include <nyqvol/core/numeric.h>
#include <nyqvol/render/empty_space.h>
#include <nyqvol/theory/nyquist.h>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace nyqvol {

namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

/// The refinements by name, in the order names list them.
struct RefinementName {
  const char* name;
  AdaptiveRefinement AdaptiveStep::*field;
  bool CellRefinements::*resolved;
};
constexpr RefinementName kRefinements[] = {
    {"cell-band", &AdaptiveStep::cellBand, &CellRefinements::cellBand},
    {"pow2", &AdaptiveStep::powerOfTwo, &CellRefinements::powerOfTwo},
    {"amplitude", &AdaptiveStep::amplitude, &CellRefinements::amplitude},
    {"balance", &AdaptiveStep::balance, &CellRefinements::balance},
    {"transmittance", &AdaptiveStep::transmittance, &CellRefinements::transmittance},
};

}  // namespace

CellRefinements defaultRefinements(AdaptiveBound bound) {
  CellRefinements r;
  if (bound == AdaptiveBound::Paper) return r;  // the paper's rule, as the paper states it
  // Measured on the bundled and the hold-out volumes (docs/theory.md, compare_bench "[.study]"):
  // the error balance wins on both (the geometric mean of the samples ratios against uniform
  // 0.942 -> 0.924 bundled, 0.915 -> 0.901 hold-outs, worst gaps smaller). The transmittance
  // widening wins more with it but is left to be asked for: a sort-last part cannot know the T
  // in front of it. The power-of-two steps cost samples (their rounding down) for some time; the
  // per-cell v_f and the amplitude widening lose on the potentials.
  r.balance = true;
  return r;
}

CellRefinements resolveRefinements(const AdaptiveStep& p) {
  CellRefinements r = defaultRefinements(p.bound);
  for (const RefinementName& n : kRefinements) {
    const AdaptiveRefinement v = p.*(n.field);
    if (v != AdaptiveRefinement::Auto) r.*(n.resolved) = v == AdaptiveRefinement::On;
  }
  return r;
}

std::string refinementsName(const CellRefinements& r) {
  std::string out;
  for (const RefinementName& n : kRefinements)
    if (r.*(n.resolved)) out += (out.empty() ? "" : ",") + std::string(n.name);
  return out.empty() ? "none" : out;
}

void parseAdaptiveRefinements(const std::string& list, AdaptiveStep& step) {
  for (const RefinementName& n : kRefinements) step.*(n.field) = AdaptiveRefinement::Auto;
  if (list == "auto") return;
  if (list == "none") {
    for (const RefinementName& n : kRefinements) step.*(n.field) = AdaptiveRefinement::Off;
    return;
  }
  std::size_t at = 0;
  for (;;) {
    const std::size_t comma = list.find(',', at);
    std::string item = list.substr(at, comma == std::string::npos ? std::string::npos : comma - at);
    const bool off = item.rfind("no-", 0) == 0;
    if (off) item = item.substr(3);
    bool found = false;
    for (const RefinementName& n : kRefinements)
      if (item == n.name) {
        step.*(n.field) = off ? AdaptiveRefinement::Off : AdaptiveRefinement::On;
        found = true;
      }
    if (!found)
      throw std::invalid_argument("adaptive refinement '" + list.substr(at, comma - at) +
                                  "': must be auto, none, or a list of cell-band, pow2, amplitude, balance, "
                                  "transmittance (each optionally no-)");
    if (comma == std::string::npos) break;
    at = comma + 1;
  }
}

std::string adaptiveRefinementsName(const AdaptiveStep& step) {
  std::string out;
  for (const RefinementName& n : kRefinements) {
    const AdaptiveRefinement v = step.*(n.field);
    if (v == AdaptiveRefinement::Auto) continue;
    out += (out.empty() ? "" : ",") + std::string(v == AdaptiveRefinement::Off ? "no-" : "") + n.name;
  }
  return out.empty() ? "auto" : out;
}

CellBoundRule cellBoundRule(const AdaptiveStep& p) {
  CellBoundRule rule;
  rule.bound = p.bound;
  rule.oversampling = p.oversampling;
  rule.minStepVoxels = p.minStepVoxels;
  rule.windowVoxels = double(p.windowVoxels);
  rule.refine = resolveRefinements(p);
  return rule;
}

double powerOfTwoStep(double s, double minStepVoxels, double windowVoxels) {
  if (!std::isfinite(s)) return s;
  double q = windowVoxels;
  while (q > s && q * 0.5 >= minStepVoxels) q *= 0.5;
  return q <= s ? q : s;
}

double balancedFrequency(double frequency) {
  if (!(frequency > 0.0) || std::isinf(frequency)) return frequency;
  return std::cbrt(frequency * frequency * kBalanceFrequency);
}

double amplitudeFactor(double variation, double reference) {
  if (!(variation > 0.0)) return kInfinity;
  return std::max(1.0, std::sqrt(reference / variation));
}

CellBound cellBound(const CellBoundRule& rule, glm::vec2 values, double maxGradient, double shading,
                    double cellDataBandwidth) {
  CellBound b;
  const CellRefinements& refine = rule.refine;
  if (rule.bound == AdaptiveBound::Paper) {
    // adaptiveStep(v_g, m) is stepForFrequency(v_g m), bit for bit; the shading term adds to
    // v_g m.
    b.frequency = rule.tfBandwidth * maxGradient;
    const double v = b.frequency + shading;
    b.step = stepForFrequency(refine.balance ? balancedFrequency(v) : v, rule.oversampling, rule.minStepVoxels,
                              rule.windowVoxels);
    if (refine.powerOfTwo) b.step = powerOfTwoStep(b.step, rule.minStepVoxels, rule.windowVoxels);
    return b;
  }
  const double lo = values.x, hi = values.y;
  b.constant = rule.rangeBandwidth->constantOver(lo, hi);
  b.localTfBandwidth = b.constant ? 0.0 : rule.rangeBandwidth->over(lo, hi);
  const double vf = refine.cellBand && cellDataBandwidth >= 0.0 ? cellDataBandwidth : rule.dataBandwidth;
  // compositeStep() is this with shading 0: +infinity for a constant cell, else the step for
  // compositeFrequency(). A shaded constant cell is stepped by its shading term alone.
  b.frequency = compositeFrequency(vf, b.localTfBandwidth, maxGradient, b.constant);
  if (b.constant && shading == 0.0) {
    b.step = kInfinity;
    return b;
  }
  const double v = b.frequency + shading;
  b.step = stepForFrequency(refine.balance ? balancedFrequency(v) : v, rule.oversampling, rule.minStepVoxels,
                            rule.windowVoxels);
  if (refine.amplitude && !b.constant) {
    const double widened =
        b.step * amplitudeFactor(rule.rangeBandwidth->variationOver(lo, hi), rule.rangeBandwidth->variation());
    b.step = std::min(widened, rule.windowVoxels);
  }
  if (refine.powerOfTwo) b.step = powerOfTwoStep(b.step, rule.minStepVoxels, rule.windowVoxels);
  return b;
}

namespace {

/// Sums of squared first and second differences along each axis over a box of voxels [lo, hi]
/// (inclusive, local indices): a second difference needs both neighbours inside the box.
struct DifferenceSums {
  double d1[3] = {0.0, 0.0, 0.0}, d2[3] = {0.0, 0.0, 0.0};
  /// The RMS frequency (cycles per voxel) of the largest axis; 0 without variation.
  double rmsFrequency() const {
    double best = 0.0;
    for (int a = 0; a < 3; ++a) {
      if (!(d1[a] > 0.0)) continue;
      const double s2 = std::min(1.0, d2[a] / (4.0 * d1[a]));
      best = std::max(best, std::asin(std::sqrt(s2)) / kPi);
    }
    return best;
  }
};

template <class T>
DifferenceSums differenceSums(const T* v, glm::ivec3 dims, glm::ivec3 lo, glm::ivec3 hi) {
  DifferenceSums s;
  const std::ptrdiff_t stride[3] = {1, dims.x, std::ptrdiff_t(dims.x) * dims.y};
  for (int k = lo.z; k <= hi.z; ++k)
    for (int j = lo.y; j <= hi.y; ++j)
      for (int i = lo.x; i <= hi.x; ++i) {
        const glm::ivec3 p(i, j, k);
        const std::ptrdiff_t at = i + j * stride[1] + k * stride[2];
        const double f = double(v[at]);
        for (int a = 0; a < 3; ++a) {
          if (p[a] + 1 > hi[a]) continue;
          const double next = double(v[at + stride[a]]);
          s.d1[a] += (next - f) * (next - f);
          if (p[a] - 1 < lo[a]) continue;
          const double second = next - 2.0 * f + double(v[at - stride[a]]);
          s.d2[a] += second * second;
        }
      }
  return s;
}

}  // namespace

std::vector<double> cellDataBandwidths(const DenseGrid& grid, glm::ivec3 cells, double boxBandwidth) {
  const std::size_t count = std::size_t(cells.x) * std::size_t(cells.y) * std::size_t(cells.z);
  std::vector<double> out(count, 0.0);
  grid.visit([&](const auto* v) {
    const glm::ivec3 last = grid.dims - 1;
    const double box = differenceSums(v, grid.dims, glm::ivec3(0), last).rmsFrequency();
    if (!(box > 0.0)) return;
    tbb::parallel_for(std::size_t(0), count, [&](std::size_t c) {
      const glm::ivec3 cell(int(c % std::size_t(cells.x)), int((c / std::size_t(cells.x)) % std::size_t(cells.y)),
                            int(c / (std::size_t(cells.x) * std::size_t(cells.y))));
      const glm::ivec3 lo = glm::max(cell * MacroCells::kCellVoxels - 1, glm::ivec3(0));
      const glm::ivec3 hi = glm::min((cell + 1) * MacroCells::kCellVoxels + 1, last);
      const double local = differenceSums(v, grid.dims, lo, hi).rmsFrequency();
      out[c] = std::min(0.5, boxBandwidth * local / box);
    });
  });
  return out;
}

}  // namespace nyqvol
