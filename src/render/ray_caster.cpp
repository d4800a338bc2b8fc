#include <nyqvol/render/ray_caster.h>
#include <nyqvol/core/geometry.h>
#include <nyqvol/core/memory.h>
#include <nyqvol/render/empty_space.h>
#include <nyqvol/data/max_filter.h>
#include <nyqvol/theory/preintegration.h>
#include <nyqvol/theory/transfer_function_2d.h>
#include <nyqvol/data/sampler.h>

#include <nlohmann/json.hpp>
#include <openvdb/tools/Count.h>
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <mutex>
#include <tuple>

namespace nyqvol {

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kInf = std::numeric_limits<double>::infinity();

double secondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

/// Per-ray accumulation shared by all step policies: one segment of length len represented by
/// its midpoint sample, composited exactly for a constant (k, tau) segment.
struct Compositor {
  glm::dvec3 color{0.0};
  double transmittance = 1.0;
  double depth = 0.0;  ///< accumulated optical depth: alpha = -expm1(-depth) keeps tiny alphas

  void add(const TfSample& s, double len) {
    const double opticalDepth = double(s.extinction) * len;
    const double alpha = -std::expm1(-opticalDepth);
    color += transmittance * alpha * glm::dvec3(s.color);
    transmittance *= std::exp(-opticalDepth);
    depth += opticalDepth;
  }
  /// Output alpha 1 - T, computed so that optical depths below 1e-16 do not round to 0.
  double alpha() const { return -std::expm1(-depth); }
};

/// A ray in index space between its clipped entry and exit; t counts voxel lengths.
struct IndexRay {
  glm::dvec3 origin;
  glm::dvec3 direction;
  double t0 = 0.0, t1 = 0.0;
  double jitter = 1.0;  ///< fraction (0,1] of the first step; 1 = no jitter
};

/// Classification of a 2D transfer function: f from the value sampler, |grad f| by trilinear
/// interpolation of the (dense) gradient-magnitude grid at the same point.
struct Classify2D {
  const TransferFunction2D* tf;
  const DenseGrid* gradient;
};

template <class Sampler>
TfSample classifyAt(const TransferFunction& tf, const Sampler& sampler, const glm::dvec3& p) {
  return tf(sampler.value(p));
}
template <class Sampler>
TfSample classifyAt(const Classify2D& c, const Sampler& sampler, const glm::dvec3& p) {
  return (*c.tf)(sampler.value(p), DenseSampler(*c.gradient).value(p));
}

/// Samples one segment [a, b] at its midpoint and composites it; false once the ray is done.
template <class Sampler, class TF>
bool segment(const Sampler& sampler, const TF& tf, const IndexRay& ray, double a, double b,
             double earlyExit, Compositor& comp, RayResult& r) {
  const TfSample s = classifyAt(tf, sampler, ray.origin + ray.direction * (0.5 * (a + b)));
  ++r.samples;
  r.marchedLength += b - a;
  if (s.extinction > 0.0f) {
    ++r.samplesNonzero;
    comp.add(s, b - a);
    if (comp.transmittance < earlyExit) {
      r.terminatedEarly = true;
      return false;
    }
  }
  return true;
}

/// A resolved uniform march (uniform, global and kraus policies). Segment i spans
/// [b(i-1), b(i)] with b(i) = t0 + j step + i step, j the jitter fraction (the first segment is
/// j step long), computed from i rather than accumulated, so long rays do not drift.
/// Skipping (when `skip` is set) drops segments whose midpoint lies in an empty macro-cell, and
/// every later one whose midpoint lies before the ray leaves that cell: their samples have tau = 0,
/// which composites to exactly nothing, so the image is bit for bit the one without skipping.
struct UniformMarch {
  double step;
  template <class Sampler, class TF>
  void operator()(const Sampler& sampler, const TF& tf, const IndexRay& ray, double earlyExit,
                  const EmptySpaceSkipper* skip, Compositor& comp, RayResult& r) const {
    r.smallestStep = step;
    const double first = ray.jitter * step;
    const double base = ray.t0 + first;  // b(i) = base + i step
    for (std::uint64_t i = 0;; ++i) {
      const double a = i == 0 ? ray.t0 : base + double(i - 1) * step;
      if (!(a < ray.t1)) break;
      const double b = std::min(base + double(i) * step, ray.t1);
      if (!(b > a)) break;  // step below the resolution of t: nothing more to integrate
      if (skip) {
        glm::ivec3 cell;
        if (skip->emptyAt(ray.origin + ray.direction * (0.5 * (a + b)), cell)) {
          // Midpoint of segment k >= 1 is base + (k - 1/2) step; skip every k < j, where
          // j = floor(X + 1/2) with X = (exit - base) / step keeps midpoint(j - 1) <= exit - step.
          const double exit = skip->exitT(ray.origin, ray.direction, cell);
          const double x = (exit - base) / step;
          std::uint64_t j = i + 1;
          if (x > 0.5) j = std::max(j, std::uint64_t(std::floor(x + 0.5)));
          // The cell may reach past the ray's end: count only segments the ray has.
          const auto exists = [&](std::uint64_t k) { return k == 0 || base + double(k - 1) * step < ray.t1; };
          if (!exists(j - 1)) {
            const double y = (ray.t1 - base) / step;
            std::uint64_t last = y > 0.0 ? std::uint64_t(std::ceil(y)) : 0;
            while (last > i && !exists(last)) --last;
            while (exists(last + 1)) ++last;
            j = std::max(i + 1, last + 1);
          }
          const double next = std::min(base + double(j - 1) * step, ray.t1);
          r.samplesSkipped += j - i;
          r.skippedLength += next - a;
          i = j - 1;
          continue;
        }
      }
      if (!segment(sampler, tf, ray, a, b, earlyExit, comp, r)) break;
    }
  }
};

/// The §4.1 adaptive march (see AdaptiveStep for why two cell-max lookups bound each segment).
/// With skipping, a segment start inside an empty macro-cell jumps to where the ray leaves the
/// cell: the whole interval lies in the cell, so tau = 0 on it. Later sample positions then
/// differ from the unskipped march (both are valid adaptive discretisations).
template <class Lookup>
struct AdaptiveMarchT {
  const Lookup* lookupSource;
  glm::ivec3 lo, hi;
  double tfBandwidth, oversampling, minStep, window;

  double stepFor(double m) const { return adaptiveStep(tfBandwidth, m, oversampling, minStep, window); }

