/// @file fast_march.h
/// The float integrator (Integrator::Fast): the uniform and adaptive marches over the interval
/// iterator (cell_walk.h), trilinear in float from the dense copy, the transfer function from
/// FastTables, compositing in float; internal to the render part. The double marches of
/// reference_march.h stay the reference (Integrator::Reference) that ground truths are rendered
/// with.
#pragma once

#include "render/derived/chunked_grid.h"
#include "render/derived/fast_tables.h"
#include "render/integrate/packets/packet_kernel.h"
#include "render/integrate/reference/reference_march.h"
#include "render/iterate/adaptive_cursor.h"
#include "render/iterate/cell_walk.h"
#include "render/shading/fast_shade.h"
#include "render/shading/shade.h"

#include <glm/glm.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <optional>
#include <string>
#include <type_traits>

namespace nyqvol {

/// Front-to-back compositing in float: colour premultiplied, transmittance T, and the output
/// alpha accumulated as sum T alpha (= 1 - T exactly, but in float it keeps optical depths far
/// below epsilon that 1 - T rounds to 0, so colour never exceeds maxColor times alpha).
struct FastCompositor {
  glm::vec3 color{0.0f};
  float transmittance = 1.0f;
  float alpha = 0.0f;
  /// Adds a segment's (c alpha, alpha); false once T falls below the early-exit threshold.
  bool add(const glm::vec4& e, float earlyExit) {
    color += transmittance * glm::vec3(e);
    alpha += transmittance * e.w;
    transmittance *= 1.0f - e.w;
    return !(transmittance < earlyExit);
  }
  glm::vec4 rgba() const { return glm::vec4(color, std::min(alpha, 1.0f)); }
};

/// exp(-x) for x >= 0 in float, by the operations packet_kernel.h's exp_constants describe (the
/// packet kernels repeat them lane by lane, so the adaptive march's packets are its scalar loop
/// bit for bit): within 2 ulp of exp(-x) over [1/16, 87] (tested), 1.6e-38 beyond.
NYQVOL_HOT float expNegative(float x) {
  using namespace packet::exp_constants;
  x = x < kExpMaxArg ? x : kExpMaxArg;  // a NaN reads as the largest argument
  const int n = int(x * kLog2e + 0.5f);
  const float nf = float(n);
  const float u = -((x - nf * kLn2Hi) - nf * kLn2Lo);
  const float p = 1.0f + u * (1.0f + u * (kC2 + u * (kC3 + u * (kC4 + u * (kC5 + u * (kC6 + u * kC7))))));
  const std::uint32_t bits = std::uint32_t(127 - n) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return p * scale;
}

/// 1 - exp(-x) for x >= 0 in float: a Taylor polynomial below 1/16 (its truncation error
/// x^5/120 is under 1e-8 relative there, and it keeps tiny optical depths that 1 - exp(-x) would
/// cancel away), expNegative above (no cancellation left to fear).
NYQVOL_HOT float oneMinusExp(float x) {
  if (x < packet::exp_constants::kTaylorBelow) return x * (1.0f - x * (0.5f - x * (1.0f / 6.0f - x * (1.0f / 24.0f))));
  return 1.0f - expNegative(x);
}

/// (c alpha, alpha) of a segment of length len from a (c, tau) entry: alpha = 1 - exp(-tau len).
NYQVOL_HOT glm::vec4 segmentEntry(const glm::vec4& colourTau, float len) {
  const float alpha = oneMinusExp(colourTau.w * len);
  return glm::vec4(glm::vec3(colourTau) * alpha, alpha);
}

/// The uniform policies' sample lattice of one ray (UniformMarch's): segment 0 is [t0, base]
/// with base = t0 + jitter step, segment k >= 1 is [base + (k-1) step, base + k step], the last
/// one shortened to end at t1; each is represented by its midpoint.
struct UniformLattice {
  double t0, t1, base, step, invStep;
  std::uint64_t count = 0;  ///< segments of the ray

