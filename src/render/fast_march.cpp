// The float integrator's per-ray marches (declared in fast_march.h).
//
// Tried and measured (tooth 512x512, step 0.5, one thread, best of 5): compiling these with GCC's
// target_clones for x86-64-v4 (AVX-512) and v3 (AVX2 + FMA) beside the baseline gave no
// measurable gain (47.9 against 46-48 M samples/s): the scalar loop is bound by its dependent
// chain of lookups, not by instruction width, and FMA contraction would make images differ in
// the last bits between CPUs. Wider units need ray packets (README, Performance).
#include "render/fast_march.h"


namespace nyqvol {

namespace {

/// Scales an entry's colour by the shading at ray parameter t (where it has alpha).
template <class Volume>
inline void shadeEntry(const ShadeSetup& shade, const Volume& volume, const IndexRay& ray, double t, glm::vec4& e) {
  if (!(e.w > 0.0f)) return;
  const float s = float(shade.scaleAt(volume, ray.origin + ray.direction * t, t - ray.t0, ray.cutPlane));
  e.x *= s;
  e.y *= s;
  e.z *= s;
}

}  // namespace

template <bool Shade, class Volume>
bool FastUniformMarch::sampleRange(const Volume& volume, const IndexRay& ray, const UniformLattice& lattice,
                                   std::uint64_t k0, std::uint64_t k1, float earlyExit, FastCompositor& comp,
                                   RayResult& r) const {
  if (k0 >= k1) return true;
  const auto partial = [&](std::uint64_t k) {
    const glm::dvec3 p = ray.origin + ray.direction * lattice.mid(k);
    const float v = volume.value(p);
    const double len = lattice.end(k) - lattice.start(k);
    glm::vec4 e = segmentEntry(tables->colourTau(v), float(len));
    if constexpr (Shade) shadeEntry(*shade, volume, ray, lattice.mid(k), e);
    ++r.samples;
    r.marchedLength += len;
    r.samplesNonzero += e.w > 0.0f;
    return comp.add(e, earlyExit);
  };
  std::uint64_t k = k0;
  if (k == 0 && !partial(k++)) return false;
  const std::uint64_t interiorEnd = std::min(k1, lattice.count - 1);
  const std::uint64_t first = k;
  bool alive = true;
  if (k < interiorEnd) {
    // The hot loop, on locals only (stores through comp or r could alias the volume's floats
    // and force reloads). Interior segments are full: midpoint base + (k - 1/2) step.
    glm::vec3 color = comp.color;
    float transmittance = comp.transmittance, alpha = comp.alpha;
    std::uint64_t nonzero = 0;
    const glm::dvec3 o = ray.origin, d = ray.direction;
    const double base = lattice.base, step = lattice.step;
    double kd = double(k);
    for (; k < interiorEnd; ++k, kd += 1.0) {
      const double t = base + (kd - 0.5) * step;
      const float v = volume.value(o + d * t);
      glm::vec4 e = tables->stepEntry(v);
      if constexpr (Shade) shadeEntry(*shade, volume, ray, t, e);
      nonzero += e.w > 0.0f;
      color += transmittance * glm::vec3(e);
      alpha += transmittance * e.w;
      transmittance *= 1.0f - e.w;
      if (transmittance < earlyExit) {
        ++k;
        alive = false;
        break;
      }
    }
    comp.color = color;
    comp.transmittance = transmittance;
    comp.alpha = alpha;
    r.samples += k - first;
    r.samplesNonzero += nonzero;
    r.marchedLength += double(k - first) * step;
  }
  if (!alive) return false;
  if (k < k1 && !partial(k)) return false;  // the last segment, shortened at t1
  return true;
}

void FastUniformMarch::run(const IndexRay& ray, float earlyExit, const EmptySpaceSkipper* skip,
                           FastCompositor& comp, RayResult& r) const {
  withFastVolume(*grid, [&](const auto& volume) { runWith(volume, ray, earlyExit, skip, comp, r); });
}

template <class Volume>
void FastUniformMarch::runWith(const Volume& volume, const IndexRay& ray, float earlyExit,
                               const EmptySpaceSkipper* skip, FastCompositor& comp, RayResult& r) const {
  r.smallestStep = step;
  const UniformLattice lattice(ray, step);
  if (lattice.count == 0) return;
  const auto range = [&](std::uint64_t k0, std::uint64_t k1) {
    return shade ? sampleRange<true>(volume, ray, lattice, k0, k1, earlyExit, comp, r)
                 : sampleRange<false>(volume, ray, lattice, k0, k1, earlyExit, comp, r);
  };
  if (!skip) {
    r.terminatedEarly = !range(0, lattice.count);
    return;
  }
  CellWalk walk(*skip, ray.origin, ray.direction, ray.t0, ray.t1);
  std::uint64_t k = 0;
  for (;;) {
    const std::uint64_t end = walk.last() ? lattice.count : lattice.before(walk.exit());
    if (walk.empty()) {
      if (end > k) {
        r.samplesSkipped += end - k;
        r.skippedLength += lattice.end(end - 1) - lattice.start(k);
      }
    } else if (!range(k, end)) {
      r.terminatedEarly = true;
      return;
    }
    k = end;
    if (walk.last()) return;
    walk.next();
  }
}

void FastAdaptiveMarch::run(const IndexRay& ray, float earlyExit, const EmptySpaceSkipper*, FastCompositor& comp,
                            RayResult& r) const {
  withFastVolume(*grid, [&](const auto& volume) { runWith(volume, ray, earlyExit, comp, r); });
}

template <class Volume>
void FastAdaptiveMarch::runWith(const Volume& volume, const IndexRay& ray, float earlyExit, FastCompositor& comp,
                                RayResult& r) const {
  steps.segments(ray, r, [&](double a, double e, double) {
    const glm::dvec3 p = ray.origin + ray.direction * (0.5 * (a + e));
    const float v = volume.value(p);
    glm::vec4 entry = segmentEntry(tables->colourTau(v), float(e - a));
    if (shade) shadeEntry(*shade, volume, ray, 0.5 * (a + e), entry);
    ++r.samples;
    r.marchedLength += e - a;
    r.samplesNonzero += entry.w > 0.0f;
    if (comp.add(entry, earlyExit)) return true;
    r.terminatedEarly = true;
    return false;
  });
}

}  // namespace nyqvol