  template <class Sampler, class TF, class CellMax>
  void operator()(const Sampler& sampler, const TF& tf, const IndexRay& ray, double earlyExit,
                  const EmptySpaceSkipper* skip, Compositor& comp, RayResult& r, const CellMax& lookup) const {
    double a = ray.t0;
    double fraction = ray.jitter;
    r.smallestStep = kInf;
    while (a < ray.t1) {
      if (skip) {
        glm::ivec3 cell;
        const glm::dvec3 p = ray.origin + ray.direction * a;
        if (skip->emptyAt(p, cell)) {
          const double exit = std::min(skip->exitT(ray.origin, ray.direction, cell), ray.t1);
          if (exit > a) {
            r.skippedLength += exit - a;
            a = exit;
            continue;
          }
        }
      }
      // A guess from the segment start, then the bound from the guessed segment's midpoint; the
      // final segment lies inside the guessed one, which the midpoint lookup covers.
      const double guess = stepFor(lookup.cellMax(ray.origin + ray.direction * a));
      const double mid = lookup.cellMax(ray.origin + ray.direction * (a + 0.5 * std::min(guess, ray.t1 - a)));
      const double s = std::min(guess, stepFor(mid));
      r.smallestStep = std::min(r.smallestStep, s);
      const double b = std::min(a + fraction * s, ray.t1);
      fraction = 1.0;
      if (!(b > a)) break;
      if (!segment(sampler, tf, ray, a, b, earlyExit, comp, r)) break;
      a = b;
    }
  }
};
/// The pre-integrated march (PreintegratedStep): uniform segments, f at both ends, table lookup.
struct PreintegratedMarch {
  const PreintegrationTable* table;
  double step;
  template <class Sampler, class TF>
  void operator()(const Sampler& sampler, const TF&, const IndexRay& ray, double earlyExit,
                  const EmptySpaceSkipper*, Compositor& comp, RayResult& r) const {
    r.smallestStep = step;
    const double first = ray.jitter * step;
    const double base = ray.t0 + first;
    float front = sampler.value(ray.origin + ray.direction * ray.t0);
    ++r.samples;
    for (std::uint64_t i = 0;; ++i) {
      const double a = i == 0 ? ray.t0 : base + double(i - 1) * step;
      if (!(a < ray.t1)) break;
      const double b = std::min(base + double(i) * step, ray.t1);
      if (!(b > a)) break;
      const float back = sampler.value(ray.origin + ray.direction * b);
      ++r.samples;
      r.marchedLength += b - a;
      glm::vec4 seg = (*table)(front, back);
      front = back;
      if (seg.w <= 0.0f) continue;
      ++r.samplesNonzero;
      double alpha = seg.w;
      glm::dvec3 color(seg);
      const double len = b - a;
      if (len != step) {
        // Length-normalised approximation for a segment of another length: exact for constant
        // (k, tau), approximate otherwise.
        const double scaled = -std::expm1(std::log1p(-std::min(alpha, 1.0 - 1e-16)) * (len / step));
        color *= scaled / alpha;
        alpha = scaled;
      }
      comp.color += comp.transmittance * color;
      comp.transmittance *= 1.0 - alpha;
      comp.depth -= std::log1p(-std::min(alpha, 1.0 - 1e-16));
      if (comp.transmittance < earlyExit) {
        r.terminatedEarly = true;
        break;
      }
    }
  }
};

/// The §4.1 march for a 2D transfer function (§3.5): m1 bounds |df/ds| and m2 |d|grad f|/ds| over
/// the segment (the same two-lookup rule as AdaptiveMarchT, on the max-filtered |grad f| and
/// |grad |grad f|| grids), and the frequency is bounded by m1 B(1,0) + m2 B(0,1) with B the
/// eq. 21 bound of TransferFunction2D::eq21FrequencyBound — subadditive because B is a maximum
/// of a sum over theta, so this never falls below eq. 21 (tested).
struct Adaptive2DMarch {
  const DenseGrid* filteredGradient;
  const DenseGrid* filteredGradientGradient;
  double b10, b01;  ///< eq21FrequencyBound(1, 0) and (0, 1), cycles per voxel per unit of m
  double oversampling, minStep, window;

  double stepFor(double m1, double m2) const {
    const double v = m1 * b10 + m2 * b01;
    if (!(v > 0.0)) return window;
    return std::clamp(1.0 / (2.0 * oversampling * v), minStep, window);
  }

  template <class Sampler, class TF, class CellMax>
  void operator()(const Sampler& sampler, const TF& tf, const IndexRay& ray, double earlyExit,
                  const EmptySpaceSkipper*, Compositor& comp, RayResult& r, const CellMax& lookups) const {
    double a = ray.t0;
    double fraction = ray.jitter;
    r.smallestStep = kInf;
    while (a < ray.t1) {
      const glm::dvec3 p = ray.origin + ray.direction * a;
      const double guess = stepFor(lookups.first.cellMax(p), lookups.second.cellMax(p));
      const glm::dvec3 c = ray.origin + ray.direction * (a + 0.5 * std::min(guess, ray.t1 - a));
      const double s = std::min(guess, stepFor(lookups.first.cellMax(c), lookups.second.cellMax(c)));
      r.smallestStep = std::min(r.smallestStep, s);
      const double b = std::min(a + fraction * s, ray.t1);
      fraction = 1.0;
      if (!(b > a)) break;
      if (!segment(sampler, tf, ray, a, b, earlyExit, comp, r)) break;
      a = b;
    }
  }
};

using AdaptiveMarch = AdaptiveMarchT<openvdb::FloatGrid>;
using DenseAdaptiveMarch = AdaptiveMarchT<DenseGrid>;

std::optional<IndexRay> toIndexRay(const Volume& volume, const Ray& ray) {
  const glm::dmat4& m = volume.worldToIndex();
  IndexRay r;
  r.origin = glm::dvec3(m * glm::dvec4(ray.origin, 1.0));
  r.direction = glm::normalize(glm::dmat3(m) * ray.direction);
  const glm::dvec3 lo = glm::dvec3(volume.indexMin());
  const glm::dvec3 hi = glm::dvec3(volume.indexMin() + volume.dims() - 1);
  const auto span = clipRayToBox(r.origin, r.direction, lo, hi);
  if (!span) return std::nullopt;
  r.t0 = span->first;
  r.t1 = span->second;
  return r;
}

/// A fraction in (0, 1] from a pixel: a 64-bit integer hash (splitmix64), independent of threads.
double jitterFraction(glm::ivec2 pixel) {
  std::uint64_t z = (std::uint64_t(std::uint32_t(pixel.x)) << 32) ^ std::uint32_t(pixel.y);
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  z ^= z >> 31;
  return (double(z >> 11) + 1.0) * (1.0 / 9007199254740992.0);  // (0, 1]
}

struct TileStats {
  std::uint64_t raysHit = 0, raysTerminatedEarly = 0, samples = 0, samplesNonzero = 0, samplesSkipped = 0;
  double marchedLength = 0.0, skippedLength = 0.0;
  double smallestStep = kInf;
};

std::uint64_t domainVoxels(const Volume& v) {
  return std::uint64_t(v.dims().x) * std::uint64_t(v.dims().y) * std::uint64_t(v.dims().z);
}

/// The range R the Kraus bound scales v_g by (the bound is derived for data in [0, 1]).
double dataRange(const Volume& volume) { return double(volume.maxValue()) - double(volume.minValue()); }

double clampUniform(double step, double minStep, double diagonal) {
  return std::clamp(step, minStep, std::max(diagonal, minStep));
}

}  // namespace