  UniformLattice(const IndexRay& ray, double stepVoxels)
      : t0(ray.t0), t1(ray.t1), base(ray.t0 + ray.jitter * stepVoxels), step(stepVoxels), invStep(1.0 / stepVoxels) {
    if (!(t0 < t1)) return;
    const double c = (t1 - base) * invStep;
    std::uint64_t n = c > 0.0 ? std::uint64_t(std::ceil(c)) + 1 : 1;
    while (n > 1 && !(start(n - 1) < t1)) --n;
    while (start(n) < t1) ++n;
    count = n;
  }
  double start(std::uint64_t k) const { return k == 0 ? t0 : base + double(k - 1) * step; }
  double end(std::uint64_t k) const { return std::min(base + double(k) * step, t1); }
  double mid(std::uint64_t k) const { return 0.5 * (start(k) + end(k)); }
  /// Segments whose midpoint lies before t (midpoints increase with k): where an interval ending
  /// at t splits the lattice.
  std::uint64_t before(double t) const {
    if (count == 0 || !(mid(0) < t)) return 0;
    const double x = (t - base) * invStep + 0.5;  // mid(k) < t for k < x (k >= 1, before rounding)
    std::uint64_t k = x <= 1.0 ? 1 : (x >= double(count) ? count : std::uint64_t(std::ceil(x)));
    while (k < count && mid(k) < t) ++k;
    while (k > 1 && !(mid(k - 1) < t)) --k;
    return k;
  }
};

/// The float form of a ray's interior samples (the scalar loop's and the packet kernels'): the
/// entry point t0 relative to the dense box's corner, the direction, and c = jitter - 1/2, so
/// that interior segment k (>= 1) has its midpoint at origin + dir (k + c) step. Measured from
/// the entry, the positions stay small and float keeps them to a few 1e-5 voxel.
struct FloatRay {
  glm::vec3 origin{0.0f}, dir{0.0f};
  float c = 0.0f;
  FloatRay(const IndexRay& ray, const glm::ivec3& boxLo)
      : origin(ray.origin + ray.direction * ray.t0 - glm::dvec3(boxLo)),
        dir(ray.direction),
        c(float(ray.jitter - 0.5)) {}
  glm::vec3 at(float k, float step) const { return origin + dir * ((k + c) * step); }
};

/// Rays longer than this many segments take the scalar interior loop in double instead: a float
/// segment index is exact below 2^24.
inline constexpr std::uint64_t kFloatLatticeSegments = std::uint64_t(1) << 24;

/// One ray of the uniform march as a sequence of interior ranges: the interval iterator's walk
/// (cell_walk.h) merged into runs of non-empty macro-cells, the lattice's first and last
/// (shortened) segments done through `partial`, skipped segments counted. The scalar march and the
/// packet march (fast_packets.cpp) both consume it, so they sample the same segments in the same
/// order.
class UniformCursor {
 public:
  /// owner: where set (the chunked copy's table, ChunkedGrid::owner, over the walk's cells), a
  /// range also ends where the walk enters a cell of another chunk, so each range reads one
  /// chunk (rangeOwner()); skip must then be set (all cells non-empty without skipping).
  UniformCursor(const IndexRay& ray, double step, const EmptySpaceSkipper* skip, const std::uint32_t* owner = nullptr)
      : mLattice(ray, step), mOwner(owner) {
    if (skip && mLattice.count > 0) mWalk.emplace(*skip, ray.origin, ray.direction, ray.t0, ray.t1);
  }
  const UniformLattice& lattice() const { return mLattice; }
  /// The owner of the cells of the range next() last returned (with an owner table).
  std::uint32_t rangeOwner() const { return mRunOwner; }

  /// The next range [a, b) of interior segments (full length, 1 <= a < b <= count - 1) to
  /// sample, after any first or last segment before it (partial(k) samples segment k and returns
  /// false once the ray is opaque) and the skipped segments before it. False when the ray is done;
  /// r.terminatedEarly is set where a partial segment ended it.
  template <class Partial>
  bool next(Partial&& partial, RayResult& r, std::uint64_t& a, std::uint64_t& b) {
    const std::uint64_t count = mLattice.count;
    for (;;) {
      if (mK < mEnd) {
        if (mK == 0 || mK == count - 1) {
          if (!partial(mK)) {
            r.terminatedEarly = true;
            return false;
          }
          ++mK;
          continue;
        }
        a = mK;
        b = std::min(mEnd, count - 1);
        mK = b;
        return true;
      }
      if (mDone || count == 0) return false;
      if (!mWalk) {
        mEnd = count;
        mDone = true;
        continue;
      }
      if (mWalk->empty())
        skipEmptyRun(r);
      else
        findNonEmptyRunEnd();
    }
  }

