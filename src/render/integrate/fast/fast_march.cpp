// The float integrator's per-ray marches (declared in fast_march.h).
//
// Tried and measured (tooth 512x512, step 0.5, one thread, best of 5): compiling these with GCC's
// target_clones for x86-64-v4 (AVX-512) and v3 (AVX2 + FMA) beside the baseline gave no
// measurable gain (47.9 against 46-48 M samples/s): the scalar loop is bound by its dependent
// chain of lookups, not by instruction width, and FMA contraction would make images differ in
// the last bits between CPUs. Wider units need ray packets (docs/performance.md).
#include "render/integrate/fast/fast_march.h"

namespace nyqvol {

template <class Volume>
bool FastUniformMarch::samplePartial(const Volume& volume, const IndexRay& ray, const UniformLattice& lattice,
                                     std::uint64_t k, float earlyExit, FastCompositor& comp, RayResult& r) const {
  const glm::dvec3 p = ray.origin + ray.direction * lattice.mid(k);
  const float v = volume.value(p);
  const double len = lattice.end(k) - lattice.start(k);
  glm::vec4 e = segmentEntry(tables->colourTau(v), float(len));
  if (fastShade) {
    const FastShade& fs = *fastShade;
    shadeEntry(fs.params(), volume, glm::vec3(p - glm::dvec3(volume.lo())), float(lattice.mid(k) - ray.t0),
               fs.cutDepth(ray.cutPlane), fs.cutFace(ray.cutPlane), e);
  }
  ++r.samples;
  r.marchedLength += len;
  r.samplesNonzero += e.w > 0.0f;
  return comp.add(e, earlyExit);
}

template <bool Shade, class Volume>
bool FastUniformMarch::sampleInterior(const Volume& volume, const IndexRay& ray, const UniformLattice& lattice,
                                      std::uint64_t a, std::uint64_t b, float earlyExit, FastCompositor& comp,
                                      RayResult& r) const {
  // The hot loop, on locals only (stores through comp or r could alias the volume's floats and
  // force reloads). Interior segments are full: midpoint base + (k - 1/2) step, in float from the
  // ray's entry (FloatRay); the packet kernels (packet_kernel_impl.h) repeat these operations.
  glm::vec3 color = comp.color;
  float transmittance = comp.transmittance, alpha = comp.alpha;
  std::uint64_t nonzero = 0;
  const FloatRay fr(ray, volume.lo());
  const float stepF = float(step);
  const bool inFloat = lattice.count <= kFloatLatticeSegments;
  const glm::dvec3 o = ray.origin, d = ray.direction;
  const glm::dvec3 lo(volume.lo());
  // Shade: at the sample's float position, depth (k + c) step behind the entry (the kernels').
  const packet::Shading* sh = Shade ? &fastShade->params() : nullptr;
  const float cutDepth = Shade ? fastShade->cutDepth(ray.cutPlane) : 0.0f;
  const float cutFace = Shade ? fastShade->cutFace(ray.cutPlane) : 0.0f;
  std::uint64_t k = a;
  float kf = float(a);
  bool alive = true;
  for (; k < b; ++k, kf += 1.0f) {
    const double t = lattice.base + (double(k) - 0.5) * step;  // (the double lattice only)
    const glm::vec3 q = inFloat ? fr.at(kf, stepF) : glm::vec3(o + d * t - lo);
    const float v = volume.valueAt(q);
    glm::vec4 e = tables->stepEntry(v);
    if constexpr (Shade)
      shadeEntry(*sh, volume, q, inFloat ? (kf + fr.c) * stepF : float(t - ray.t0), cutDepth, cutFace, e);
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
  countInterior(k - a, nonzero, r);
  return alive;
}

void FastUniformMarch::run(const IndexRay& ray, float earlyExit, const EmptySpaceSkipper* skip, FastCompositor& comp,
                           RayResult& r) const {
  const auto march = [&](const auto& volume) { runWith(volume, ray, earlyExit, skip, comp, r); };
  if (grid)
    withFastVolume(*grid, march);
  else
    withChunkedVolume(*chunks, march);
}

template <class Volume>
void FastUniformMarch::runWith(const Volume& volume, const IndexRay& ray, float earlyExit,
                               const EmptySpaceSkipper* skip, FastCompositor& comp, RayResult& r) const {
  r.smallestStep = step;
  UniformCursor cursor(ray, step, skip);
  const UniformLattice& lattice = cursor.lattice();
  const auto partial = [&](std::uint64_t k) { return samplePartial(volume, ray, lattice, k, earlyExit, comp, r); };
  std::uint64_t a = 0, b = 0;
  while (cursor.next(partial, r, a, b)) {
    const bool alive = fastShade ? sampleInterior<true>(volume, ray, lattice, a, b, earlyExit, comp, r)
                                 : sampleInterior<false>(volume, ray, lattice, a, b, earlyExit, comp, r);
    if (!alive) {
      r.terminatedEarly = true;
      return;
    }
  }
}

void FastAdaptiveMarch::run(const IndexRay& ray, float earlyExit, const EmptySpaceSkipper*, FastCompositor& comp,
                            RayResult& r) const {
  const auto march = [&](const auto& volume) { runWith(volume, ray, earlyExit, comp, r); };
  if (grid)
    withFastVolume(*grid, march);
  else
    withChunkedVolume(*chunks, march);
}

template <bool Shade, class Volume>
bool FastAdaptiveMarch::sampleRun(const Volume& volume, const IndexRay& ray, const AdaptiveRun& run, float earlyExit,
                                  FastCompositor& comp, RayResult& r) const {
  // On locals only, as the uniform interior loop; the packet kernels (packet_kernel_impl.h)
  // repeat these operations.
  glm::vec3 color = comp.color;
  float transmittance = comp.transmittance, alpha = comp.alpha;
  std::uint64_t nonzero = 0;
  const glm::vec3 origin(ray.origin + ray.direction * run.a - glm::dvec3(volume.lo()));
  const glm::vec3 dir(ray.direction);
  const float s = float(run.s);
  // Shade: at the sample's float position, depth d0 + (j + 1/2) s behind the entry (the kernels').
  const packet::Shading* sh = Shade ? &fastShade->params() : nullptr;
  const float cutDepth = Shade ? fastShade->cutDepth(ray.cutPlane) : 0.0f;
  const float cutFace = Shade ? fastShade->cutFace(ray.cutPlane) : 0.0f;
  const float d0 = float(run.a - ray.t0);
  std::uint64_t j = 0;
  float jf = 0.0f;
  bool alive = true;
  for (; j < run.n; ++j, jf += 1.0f) {
    const float sp = (jf + 0.5f) * s;
    const glm::vec3 q = origin + dir * sp;
    const float v = volume.valueAt(q);
    glm::vec4 e = segmentEntry(tables->colourTau(v), s);
    if constexpr (Shade) shadeEntry(*sh, volume, q, d0 + sp, cutDepth, cutFace, e);
    nonzero += e.w > 0.0f;
    color += transmittance * glm::vec3(e);
    alpha += transmittance * e.w;
    transmittance *= 1.0f - e.w;
    if (transmittance < earlyExit) {
      ++j;
      alive = false;
      break;
    }
  }
  comp.color = color;
  comp.transmittance = transmittance;
  comp.alpha = alpha;
  countRun(j, nonzero, run.s, r);
  if (!alive) r.terminatedEarly = true;
  return alive;
}

template <class Volume>
void FastAdaptiveMarch::runWith(const Volume& volume, const IndexRay& ray, float earlyExit, FastCompositor& comp,
                                RayResult& r) const {
  AdaptiveCursor cursor(steps, ray, r);
  AdaptiveRun run;
  for (std::uint64_t runs = 0;; ++runs) {
    // The packet march queues kTransmittanceRuns runs at a time, from the T before them.
    if (runs % kTransmittanceRuns == 0) cursor.setTransmittance(comp.transmittance);
    if (!cursor.next(r, run)) return;
    const bool alive = fastShade ? sampleRun<true>(volume, ray, run, earlyExit, comp, r)
                                 : sampleRun<false>(volume, ray, run, earlyExit, comp, r);
    if (!alive) return;
  }
}

}  // namespace nyqvol

namespace nyqvol {

// The packet march (fast_packets.cpp) does its lanes' scalar work through these.
#define NYQVOL_FAST_MARCH_INSTANTIATE(T)                                                                          \
  template bool FastUniformMarch::samplePartial(const FastVolume<T>&, const IndexRay&, const UniformLattice&,     \
                                                std::uint64_t, float, FastCompositor&, RayResult&) const;         \
  template void FastUniformMarch::runWith(const FastVolume<T>&, const IndexRay&, float, const EmptySpaceSkipper*, \
                                          FastCompositor&, RayResult&) const;
#define NYQVOL_CHUNKED_MARCH_INSTANTIATE(T)                                                                          \
  template bool FastUniformMarch::samplePartial(const ChunkedVolume<T>&, const IndexRay&, const UniformLattice&,     \
                                                std::uint64_t, float, FastCompositor&, RayResult&) const;            \
  template void FastUniformMarch::runWith(const ChunkedVolume<T>&, const IndexRay&, float, const EmptySpaceSkipper*, \
                                          FastCompositor&, RayResult&) const;                                        \
  template bool FastUniformMarch::sampleInterior<false>(const ChunkedVolume<T>&, const IndexRay&,                    \
                                                        const UniformLattice&, std::uint64_t, std::uint64_t, float,  \
                                                        FastCompositor&, RayResult&) const;
NYQVOL_CHUNKED_MARCH_INSTANTIATE(float)
NYQVOL_CHUNKED_MARCH_INSTANTIATE(std::uint8_t)
NYQVOL_CHUNKED_MARCH_INSTANTIATE(std::int8_t)
NYQVOL_CHUNKED_MARCH_INSTANTIATE(std::uint16_t)
NYQVOL_CHUNKED_MARCH_INSTANTIATE(std::int16_t)
#undef NYQVOL_CHUNKED_MARCH_INSTANTIATE
NYQVOL_FAST_MARCH_INSTANTIATE(float)
NYQVOL_FAST_MARCH_INSTANTIATE(std::uint8_t)
NYQVOL_FAST_MARCH_INSTANTIATE(std::int8_t)
NYQVOL_FAST_MARCH_INSTANTIATE(std::uint16_t)
NYQVOL_FAST_MARCH_INSTANTIATE(std::int16_t)
#undef NYQVOL_FAST_MARCH_INSTANTIATE

}  // namespace nyqvol