struct RayCaster::Cache {
  std::mutex mutex;
  std::shared_ptr<const DenseGrid> dense;
  std::shared_ptr<const MacroCells> macroCells;
  openvdb::FloatGrid::ConstPtr gradient;
  std::map<int, openvdb::FloatGrid::ConstPtr> filtered;
  std::map<int, std::shared_ptr<const DenseGrid>> denseFiltered;
  std::map<std::tuple<double, int, double>, std::shared_ptr<const PreintegrationTable>> tables;
  std::shared_ptr<const DenseGrid> denseGradient;
  openvdb::FloatGrid::ConstPtr gradientGradient;
  std::map<int, std::shared_ptr<const DenseGrid>> denseFilteredGradientGradient;
  std::optional<double> tfBandwidth, dataBandwidth, maxGradient, maxGradientGradient;
};

std::string stepPolicyName(const StepPolicy& policy) {
  return std::visit([](const auto& p) -> std::string {
    using P = std::decay_t<decltype(p)>;
    if constexpr (std::is_same_v<P, UniformStep>) return "uniform";
    else if constexpr (std::is_same_v<P, GlobalNyquistStep>) return "global";
    else if constexpr (std::is_same_v<P, KrausStep>) return "kraus";
    else if constexpr (std::is_same_v<P, PreintegratedStep>) return "preintegrated";
    else return "adaptive";
  }, policy);
}

namespace {

void requirePositiveOption(double x, const std::string& what) {
  if (!(x > 0.0) || !std::isfinite(x))
    throw std::invalid_argument(what + " " + std::to_string(x) + ": must be a positive, finite number");
}

}  // namespace

void validate(const RenderOptions& options) {
  std::visit([](const auto& p) {
    using P = std::decay_t<decltype(p)>;
    if constexpr (std::is_same_v<P, UniformStep>) {
      requirePositiveOption(p.stepVoxels, "step (voxels)");
    } else if constexpr (std::is_same_v<P, PreintegratedStep>) {
      requirePositiveOption(p.stepVoxels, "step (voxels)");
      requirePositiveOption(p.tableOversampling, "table oversampling");
      if (p.tableResolution < 2 || p.tableResolution > kMaxPreintegrationResolution)
        throw std::invalid_argument("table resolution " + std::to_string(p.tableResolution) + ": must be from 2 to " +
                                    std::to_string(kMaxPreintegrationResolution));
    } else {
      requirePositiveOption(p.oversampling, "oversampling");
      requirePositiveOption(p.minStepVoxels, "min step (voxels)");
      if constexpr (std::is_same_v<P, AdaptiveStep>) {
        if (p.windowVoxels < 1 || p.windowVoxels > kMaxWindowVoxels)
          throw std::invalid_argument("window " + std::to_string(p.windowVoxels) + ": must be from 1 to " +
                                      std::to_string(kMaxWindowVoxels) + " voxels");
        if (p.minStepVoxels > p.windowVoxels)
          throw std::invalid_argument("min step " + std::to_string(p.minStepVoxels) + ": must not exceed the window (" +
                                      std::to_string(p.windowVoxels) + " voxels)");
      }
    }
  }, options.step);
  if (options.tfBandwidth && !(*options.tfBandwidth >= 0.0 && std::isfinite(*options.tfBandwidth)))
    throw std::invalid_argument("transfer-function bandwidth " + std::to_string(*options.tfBandwidth) +
                                ": must be finite and >= 0 (cycles per data unit)");
  if (!(options.earlyExitThreshold >= 0.0 && options.earlyExitThreshold < 1.0))
    throw std::invalid_argument("early-exit threshold " + std::to_string(options.earlyExitThreshold) +
                                ": must be in [0, 1) (0 turns early termination off)");
  if (options.threads < 0)
    throw std::invalid_argument("threads " + std::to_string(options.threads) +
                                ": must be >= 0 (0 = all hardware threads)");
  if (options.tileSize < 1)
    throw std::invalid_argument("tile size " + std::to_string(options.tileSize) + ": must be >= 1");
  if (!(options.maxSamples >= 0.0))
    throw std::invalid_argument("max samples " + std::to_string(options.maxSamples) +
                                ": must be >= 0 (0 = no limit)");
}

void checkSamples(double samples, double limit, const std::string& what) {
  if (!(limit > 0.0) || std::isinf(limit) || samples <= limit) return;
  char buf[200];
  std::snprintf(buf, sizeof buf,
                ": about %.3g samples, more than the limit %.3g (RenderOptions::maxSamples; raise it with "
                "--max-samples, 0 = no limit)",
                samples, limit);
  throw std::invalid_argument(what + buf);
}

int effectiveThreads(int requested) {
  // TBB runs at most max_allowed_parallelism threads (the hardware's unless a global_control
  // lowers it), whatever an arena asks for: report that, not the request.
  const int allowed = int(std::min<std::size_t>(
      tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism), 1u << 30));
  const int automatic = std::min(tbb::info::default_concurrency(), allowed);
  if (requested <= 0) return std::max(1, automatic);
  return std::max(1, std::min(requested, allowed));
}

RayCaster::RayCaster(Volume volume, TransferFunction transferFunction)
    : mVolume(std::move(volume)), mTransferFunction(std::move(transferFunction)),
      mCache(std::make_shared<Cache>()) {}

RayCaster::RayCaster(Volume volume, TransferFunction2D transferFunction)
    : mVolume(std::move(volume)),
      // The 1D slot holds a transparent stand-in; every path checks transferFunction2D() first.
      mTransferFunction({{0.0, {0.0f, 0.0f, 0.0f}, 0.0}}, {0.0, 1.0}, transferFunction.name()),
      mTransferFunction2D(std::make_shared<const TransferFunction2D>(std::move(transferFunction))),
      mCache(std::make_shared<Cache>()) {}

std::shared_ptr<const DenseGrid> RayCaster::denseGradient() const {
  const auto gradient = gradientMagnitude();
  std::lock_guard<std::mutex> lock(mCache->mutex);
  if (!mCache->denseGradient)
    mCache->denseGradient = std::make_shared<const DenseGrid>(denseCopy(*gradient, mVolume.indexMin(), mVolume.dims()));
  return mCache->denseGradient;
}

openvdb::FloatGrid::ConstPtr RayCaster::gradientOfGradient() const {
  const auto gradient = gradientMagnitude();
  std::lock_guard<std::mutex> lock(mCache->mutex);
  if (!mCache->gradientGradient) {
    const glm::ivec3 lo = mVolume.indexMin(), hi = mVolume.indexMin() + mVolume.dims() - 1;
    const Volume g = volumeFromGrid(gradient->deepCopy(), mVolume.name() + "_gradient",
                                    openvdb::CoordBBox(openvdb::Coord(lo.x, lo.y, lo.z), openvdb::Coord(hi.x, hi.y, hi.z)));
    mCache->gradientGradient = gradientMagnitudeGrid(g);
  }
  return mCache->gradientGradient;
}