 private:
  /// A run of empty cells: skipped up to the next non-empty cell or the ray's end.
  NYQVOL_HOT void skipEmptyRun(RayResult& r) {
    CellWalk& w = *mWalk;
    const std::uint64_t count = mLattice.count;
    std::uint64_t end = count;
    for (;;) {
      if (w.last()) {
        mDone = true;
        break;
      }
      const double exit = w.exit();
      w.next();
      if (!w.empty()) {
        end = mLattice.before(exit);
        break;
      }
    }
    if (end > mK) {
      r.samplesSkipped += end - mK;
      r.skippedLength += mLattice.end(end - 1) - mLattice.start(mK);
      mK = end;
    }
  }
  /// A run of non-empty cells: it ends before the next empty cell (or the next cell of another
  /// chunk) or at the ray's end.
  NYQVOL_HOT void findNonEmptyRunEnd() {
    CellWalk& w = *mWalk;
    if (mOwner) mRunOwner = mOwner[w.index()];
    for (;;) {
      if (w.last()) {
        mEnd = mLattice.count;
        mDone = true;
        break;
      }
      const double exit = w.exit();
      w.next();
      if (w.empty() || (mOwner && mOwner[w.index()] != mRunOwner)) {
        mEnd = std::max(mK, mLattice.before(exit));
        break;
      }
    }
  }

  UniformLattice mLattice;
  std::optional<CellWalk> mWalk;
  std::uint64_t mK = 0, mEnd = 0;  ///< next segment; end of the current non-empty run
  bool mDone = false;              ///< no cells left to walk
  const std::uint32_t* mOwner = nullptr;
  std::uint32_t mRunOwner = 0;
};

/// The uniform march on the fast path. Samples sit on the lattice whether or not skipping is on;
/// a sample in an empty cell has alpha = 0 and colour 0 in the tables, which composite to exactly
/// nothing, so skipping leaves the image bit for bit unchanged.
struct FastUniformMarch {
  const DenseGrid* grid;  ///< the dense copy, or null: the chunked copy
  const FastTables* tables;
  double step;
  const ShadeSetup* shade = nullptr;    ///< gradient shading, or none
  const ChunkedGrid* chunks = nullptr;  ///< where grid is null
  /// Where shade is set: its float form for this march's copy (prepareFastShade), which the
  /// marches shade with.
  std::shared_ptr<const FastShade> fastShade;
  /// The chunked copy's cells, all non-empty: what the packet march walks to split ranges by
  /// chunk when skipping is off.
  EmptySpaceSkipper chunkCells{};

  /// Samples interior segments [a, b) of the lattice into comp and r; false once the ray is
  /// opaque. Shade: scale each sample's colour by the shading at its point (fast_march.cpp).
  template <bool Shade, class Volume>
  bool sampleInterior(const Volume& volume, const IndexRay& ray, const UniformLattice& lattice, std::uint64_t a,
                      std::uint64_t b, float earlyExit, FastCompositor& comp, RayResult& r) const;
  /// Counts `taken` interior segments of a range, `nonzero` of them with alpha > 0, into r: the
  /// one bookkeeping of the scalar loop and the packet march.
  void countInterior(std::uint64_t taken, std::uint64_t nonzero, RayResult& r) const {
    r.samples += taken;
    r.samplesNonzero += nonzero;
    r.marchedLength += double(taken) * step;
  }
  /// Samples one first or last segment k through colourTau; false once the ray is opaque.
  template <class Volume>
  bool samplePartial(const Volume& volume, const IndexRay& ray, const UniformLattice& lattice, std::uint64_t k,
                     float earlyExit, FastCompositor& comp, RayResult& r) const;
  /// One ray (fast_march.cpp).
  void run(const IndexRay& ray, float earlyExit, const EmptySpaceSkipper* skip, FastCompositor& comp,
           RayResult& r) const;
  /// The rays[0..n) through packets of `kernel`'s width (fast_packets.cpp): out[i] is what run()
  /// and traceAny() give rays[i] (jitter already set), bit for bit, rgba and hit included.
  /// Shading (fastShade) over the dense copy only. Returns the kernel's lane-steps (lanes x
  /// lockstep iterations).
  std::uint64_t runPackets(const packet::Kernel& kernel, const IndexRay* rays, std::size_t n, float earlyExit,
                           const EmptySpaceSkipper* skip, RayResult* out) const;
  template <class Volume>
  std::uint64_t packetsWith(const Volume& volume, const packet::Kernel& kernel, const IndexRay* rays, std::size_t n,
                            float earlyExit, const EmptySpaceSkipper* skip, RayResult* out) const;
  /// One ray through the volume of the grid's storage type.
  template <class Volume>
  void runWith(const Volume& volume, const IndexRay& ray, float earlyExit, const EmptySpaceSkipper* skip,
               FastCompositor& comp, RayResult& r) const;
};

/// The adaptive march on the fast path: CellSteps' segments (paper or composite steps per
/// macro-cell; the paper's from the largest gradient magnitude over the voxels a trilinear sample
/// inside the cell reads), each sampled at its midpoint through FastTables. Each run of the
/// cursor (AdaptiveRun: equal segments inside a cell, or a single segment) is sampled in float
/// from its start, as the uniform interior is from the ray's entry: midpoint j at
/// start + dir (j + 1/2) s.
struct FastAdaptiveMarch {
  const DenseGrid* grid;  ///< the dense copy, or null: the chunked copy
  const FastTables* tables;
  CellSteps steps;
  const ShadeSetup* shade = nullptr;           ///< gradient shading, or none
  const ChunkedGrid* chunks = nullptr;         ///< where grid is null
  std::shared_ptr<const FastShade> fastShade;  ///< as FastUniformMarch's

