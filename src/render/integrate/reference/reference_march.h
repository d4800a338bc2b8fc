/// @file reference_march.h
/// The per-ray integrators (uniform, adaptive, pre-integrated, 2D adaptive), their per-task
/// samplers and the one-ray driver; internal to the render part. Templated on the sampler and
/// classifier so that dispatch happens once per render.
#pragma once

#include <nyqvol/core/geometry.h>
#include <nyqvol/data/sampler.h>
#include <nyqvol/data/vdb_grid.h>
#include <nyqvol/render/empty_space.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/nyquist.h>
#include <nyqvol/theory/preintegration.h>
#include <nyqvol/theory/transfer_function_2d.h>

#include "render/shading/shade.h"

#include <glm/glm.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <type_traits>
#include <utility>

namespace nyqvol {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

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
  int cutPlane = -1;    ///< the clip plane (IndexClip::planes) that set t0, or -1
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

/// Classification at ray parameter t: the classifier's own at the point; for a shaded one its
/// colour scaled by the shading there where tau > 0 (by a cut plane's normal just behind a cut).
template <class TF, class Sampler, class Ray>
TfSample classifyAlong(const TF& tf, const Sampler& sampler, const Ray& ray, double t) {
  return classifyAt(tf, sampler, ray.origin + ray.direction * t);
}
template <class Inner, class Sampler, class Ray>
TfSample classifyAlong(const Shaded<Inner>& c, const Sampler& sampler, const Ray& ray, double t) {
  const glm::dvec3 p = ray.origin + ray.direction * t;
  TfSample s = classifyAt(c.inner, sampler, p);
  if (s.extinction > 0.0f) s.color *= float(c.setup->scaleAt(sampler, p, t - ray.t0, ray.cutPlane));
  return s;
}

/// Samples one segment [a, b] at its midpoint and composites it; false once the ray is done.
template <class Sampler, class TF>
bool segment(const Sampler& sampler, const TF& tf, const IndexRay& ray, double a, double b, double earlyExit,
             Compositor& comp, RayResult& r) {
  const TfSample s = classifyAlong(tf, sampler, ray, 0.5 * (a + b));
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

/// Takes an adaptive segment of step s from a (the first one shortened to fraction s), composites
/// it and moves a to its end; false once the ray is done.
template <class Sampler, class TF>
bool adaptiveSegment(const Sampler& sampler, const TF& tf, const IndexRay& ray, double s, double earlyExit, double& a,
                     double& fraction, Compositor& comp, RayResult& r) {
  r.smallestStep = std::min(r.smallestStep, s);
  const double b = std::min(a + fraction * s, ray.t1);
  fraction = 1.0;
  if (!(b > a)) return false;
  if (!segment(sampler, tf, ray, a, b, earlyExit, comp, r)) return false;
  a = b;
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
  double shading = 0.0;  ///< the shading term added to v_g m (its largest over the volume), cycles per voxel

  /// adaptiveStep(v_g, m) with the shading term added (stepForFrequency of v_g m alone is the same
  /// step, bit for bit).
  double stepFor(double m) const { return stepForFrequency(tfBandwidth * m + shading, oversampling, minStep, window); }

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
      if (!adaptiveSegment(sampler, tf, ray, s, earlyExit, a, fraction, comp, r)) break;
    }
  }
};
/// The pre-integrated march (PreintegratedStep): uniform segments, f at both ends, table lookup.
struct PreintegratedMarch {
  const PreintegrationTable* table;
  double step;
  /// Sort-last (SortLastOptions::cells): where its flags are set, a segment whose midpoint
  /// lies in the cell belongs to another box and is passed over (the next one of ours samples its
  /// front afresh), so the boxes' renders partition the whole render's segments exactly. No
  /// flags (empty == nullptr): every segment is ours.
  EmptySpaceSkipper foreign{};
  /// With skipping, the segments that lie inside one empty macro-cell (classified by the table:
  /// MacroCells::classify(PreintegrationTable)) are passed over without sampling: the table reads
  /// opacity 0 for them, so the image is the unskipped one bit for bit; the next segment samples
  /// its front afresh.
  template <class Sampler, class TF>
  void operator()(const Sampler& sampler, const TF&, const IndexRay& ray, double earlyExit,
                  const EmptySpaceSkipper* skip, Compositor& comp, RayResult& r) const {
    r.smallestStep = step;
    const double first = ray.jitter * step;
    const double base = ray.t0 + first;
    const auto at = [&](double t) { return ray.origin + ray.direction * t; };
    float front = 0.0f;
    bool haveFront = false;
    for (std::uint64_t i = 0;; ++i) {
      const double a = i == 0 ? ray.t0 : base + double(i - 1) * step;
      if (!(a < ray.t1)) break;
      const double b = std::min(base + double(i) * step, ray.t1);
      if (!(b > a)) break;
      if (foreign.empty) {
        glm::ivec3 cell;
        if (foreign.emptyAt(at(0.5 * (a + b)), cell)) {
          haveFront = false;
          continue;
        }
      }
      if (skip && skipEmptyCell(*skip, ray, base, a, b, i, r)) {
        haveFront = false;
        continue;
      }
      if (!haveFront) {
        front = sampler.value(at(a));
        ++r.samples;
        haveFront = true;
      }
      const float back = sampler.value(at(b));
      ++r.samples;
      r.marchedLength += b - a;
      glm::vec4 seg = (*table)(front, back);
      front = back;
      if (seg.w <= 0.0f) continue;
      if (!composite(seg, b - a, earlyExit, comp, r)) break;
    }
  }