double RayCaster::maxGradientGradient() const {
  const openvdb::FloatGrid::ConstPtr gg = gradientOfGradient();
  std::lock_guard<std::mutex> lock(mCache->mutex);
  if (!mCache->maxGradientGradient)
    mCache->maxGradientGradient = std::max(0.0, double(openvdb::tools::minMax(gg->tree()).max()));
  return *mCache->maxGradientGradient;
}

std::shared_ptr<const DenseGrid> RayCaster::denseFilteredGradientGradient(int filterWindowVoxels) const {
  const auto gg = gradientOfGradient();
  const glm::ivec3 lo = mVolume.indexMin(), hi = mVolume.indexMin() + mVolume.dims() - 1;
  std::lock_guard<std::mutex> lock(mCache->mutex);
  auto& slot = mCache->denseFilteredGradientGradient[filterWindowVoxels];
  if (!slot) {
    const auto filtered = maxFilter(*gg, openvdb::CoordBBox(openvdb::Coord(lo.x, lo.y, lo.z), openvdb::Coord(hi.x, hi.y, hi.z)),
                                    filterWindowVoxels);
    slot = std::make_shared<const DenseGrid>(denseCopy(*filtered, mVolume.indexMin(), mVolume.dims()));
  }
  return slot;
}

openvdb::FloatGrid::ConstPtr RayCaster::gradientMagnitude() const {
  std::lock_guard<std::mutex> lock(mCache->mutex);
  if (!mCache->gradient) mCache->gradient = gradientMagnitudeGrid(mVolume);
  return mCache->gradient;
}

openvdb::FloatGrid::ConstPtr RayCaster::filteredGradient(int windowVoxels) const {
  const openvdb::FloatGrid::ConstPtr gradient = gradientMagnitude();
  std::lock_guard<std::mutex> lock(mCache->mutex);
  auto& slot = mCache->filtered[windowVoxels];
  if (!slot) {
    const glm::ivec3 lo = mVolume.indexMin(), hi = mVolume.indexMin() + mVolume.dims() - 1;
    slot = maxFilter(*gradient, openvdb::CoordBBox(openvdb::Coord(lo.x, lo.y, lo.z), openvdb::Coord(hi.x, hi.y, hi.z)),
                     windowVoxels);
  }
  return slot;
}

std::shared_ptr<const DenseGrid> RayCaster::denseVolume() const {
  std::lock_guard<std::mutex> lock(mCache->mutex);
  if (!mCache->dense) mCache->dense = std::make_shared<const DenseGrid>(denseCopy(mVolume));
  return mCache->dense;
}

std::shared_ptr<const MacroCells> RayCaster::macroCells() const {
  const auto dense = denseVolume();
  std::lock_guard<std::mutex> lock(mCache->mutex);
  if (!mCache->macroCells) mCache->macroCells = std::make_shared<const MacroCells>(*dense);
  return mCache->macroCells;
}

std::shared_ptr<const DenseGrid> RayCaster::denseFilteredGradient(int windowVoxels) const {
  const auto filtered = filteredGradient(windowVoxels);
  std::lock_guard<std::mutex> lock(mCache->mutex);
  auto& slot = mCache->denseFiltered[windowVoxels];
  if (!slot) slot = std::make_shared<const DenseGrid>(denseCopy(*filtered, mVolume.indexMin(), mVolume.dims()));
  return slot;
}

std::shared_ptr<const PreintegrationTable> RayCaster::preintegrationTable(const PreintegratedStep& step) const {
  const double vg = tfBandwidth();
  std::lock_guard<std::mutex> lock(mCache->mutex);
  auto& slot = mCache->tables[{step.stepVoxels, step.tableResolution, step.tableOversampling}];
  if (!slot) {
    PreintegrationOptions o;
    o.resolution = step.tableResolution;
    o.oversampling = step.tableOversampling;
    o.tfBandwidth = vg;
    slot = std::make_shared<const PreintegrationTable>(mTransferFunction, step.stepVoxels, o);
  }
  return slot;
}

double RayCaster::tfBandwidth() const {
  std::lock_guard<std::mutex> lock(mCache->mutex);
  if (!mCache->tfBandwidth) mCache->tfBandwidth = transferFunctionBandwidth(mTransferFunction);
  return *mCache->tfBandwidth;
}

double RayCaster::dataBandwidth() const {
  std::lock_guard<std::mutex> lock(mCache->mutex);
  if (!mCache->dataBandwidth) mCache->dataBandwidth = nyqvol::dataBandwidth(mVolume);
  return *mCache->dataBandwidth;
}

double RayCaster::maxGradient() const {
  const openvdb::FloatGrid::ConstPtr gradient = gradientMagnitude();
  std::lock_guard<std::mutex> lock(mCache->mutex);
  if (!mCache->maxGradient) mCache->maxGradient = std::max(0.0, double(openvdb::tools::minMax(gradient->tree()).max()));
  return *mCache->maxGradient;
}