  /// The float integrator over the segments (fast_march.cpp).
  void run(const IndexRay& ray, float earlyExit, const EmptySpaceSkipper*, FastCompositor& comp, RayResult& r) const;
  template <class Volume>
  void runWith(const Volume& volume, const IndexRay& ray, float earlyExit, FastCompositor& comp, RayResult& r) const;
  /// The run's segments (the packet kernels repeat these operations); false once the ray is
  /// opaque.
  template <bool Shade, class Volume>
  bool sampleRun(const Volume& volume, const IndexRay& ray, const AdaptiveRun& run, float earlyExit,
                 FastCompositor& comp, RayResult& r) const;
  /// Counts `taken` segments of a run of step s, `nonzero` of them with alpha > 0, into r: the
  /// one bookkeeping of the scalar loop and the packet march.
  static void countRun(std::uint64_t taken, std::uint64_t nonzero, double s, RayResult& r) {
    r.samples += taken;
    r.samplesNonzero += nonzero;
    r.marchedLength += double(taken) * s;
  }
  /// The rays[0..n) through packets of `kernel`'s width (fast_packets.cpp): out[i] is what run()
  /// and traceAny() give rays[i] (jitter already set), bit for bit, shaded or not. Over the
  /// dense copy only. Returns the kernel's lane-steps.
  std::uint64_t runPackets(const packet::Kernel& kernel, const IndexRay* rays, std::size_t n, float earlyExit,
                           const EmptySpaceSkipper* skip, RayResult* out) const;
};

}  // namespace nyqvol

namespace nyqvol {

/// Builds a fast march's FastShade from its ShadeSetup (once per render, after resolveShading):
/// the specular table and the float constants for the march's copy. Without shading, none.
/// Over the dense copy, `gradient` (or null) gives the normals (FastShade).
template <class March>
void prepareFastShade(March& march, const ShadingGradient* gradient = nullptr) {
  march.fastShade.reset();
  if (!march.shade) return;
  if (march.grid)
    march.fastShade = std::make_shared<const FastShade>(*march.shade, march.grid->lo, gradient);
  else
    march.fastShade = std::make_shared<const FastShade>(*march.shade, march.chunks->lo);
}

template <class March>
inline constexpr bool kIsFastMarch =
    std::is_same_v<March, FastUniformMarch> || std::is_same_v<March, FastAdaptiveMarch>;

/// One ray through any resolved march: the fast ones here, the reference ones by traceWith.
template <class March, class ValueSampler, class TF>
RayResult traceAny(const March& march, const TaskSamplers<March, ValueSampler>& samplers, const TF& tf, IndexRay ray,
                   const RenderOptions& options, const EmptySpaceSkipper* skip, glm::ivec2 pixel) {
  if constexpr (kIsFastMarch<March>) {
    RayResult r;
    r.hit = true;
    if (options.jitter) ray.jitter = jitterFraction(pixel);
    FastCompositor comp;
    march.run(ray, float(options.earlyExitThreshold), skip, comp, r);
    r.rgba = comp.rgba();
    return r;
  } else {
    return traceWith(march, samplers, tf, ray, options, skip, pixel);
  }
}

}  // namespace nyqvol