  /// When segment i ([a, b], b(i) = base + i step) ends inside an empty macro-cell, counts it and
  /// the later ones that end there as skipped and moves i to the last of them; true then.
  inline bool skipEmptyCell(const EmptySpaceSkipper& skip, const IndexRay& ray, double base, double a, double b,
                            std::uint64_t& i, RayResult& r) const {
    glm::ivec3 cell;
    const double exit =
        skip.emptyAt(ray.origin + ray.direction * a, cell) ? skip.exitT(ray.origin, ray.direction, cell) : -kInf;
    if (!(b <= exit)) return false;
    // Segments i .. j end inside the cell: b(j) = base + j step <= exit.
    std::uint64_t j = i;
    const double x = (exit - base) / step;
    if (x > double(i)) j = std::uint64_t(std::floor(x));
    while (j > i && !(std::min(base + double(j) * step, ray.t1) <= exit)) --j;
    while (j > i && !(base + double(j - 1) * step < ray.t1)) --j;  // segment j must exist
    r.samplesSkipped += j - i + 1;
    r.skippedLength += std::min(base + double(j) * step, ray.t1) - a;
    i = j;
    return true;
  }

  /// Composites a segment of length len with the table's entry seg (opacity > 0); false once the
  /// ray is done.
  inline bool composite(const glm::vec4& seg, double len, double earlyExit, Compositor& comp, RayResult& r) const {
    ++r.samplesNonzero;
    double alpha = seg.w;
    glm::dvec3 color(seg);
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
      return false;
    }
    return true;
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
  double shading = 0.0;  ///< the shading term added (its largest over the volume), cycles per voxel

  double stepFor(double m1, double m2) const {
    const double v = m1 * b10 + m2 * b01 + shading;
    if (!(v > 0.0)) return window;
    return std::clamp(1.0 / (2.0 * oversampling * v), minStep, window);
  }

  template <class Sampler, class TF, class CellMax>
  void operator()(const Sampler& sampler, const TF& tf, const IndexRay& ray, double earlyExit, const EmptySpaceSkipper*,
                  Compositor& comp, RayResult& r, const CellMax& lookups) const {
    double a = ray.t0;
    double fraction = ray.jitter;
    r.smallestStep = kInf;
    while (a < ray.t1) {
      const glm::dvec3 p = ray.origin + ray.direction * a;
      const double guess = stepFor(lookups.first.cellMax(p), lookups.second.cellMax(p));
      const glm::dvec3 c = ray.origin + ray.direction * (a + 0.5 * std::min(guess, ray.t1 - a));
      const double s = std::min(guess, stepFor(lookups.first.cellMax(c), lookups.second.cellMax(c)));
      if (!adaptiveSegment(sampler, tf, ray, s, earlyExit, a, fraction, comp, r)) break;
    }
  }
};