namespace {

/// What a StepPolicy resolves to for one render: a concrete march (holding what it reads).
using Resolved = std::variant<UniformMarch, AdaptiveMarch, DenseAdaptiveMarch, PreintegratedMarch, Adaptive2DMarch>;
struct ResolvedPolicy {
  Resolved march;
  openvdb::FloatGrid::ConstPtr filtered;           ///< keeps AdaptiveMarch's grid alive
  std::shared_ptr<const DenseGrid> denseFiltered;  ///< keeps DenseAdaptiveMarch's grid alive
  std::shared_ptr<const DenseGrid> dense;          ///< the dense volume (dense sampler)
  std::shared_ptr<const MacroCells> macroCells;
  std::shared_ptr<const PreintegrationTable> table;  ///< keeps PreintegratedMarch's table alive
  std::shared_ptr<const DenseGrid> denseGradient, denseFilteredGradientGradient;  ///< 2D transfer functions
  std::vector<std::uint8_t> empty;                 ///< per macro-cell, for this transfer function
  EmptySpaceSkipper skipper;
  bool skip = false;
};

double domainDiagonal(const Volume& volume) {
  return glm::length(glm::dvec3(volume.dims() - 1));
}

/// The uniform step global (eq. 13) sampling resolves to; for a 2D transfer function the box
/// reading of eq. 21 (TransferFunction2D::boxFrequency), equal to eq. 13 for a value-only one.
double globalStepVoxels(const RayCaster& caster, const GlobalNyquistStep& p, double tfBandwidth) {
  const double diagonal = domainDiagonal(caster.volume());
  if (const TransferFunction2D* tf2 = caster.transferFunction2D()) {
    const double v = tf2->boxFrequency(caster.maxGradient(), caster.maxGradientGradient());
    return clampUniform(v > 0.0 ? 1.0 / (2.0 * p.oversampling * v) : kInf, p.minStepVoxels, diagonal);
  }
  return clampUniform(nyquistStep(tfBandwidth, caster.maxGradient(), p.oversampling), p.minStepVoxels, diagonal);
}

double krausStepVoxels(const RayCaster& caster, const KrausStep& p, double tfBandwidth) {
  return clampUniform(krausStep(tfBandwidth, caster.dataBandwidth(), dataRange(caster.volume()), p.oversampling),
                      p.minStepVoxels, domainDiagonal(caster.volume()));
}

/// v_g a 1D render uses: the override, else the transfer function's.
double renderTfBandwidth(const RayCaster& caster, const RenderOptions& options) {
  return options.tfBandwidth ? *options.tfBandwidth : caster.tfBandwidth();
}

std::string number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

/// The smallest segment a policy can take, and what sets it (naming the option, library and CLI).
struct SmallestStep {
  double stepVoxels = 0.0;
  double perRay = 2.0;  ///< samples a ray may take beyond length / step: its first and last segments
  std::string what;
};

SmallestStep smallestStep(const RayCaster& caster, const RenderOptions& options, bool tight) {
  SmallestStep out;
  std::visit([&](const auto& p) {
    using P = std::decay_t<decltype(p)>;
    if constexpr (std::is_same_v<P, UniformStep>) {
      out.stepVoxels = p.stepVoxels;
      out.what = "step " + number(p.stepVoxels) + " voxels (UniformStep::stepVoxels, --step)";
    } else if constexpr (std::is_same_v<P, PreintegratedStep>) {
      out.stepVoxels = p.stepVoxels;
      out.perRay = 3.0;  // f at the front of the first segment too
      out.what = "pre-integrated step " + number(p.stepVoxels) + " voxels (PreintegratedStep::stepVoxels, --step)";
    } else {
      const std::string q = "oversampling " + number(p.oversampling) + " (--oversample)";
      const std::string minStep = "min step " + number(p.minStepVoxels) + " voxels (--min-step)";
      out.stepVoxels = p.minStepVoxels;
      out.what = stepPolicyName(options.step) + " steps down to the " + minStep;
      if (!tight) return;
      if constexpr (std::is_same_v<P, GlobalNyquistStep>) {
        out.stepVoxels = globalStepVoxels(caster, p, renderTfBandwidth(caster, options));
        out.what = "global step " + number(out.stepVoxels) + " voxels from " + q + ", at least the " + minStep;
      } else if constexpr (std::is_same_v<P, KrausStep>) {
        out.stepVoxels = krausStepVoxels(caster, p, renderTfBandwidth(caster, options));
        out.what = "kraus step " + number(out.stepVoxels) + " voxels from " + q + ", at least the " + minStep;
      } else {
        // Every adaptive segment bounds max|f'| over it by at most the largest gradient (the
        // max-filtered grid's values are the gradient grid's), so no step is below the step for it.
        const double window = double(p.windowVoxels);
        if (const TransferFunction2D* tf2 = caster.transferFunction2D()) {
          const double v = caster.maxGradient() * tf2->eq21FrequencyBound(1.0, 0.0) +
                           caster.maxGradientGradient() * tf2->eq21FrequencyBound(0.0, 1.0);
          out.stepVoxels = v > 0.0 ? std::clamp(1.0 / (2.0 * p.oversampling * v), p.minStepVoxels, window) : window;
        } else {
          out.stepVoxels = adaptiveStep(renderTfBandwidth(caster, options), caster.maxGradient(), p.oversampling,
                                        p.minStepVoxels, window);
        }
        out.what = "adaptive steps down to " + number(out.stepVoxels) + " voxels from " + q + ", at least the " +
                   minStep;
      }
    }
  }, options.step);
  return out;
}

/// Rays that may meet the domain box and their summed length inside it, voxels.
struct RayLengths {
  double rays = 0.0;
  double lengthVoxels = 0.0;
};

/// Every ray counted with the box's diagonal, the longest chord it has.
RayLengths quickRayLengths(const Volume& volume, int width, int height) {
  const double rays = double(width) * double(height);
  return {rays, rays * domainDiagonal(volume)};
}

/// Each pixel's ray clipped to the box; rows summed in order, so the sum does not depend on threads.
RayLengths tightRayLengths(const Volume& volume, const Camera& camera, int width, int height, int threads) {
  std::vector<RayLengths> rows(static_cast<std::size_t>(height));
  tbb::task_arena arena(effectiveThreads(threads));
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, height), [&](const tbb::blocked_range<int>& range) {
      for (int y = range.begin(); y != range.end(); ++y) {
        RayLengths& row = rows[std::size_t(y)];
        for (int x = 0; x < width; ++x)
          if (const auto ray = toIndexRay(volume, camera.ray(x + 0.5, y + 0.5, width, height))) {
            row.rays += 1.0;
            row.lengthVoxels += ray->t1 - ray->t0;
          }
      }
    });
  });
  RayLengths all;
  for (const RayLengths& row : rows) {
    all.rays += row.rays;
    all.lengthVoxels += row.lengthVoxels;
  }
  return all;
}

/// Segments of a ray of length L at steps >= d: the first (jitter-shortened) one, ceil((L - first) / d)
/// more; the relative slack covers the rounding of t.
double samplesFor(const RayLengths& rays, const SmallestStep& step) {
  return rays.lengthVoxels / step.stepVoxels * (1.0 + 1e-9) + step.perRay * rays.rays;
}

/// The transfer-function samples a PreintegrationTable build takes: entry (i, j) integrates with
/// max(1, ceil(|v_j - v_i| / dv)) sub-steps, at most kMaxPreintegrationSubSteps, dv = 1 / (2 q v_g)
/// over the function's value range (preintegration.h); summed by span |i - j|, O(resolution).
double tableSubSteps(const TransferFunction& tf, const PreintegratedStep& p, double tfBandwidth) {
  const std::vector<TfPoint>& points = tf.points();
  const double lo = std::min(tf.domain()[0], points.front().value);
  const double hi = std::max(tf.domain()[1], points.back().value);
  const double spacing = (hi > lo ? hi - lo : 1.0) / double(p.tableResolution - 1);
  const double valueStep = tfBandwidth > 0.0 ? 1.0 / (2.0 * p.tableOversampling * tfBandwidth) : kInf;
  const double res = double(p.tableResolution);
  double total = res;  // the diagonal: one sub-step each
  for (int d = 1; d < p.tableResolution; ++d) {
    const double n = std::isfinite(valueStep) ? std::ceil(double(d) * spacing / valueStep * (1.0 + 1e-12)) : 1.0;
    total += 2.0 * (res - double(d)) * std::clamp(n, 1.0, double(kMaxPreintegrationSubSteps));
  }
  return total;
}

/// Builds the derived data a policy needs (v_g, gradients, filters) and fills the policy's fields
/// of stats; done once per render, never per sample.
ResolvedPolicy resolvePolicy(const RayCaster& caster, const RenderOptions& options, RenderStats& stats) {
  const Volume& volume = caster.volume();
  const glm::ivec3 lo = volume.indexMin(), hi = volume.indexMin() + volume.dims() - 1;
  ResolvedPolicy out;
  out.march = UniformMarch{0.0};
  if (const TransferFunction2D* tf2 = caster.transferFunction2D()) {
    // 2D transfer functions read |grad f| from a dense grid, so they take the dense path.
    if (domainVoxels(volume) > kMaxDenseVoxels)
      throw std::invalid_argument("2D transfer function on '" + volume.name() + "': its domain of " +
                                  std::to_string(domainVoxels(volume)) + " voxels is too large for the dense "
                                  "gradient grid (limit " + std::to_string(kMaxDenseVoxels) + ")");
    out.dense = caster.denseVolume();
    out.denseGradient = caster.denseGradient();
    stats.sampler = "dense";
    stats.tfBandwidth = tf2->axisBandwidths()[0];
    std::visit([&](const auto& p) {
      using P = std::decay_t<decltype(p)>;
      if constexpr (std::is_same_v<P, UniformStep>) {
        stats.stepVoxels = p.stepVoxels;
        out.march = UniformMarch{p.stepVoxels};
      } else if constexpr (std::is_same_v<P, GlobalNyquistStep>) {
        stats.oversampling = p.oversampling;
        stats.minStepVoxels = p.minStepVoxels;
        stats.maxGradient = caster.maxGradient();
        // The box reading of eq. 21 (TransferFunction2D::boxFrequency): exact over the directions
        // f' can take, equal to eq. 13 for a value-only function; computed once per render.
        stats.stepVoxels = globalStepVoxels(caster, p, stats.tfBandwidth);
        out.march = UniformMarch{stats.stepVoxels};
      } else if constexpr (std::is_same_v<P, AdaptiveStep>) {
        stats.oversampling = p.oversampling;
        stats.minStepVoxels = p.minStepVoxels;
        stats.windowVoxels = p.windowVoxels;
        stats.maxGradient = caster.maxGradient();
        const int filterWindow = adaptiveFilterWindow(p.windowVoxels);
        out.denseFiltered = caster.denseFilteredGradient(filterWindow);
        out.denseFilteredGradientGradient = caster.denseFilteredGradientGradient(filterWindow);
        out.march = Adaptive2DMarch{out.denseFiltered.get(), out.denseFilteredGradientGradient.get(),
                                    tf2->eq21FrequencyBound(1.0, 0.0), tf2->eq21FrequencyBound(0.0, 1.0),
                                    p.oversampling, p.minStepVoxels, double(p.windowVoxels)};
      } else {
        throw std::invalid_argument("sampling '" + stepPolicyName(options.step) +
                                    "' needs a 1D transfer function (2D ones support uniform, global and adaptive)");
      }
    }, options.step);
    return out;
  }
  // A sparse .vdb may span a huge box with few active voxels: the dense paths (dense sampler,
  // macro-cells, the adaptive max filter) would allocate the box, so above kMaxDenseVoxels the
  // render falls back to the tree and leaves skipping out; adaptive needs the dense filter.
  const bool fitsDense = domainVoxels(volume) <= kMaxDenseVoxels;
  const bool dense = options.sampler == SamplerKind::Dense && fitsDense;
  if ((std::holds_alternative<AdaptiveStep>(options.step) || std::holds_alternative<KrausStep>(options.step)) &&
      !fitsDense)
    throw std::invalid_argument(stepPolicyName(options.step) + " sampling of '" + volume.name() + "': its domain of " +
                                std::to_string(domainVoxels(volume)) + " voxels exceeds the " +
                                std::to_string(kMaxDenseVoxels) + " its dense analysis can hold; use uniform or global sampling");
  std::visit([&](const auto& p) {
    using P = std::decay_t<decltype(p)>;
    if constexpr (std::is_same_v<P, UniformStep>) {
      stats.stepVoxels = p.stepVoxels;
      out.march = UniformMarch{p.stepVoxels};
    } else if constexpr (std::is_same_v<P, PreintegratedStep>) {
      stats.stepVoxels = p.stepVoxels;
      stats.oversampling = p.tableOversampling;
      out.table = caster.preintegrationTable(p);
      stats.tableSeconds = out.table->buildSeconds();
      stats.tableBytes = out.table->memoryBytes();
      stats.tfBandwidth = out.table->tfBandwidth();
      out.march = PreintegratedMarch{out.table.get(), p.stepVoxels};
    } else {
      stats.oversampling = p.oversampling;
      stats.minStepVoxels = p.minStepVoxels;
      stats.tfBandwidth = renderTfBandwidth(caster, options);
      if constexpr (std::is_same_v<P, GlobalNyquistStep>) {
        stats.maxGradient = caster.maxGradient();
        stats.stepVoxels = globalStepVoxels(caster, p, stats.tfBandwidth);
        out.march = UniformMarch{stats.stepVoxels};
      } else if constexpr (std::is_same_v<P, KrausStep>) {
        stats.dataBandwidth = caster.dataBandwidth();
        stats.stepVoxels = krausStepVoxels(caster, p, stats.tfBandwidth);
        out.march = UniformMarch{stats.stepVoxels};
      } else {
        stats.windowVoxels = p.windowVoxels;
        stats.maxGradient = caster.maxGradient();
        const int filterWindow = adaptiveFilterWindow(p.windowVoxels);
        if (dense) {
          out.denseFiltered = caster.denseFilteredGradient(filterWindow);
          out.march = DenseAdaptiveMarch{out.denseFiltered.get(), lo, hi, stats.tfBandwidth, p.oversampling,
                                         p.minStepVoxels, double(p.windowVoxels)};
        } else {
          out.filtered = caster.filteredGradient(filterWindow);
          out.march = AdaptiveMarch{out.filtered.get(), lo, hi, stats.tfBandwidth, p.oversampling, p.minStepVoxels,
                                    double(p.windowVoxels)};
        }
      }
    }
  }, options.step);
  if (dense) out.dense = caster.denseVolume();
  if (options.skipEmpty && fitsDense && !std::holds_alternative<PreintegratedStep>(options.step)) {
    // Only the classification depends on the transfer function; the cells are kept per volume.
    out.macroCells = caster.macroCells();
    out.empty = out.macroCells->classify(caster.transferFunction());
    out.skipper = {out.empty.data(), out.macroCells->cells(), glm::dvec3(out.macroCells->lo())};
    out.skip = true;
  }
  stats.sampler = dense ? "dense" : "openvdb";
  stats.skipping = out.skip;
  return out;
}

/// Per-task query state for a march kind: the value sampler, and for adaptive the cell-max lookup.
template <class March>
struct LookupFor {
  using Type = CellMaxSampler;
};
template <>
struct LookupFor<DenseAdaptiveMarch> {
  using Type = DenseCellMaxSampler;
};
template <>
struct LookupFor<Adaptive2DMarch> {
  using Type = std::pair<DenseCellMaxSampler, DenseCellMaxSampler>;
};