using AdaptiveMarch = AdaptiveMarchT<openvdb::FloatGrid>;
using DenseAdaptiveMarch = AdaptiveMarchT<DenseGrid>;

/// Clipping in index space (ClipOptions resolved for one volume): planes n.p + d >= 0 (a clip box
/// as six of them), with each plane's world unit normal for shading the cut face.
struct IndexClip {
  std::vector<glm::dvec4> planes;
  std::vector<glm::dvec3> worldNormals;
  bool any() const { return !planes.empty(); }
};

/// Cuts [t0, t1] of origin + t dir to the clip region; false when nothing is left. cutPlane is set
/// to the plane that moved t0 last (-1 if none did).
inline bool clipSpan(const IndexClip& clip, const glm::dvec3& origin, const glm::dvec3& dir, double& t0, double& t1,
                     int& cutPlane) {
  cutPlane = -1;
  for (std::size_t i = 0; i < clip.planes.size(); ++i) {
    const glm::dvec4& p = clip.planes[i];
    const glm::dvec3 n(p);
    const double at0 = glm::dot(n, origin) + p.w;  // n.(origin + t dir) + d = at0 + t slope
    const double slope = glm::dot(n, dir);
    if (slope == 0.0) {
      if (at0 < 0.0) return false;
      continue;
    }
    const double t = -at0 / slope;
    if (slope > 0.0) {
      if (t > t0) {
        t0 = t;
        cutPlane = int(i);
      }
    } else {
      t1 = std::min(t1, t);
    }
  }
  return t0 < t1;
}

inline std::optional<IndexRay> toIndexRay(const Volume& volume, const Ray& ray, const IndexClip* clip = nullptr) {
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
  if (clip && clip->any() && !clipSpan(*clip, r.origin, r.direction, r.t0, r.t1, r.cutPlane)) return std::nullopt;
  return r;
}

/// A fraction in (0, 1] from a pixel: a 64-bit integer hash (splitmix64), independent of threads.
inline double jitterFraction(glm::ivec2 pixel) {
  std::uint64_t z = (std::uint64_t(std::uint32_t(pixel.x)) << 32) ^ std::uint32_t(pixel.y);
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  z ^= z >> 31;
  return (double(z >> 11) + 1.0) * (1.0 / 9007199254740992.0);  // (0, 1]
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
      lookup.emplace(DenseCellMaxSampler(*march.filteredGradient),
                     DenseCellMaxSampler(*march.filteredGradientGradient));
  }
  ValueSampler value;
  std::optional<typename LookupFor<March>::Type> lookup;
};

struct CellAdaptiveMarch;  // iterate/adaptive_cursor.h

template <class March, class ValueSampler, class TF>
RayResult traceWith(const March& march, const TaskSamplers<March, ValueSampler>& samplers, const TF& tf, IndexRay ray,
                    const RenderOptions& options, const EmptySpaceSkipper* skip, glm::ivec2 pixel) {
  RayResult r;
  r.hit = true;
  if (options.jitter) ray.jitter = jitterFraction(pixel);
  Compositor comp;
  if constexpr (std::is_same_v<March, UniformMarch> || std::is_same_v<March, PreintegratedMarch> ||
                std::is_same_v<March, CellAdaptiveMarch>)
    march(samplers.value, tf, ray, options.earlyExitThreshold, skip, comp, r);
  else
    march(samplers.value, tf, ray, options.earlyExitThreshold, skip, comp, r, *samplers.lookup);
  r.rgba = glm::vec4(glm::vec3(comp.color), float(comp.alpha()));
  return r;
}

}  // namespace nyqvol