template <class March, class ValueSampler>
struct TaskSamplers {
  TaskSamplers(const ValueSampler& v, const March& march) : value(v) {
    if constexpr (std::is_same_v<March, AdaptiveMarch>) lookup.emplace(*march.lookupSource, march.lo, march.hi);
    if constexpr (std::is_same_v<March, DenseAdaptiveMarch>) lookup.emplace(*march.lookupSource);
    if constexpr (std::is_same_v<March, Adaptive2DMarch>)
      lookup.emplace(DenseCellMaxSampler(*march.filteredGradient), DenseCellMaxSampler(*march.filteredGradientGradient));
  }
  ValueSampler value;
  std::optional<typename LookupFor<March>::Type> lookup;
};

template <class March, class ValueSampler, class TF>
RayResult traceWith(const March& march, const TaskSamplers<March, ValueSampler>& samplers, const TF& tf,
                    IndexRay ray, const RenderOptions& options, const EmptySpaceSkipper* skip, glm::ivec2 pixel) {
  RayResult r;
  r.hit = true;
  if (options.jitter) ray.jitter = jitterFraction(pixel);
  Compositor comp;
  if constexpr (std::is_same_v<March, UniformMarch> || std::is_same_v<March, PreintegratedMarch>)
    march(samplers.value, tf, ray, options.earlyExitThreshold, skip, comp, r);
  else
    march(samplers.value, tf, ray, options.earlyExitThreshold, skip, comp, r, *samplers.lookup);
  r.rgba = glm::vec4(glm::vec3(comp.color), float(comp.alpha()));
  return r;
}

/// Calls f(march, valueSamplerFactory, classifier) once for the resolved march, sampler kind and
/// transfer-function kind: the only dispatch of a render.
template <class F>
void dispatch(const ResolvedPolicy& policy, const RayCaster& caster, F&& f) {
  std::visit([&](const auto& march) {
    auto withTf = [&](auto makeSampler) {
      if (const TransferFunction2D* tf2 = caster.transferFunction2D())
        f(march, makeSampler, Classify2D{tf2, policy.denseGradient.get()});
      else
        f(march, makeSampler, caster.transferFunction());
    };
    if (policy.dense) {
      const DenseGrid* grid = policy.dense.get();
      withTf([grid] { return DenseSampler(*grid); });
    } else {
      const Volume* volume = &caster.volume();
      withTf([volume] { return VdbSampler(*volume); });
    }
  }, policy.march);
}

}  // namespace

RayResult RayCaster::traceRay(const Ray& worldRay, const RenderOptions& options, glm::ivec2 pixel) const {
  validate(options);
  const auto ray = toIndexRay(mVolume, worldRay);
  if (ray && options.maxSamples > 0.0) {
    // The work bound of render() for this one ray.
    const RayLengths one{1.0, ray->t1 - ray->t0};
    if (samplesFor(one, smallestStep(*this, options, false)) > options.maxSamples) {
      const SmallestStep step = smallestStep(*this, options, true);
      checkSamples(samplesFor(one, step), options.maxSamples, step.what + " for a ray through '" + mVolume.name() + "'");
    }
  }
  RenderStats stats;
  const ResolvedPolicy policy = resolvePolicy(*this, options, stats);
  if (!ray) return {};
  RayResult result;
  dispatch(policy, *this, [&](const auto& march, auto makeSampler, const auto& tf) {
    using M = std::decay_t<decltype(march)>;
    using S = decltype(makeSampler());
    const TaskSamplers<M, S> samplers(makeSampler(), march);
    result = traceWith(march, samplers, tf, *ray, options, policy.skip ? &policy.skipper : nullptr, pixel);
  });
  return result;
}

double RayCaster::memoryEstimate(int width, int height, const RenderOptions& options) const {
  validate(options);
  checkImageSize(width, height);
  constexpr double kFloat = sizeof(float);
  const double voxels = double(domainVoxels(mVolume));
  const bool fitsDense = domainVoxels(mVolume) <= kMaxDenseVoxels;
  // OpenVDB grids derived from the volume (gradient, filtered) have about its topology; a dense
  // copy holds every voxel of the domain box.
  const double grid = double(mVolume.memoryBytes());
  const double denseCopy = voxels * kFloat;
  double bytes = double(width) * double(height) * sizeof(glm::vec4);
  std::lock_guard<std::mutex> lock(mCache->mutex);
  const Cache& c = *mCache;
  if (mTransferFunction2D) {
    if (!c.dense) bytes += denseCopy;
    if (!c.denseGradient) bytes += denseCopy;
    if (!c.gradient) bytes += grid;
    if (!std::holds_alternative<UniformStep>(options.step) && !c.gradientGradient) bytes += grid;
    if (const auto* a = std::get_if<AdaptiveStep>(&options.step)) {
      const int w = adaptiveFilterWindow(a->windowVoxels);
      if (!c.filtered.count(w)) bytes += grid;
      if (!c.denseFiltered.count(w)) bytes += denseCopy;
      if (!c.denseFilteredGradientGradient.count(w)) bytes += grid + denseCopy;
    }
    return bytes;
  }
  if (!fitsDense) return bytes;  // the tree path allocates nothing per voxel
  const bool adaptive = std::holds_alternative<AdaptiveStep>(options.step);
  const bool dense = options.sampler == SamplerKind::Dense;
  const bool skip = options.skipEmpty && !std::holds_alternative<PreintegratedStep>(options.step);
  if ((dense || skip) && !c.dense) bytes += denseCopy;  // the macro-cells are built from it
  if (skip && !c.macroCells) bytes += voxels / 512.0 * (sizeof(glm::vec2) + 1.0);
  if ((adaptive || std::holds_alternative<GlobalNyquistStep>(options.step)) && !c.gradient) bytes += grid;
  if (std::holds_alternative<KrausStep>(options.step) && !c.dataBandwidth) bytes += denseCopy;
  if (const auto* a = std::get_if<AdaptiveStep>(&options.step)) {
    const int w = adaptiveFilterWindow(a->windowVoxels);
    if (!c.filtered.count(w)) bytes += grid;
    if (dense && !c.denseFiltered.count(w)) bytes += denseCopy;
  }
  if (const auto* p = std::get_if<PreintegratedStep>(&options.step))
    if (!c.tables.count({p->stepVoxels, p->tableResolution, p->tableOversampling}))
      bytes += double(p->tableResolution) * double(p->tableResolution) * sizeof(glm::vec4);
  return bytes;
}

double RayCaster::sampleBound(const Camera& camera, int width, int height, const RenderOptions& options,
                              Bound precision) const {
  validate(options);
  if (width < 1 || height < 1)
    throw std::invalid_argument("image size " + std::to_string(width) + "x" + std::to_string(height) +
                                ": width and height must be at least 1");
  const bool tight = precision == Bound::Tight;
  const SmallestStep step = smallestStep(*this, options, tight);
  const RayLengths rays = tight ? tightRayLengths(mVolume, camera, width, height, options.threads)
                                : quickRayLengths(mVolume, width, height);
  return samplesFor(rays, step);
}

RayCaster::Result RayCaster::render(const Camera& camera, int width, int height,
                                    const RenderOptions& options) const {
  validate(options);
  const std::string what = stepPolicyName(options.step) + " rendering of '" + mVolume.name() + "' at " +
                           std::to_string(width) + "x" + std::to_string(height);
  // Fail up front, before building anything, when the image and derived data cannot fit.
  checkMemory(memoryEstimate(width, height, options), what);
  // ... or when the work has no end in sight. The quick bound costs nothing; the tight one (a pass
  // over the pixels, and max|f'| or v_f, which the render would build anyway) only when needed.
  if (options.maxSamples > 0.0 && sampleBound(camera, width, height, options, Bound::Quick) > options.maxSamples) {
    const SmallestStep step = smallestStep(*this, options, true);
    checkSamples(samplesFor(tightRayLengths(mVolume, camera, width, height, options.threads), step),
                 options.maxSamples, step.what + " for " + what);
  }
  // A pre-integration table not built yet is work of its own: its transfer-function samples.
  if (const auto* p = std::get_if<PreintegratedStep>(&options.step); p && options.maxSamples > 0.0 && !mTransferFunction2D) {
    bool cached = false;
    {
      std::lock_guard<std::mutex> lock(mCache->mutex);
      cached = mCache->tables.count({p->stepVoxels, p->tableResolution, p->tableOversampling}) > 0;
    }
    if (!cached)
      checkSamples(tableSubSteps(mTransferFunction, *p, tfBandwidth()), options.maxSamples,
                   "pre-integration table of " + std::to_string(p->tableResolution) + "x" +
                       std::to_string(p->tableResolution) + " entries (--table-resolution) at table oversampling " +
                       number(p->tableOversampling) + " (--table-oversample) for " + what);
  }
  const auto setupStart = Clock::now();
  Result result{Image(width, height), RenderStats{}};
  RenderStats& stats = result.stats;
  stats.mode = stepPolicyName(options.step);
  stats.width = width;
  stats.height = height;
  stats.rays = std::uint64_t(width) * std::uint64_t(height);
  stats.earlyExitThreshold = options.earlyExitThreshold;
  stats.jitter = options.jitter;

  const ResolvedPolicy policy = resolvePolicy(*this, options, stats);

  const int tile = options.tileSize;
  const int tilesX = (width + tile - 1) / tile;
  const int tilesY = (height + tile - 1) / tile;
  const std::size_t tileCount = std::size_t(tilesX) * std::size_t(tilesY);
  std::vector<TileStats> tileStats(tileCount);
  std::atomic<std::size_t> tilesDone{0};
  tbb::task_arena arena(effectiveThreads(options.threads));
  stats.threads = arena.max_concurrency();
  stats.setupSeconds = secondsSince(setupStart);

  const auto renderStart = Clock::now();
  Image& image = result.image;
  // One instantiation of the tile loop per march and sampler kind: no dispatch inside the loop.
  const EmptySpaceSkipper* skip = policy.skip ? &policy.skipper : nullptr;
  dispatch(policy, *this, [&](const auto& march, auto makeSampler, const auto& tf) {
    using M = std::decay_t<decltype(march)>;
    using S = decltype(makeSampler());
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, tileCount, 1),
                        [&](const tbb::blocked_range<std::size_t>& range) {
        const TaskSamplers<M, S> samplers(makeSampler(), march);  // accessors are per task, not shared
        for (std::size_t t = range.begin(); t != range.end(); ++t) {
          const int x0 = int(t % std::size_t(tilesX)) * tile;
          const int y0 = int(t / std::size_t(tilesX)) * tile;
          const int x1 = std::min(x0 + tile, width);
          const int y1 = std::min(y0 + tile, height);
          TileStats& ts = tileStats[t];
          for (int y = y0; y < y1; ++y) {
            for (int x = x0; x < x1; ++x) {
              const auto ray = toIndexRay(mVolume, camera.ray(x + 0.5, y + 0.5, width, height));
              if (!ray) {
                image.at(x, y) = glm::vec4(0.0f);
                continue;
              }
              const RayResult rr = traceWith(march, samplers, tf, *ray, options, skip, {x, y});
              image.at(x, y) = rr.rgba;
              ++ts.raysHit;
              ts.raysTerminatedEarly += rr.terminatedEarly;
              ts.samples += rr.samples;
              ts.samplesNonzero += rr.samplesNonzero;
              ts.samplesSkipped += rr.samplesSkipped;
              ts.marchedLength += rr.marchedLength;
              ts.skippedLength += rr.skippedLength;
              if (rr.samples > 0) ts.smallestStep = std::min(ts.smallestStep, rr.smallestStep);
            }
          }
          const std::size_t done = ++tilesDone;
          if (options.progress) options.progress(done, tileCount);
        }
      }, tbb::simple_partitioner());
    });
  });
  stats.renderSeconds = secondsSince(renderStart);

  // Summed in tile order, so the totals (marchedLength included) do not depend on scheduling.
  double smallest = kInf;
  for (const TileStats& ts : tileStats) {
    stats.raysHit += ts.raysHit;
    stats.raysTerminatedEarly += ts.raysTerminatedEarly;
    stats.samples += ts.samples;
    stats.samplesNonzero += ts.samplesNonzero;
    stats.samplesSkipped += ts.samplesSkipped;
    stats.marchedLength += ts.marchedLength;
    stats.skippedLength += ts.skippedLength;
    smallest = std::min(smallest, ts.smallestStep);
  }
  stats.meanStepVoxels = stats.samples > 0 ? stats.marchedLength / double(stats.samples) : 0.0;
  stats.smallestStepVoxels = std::isfinite(smallest) ? smallest : 0.0;
  return result;
}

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
  const auto acc = filtered->getConstAccessor();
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

std::string RenderStats::toJson() const {
  nlohmann::ordered_json j;
  j["mode"] = mode;
  j["step_voxels"] = stepVoxels;
  j["oversampling"] = oversampling;
  j["window_voxels"] = windowVoxels;
  j["min_step_voxels"] = minStepVoxels;
  j["tf_bandwidth"] = tfBandwidth;
  j["max_gradient"] = maxGradient;
  j["data_bandwidth"] = dataBandwidth;
  j["jitter"] = jitter;
  j["sampler"] = sampler;
  j["table_seconds"] = tableSeconds;
  j["table_bytes"] = tableBytes;
  j["skipping"] = skipping;
  j["width"] = width;
  j["height"] = height;
  j["rays"] = rays;
  j["rays_hit"] = raysHit;
  j["rays_terminated_early"] = raysTerminatedEarly;
  j["samples"] = samples;
  j["samples_nonzero"] = samplesNonzero;
  j["samples_skipped"] = samplesSkipped;
  j["marched_length_voxels"] = marchedLength;
  j["skipped_length_voxels"] = skippedLength;
  j["mean_step_voxels"] = meanStepVoxels;
  j["smallest_step_voxels"] = smallestStepVoxels;
  j["early_exit_threshold"] = earlyExitThreshold;
  j["threads"] = threads;
  j["setup_seconds"] = setupSeconds;
  j["render_seconds"] = renderSeconds;
  j["samples_per_second"] = samplesPerSecond();
  return j.dump(2);
}

}  // namespace nyqvol
